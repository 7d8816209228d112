import pytest
import torch
from pydantic import ValidationError
from torch import nn

from slm_lab.agent.net import NETS, PLANNED_NETS, MLPNet, net_util
from slm_lab.agent.net.optim_step import NetOptim
from slm_lab.lib.error import LabError


def make_spec(**kwargs) -> MLPNet.Spec:
    spec = {"type": "MLPNet", "hid_layers": [16, 8], "hid_layers_activation": "relu",
            "optim_spec": {"name": "Adam", "lr": 0.01}, **kwargs}
    return MLPNet.Spec.model_validate(spec)


def test_registry():
    assert NETS["MLPNet"] is MLPNet
    assert "HydraMLPNet" in PLANNED_NETS and not {"MLPNet", "ConvNet", "RecurrentNet"} & PLANNED_NETS


def test_single_head_shape():
    net = MLPNet(make_spec(), 4, 2)
    out = net(torch.zeros(5, 4))
    assert isinstance(out, torch.Tensor) and out.shape == (5, 2)


def test_multi_head_shapes():
    net = MLPNet(make_spec(), 4, [3, 3, 1])
    outs = net(torch.zeros(5, 4))
    assert isinstance(outs, list) and [o.shape for o in outs] == [(5, 3), (5, 3), (5, 1)]


def test_shape_input_is_flattened():
    net = MLPNet(make_spec(), (2, 3), 2)
    assert net.body[0].in_features == 6
    assert net(torch.zeros(5, 2, 3)).shape == (5, 2)


def test_no_hidden_layers_is_linear():
    net = MLPNet(make_spec(hid_layers=[]), 4, 2)
    assert len(net.body) == 0 and net(torch.zeros(1, 4)).shape == (1, 2)


def test_layers_activation_and_batch_norm():
    net = MLPNet(make_spec(hid_layers=[8], hid_layers_activation="tanh", batch_norm=True), 4, 2)
    assert [type(m) for m in net.body] == [nn.Linear, nn.BatchNorm1d, nn.Tanh]


def test_out_layer_activation_per_head():
    net = MLPNet(make_spec(out_layer_activation=["tanh", None]), 4, [2, 1])
    assert isinstance(net.heads[0][1], nn.Tanh) and isinstance(net.heads[1], nn.Linear)
    with pytest.raises(LabError, match="one entry per head"):
        MLPNet(make_spec(out_layer_activation=["tanh"]), 4, [2, 1])


def test_init_fn_applied_with_zero_bias():
    torch.manual_seed(0)
    net = MLPNet(make_spec(hid_layers=[32], init_fn="orthogonal_"), 32, 32)
    w = net.body[0].weight
    # orthogonal_ with relu gain sqrt(2): W W^T = 2 I
    assert torch.allclose(w @ w.T, 2.0 * torch.eye(32), atol=1e-4)
    assert all((m.bias == 0).all() for m in net.modules() if isinstance(m, nn.Linear))


def test_default_init_keeps_torch_bias():
    torch.manual_seed(0)
    net = MLPNet(make_spec(), 4, 2)
    assert (net.body[0].bias != 0).any()


@pytest.mark.parametrize("key, value, needle", [
    ("hid_layers_activation", "rlu", "did you mean 'relu'"),
    ("init_fn", "orthogonal", "did you mean 'orthogonal_'"),
    ("hid_layer", [8], "hid_layer"),
    ("update_type", "soft", "update_type"),
])
def test_spec_errors(key, value, needle):
    with pytest.raises(ValidationError, match=needle):
        make_spec(**{key: value})


def test_a_gradient_step_reduces_regression_loss(clock):
    torch.manual_seed(0)
    net = MLPNet(make_spec(), 3, 1)
    optim = net_util.get_optim(net, net.net_spec.optim_spec)
    lr_scheduler = net_util.get_lr_scheduler(optim, None, clock)
    loss_fn = net_util.get_loss_fn({"name": "MSELoss"})
    x = torch.randn(64, 3)
    y = x @ torch.tensor([[1.0], [-2.0], [0.5]])
    first = loss_fn(net(x), y).item()
    step = NetOptim(net, optim, lr_scheduler, clock)
    for _ in range(100):
        grad_norm = step.step(loss_fn(net(x), y))
    assert loss_fn(net(x), y).item() < 0.1 * first
    assert clock.opt_step == 100
    assert isinstance(grad_norm, float) and grad_norm > 0


def test_a_gradient_step_clips_grad_norm(clock):
    torch.manual_seed(0)
    net = MLPNet(make_spec(clip_grad_val=0.1), 3, 1)
    optim = torch.optim.SGD(net.parameters(), lr=0.0)
    loss = (net(torch.randn(8, 3)) * 1000).pow(2).mean()
    grad_norm = NetOptim(net, optim, net_util.NoOpLRScheduler(optim), clock, net.net_spec.clip_grad_val).step(loss)
    assert grad_norm > 0.1  # the norm before clipping is reported
    after = torch.nn.utils.get_total_norm([p.grad for p in net.parameters()])
    assert after == pytest.approx(0.1, rel=1e-4)


def test_layer_norm_after_each_hidden_linear_and_batch_norm_first():
    net = MLPNet(make_spec(hid_layers=[8, 4], layer_norm=True), 4, 2)
    assert [type(m) for m in net.body] == [nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear, nn.LayerNorm, nn.ReLU]
    assert net.body[1].normalized_shape == (8,)
    both = MLPNet(make_spec(hid_layers=[8], layer_norm=True, batch_norm=True), 4, 2)
    assert [type(m) for m in both.body] == [nn.Linear, nn.BatchNorm1d, nn.ReLU]  # as the original


def test_log_std_init_replaces_the_scale_head_with_one_parameter():
    net = MLPNet(make_spec(log_std_init=-0.5), 4, [3, 3])
    assert len(net.heads) == 1 and torch.equal(net.log_std.data, torch.full((3,), -0.5))
    loc, log_std = net(torch.randn(5, 4))
    assert loc.shape == log_std.shape == (5, 3) and (log_std == -0.5).all()
    log_std.sum().backward()
    assert torch.equal(net.log_std.grad, torch.full((3,), 5.0))  # one per state of the batch
    assert "log_std" in net.state_dict()


@pytest.mark.parametrize("out_dim", [[1, 1], [3, 3, 1], 2])
def test_log_std_init_keeps_the_heads_of_a_1d_action_or_a_shared_net(out_dim):
    net = MLPNet(make_spec(log_std_init=0.0), 4, out_dim)
    assert net.log_std is None and len(net.heads) == (len(out_dim) if isinstance(out_dim, list) else 1)


def test_fractional_update_frequency_is_accepted():
    assert make_spec(update_frequency=0.9).update_frequency == 0.9
    assert make_spec(update_frequency=100).update_frequency == 100


def test_bfloat16_precision_runs_the_hidden_layers_in_bfloat16_and_keeps_float32_heads(monkeypatch):
    monkeypatch.setattr(net_util, "has_native_bf16", lambda device: True)  # as on a CPU with AMX
    torch.manual_seed(0)
    net = MLPNet(make_spec(hid_layers=[32, 32], precision="bfloat16"), 4, [2, 1])
    x = torch.randn(16, 4)
    pi, v = net(x)
    assert pi.dtype == v.dtype == torch.float32
    with torch.no_grad():
        body = net.body(x)  # float32: autocast is the net's forward's own
        reference = net.heads[0](body)
    assert torch.allclose(pi, reference, atol=0.05 * float(reference.abs().max()))  # 8 mantissa bits
    assert not torch.equal(pi, reference)  # the hidden products did run in bfloat16
    (pi.sum() + v.sum()).backward()
    assert all(p.dtype == torch.float32 and p.grad.dtype == torch.float32 for p in net.parameters())


def test_bfloat16_mlp_runs_float32_with_a_warning_where_the_device_emulates_it(monkeypatch, caplog):
    monkeypatch.setattr(net_util, "has_native_bf16", lambda device: False)
    torch.manual_seed(0)
    net = MLPNet(make_spec(hid_layers=[32], precision="bfloat16"), 4, 2)
    x = torch.randn(3, 4)
    assert torch.equal(net(x), net.heads[0](net.body(x)))
    assert "precision bfloat16 needs a device that computes bfloat16 natively" in caplog.text
