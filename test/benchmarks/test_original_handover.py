"""benchmarks/original_handover.py: the original's layouts into this lab's, and a resume from them.

`dump` itself runs under the original's python on its pickled session; it was checked on the
real original by hand (docs/PARITY.md: both labs' critics give the same Q on the same batch
after the handover). Here: its three conversions on hand-made original layouts, and `write`
into a real run of this lab, which then trains on from the handed-over frame.
"""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
spec_ = importlib.util.spec_from_file_location("original_handover", ROOT / "benchmarks" / "original_handover.py")
handover = importlib.util.module_from_spec(spec_)
spec_.loader.exec_module(handover)


def test_actor_head_of_a_1d_action_splits_into_loc_and_scale():
    w, b = torch.arange(6.0).reshape(2, 3), torch.tensor([7.0, 8.0])
    sd = {"body.body.0.weight": torch.ones(3, 4), "body.body.1.step": torch.tensor(9),
          "tails.0.weight": w, "tails.0.bias": b}
    out = handover._lab_net(sd, actor=True)
    assert set(out) == {"body.body.0.weight", "body.body.1.steps", "heads.0.weight", "heads.0.bias",
                        "heads.1.weight", "heads.1.bias"}
    assert out["heads.0.weight"].tolist() == [[0.0, 1.0, 2.0]] and out["heads.1.weight"].tolist() == [[3.0, 4.0, 5.0]]
    assert out["heads.0.bias"].tolist() == [7.0] and out["heads.1.bias"].tolist() == [8.0]
    assert int(out["body.body.1.steps"]) == 9
    critic = handover._lab_net({"tails.0.weight": torch.ones(2, 3)}, actor=False)  # two Q outputs stay one head
    assert list(critic) == ["heads.0.weight"] and critic["heads.0.weight"].shape == (2, 3)
    wide = handover._lab_net({"tails.0.weight": torch.ones(2, 3), "tails.1.weight": torch.zeros(2, 3)}, actor=True)
    assert wide["heads.1.weight"].sum() == 0 and wide["heads.0.weight"].shape == (2, 3)


def test_actor_head_moments_split_like_its_weight_and_bias():
    def moment(shape, v):
        return {"step": torch.tensor(5.0), "exp_avg": torch.full(shape, v), "exp_avg_sq": torch.full(shape, v * 10)}
    head_w = moment((2, 3), 0.0)
    head_w["exp_avg"][1] = 1.0
    states = [moment((3, 4), 0.5), moment((3,), 0.5), moment((3, 3), 0.5), moment((3,), 0.5), head_w,
              {"step": torch.tensor(5.0), "exp_avg": torch.tensor([2.0, 3.0]), "exp_avg_sq": torch.tensor([4.0, 6.0])}]
    out = handover._lab_optim({"state": dict(enumerate(states)), "param_groups": []}, actor=True)
    assert len(out) == 8  # body 4; loc weight, loc bias, scale weight, scale bias, as this lab's head order
    assert out[4]["exp_avg"].tolist() == [[0.0] * 3] and out[6]["exp_avg"].tolist() == [[1.0] * 3]
    assert out[5]["exp_avg"].tolist() == [2.0] and out[7]["exp_avg_sq"].tolist() == [6.0]
    assert all(float(s["step"]) == 5 for s in out)


def test_flat_ring_becomes_time_env_rows_with_final_states_from_the_next_row():
    # 2 envs, a full ring of 8 whose newest transition sits at index 3: the oldest row is 4, 5.
    # State of transition i is [i]; env 1 ended its episode at time row 1 (flat index 7), so
    # the original's next row holds its final observation (next-step autoreset).
    states = [np.array([float(i)], np.float16) for i in range(8)]
    dones = [False] * 8
    dones[7] = True
    memory = SimpleNamespace(max_size=8, size=8, head=3, states=states, dones=dones, terminateds=[False] * 8,
                             truncateds=dones, rewards=[float(-i) for i in range(8)],
                             actions=[np.array([0.5 if i % 2 else -1.0], np.float32) for i in range(8)],
                             ns_buffer=[np.array([20.0]), np.array([21.0])])
    out = handover._lab_replay(memory, num_envs=2, low=np.array([-2.0]), high=np.array([2.0]))
    assert out["states"][..., 0].tolist() == [[4, 5], [6, 7], [0, 1], [2, 3]]
    assert out["rewards"].tolist() == [[-4, -5], [-6, -7], [-0, -1], [-2, -3]]
    assert out["truncateds"].tolist() == [[False, False], [False, True], [False, False], [False, False]]
    assert out["final_states"][1, 1, 0] == 1.0 and out["final_states"].abs().sum() == 1.0  # row 2's state of env 1
    assert out["latest_next"][:, 0].tolist() == [20.0, 21.0]
    assert out["actions"][..., 0].tolist() == [[-2.0, 1.0]] * 4  # [-1, 1] → the env's [-2, 2]
    memory.head = 2  # the oldest transition (3) belongs to env 1: no whole rows
    with pytest.raises(SystemExit, match="whole rows"):
        handover._lab_replay(memory, num_envs=2, low=np.array([-2.0]), high=np.array([2.0]))


SPEC = {
    "agent": {"name": "CrossQ",
              "algorithm": {"name": "CrossQ", "action_pdtype": "Normal", "gamma": 0.99, "training_iter": 1,
                            "training_start_step": 64, "policy_delay": 3},
              "memory": {"name": "Replay", "batch_size": 16, "max_size": 200},
              "net": {"type": "TorchArcNet", "optim_spec": {"name": "Adam", "lr": 0.001},
                      "arc": {"modules": {"body": {"Sequential": [{"LazyLinear": {"out_features": 16}}, {"ReLU": None}]}},
                              "graph": {"input": "x", "modules": {"body": ["x"]}, "output": "body"}}},
              "critic_net": {"type": "TorchArcNet", "optim_spec": {"name": "Adam", "lr": 0.001},
                             "arc": {"modules": {"body": {"Sequential": [
                                 {"LazyLinear": {"out_features": 16}},
                                 {"LazyBatchRenorm1d": {"momentum": 0.01, "warmup_steps": 50}}, {"ReLU": None}]}},
                                 "graph": {"input": "x", "modules": {"body": ["x"]}, "output": "body"}}}},
    "env": {"name": "Pendulum-v1", "num_envs": 2, "max_frame": 200},
    "meta": {"eval_frequency": 200, "log_frequency": 100, "max_session": 1, "checkpoint_memory": True},
}


def run_lab(tmp_path, *args):
    return subprocess.run([sys.executable, str(ROOT / "run_lab.py"), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)


def test_write_then_this_lab_trains_on_from_the_handed_over_frame(tmp_path):
    spec = tmp_path / "cq.json"
    spec.write_text(json.dumps({"cq": SPEC}))
    made = run_lab(tmp_path, str(spec), "cq", "train")
    assert made.returncode == 0, made.stderr[-2000:]
    run = next(tmp_path.glob("data/cq_*"))
    ckpt_path = next(run.glob("model/cq_t0_s0_resume.pt"))
    ckpt = torch.load(ckpt_path, weights_only=True)
    alg, buffers = ckpt["algorithm"], ckpt["memory"]["buffers"]
    g = torch.Generator().manual_seed(0)
    dump = {  # what `dump` writes: this lab's layout, the original's values (here: new ones)
        "nets": {k: {p: v + 1 if v.is_floating_point() else v + 7 for p, v in sd.items()} for k, sd in alg["nets"].items()},
        "optims": {k: [dict(s, exp_avg=s["exp_avg"] + 3) for s in o["state"].values()] for k, o in alg["optims"].items()},
        "alpha_optim": alg["alpha_optim"], "log_alpha": torch.tensor([-1.5]), "train_iter_count": 900, "policy_delay": 3,
        **{k: torch.rand(v.shape, generator=g).to(v.dtype) for k, v in buffers.items()},
        "seen_size": 1200, "frame": 1200, "t": 600,
    }
    torch.save(dump, tmp_path / "dump.pt")
    handover.write(str(tmp_path / "dump.pt"), str(run), 0)
    written = torch.load(ckpt_path, weights_only=True)
    for k, sd in dump["nets"].items():
        assert all(torch.equal(written["algorithm"]["nets"][k][p], v) for p, v in sd.items())
    assert torch.equal(written["algorithm"]["optims"]["q1_net"]["state"][0]["exp_avg"], dump["optims"]["q1_net"][0]["exp_avg"])
    assert torch.equal(written["memory"]["buffers"]["states"], dump["states"])
    assert written["memory"]["counters"] == {"head": 0, "size": 100, "seen_size": 1200, "last_sample_seen": 1200}
    assert written["env"]["clock"]["frame"] == 1200 and written["env"]["clock"]["opt_step"] == 2 * 900 + 300
    assert not list(run.glob("info/*_session_df_*.csv"))  # the short run's rows are gone
    resumed = run_lab(tmp_path, str(spec), "cq", f"train@{run}", "--set", "env.max_frame=1400")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "resumes at frame 1200" in resumed.stderr
    rows = pd.read_csv(next(run.glob("info/cq_t0_s0_session_df_eval.csv")))
    assert rows["frame"].tolist() == [1300, 1400]
    assert rows["opt_step"].iloc[-1] > 2 * 900 + 300  # it trained on from there
