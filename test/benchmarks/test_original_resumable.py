"""benchmarks/original_resumable.py against a small stand-in of the original lab's package.

The stand-in has what the script relies on in the original (kengz/SLM-Lab v5.3): a Session
whose `run_rl` begins with `env.reset()` and calls `agent.update(...)` then `try_ckpt` each
step; clock wrappers whose `__getattr__` passes every name on to `self.env`; a gymnasium
vector env made from closures; draws from torch's and numpy's global generators in the
agent. A session killed right after a save and run again must write the same rows as one
that was never killed. The real original was checked by hand: two runs resumed from one
saved file wrote the same rows (docs/PARITY.md).
"""

import os
import pickle
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[2] / "benchmarks" / "original_resumable.py"

FAKE = {
    "slm_lab/__init__.py": "",
    "slm_lab/agent/__init__.py": """
        import numpy as np, torch
        class Agent:
            def __init__(self):
                self.net = torch.nn.Linear(3, 1)
                self.opt = torch.optim.Adam(self.net.parameters(), lr=0.01)
                self.rows = []
            def act(self, state):
                return np.random.uniform(-2, 2, (len(state), 1)).astype(np.float32)
            def update(self, state, action, reward, next_state, done, terminated, truncated):
                x = torch.as_tensor(next_state) + torch.randn(len(next_state), 3)
                loss = self.net(x).pow(2).mean()
                self.opt.zero_grad(); loss.backward(); self.opt.step()
                self.last = float(loss) + float(reward.sum())
    """,
    "slm_lab/agent/memory/__init__.py": "",
    "slm_lab/agent/memory/replay.py": """
        import numpy as np
        class Replay:  # the original's ring: one slot per env and step, envs interleaved
            def __init__(self, max_size, num_envs):
                self.max_size, self.ns_idx_offset, self.size, self.head = max_size, num_envs, 0, -1
                self.dones = [None] * max_size
            def sample_idxs(self, batch_size):
                return np.random.randint(self.size, size=batch_size)
    """,
    "slm_lab/env/__init__.py": "",
    "slm_lab/env/wrappers.py": """
        import gymnasium as gym
        class ClockWrapper(gym.Wrapper):
            def __getattr__(self, name):
                return getattr(self.env, name)
        class VectorClockWrapper(gym.vector.VectorWrapper):
            frame = 0
            num_envs, max_frame, eval_frequency = 2, 40, 10
            def step(self, action):
                self.frame += self.num_envs
                return self.env.step(action)
            def get(self):
                return self.frame
            def __getattr__(self, name):
                return getattr(self.env, name)
        def make(seed):
            def create_single_env():  # a closure, as the original's make_vec has
                return gym.make("Pendulum-v1")
            env = VectorClockWrapper(gym.vector.SyncVectorEnv([create_single_env] * 2))
            env.reset(seed=seed)
            return env
    """,
    "slm_lab/experiment/__init__.py": "",
    "slm_lab/experiment/analysis.py": """
        def analyze_session(spec, rows, mode):
            return {"rows": rows}
        def analyze_trial(spec, metrics):
            return {"scalar": {"sessions": len(metrics)}}
    """,
    "slm_lab/experiment/control.py": """
        import os, numpy as np, torch
        from slm_lab.agent import Agent
        from slm_lab.env import wrappers
        from slm_lab.experiment import analysis
        class Session:
            def __init__(self, spec):
                self.spec = spec
                torch.manual_seed(spec["meta"]["session"]); np.random.seed(spec["meta"]["session"])
                self.agent, self.env = Agent(), wrappers.make(spec["meta"]["session"])
            def try_ckpt(self, agent, env):
                agent.rows.append((env.get(), agent.last))
                if env.get() == int(os.environ.get("KILL_AT", -1)) + env.num_envs:
                    os._exit(9)  # killed one step after the save at KILL_AT
            def run_rl(self):
                state, info = self.env.reset()
                while self.env.get() < self.env.max_frame:
                    action = self.agent.act(state)
                    next_state, reward, terminated, truncated, info = self.env.step(action)
                    self.agent.update(state=state, action=action, reward=reward, next_state=next_state,
                                      done=terminated | truncated, terminated=terminated, truncated=truncated)
                    self.try_ckpt(self.agent, self.env)
                    state = next_state
            def run(self):
                self.run_rl()
                return analysis.analyze_session(self.spec, self.agent.rows, "eval")
    """,
    "slm_lab/lib/__init__.py": "",
    "slm_lab/lib/logger.py": "def info(msg):\n    print(msg, flush=True)\n",
    "slm_lab/lib/util.py": """
        import json
        def frame_mod(frame, frequency, num_envs):
            return frame % frequency < num_envs
        def set_logger(spec, logger, unit):
            pass
        def read(path):
            return json.load(open(path))
        def write(obj, path):
            json.dump(obj, open(path, "w"))
        def smart_path(path):
            return path
    """,
    "slm_lab/spec/__init__.py": "",
    "slm_lab/spec/spec_util.py": """
        from slm_lab.lib import util
        def get(spec_file, spec_name):
            return util.read(f"slm_lab/spec/{spec_file}")[spec_name]
        def override_spec(spec, mode):
            return spec
        def tick(spec, unit):
            spec["meta"][unit] = spec["meta"].get(unit, -1) + 1
            spec["meta"]["predir"] = "data/toy"
        def save(spec, unit):
            pass
    """,
}


@pytest.fixture
def fake_original(tmp_path):
    for rel, text in FAKE.items():
        path = tmp_path / "fake" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    spec = tmp_path / "toy.json"
    spec.write_text('{"toy": {"meta": {"max_session": 2}, "env": {"max_frame": 40}}}')  # --sessions 1 overrides 2
    return tmp_path / "fake", spec


def _run(fake: Path, *args: str, kill_at: int | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(fake)}
    if kill_at is not None:
        env["KILL_AT"] = str(kill_at)
    return subprocess.run([sys.executable, str(SCRIPT), *args], env=env, capture_output=True, text=True,
                          timeout=120)


def _rows(work: Path, s: int) -> list:
    return pickle.loads((work / f"session{s}_metrics.pkl").read_bytes())["rows"]


def test_a_killed_session_resumes_where_it_was_saved(fake_original, tmp_path):
    fake, spec = fake_original
    plain, killed = tmp_path / "plain", tmp_path / "killed"
    init = _run(fake, "init", str(spec), "toy", str(plain), "--sessions", "1")
    assert init.returncode == 0, init.stderr
    assert (plain / "slm_lab" / "spec" / "toy.json").exists()
    run = _run(fake, "session", str(plain), "0")
    assert run.returncode == 0 and "never sampled" not in run.stdout  # no --mask-autoreset-rows
    trial = _run(fake, "trial", str(plain))
    assert trial.returncode == 0 and "{'sessions': 1}" in trial.stdout
    killed.mkdir()
    shutil.copyfile(plain / "trial_spec.json", killed / "trial_spec.json")
    run = _run(fake, "session", str(killed), "0", kill_at=20)
    assert run.returncode == 9 and "saved at frame 20" in run.stdout
    assert not (killed / "session0_metrics.pkl").exists()
    run = _run(fake, "session", str(killed), "0")
    assert run.returncode == 0 and "resumed at frame 20" in run.stdout, run.stderr
    rows = _rows(plain, 0)
    assert [frame for frame, _ in rows] == list(range(2, 42, 2))
    assert _rows(killed, 0) == rows  # the same losses, env draws and noise from frame 22 on


MASKED = """
import sys
sys.path.insert(0, {bench!r})
import numpy as np
import original_resumable as o
from slm_lab.agent.memory.replay import Replay
o.mask_autoreset_rows()
full = Replay(8, 2)  # 4 rows of 2 envs, the newest at slots 2, 3: the oldest row is slots 4, 5
full.size, full.head, full.dones = 8, 3, [False] * 8
full.dones[4] = True  # env 0 ended in the oldest row: slot 6, its next row, is the reset step
full.dones[3] = True  # env 1 ended in the newest row: its reset step is not stored yet
np.random.seed(0)
print(sorted(set(full.sample_idxs(5000).tolist())))
part = Replay(8, 2)  # 3 rows filled, slots 0-5; env 1 ended in row 0, so slot 3 is its reset step
part.size, part.head, part.dones = 6, 5, [False, True, False, False, False, False, None, None]
print(sorted(set(part.sample_idxs(5000).tolist())))
"""


def test_mask_autoreset_rows_never_samples_the_row_after_an_end(fake_original, tmp_path):
    fake, _ = fake_original
    code = MASKED.format(bench=str(SCRIPT.parent))
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(fake)},
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)  # not this lab's slm_lab
    assert out.returncode == 0, out.stderr
    # slot 5 (the oldest row) has no row before it: the wrapped slot 3 is the newest row's, not its past
    assert out.stdout.split("\n")[:2] == ["[0, 1, 2, 3, 4, 5, 7]", "[0, 1, 2, 4, 5]"]


def test_a_masked_control_is_kept_for_its_sessions(fake_original, tmp_path):
    fake, spec = fake_original
    work = tmp_path / "masked"
    assert _run(fake, "init", str(spec), "toy", str(work), "--sessions", "1", "--mask-autoreset-rows").returncode == 0
    run = _run(fake, "session", str(work), "0")
    assert run.returncode == 0 and "never sampled" in run.stdout, run.stderr
