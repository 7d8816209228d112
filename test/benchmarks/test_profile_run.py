"""benchmarks/profile_run.py's split of a session's cProfile times, on hand-made stats."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
import profile_run  # noqa: E402  (a script folder, not a package)

LAB = "/x/slm_lab"


def _stat(cumulative: float) -> tuple:
    return (1, 1, 0.0, cumulative, {})  # pstats' (calls, primitive calls, tottime, cumtime, callers)


STATS = {
    (f"{LAB}/env/base.py", 300, "step"): _stat(30.0),
    (f"{LAB}/env/base.py", 250, "reset"): _stat(1.0),
    (f"{LAB}/agent/agent.py", 40, "act"): _stat(8.0),
    (f"{LAB}/agent/memory/onpolicy.py", 20, "update"): _stat(1.0),
    (f"{LAB}/agent/algorithm/ppo.py", 91, "train"): _stat(40.0),
    (f"{LAB}/agent/algorithm/actor_critic.py", 120, "train"): _stat(39.0),  # called by PPO's: counted once
    ("/site/torch/_tensor.py", 600, "backward"): _stat(15.0),
    (f"{LAB}/agent/net/optim_step.py", 86, "optim_step"): _stat(5.0),
    (f"{LAB}/experiment/loop.py", 86, "eval_checkpoint"): _stat(4.0),
}


def test_shares_split_the_total_and_count_nested_calls_once():
    parts = profile_run.shares(STATS, total=100.0)
    assert parts == pytest.approx({
        "env step (training)": 31.0, "acting (forward, sampling)": 8.0, "memory update": 1.0,
        "update: forward, loss, Python": 20.0, "update: backward": 15.0, "update: optimiser step": 5.0,
        "evaluation checkpoints": 4.0, "the rest (loop, logging)": 16.0})
    assert sum(parts.values()) == pytest.approx(100.0)
