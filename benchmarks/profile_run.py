"""Where one session's time goes: env, acting, memory, update (forward and loss, backward,
optimiser step), and the rest (checkpoints, evaluation, logging, the loop itself).

    python benchmarks/profile_run.py SPEC_FILE SPEC_NAME [--frames F] [--set VAR=VALUE ...] [--seed S]

One session on one torch thread runs twice: once plainly, for its wall time, then under
cProfile, whose per-function cumulative times give the shares. cProfile charges a little for
every Python call, so Python-heavy parts read somewhat larger than they run; the plain wall
time is printed beside. The env-alone line steps the same vector env with uniformly random
actions for the same number of frames: the part of the wall no algorithm can take away.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from collections.abc import Callable

import numpy as np
from bench_util import pin_one_thread

Key = tuple[str, int, str]  # pstats' (file, line, function)


def _session(spec_file: str, spec_name: str, sets: dict, frames: int | None, seed: int, tmp: str):
    from slm_lab.experiment.control import Session
    from slm_lab.experiment.run_data import RunDir
    from slm_lab.spec.validate import load_spec, load_spec_dict

    d = load_spec(spec_file, spec_name, sets).model_dump()
    if frames:
        d["env"]["max_frame"] = frames
    d["meta"]["max_session"] = 1
    spec = load_spec_dict(d)
    return Session(spec, RunDir.create(spec.name, tmp), 0, 0, seed=seed), spec


def _cum(stats: dict[Key, tuple], match: Callable[[str, str], bool]) -> float:
    """The largest cumulative time of the functions `match(file, name)` picks: the outermost of
    nested ones (a subclass's train calling its parent's counts once)."""
    times = [v[3] for (file, _, name), v in stats.items() if match(file.replace("\\", "/"), name)]
    return max(times, default=0.0)


def _in(part: str, *names: str) -> Callable[[str, str], bool]:
    return lambda file, name: part in file and name in names


def shares(stats: dict[Key, tuple], total: float) -> dict[str, float]:
    """Seconds per part of the session, from cProfile's cumulative times."""
    env = _cum(stats, _in("slm_lab/env/base.py", "step")) + _cum(stats, _in("slm_lab/env/base.py", "reset"))
    act = _cum(stats, _in("slm_lab/agent/agent.py", "act"))
    memory = _cum(stats, _in("slm_lab/agent/memory/", "update"))
    update = _cum(stats, _in("slm_lab/agent/algorithm/", "train"))
    backward = _cum(stats, _in("torch/_tensor.py", "backward"))
    # the lab's own Adam / RMSprop step (net/optim_step.py) or torch's
    optimiser = max(_cum(stats, _in("slm_lab/agent/net/optim_step.py", "optim_step")),
                    _cum(stats, lambda f, n: "torch/optim/" in f and n in ("step", "wrapper")))
    evaluation = _cum(stats, _in("slm_lab/experiment/loop.py", "eval_checkpoint"))  # its callbacks' files
    parts = {"env step (training)": env, "acting (forward, sampling)": act, "memory update": memory,
             "update: forward, loss, Python": update - backward - optimiser, "update: backward": backward,
             "update: optimiser step": optimiser, "evaluation checkpoints": evaluation}
    parts["the rest (loop, logging)"] = total - sum(parts.values())
    return parts


def env_alone(spec, frames: int, seed: int) -> float:
    """Seconds the spec's training env takes for `frames` frames of uniformly random actions."""
    from slm_lab.env import make_env

    env = make_env(spec.env.model_copy(update={"max_frame": frames}), seed=seed)
    env.action_space.seed(seed)
    env.reset()
    start = time.perf_counter()
    while not env.done:
        env.step(np.stack([env.action_space.sample() for _ in range(env.num_envs)]))
    wall = time.perf_counter() - start
    env.close()
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec_file")
    parser.add_argument("spec_name")
    parser.add_argument("--frames", type=int, default=None, help="max_frame of the session (default: the spec's)")
    parser.add_argument("--set", action="append", default=[], metavar="VAR=VALUE", help="fill ${VAR} placeholders")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    pin_one_thread()
    sets = dict(s.split("=", 1) for s in args.set)
    with tempfile.TemporaryDirectory() as tmp:
        session, spec = _session(args.spec_file, args.spec_name, sets, args.frames, args.seed, tmp)
        start = time.perf_counter()
        session.run()
        wall = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        session, _ = _session(args.spec_file, args.spec_name, sets, args.frames, args.seed, tmp)
        prof = cProfile.Profile()
        start = time.perf_counter()
        prof.runcall(session.run)
        profiled = time.perf_counter() - start
    frames = spec.env.max_frame
    alone = env_alone(spec, frames, args.seed)
    print(f"{spec.name}: {frames} frames, wall {wall:.1f} s ({frames / wall:.0f} fps); "
          f"under cProfile {profiled:.1f} s")
    for part, seconds in shares(pstats.Stats(prof).stats, profiled).items():
        print(f"  {part:30s} {seconds:8.2f} s  {100 * seconds / profiled:5.1f}%")
    print(f"env alone, random actions, same frames: {alone:.1f} s = {100 * alone / wall:.0f}% of the plain wall")


if __name__ == "__main__":
    main()
