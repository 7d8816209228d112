"""benchmarks/sac_vs_sb3.py: the lab's side is SB3's SAC defaults, and the floor's parts run."""

import sys
from pathlib import Path

from slm_lab.spec.validate import load_spec_dict

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
import bench_util  # noqa: E402  (a script folder, not a package)
import sac_vs_sb3  # noqa: E402


def test_lab_side_is_sb3s_defaults():
    spec = load_spec_dict(sac_vs_sb3.lab_spec(1000))
    a, net = spec.agent.algorithm, spec.agent.net
    assert (a.name, a.training_iter, a.training_start_step, a.gamma) == ("SoftActorCritic", 1, 100, 0.99)
    assert a.log_alpha_min is None and a.log_alpha_max is None  # SB3 clamps no α
    assert a.compile is False  # eager unless --compile adds the compiled side
    assert (spec.agent.memory.batch_size, spec.agent.memory.max_size) == (256, 1_000_000)
    assert net.hid_layers == [256, 256] and net.optim_spec["lr"] == 3e-4 and net.polyak_coef == 0.005
    assert (spec.env.name, spec.env.num_envs) == ("Pendulum-v1", 1)


def test_floor_parts_run():
    assert bench_util.env_alone(sac_vs_sb3.lab_spec(50)["env"], 50, seed=0) > 0
    assert sac_vs_sb3.nets_alone(110) > 0  # 110 acting forwards, 10 gradient steps


def test_bf16_check_sets_the_precision_of_every_net_and_trains(monkeypatch):
    import bf16_sac
    from slm_lab.agent.net import net_util

    spec = bf16_sac.with_precision(sac_vs_sb3.lab_spec(150), "bfloat16")
    assert load_spec_dict(spec).agent.net.precision == "bfloat16"
    monkeypatch.setattr(net_util, "has_native_bf16", lambda device: True)  # what --emulate does
    _, session = bench_util.timed_session(spec, seed=0)
    algorithm = session.agent.algorithm
    assert all(net.bf16 for net in (algorithm.net, algorithm.q1_net, algorithm.q2_net))
