"""Head stds (CleanRL's layer_init) and spectral norm on the penultimate Linear, by hand."""

import pytest
import torch
from torch import nn

from slm_lab.agent.net import MLPNet, net_util, weights
from slm_lab.lib.error import LabError


def mlp(out_dim, **kwargs) -> MLPNet:
    spec = {"type": "MLPNet", "hid_layers": [16], "hid_layers_activation": "tanh", **kwargs}
    return MLPNet(MLPNet.Spec.model_validate(spec), 4, out_dim)


def test_head_stds_are_orthogonal_gains_with_zero_bias():
    torch.manual_seed(0)
    net = mlp([3, 3, 1], init_fn="orthogonal_", actor_init_std=0.01, critic_init_std=1.0)
    actor, scale, critic = (h.weight for h in net.heads)
    # an orthogonal (3, 16) weight with gain g has W W^T = g^2 I: 1e-4 I for the actor head
    assert torch.allclose(actor @ actor.T, 1e-4 * torch.eye(3), atol=1e-8)
    # the (1, 16) value head: a unit row
    assert critic.norm().item() == pytest.approx(1.0, abs=1e-6)
    # the middle head keeps init_fn's: orthogonal with tanh's gain 5/3
    assert torch.allclose(scale @ scale.T, (5 / 3) ** 2 * torch.eye(3), atol=1e-4)
    assert all((h.bias == 0).all() for h in net.heads)


def test_head_stds_leave_a_single_head_alone():
    torch.manual_seed(0)
    net = mlp(2, actor_init_std=0.01, critic_init_std=1.0)
    torch.manual_seed(0)
    plain = mlp(2)
    assert torch.equal(net.heads[0].weight, plain.heads[0].weight)


def test_init_heads_takes_first_and_last_head():
    heads = nn.ModuleList([nn.Linear(8, 2), nn.Linear(8, 1)])
    weights.init_heads(heads, None, 2.0)
    assert heads[1].weight.norm().item() == pytest.approx(2.0, abs=1e-6) and (heads[1].bias == 0).all()
    assert (heads[0].bias != 0).any()  # actor_std None: untouched


def test_spectral_norm_wraps_the_penultimate_linear():
    torch.manual_seed(0)
    net = mlp(1, hid_layers=[16, 16])  # Linears: body.0, body.2, heads.0
    weights.spectral_norm_penultimate(net)
    layer = net.body[2]
    assert hasattr(layer, "weight_orig") and not hasattr(net.body[0], "weight_orig")
    assert not hasattr(net.heads[0], "weight_orig")
    with torch.no_grad():
        for _ in range(50):  # each train-mode forward takes one power-iteration step
            net(torch.randn(8, 4))
    # the weight used is W / σ(W): its largest singular value is 1
    assert torch.linalg.matrix_norm(layer.weight, ord=2).item() == pytest.approx(1.0, abs=1e-3)


def test_spectral_norm_nets_copy_into_each_other():
    a, b = mlp(1), mlp(1)
    _ = a.param_list  # a caches its parameter list before wrapping, b does not
    for n in (a, b):
        weights.spectral_norm_penultimate(n)
    net_util.copy(a, b)
    x = torch.randn(3, 4)
    a.eval(), b.eval()
    assert torch.equal(a(x), b(x))


def test_spectral_norm_needs_two_linears():
    with pytest.raises(LabError, match="2 Linear layers"):
        weights.spectral_norm_penultimate(mlp(1, hid_layers=[]))
