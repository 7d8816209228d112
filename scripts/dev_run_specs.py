"""Run every spec of the given spec files (or folders) in dev mode and sort the outcomes.

Each run is its own `run_lab.py FILE NAME dev --set ...` subprocess (one session, the dev frame
cap, grown to the first update), so one crash or hang cannot stop the others. `${env}` and
`${max_frame}` are filled as the library test fills them (spec/survey.py: one run per
spec_params env). Outcomes:

- ran: exit 0;
- reason: exit 2 with a one-line "cannot run here (...)" (spec/unsupported.py, docs/UNSUPPORTED.md);
- clean: exit 2 with one error line (a spec the original itself refused, say);
- FAIL: anything else (a traceback, a timeout): a bug.

    python scripts/dev_run_specs.py PATH/TO/v5/benchmark -j 2 --timeout 900
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from slm_lab.spec.loader import read_spec_file
from slm_lab.spec.survey import run_sets

ROOT = Path(__file__).resolve().parents[1]


def spec_runs(paths: list[str], only: str | None) -> list[tuple[str, str, dict]]:
    """(file, spec name, --set pairs) of every run of the files, folders searched for specs."""
    files = []
    for p in map(Path, paths):
        files += sorted(f for f in p.rglob("*") if f.suffix in (".json", ".yaml")) if p.is_dir() else [p]
    runs = []
    for f in (f.resolve() for f in files if not f.name.startswith("_")):
        for name, raw in read_spec_file(f).items():
            if only is None or only in name:
                runs += [(str(f), name, sets) for sets in run_sets(raw)]
    return runs


def run_one(spec_file: str, spec_name: str, sets: dict, timeout: int) -> tuple[str, float, str]:
    """(outcome, wall seconds, last output line) of one dev-mode run."""
    cmd = [sys.executable, "run_lab.py", spec_file, spec_name, "dev"]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v}"]
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "FAIL", time.perf_counter() - start, f"timeout after {timeout} s"
    wall = time.perf_counter() - start
    out = (proc.stderr + proc.stdout).strip()
    last = out.splitlines()[-1] if out else ""
    if proc.returncode == 0:
        return "ran", wall, last
    if proc.returncode == 2 and "Traceback" not in out:
        return ("reason" if "cannot run here (" in last else "clean"), wall, last
    return "FAIL", wall, last


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", help="spec files or folders")
    parser.add_argument("--timeout", type=int, default=900, help="seconds per run")
    parser.add_argument("--only", default=None, help="run only spec names containing this")
    parser.add_argument("-j", "--jobs", type=int, default=1, help="runs at a time")
    args = parser.parse_args()
    runs = spec_runs(args.paths, args.only)
    counts: dict[str, int] = {}

    def one(run):
        outcome, wall, last = run_one(*run, args.timeout)
        counts[outcome] = counts.get(outcome, 0) + 1
        sets = " ".join(f"{k}={v}" for k, v in run[2].items())
        print(f"{outcome:6s} {Path(run[0]).name}:{run[1]} {sets} ({wall:.0f} s)"
              + ("" if outcome == "ran" else f"\n       {last}"), flush=True)

    with ThreadPoolExecutor(args.jobs) as pool:
        list(pool.map(one, runs))
    print(f"{len(runs)} runs: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    sys.exit(1 if counts.get("FAIL") else 0)


if __name__ == "__main__":
    main()
