"""Run every spec of the given spec files (or folders) in dev mode and sort the outcomes.

Each run is its own child process, forked from this one once the lab is imported (a run costs
its work, not the 4 s of imports), in its own process group so a crash or hang (killed at
--timeout, with any workers it spawned) cannot stop the others; each gets its share of the CPUs
as torch threads. Atari runs go last. `${env}` and `${max_frame}` are
filled as the library test fills them (spec/survey.py: one run per spec_params env). Run
folders go under ./data, as the lab's own runs do. Outcomes:

- ran: `run_lab.py FILE NAME dev --set ...` exited 0;
- built: (--variants build) a spec_params variant after a spec's first: its env (one sub-env)
  and agent built and 100 random env steps taken, the checks that depend on the env id;
- reason: exit 2 with a one-line "cannot run here (...)" (spec/unsupported.py, docs/UNSUPPORTED.md);
- clean: exit 2 with one error line (a spec the original itself refused, say);
- FAIL: anything else (a traceback, a timeout): a bug.

    python scripts/dev_run_specs.py PATH/TO/v5/benchmark -j 2 --timeout 900
    python scripts/dev_run_specs.py PATH/TO/book --variants build   # 57 Atari games: one run, 56 builds
    python scripts/dev_run_specs.py PATH/TO/v5 PATH/TO/book -j 2 --variants build --dev-frames 2000
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

from slm_lab import cli
from slm_lab.env import make_env
from slm_lab.env.base import ensure_registered
from slm_lab.env.wrappers import is_atari
from slm_lab.experiment import lab
from slm_lab.experiment.preflight import check_runnable
from slm_lab.lib.error import LabError
from slm_lab.spec.loader import read_spec_file
from slm_lab.spec.survey import run_sets
from slm_lab.spec.validate import load_spec

BUILD_STEPS = 100


def spec_runs(paths: list[str], only: str | None, atari_only: bool = False) -> list[tuple[str, str, dict]]:
    """(file, spec name, --set pairs) of every run of the files, folders searched for specs;
    the Atari runs last (each takes minutes: a conv net's update), or alone with `atari_only`."""
    files = []
    for p in map(Path, paths):
        files += sorted(f for f in p.rglob("*") if f.suffix in (".json", ".yaml")) if p.is_dir() else [p]
    runs = []
    for f in (f.resolve() for f in files if not f.name.startswith("_")):
        for name, raw in read_spec_file(f).items():
            if only is None or only in name:
                runs += [(_plays_atari(raw, sets), (str(f), name, sets)) for sets in run_sets(raw, f)]
    runs.sort(key=lambda r: r[0])  # stable: each group keeps the files' order
    return [run for atari, run in runs if atari or not atari_only]


def _plays_atari(raw: dict, sets: dict) -> bool:
    envs = raw.get("env", [])
    names = [str(e.get("name", "")) for e in (envs if isinstance(envs, list) else [envs])] + [sets.get("env", "")]
    for name in names:
        ensure_registered(name)
    return any(is_atari(name) for name in names)


def dev_run(spec_file: str, spec_name: str, sets: dict) -> None:
    argv = ["run", spec_file, spec_name, "dev"]
    for k, v in sets.items():
        argv += ["--set", f"{k}={v}"]
    cli.main(argv)


def build_run(spec_file: str, spec_name: str, sets: dict) -> None:
    """Load the variant, build its env (one sub-env: the id is what varies) and agent, and step
    its env at random."""
    spec = load_spec(spec_file, spec_name, {**sets, "env.num_envs": "1"})
    check_runnable(spec)
    env = make_env(spec.env, seed=0)
    env.reset()
    for _ in range(BUILD_STEPS):
        env.step(env.action_space.sample())
    env.close()


def _child(job, run: tuple, log: str, threads: int, dev_frames: int | None) -> None:
    """In the forked child: own process group, output to `log`, exit with the run's code."""
    os.setpgid(0, 0)
    if dev_frames:
        lab.DEV_MAX_FRAME = dev_frames  # still grown to the first update where that comes later
    os.environ["OMP_NUM_THREADS"] = str(threads)  # the lab's sessions take no more than their share
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(fd, 1), os.dup2(fd, 2)
    code = 0
    try:
        job(*run)
    except SystemExit as err:  # the CLI's exit, after its one line for a LabError
        code = err.code if isinstance(err.code, int) else int(err.code is not None)
    except LabError as err:  # a build's, printed as the CLI prints it
        print(f"slm-lab: error: {err}", file=sys.stderr)
        code = err.exit_code
    except BaseException:
        traceback.print_exc()
        code = 1
    sys.stdout.flush(), sys.stderr.flush()
    os._exit(code)


def outcome(code: int, out: str, ok: str) -> str:
    if code == 0:
        return ok
    if code == 2 and "Traceback" not in out:
        return "reason" if "cannot run here (" in out.splitlines()[-1] else "clean"
    return "FAIL"


class Runner:
    """Up to `jobs` forked children at a time; each result printed as it ends."""

    def __init__(self, jobs: int, timeout: int, logs: str, dev_frames: int | None):
        self.jobs, self.timeout, self.logs, self.dev_frames = jobs, timeout, logs, dev_frames
        self.threads = max(1, len(os.sched_getaffinity(0)) // jobs)
        self.active: dict[int, tuple] = {}  # pid -> (run, kind, start, log)
        self.counts: dict[str, int] = {}
        self.started = 0

    def start(self, run: tuple, kind: str) -> None:
        self.started += 1
        log = os.path.join(self.logs, f"{self.started}.log")
        sys.stdout.flush(), sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            _child(dev_run if kind == "ran" else build_run, run, log, self.threads, self.dev_frames)
        self.active[pid] = (run, kind, time.perf_counter(), log)

    def wait_slot(self, free: int) -> None:
        """Reap children until at most `jobs - free` are running."""
        while len(self.active) > self.jobs - free:
            pid, status = os.waitpid(-1, os.WNOHANG)
            if pid:
                self.report(pid, os.waitstatus_to_exitcode(status), None)
                continue
            now = time.perf_counter()
            for pid, (_, _, start, _) in list(self.active.items()):
                if now - start > self.timeout:
                    os.killpg(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    self.report(pid, -9, f"timeout after {self.timeout} s")
            time.sleep(0.1)

    def report(self, pid: int, code: int, note: str | None) -> None:
        run, kind, start, log = self.active.pop(pid)
        out = Path(log).read_text(errors="replace").strip()
        os.remove(log)
        result = "FAIL" if note else outcome(code, out, kind)
        self.counts[result] = self.counts.get(result, 0) + 1
        last = note or (out.splitlines()[-1] if out else f"exit {code}, no output")
        sets = " ".join(f"{k}={v}" for k, v in run[2].items())
        print(f"{result:6s} {Path(run[0]).name}:{run[1]} {sets} ({time.perf_counter() - start:.0f} s)"
              + ("" if result in ("ran", "built") else f"\n       {last}"), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="spec files or folders")
    parser.add_argument("--timeout", type=int, default=900, help="seconds per run")
    parser.add_argument("--only", default=None, help="run only spec names containing this")
    parser.add_argument("-j", "--jobs", type=int, default=1, help="runs at a time")
    parser.add_argument("--dev-frames", type=int, default=None,
                        help="dev mode's frame cap (the lab's: 10k), still grown to the first update")
    parser.add_argument("--start", type=int, default=0,
                        help="skip the first N runs of the ordered list (go on with a pass that was stopped)")
    parser.add_argument("--atari-only", action="store_true", help="only the runs that play Atari")
    parser.add_argument("--variants", choices=("run", "build"), default="run",
                        help="spec_params variants after a spec's first: dev-run each, or build each")
    args = parser.parse_args()
    runs = spec_runs([str(Path(p).resolve()) for p in args.paths], args.only, args.atari_only)
    seen: set[tuple[str, str]] = {run[:2] for run in runs[:args.start]}  # variants after those are builds
    runs = runs[args.start:]
    with tempfile.TemporaryDirectory() as logs:
        runner = Runner(args.jobs, args.timeout, logs, args.dev_frames)
        for run in runs:
            first = run[:2] not in seen
            seen.add(run[:2])
            runner.wait_slot(free=1)
            runner.start(run, "ran" if first or args.variants == "run" else "built")
        runner.wait_slot(free=runner.jobs)
    counts = runner.counts
    print(f"{len(runs)} runs: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    sys.exit(1 if counts.get("FAIL") else 0)


if __name__ == "__main__":
    main()
