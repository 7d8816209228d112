"""benchmarks/compile_check.py: the batched twin critic computes what two critics do, and the
table reads its measurements. Compiling is not run here: inductor needs a C++ compiler."""

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
import bench_util  # noqa: E402  (a script folder, not a package)
import compile_check  # noqa: E402


def test_twin_mlp_matches_two_nets_forward_and_gradients():
    torch.manual_seed(0)
    nets = (bench_util.mlp(4, [8, 6], 1), bench_util.mlp(4, [8, 6], 1))
    twin = compile_check.TwinMLP(nets)
    x = torch.randn(5, 4)
    separate = torch.stack([net(x) for net in nets])
    joint = twin(x)
    torch.testing.assert_close(joint, separate)
    separate.square().sum().backward()
    joint.square().sum().backward()
    for i, net in enumerate(nets):
        linears = [m for m in net if isinstance(m, torch.nn.Linear)]
        for w, b, lin in zip(twin.weights, twin.biases, linears):
            torch.testing.assert_close(w.grad[i], lin.weight.grad.T)
            torch.testing.assert_close(b.grad[i, 0], lin.bias.grad)


def test_twin_mlp_takes_one_input_per_critic():
    twin = compile_check.TwinMLP((bench_util.mlp(3, [4], 2), bench_util.mlp(3, [4], 2)))
    x = torch.randn(2, 7, 3)
    assert twin(x).shape == (2, 7, 2)
    torch.testing.assert_close(twin(x)[1], twin(x[1])[1])


def test_batched_and_separate_sac_steps_give_the_same_loss():
    # same seed, same initial weights (TwinMLP copies them): the first losses agree
    torch.testing.assert_close(compile_check.sac_step(batched=True)(), compile_check.sac_step()())


def test_measure_and_report_eager_pieces():
    results = compile_check.measure(["sac_bmm", "act", "sac_lab", "sac_lab_compile", "ppo_lab", "ppo_lab_compile",
                                     "a2c_lab", "clip_adam_lab", "clip_adam_compile"], steps=2, rounds=1,
                                    compile_too=False)
    # the lab's steps with the key, and the compiled clip and Adam, compile
    assert set(results) == {"sac_bmm", "act eager", "sac_lab", "ppo_lab", "a2c_lab", "clip_adam_lab"}
    lines = compile_check.report({"sac eager": {"ms": 2.0, "first_s": 0.0},
                                  "sac compiled": {"ms": 1.0, "first_s": 5.0}}, horizon=1000)
    # compiled: 5 s of compiling plus 1000 calls of 1 ms = 6.0 s; twice the eager speed per call
    assert lines[2].split()[-1] == "6.0"
    assert lines[-1] == "sac compiled: 2.00x the speed of sac eager per call"
    lines = compile_check.report({"sac_lab": {"ms": 3.0, "first_s": 0.0},
                                  "sac_lab_compile": {"ms": 2.0, "first_s": 9.0}}, horizon=1000)
    assert lines[-1] == "sac_lab_compile: 1.50x the speed of sac_lab per call"  # a base with no "eager" side
