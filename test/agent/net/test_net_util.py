import math

import pytest
import torch
from pydantic import ValidationError
from torch import nn

from slm_lab.agent.net import MLPNet, NetSpec, net_util
from slm_lab.lib.error import LabError


def linear(w: float, b: float) -> nn.Linear:
    layer = nn.Linear(1, 1)
    with torch.no_grad():
        layer.weight.fill_(w)
        layer.bias.fill_(b)
    return layer


def net_spec(**kwargs) -> NetSpec:
    return NetSpec.model_validate({"type": "MLPNet", **kwargs})


@pytest.mark.parametrize("name, cls", [("relu", nn.ReLU), ("SELU", nn.SELU), ("leakyrelu", nn.LeakyReLU),
                                       ("gelu", nn.GELU), ("none", nn.Identity), (None, nn.Identity)])
def test_get_activation(name, cls):
    assert type(net_util.get_activation(name)) is cls


def test_get_activation_unknown():
    with pytest.raises(ValueError, match="did you mean 'tanh'"):
        net_util.get_activation("tanhh")


def test_init_params_xavier_and_kaiming_zero_bias():
    layer = nn.Linear(3, 2)
    net_util.init_params(layer, "xavier_uniform_", "tanh")
    # xavier bound = gain * sqrt(6 / (fan_in + fan_out)) = 5/3 * sqrt(6 / 5)
    assert layer.weight.abs().max() <= 5 / 3 * (6 / 5) ** 0.5
    assert (layer.bias == 0).all()
    net_util.init_params(layer, "ones_")
    assert (layer.weight == 1).all()


def test_get_optim_and_aliases():
    net = nn.Linear(2, 1)
    optim = net_util.get_optim(net, {"name": "RMSprop", "lr": 0.01, "alpha": 0.9})
    assert isinstance(optim, torch.optim.RMSprop) and optim.defaults["alpha"] == 0.9
    assert isinstance(net_util.get_optim(net, {"name": "GlobalAdam", "lr": 1e-3}), torch.optim.Adam)
    log_alpha = torch.zeros(1, requires_grad=True)
    assert net_util.get_optim(log_alpha, {"name": "Adam", "lr": 3e-4}).param_groups[0]["params"][0] is log_alpha


def test_get_optim_picks_one_kernel_unless_the_spec_says():
    net = nn.Linear(2, 1)
    assert net_util.get_optim(net, {"name": "Adam", "lr": 1e-3}).defaults["fused"] is True
    assert net_util.get_optim(net, {"name": "RMSprop", "lr": 1e-3}).defaults["foreach"] is True
    spec = {"name": "Adam", "lr": 1e-3, "foreach": False}
    assert net_util.get_optim(net, spec).defaults["fused"] is None


def test_unknown_optim_kwarg_names_it_with_hint():
    with pytest.raises(ValidationError, match=r"optim_spec[\s\S]*'Adam' has no parameter 'lrr' \(did you mean 'lr'\?\)"):
        net_spec(optim_spec={"name": "Adam", "lrr": 0.01})


def test_unknown_optim_name_and_actor_critic_specs():
    with pytest.raises(ValidationError, match="unknown optimizer 'Adamm' \\(did you mean 'Adam"):
        net_spec(optim_spec={"name": "Adamm", "lr": 0.01})
    with pytest.raises(ValidationError, match="critic_optim_spec[\\s\\S]*no parameter 'alpha'"):
        net_spec(critic_optim_spec={"name": "Adam", "alpha": 0.9})


def test_loss_and_scheduler_spec_errors():
    with pytest.raises(ValidationError, match="did you mean 'MSELoss'"):
        net_spec(loss_spec={"name": "MSELos"})
    with pytest.raises(ValidationError, match="'StepLR' needs parameter\\(s\\) \\['step_size'\\]"):
        net_spec(lr_scheduler_spec={"name": "StepLR", "gamma": 0.9})
    with pytest.raises(ValidationError, match="'LinearToZero' has no parameter 'frames'"):
        net_spec(lr_scheduler_spec={"name": "LinearToZero", "frames": 10})


def test_spec_names_are_case_insensitive():
    spec = net_spec(optim_spec={"name": "adam", "lr": 0.1}, loss_spec={"name": "smoothl1loss"})
    assert spec.optim_spec["name"] == "Adam" and spec.loss_spec["name"] == "SmoothL1Loss"


def test_get_loss_fn():
    loss_fn = net_util.get_loss_fn({"name": "SmoothL1Loss", "beta": 1.0})
    # Huber with beta 1: |x| < 1 -> 0.5 x^2 = 0.125; else |x| - 0.5 = 1.5
    assert loss_fn(torch.tensor([0.5, 2.0]), torch.zeros(2)) == pytest.approx((0.125 + 1.5) / 2)


def test_no_op_scheduler(clock):
    optim = torch.optim.SGD(nn.Linear(1, 1).parameters(), lr=0.1)
    sched = net_util.get_lr_scheduler(optim, None, clock)
    sched.step()
    assert sched.get_last_lr() == [0.1]


def test_step_lr(clock):
    optim = torch.optim.SGD(nn.Linear(1, 1).parameters(), lr=1.0)
    sched = net_util.get_lr_scheduler(optim, {"name": "StepLR", "step_size": 2, "gamma": 0.5}, clock)
    lrs = []
    for _ in range(4):
        optim.step()
        sched.step()
        lrs.append(sched.get_last_lr()[0])
    assert lrs == [1.0, 0.5, 0.5, 0.25]


def test_linear_to_zero_reads_clock_frame(clock):
    optim = torch.optim.SGD(nn.Linear(1, 1).parameters(), lr=0.2)
    sched = net_util.get_lr_scheduler(optim, {"name": "LinearToZero", "frame": 1000}, clock)
    assert sched.get_last_lr()[0] == pytest.approx(0.2)
    # lr = 0.2 * max(0, 1 - frame / 1000): frame 250 -> 0.15, 900 -> 0.02, 1500 -> 0
    for frame, lr in [(250, 0.15), (900, 0.02), (1500, 0.0)]:
        clock.frame = frame
        optim.step()
        sched.step()
        assert optim.param_groups[0]["lr"] == pytest.approx(lr)
    with pytest.raises(LabError, match="clock"):
        net_util.get_lr_scheduler(optim, {"name": "LinearToZero", "frame": 10})


@pytest.mark.parametrize("spec, lrs", [
    # lr = 0.2 * max(m, 1 - (1 - m) * frame / 1000) with the default m = 0.1:
    # frame 250 -> 0.2 * 0.775 = 0.155, 500 -> 0.2 * 0.55 = 0.11, 1000 and 3000 -> 0.2 * 0.1 = 0.02
    ({"name": "LinearToMin", "frame": 1000}, [0.155, 0.11, 0.02, 0.02]),
    # m = 0.033: 250 -> 0.2 * (1 - 0.967 / 4) = 0.15165, 500 -> 0.2 * 0.5165 = 0.1033, then 0.0066
    ({"name": "LinearToMin", "frame": "1000", "min_factor": 0.033}, [0.15165, 0.1033, 0.0066, 0.0066]),
])
def test_linear_to_min_decays_to_its_floor_by_clock_frame(clock, spec, lrs):
    optim = torch.optim.SGD(nn.Linear(1, 1).parameters(), lr=0.2)
    sched = net_util.get_lr_scheduler(optim, spec, clock)
    assert sched.get_last_lr()[0] == pytest.approx(0.2)
    for frame, lr in zip([250, 500, 1000, 3000], lrs):
        clock.frame = frame
        optim.step()
        sched.step()
        assert optim.param_groups[0]["lr"] == pytest.approx(lr)


def test_linear_to_min_spec_errors():
    with pytest.raises(ValidationError, match="'LinearToMin' has no parameter 'min_lr'"):
        net_spec(lr_scheduler_spec={"name": "LinearToMin", "frame": 10, "min_lr": 0.1})
    with pytest.raises(ValidationError, match=r"'LinearToMin' needs parameter\(s\) \['frame'\]"):
        net_spec(lr_scheduler_spec={"name": "LinearToMin", "min_factor": 0.1})


def test_copy():
    src, dst = linear(2.0, 1.0), linear(0.0, 0.0)
    net_util.copy(src, dst)
    assert dst.weight.item() == 2.0 and dst.bias.item() == 1.0


def test_copy_takes_buffers_and_refuses_other_shapes():
    src, dst = nn.BatchNorm1d(3), nn.BatchNorm1d(3)
    src.running_mean.fill_(0.5)
    src.num_batches_tracked.fill_(7)
    net_util.copy(src, dst)
    assert dst.running_mean.tolist() == [0.5] * 3 and dst.num_batches_tracked.item() == 7
    with pytest.raises(LabError, match="differ in shape"):
        net_util.copy(nn.Linear(1, 1), nn.Linear(1, 3))


def test_polyak_update_weights_source():
    src, dst = linear(2.0, 1.0), linear(10.0, -1.0)
    net_util.polyak_update(src, dst, 0.1)
    # dst <- 0.1 * src + 0.9 * dst: w = 0.2 + 9.0 = 9.2, b = 0.1 - 0.9 = -0.8
    assert dst.weight.item() == pytest.approx(9.2) and dst.bias.item() == pytest.approx(-0.8)
    assert src.weight.item() == 2.0
    net_util.polyak_update(src, dst, 1.0)
    assert dst.weight.item() == pytest.approx(2.0)


def test_save_load_round_trip(tmp_path):
    torch.manual_seed(0)
    spec = MLPNet.Spec(type="MLPNet", hid_layers=[4])
    net, other = MLPNet(spec, 3, 2), MLPNet(spec, 3, 2)
    optim = torch.optim.Adam(net.parameters(), lr=0.01)
    net(torch.randn(2, 3)).sum().backward()
    optim.step()
    path = str(tmp_path / "model" / "x_net_model.pt")
    net_util.save(net, path)
    net_util.save(optim, str(tmp_path / "x_net_optim.pt"))
    assert sorted(p.name for p in (tmp_path / "model").iterdir()) == ["x_net_model.pt"]
    net_util.load(other, path)
    assert all(torch.equal(a, b) for a, b in zip(net.state_dict().values(), other.state_dict().values()))
    other_optim = torch.optim.Adam(other.parameters(), lr=0.5)
    net_util.load(other_optim, str(tmp_path / "x_net_optim.pt"))
    assert other_optim.param_groups[0]["lr"] == 0.01
    assert other_optim.state_dict()["state"][0]["step"] == 1


def test_clip_grad_norm_without_clip_reports_norm():
    layer = linear(1.0, 0.0)
    layer(torch.tensor([[3.0]])).sum().backward()
    # d/dw = x = 3, d/db = 1: norm sqrt(10)
    assert net_util.clip_grad_norm(layer.parameters(), None) == pytest.approx(10 ** 0.5)
    assert layer.weight.grad.item() == 3.0


def test_clip_grad_norm_scales_to_max_norm_and_reports_the_norm_before():
    layer = linear(1.0, 0.0)
    layer(torch.tensor([[0.75]])).sum().backward()
    # grads (0.75, 1): norm 1.25; clipped to 0.5 they are scaled by 0.5 / (1.25 + 1e-6)
    assert net_util.clip_grad_norm(layer.parameters(), 0.5) == pytest.approx(1.25)
    assert layer.weight.grad.item() == pytest.approx(0.3) and layer.bias.grad.item() == pytest.approx(0.4)
    assert net_util.clip_grad_norm(layer.parameters(), 5.0) == pytest.approx(0.5)  # under: unchanged
    assert layer.bias.grad.item() == pytest.approx(0.4)


def test_clip_grad_norm_reports_a_nan_norm_without_scaling():
    layer = linear(1.0, 0.0)
    layer(torch.tensor([[float("nan")]])).sum().backward()
    assert math.isnan(net_util.clip_grad_norm(layer.parameters(), 0.5))
    assert layer.bias.grad.item() == 1.0


def test_lookahead_moves_slow_weights_every_k_steps():
    w = torch.nn.Parameter(torch.tensor([0.0]))
    opt = net_util.get_optim(w, {"name": "Lookahead", "optimizer": "SGD", "lr": 1.0, "k": 2, "alpha": 0.5})
    for _ in range(2):
        opt.zero_grad()
        (-w).sum().backward()  # grad −1: SGD adds 1 per step
        opt.step()
    # fast weights 0 → 1 → 2; at step k = 2: slow 0 + 0.5 (2 − 0) = 1, and the fast weights restart there
    assert w.item() == 1.0

