from pathlib import Path

import pytest

from slm_lab.experiment import random_baseline
from slm_lab.spec.env_ids import map_env_id
from slm_lab.spec.loader import read_spec_file
from slm_lab.spec.unsupported import UnsupportedSpecError

SHARED = Path(__file__).resolve().parents[3] / "shared" / "specs"


def test_compute_is_seeded_and_plausible():
    a = random_baseline.compute_random_baseline("CartPole-v1", episodes=20, seed=3)
    b = random_baseline.compute_random_baseline("CartPole-v1", episodes=20, seed=3)
    assert a == b
    assert 10 < a["mean"] < 40 and a["episodes"] == 20  # random CartPole episodes last about 22 steps


def test_table_covers_every_env_of_the_original_specs():
    """Every env the original's specs name that can exist here (spec/unsupported.py) has a row."""
    if not SHARED.exists():
        pytest.skip("../shared/specs is absent")
    env_ids = set()
    for path in SHARED.rglob("*"):
        if path.suffix not in (".json", ".yaml") or path.name.startswith("_"):
            continue
        for spec in read_spec_file(path).values():
            envs = spec["env"] if isinstance(spec["env"], list) else [spec["env"]]
            env_ids |= {e["name"] for e in envs} | set((spec.get("spec_params") or {}).get("env", []))
    env_ids.discard("${env}")
    table = random_baseline._table()
    missing = sorted({e for e in map(_current_id, env_ids) if e is not None and e not in table})
    assert not missing, f"run `slm-lab random-baseline {' '.join(missing)}`"


def _current_id(env_id: str) -> str | None:
    """The gymnasium id of a spec's env, None where it cannot exist here."""
    try:
        return map_env_id(env_id)
    except UnsupportedSpecError:
        return None


def test_missing_env_is_measured_not_invented(monkeypatch):
    monkeypatch.setattr(random_baseline, "_table", lambda: {})
    random_baseline.get_random_baseline.cache_clear()
    try:
        assert 10 < random_baseline.get_random_baseline("CartPole-v1") < 40
    finally:
        random_baseline.get_random_baseline.cache_clear()


class _Countdown:
    """A vector env whose copy i ends its first episode at step i + 1 (terminated for even i,
    truncated for odd), reward 1 a step, and runs on afterwards."""

    num_envs = 3

    def __init__(self):
        import gymnasium as gym

        self.action_space, self.t, self.closed = gym.spaces.MultiDiscrete([2] * self.num_envs), 0, False

    def reset(self, seed=None):
        self.t = 0

    def step(self, action):
        import numpy as np

        self.t += 1
        ends = np.arange(self.num_envs) + 1 == self.t
        return None, np.ones(self.num_envs), ends & (np.arange(3) % 2 == 0), ends & (np.arange(3) % 2 == 1), {}

    def close(self):
        self.closed = True


def test_first_episode_returns_of_a_vector_env_by_hand():
    env = _Countdown()
    assert random_baseline._first_episode_returns(env, seed=0).tolist() == [1.0, 2.0, 3.0]
    assert env.t == 3 and env.closed  # stops once every copy has ended an episode
