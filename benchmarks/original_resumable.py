"""The original SLM Lab's trial, one session per process, resumable after a kill.

    ORIGINAL_PYTHON benchmarks/original_resumable.py init SPEC_FILE SPEC_NAME WORK
        [--sessions N] [--frames F] [--mask-autoreset-rows]
    ORIGINAL_PYTHON benchmarks/original_resumable.py session WORK S     # start or resume session S
    ORIGINAL_PYTHON benchmarks/original_resumable.py trial WORK         # the trial's metrics

A long control run of the original (kengz/SLM-Lab v5.3) can outlast the machine it runs on,
and the original cannot resume a session: its checkpoints hold the nets only. This script runs
the original's own `Session` and its unchanged `run_rl` loop, and at every eval checkpoint
(`meta.eval_frequency`) writes the whole session object to WORK/session{S}.pkl: nets,
optimisers, replay, the vector env with its wrappers and generators, the metrics dataframes,
with the global torch / numpy / random states and the loop's current observation. Run again
after a kill, `session` loads that file and `run_rl` goes on from the same step; from the same
file, two resumed runs write the same rows.

ORIGINAL_PYTHON is the python of an install of the original (`bash
benchmarks/install_original.sh DIR` makes one: DIR/venv/bin/python); run it with PYTHONPATH
unset, so that it imports the original's slm_lab and not this lab's. `init` copies SPEC_FILE to
WORK/slm_lab/spec/, where the original reads spec files, writes --sessions and --frames into
the loaded spec, ticks the trial and saves its spec in the original's run folder (under the
original's source folder, `data/`) and as WORK/trial_spec.json. Start one `session` process
per session, each with OMP_NUM_THREADS=1 for one core each. `trial` computes the trial metrics
from the sessions' results once all have ended, as the original's Trial does.
benchmarks/vs_original.py --read-only reads the run folder then.

`--mask-autoreset-rows` makes a control of the original with one change, kept in WORK for every
session and resume: its Replay never samples the row after an episode's end. Its vector env
resets an env on the step after the episode ends (gymnasium's next-step autoreset), and the
original stores that step as a transition (final observation, an ignored action, reward 0, the
reset observation, not done) that the env never made; this lab's replay has no such row.
"""

import argparse
import os
import pickle
import random
import shutil
import sys
from copy import deepcopy
from pathlib import Path

os.environ.update(RENDER="false", LOG_LEVEL="INFO", OPTIMIZE_PERF="false", CUDA_OFFSET="0",
                  PROFILE="false", LOG_EXTRA="false", UPLOAD_HF="false", lab_mode="train")

import cloudpickle  # noqa: E402  (gymnasium's own dependency: the vector env holds closures)
import numpy as np  # noqa: E402
import torch  # noqa: E402
from slm_lab.agent import Agent  # noqa: E402
from slm_lab.env import wrappers  # noqa: E402
from slm_lab.experiment import analysis  # noqa: E402
from slm_lab.experiment.control import Session  # noqa: E402
from slm_lab.lib import logger, util  # noqa: E402
from slm_lab.spec import spec_util  # noqa: E402


class ResumeEnv:
    """The restored vector env, whose first reset() returns the saved observation: run_rl
    begins with a reset, and a resumed loop must go on from where the saved one was."""

    def __init__(self, env, state):
        self.__dict__.update(_env=env, _state=state)

    def reset(self, *args, **kwargs):
        state = self.__dict__.pop("_state", None)
        return self._env.reset(*args, **kwargs) if state is None else (state, {})

    def __getattr__(self, name):
        return getattr(self.__dict__["_env"], name)

    def __setattr__(self, name, value):
        setattr(self._env, name, value)


def _delegate(self, name):
    # the original's clock wrappers pass every unknown name on to self.env; while unpickling,
    # self.env is not set yet, so the lookup must fail as a missing attribute, not recurse
    if "env" not in self.__dict__:
        raise AttributeError(name)
    return getattr(self.env, name)


def _update(update):
    def recording_update(self, **transition):
        self._resume_state = transition["next_state"]  # run_rl's next `state` (vector env)
        return update(self, **transition)
    return recording_update


def _try_ckpt(try_ckpt):
    def saving_try_ckpt(self, agent, env):
        try_ckpt(self, agent, env)
        frame = env.get()
        if util.frame_mod(frame, env.eval_frequency, env.num_envs) and frame < env.max_frame:
            save(self, self._resume_path)
    return saving_try_ckpt


def save(session, path: Path):
    if isinstance(session.env, ResumeEnv):  # its saved observation is used up by now
        session.env = session.env.__dict__["_env"]
    blob = dict(session=session, state=session.agent._resume_state,
                rng=(torch.get_rng_state(), np.random.get_state(), random.getstate()))
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as f:
        cloudpickle.dump(blob, f, protocol=5)
    os.replace(tmp, path)  # a kill while writing keeps the last whole file
    logger.info(f"original_resumable: saved at frame {session.env.get()} to {path}")


def load(path: Path) -> Session:
    with open(path, "rb") as f:
        blob = pickle.load(f)
    session = blob["session"]
    torch.set_rng_state(blob["rng"][0])
    np.random.set_state(blob["rng"][1])
    random.setstate(blob["rng"][2])
    util.set_logger(session.spec, logger, "session")
    session.env = ResumeEnv(session.env, blob["state"])
    logger.info(f"original_resumable: resumed at frame {session.env.get()} from {path}")
    return session


MASK_FILE = "mask_autoreset_rows"  # in WORK: the sessions run with mask_autoreset_rows()


def mask_autoreset_rows():
    """The original's Replay draws a batch again where it holds a row right after an ended
    episode's row (the same env's transition one row, num_envs places, before)."""
    from slm_lab.agent.memory.replay import Replay

    sample_idxs = Replay.sample_idxs

    def masked_sample_idxs(self, batch_size):
        idxs = sample_idxs(self, batch_size)
        while (after := _after_end(self, idxs)).any():
            idxs[after] = np.random.randint(self.size, size=int(after.sum()))
        return idxs

    Replay.sample_idxs = masked_sample_idxs


def _after_end(memory, idxs):
    prev = (idxs - memory.ns_idx_offset) % memory.max_size
    oldest_row = (idxs - memory.head - 1) % memory.max_size < memory.ns_idx_offset  # no row before it
    return np.array([bool(memory.dones[j]) for j in prev]) & ~(oldest_row & (memory.size == memory.max_size))


def init(args):
    work = Path(args.work).resolve()
    (work / "slm_lab" / "spec").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(args.spec_file, work / "slm_lab" / "spec" / Path(args.spec_file).name)
    os.chdir(work)  # the original reads spec files from slm_lab/spec/ under the working folder
    spec = spec_util.get(Path(args.spec_file).name, args.spec_name)
    if args.sessions is not None:
        spec["meta"]["max_session"] = args.sessions
    if args.frames is not None:
        spec["env"]["max_frame"] = args.frames
    spec = spec_util.override_spec(spec, "train")
    spec_util.tick(spec, "trial")
    spec_util.save(spec, unit="trial")
    util.write(spec, str(work / "trial_spec.json"))
    if args.mask_autoreset_rows:
        (work / MASK_FILE).write_text("the original's Replay never samples the row after an episode's end\n")
    print(util.smart_path(spec["meta"]["predir"]))


def session(args):
    work = Path(args.work).resolve()
    os.chdir(work)
    if (work / MASK_FILE).exists():
        mask_autoreset_rows()
        logger.info("original_resumable: the rows after an episode's end are never sampled (--mask-autoreset-rows)")
    path = work / f"session{args.s}.pkl"
    if path.exists():
        sess = load(path)
    else:
        spec = deepcopy(util.read(str(work / "trial_spec.json")))
        for _ in range(args.s + 1):
            spec_util.tick(spec, "session")
        sess = Session(spec)
    sess._resume_path = path  # set after a load too, so a moved WORK saves where it now is
    metrics = sess.run()
    with open(work / f"session{args.s}_metrics.pkl", "wb") as f:
        pickle.dump(metrics, f)


def trial(args):
    work = Path(args.work).resolve()
    spec = util.read(str(work / "trial_spec.json"))
    metrics = []
    for s in range(spec["meta"]["max_session"]):
        with open(work / f"session{s}_metrics.pkl", "rb") as f:
            metrics.append(pickle.load(f))
    print(analysis.analyze_trial(spec, metrics)["scalar"])


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("init")
    p.add_argument("spec_file")
    p.add_argument("spec_name")
    p.add_argument("work")
    p.add_argument("--sessions", type=int)
    p.add_argument("--frames", type=int)
    p.add_argument("--mask-autoreset-rows", action="store_true",
                   help="a control: the original's Replay never samples the row after an episode's end")
    p = sub.add_parser("session")
    p.add_argument("work")
    p.add_argument("s", type=int)
    sub.add_parser("trial").add_argument("work")
    return parser.parse_args(argv)


def allow_unpickling():
    """The clock wrappers' lookup fit to be unpickled (`_delegate`); a saved session needs it to load."""
    wrappers.ClockWrapper.__getattr__ = wrappers.VectorClockWrapper.__getattr__ = _delegate


def main(argv=None):
    allow_unpickling()
    Agent.update = _update(Agent.update)
    Session.try_ckpt = _try_ckpt(Session.try_ckpt)
    args = parse_args(argv)
    {"init": init, "session": session, "trial": trial}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
