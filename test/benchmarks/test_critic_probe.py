"""benchmarks/critic_probe.py: the rows after an episode's end, found in a wrapped ring, and their
weight in the critic's loss where their targets are far off (the original's autoreset rows)."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from slm_lab.experiment import checkpoint
from test.agent.algorithm.learning import make_agent

ROOT = Path(__file__).resolve().parents[2]
spec_ = importlib.util.spec_from_file_location("critic_probe", ROOT / "benchmarks" / "critic_probe.py")
probe = importlib.util.module_from_spec(spec_)
spec_.loader.exec_module(probe)

NET = {"type": "MLPNet", "hid_layers": [16], "optim_spec": {"name": "Adam", "lr": 1e-3}}
SPEC = {"name": "probe", "agent": {
    "name": "CrossQ", "algorithm": {"name": "CrossQ", "action_pdtype": "Normal", "training_start_step": 10},
    "memory": {"name": "Replay", "batch_size": 16, "max_size": 40}, "net": NET, "critic_net": NET},
    "env": {"name": "Pendulum-v1", "num_envs": 2, "max_frame": 1000}, "meta": {"eval_frequency": 1000, "max_session": 1}}
# 30 steps into 20 rows: rows hold steps 10-29 (row = step % 20). Episodes end at steps 19 and 25
# in env 0 and 14 in env 1 (the end at step 9 is overwritten), so the rows after an end are steps
# 20 and 26 of env 0 and 15 of env 1: flat indices (row * 2 + env) 0, 12 and 31.
ENDS = {(9, 0), (19, 0), (25, 0), (14, 1)}
AFTER = [(20, 0), (26, 0), (15, 1)]


def filled_agent(outlier: float):
    agent = make_agent(SPEC)
    rng = np.random.default_rng(0)
    for step in range(30):
        done = np.array([(step, e) in ENDS for e in range(2)])
        reward = np.array([outlier if (step, e) in AFTER else -1.0 for e in range(2)], np.float32)
        agent.memory.update(rng.normal(size=(2, 3)).astype(np.float32), rng.uniform(-2, 2, (2, 1)).astype(np.float32),
                            reward, rng.normal(size=(2, 3)).astype(np.float32), np.zeros(2, bool), done)
    return agent


def test_rows_after_an_episode_end_in_a_wrapped_ring():
    assert sorted(probe.after_end(filled_agent(-1.0).memory).tolist()) == [0, 12, 31]


@pytest.mark.parametrize("outlier, far", [(-1000.0, True), (-1.0, False)])
def test_far_targets_of_those_rows_carry_the_loss(tmp_path, outlier, far):
    agent = filled_agent(outlier)
    resume, spec_file = tmp_path / "s0_resume.pt", tmp_path / "probe_spec.json"
    checkpoint.save(resume, {}, agent, agent.algorithm.env, with_memory=True)
    spec_file.write_text(json.dumps({"probe": SPEC}))
    alg, alg_state = probe.build(str(spec_file), "probe", str(resume))
    r = probe.measure(alg, alg_state, batches=12, seed=0)
    assert r["rows"] == 3 and r["of"] == 40 and r["n_in"] > 0
    if far:  # 3 rows of 40 whose error is ~1e6 against ~1: nearly all of the loss, and of its gradient
        assert r["share"] > 0.99 and r["in"]["loss"] > 100 * r["out"]["loss"]
        assert r["in"]["grad_rms"] > 3 * r["out"]["grad_rms"]
    else:  # the same rows with ordinary rewards weigh what their number does
        assert r["share"] < 0.3 and r["in"]["loss"] < 3 * r["out"]["loss"]
