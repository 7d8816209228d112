import pytest
import torch

from slm_lab.agent.net.base import actor_critic_specs
from slm_lab.agent.net.torcharc import TorchArcNet
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.validate import load_spec_dict

ARC = {"modules": {"body": {"Sequential": [{"LazyLinear": {"out_features": 8}}, {"ReLU": None}]},
                   "head": {"LazyLinear": {"out_features": 4}}},
       "graph": {"input": "x", "modules": {"body": ["x"], "head": ["body", "x"]}, "output": "head"}}


def net(arc=ARC, out_dim=2):
    return TorchArcNet(TorchArcNet.Spec(type="TorchArcNet", arc=arc), 3, out_dim)


def test_graph_and_heads():
    n = net(out_dim=[2, 1])
    out = n(torch.randn(5, 3))
    assert [o.shape for o in out] == [(5, 2), (5, 1)]
    # head takes body (8) and x (3) concatenated: an 11-feature Linear
    assert n.body["head"].in_features == 11


def test_unknown_module_is_a_spec_error():
    arc = {**ARC, "modules": {**ARC["modules"], "body": {"LazyLiner": {"out_features": 8}}}}
    spec = {"name": "t", "agent": {"name": "a", "algorithm": {"name": "Reinforce"}, "memory": {"name": "OnPolicyReplay"},
                                   "net": {"type": "TorchArcNet", "arc": arc}},
            "env": {"name": "CartPole-v1"}, "meta": {}}
    with pytest.raises(SpecError, match="LazyLiner"):
        load_spec_dict(spec)


MLP_ARC = {"modules": {"body": {"Sequential": [{"LazyLinear": {"out_features": 16}}, {"Tanh": None}]}},
           "graph": {"input": "x", "modules": {"body": ["x"]}, "output": "body"}}


def arc_net(in_dim=3, out_dim=2, **keys) -> TorchArcNet:
    return TorchArcNet(TorchArcNet.Spec.model_validate({"type": "TorchArcNet", "arc": MLP_ARC, **keys}), in_dim, out_dim)


def test_init_fn_takes_the_gain_of_hid_layers_activation_and_head_stds():
    torch.manual_seed(0)
    n = arc_net(8, [2, 1], init_fn="orthogonal_", hid_layers_activation="tanh",
                actor_init_std=0.01, critic_init_std=1.0)
    w = n.body["body"][0].weight  # (16, 8): an orthogonal one has W^T W = gain^2 I, tanh's gain 5/3
    assert torch.allclose(w.T @ w, (5 / 3) ** 2 * torch.eye(8), atol=1e-4) and (n.body["body"][0].bias == 0).all()
    actor, critic = n.heads[0].weight, n.heads[1].weight
    assert torch.allclose(actor @ actor.T, 1e-4 * torch.eye(2), atol=1e-8)
    assert critic.norm().item() == pytest.approx(1.0, abs=1e-6)


def test_init_fn_gain_defaults_to_relu_as_the_original():
    torch.manual_seed(0)
    w = arc_net(8, init_fn="orthogonal_").body["body"][0].weight
    assert torch.allclose(w.T @ w, 2.0 * torch.eye(8), atol=1e-4)


def test_normalize_scales_pixels_before_the_body():
    torch.manual_seed(0)
    plain = arc_net()
    scaled = arc_net(normalize=True)
    scaled.load_state_dict(plain.state_dict())
    x = torch.rand(4, 3)
    assert torch.allclose(scaled(x * 255), plain(x), atol=1e-6)


def test_conv_arc_keeps_the_frame_shape_and_leading_dims():
    arc = {"modules": {"conv": {"Sequential": [{"LazyConv2d": {"out_channels": 4, "kernel_size": 3, "stride": 2}},
                                               {"ReLU": None}]}},
           "graph": {"input": "x", "modules": {"conv": ["x"]}, "output": "conv"}}
    n = TorchArcNet(TorchArcNet.Spec(type="TorchArcNet", arc=arc, normalize=True), (2, 9, 9), [3, 1])
    assert n.heads[0].in_features == 4 * 4 * 4  # (9 - 3) // 2 + 1 = 4
    frames = torch.randint(0, 256, (5, 6, 2, 9, 9), dtype=torch.uint8)  # (time, envs, C, H, W)
    logits, v = n(frames)
    assert logits.shape == (5, 6, 3) and v.shape == (5, 6, 1)


def test_log_std_init_on_an_arc_policy():
    n = arc_net(3, [2, 2], log_std_init=-1.0)
    loc, log_std = n(torch.zeros(4, 3))
    assert len(n.heads) == 1 and loc.shape == (4, 2) and (log_std == -1.0).all()


def _spec_dict(net: dict) -> dict:
    return {"name": "t", "agent": {"name": "a", "algorithm": {"name": "PPO"}, "memory": {"name": "OnPolicyBatchReplay"},
                                   "net": net}, "env": {"name": "CartPole-v1", "max_frame": 100}, "meta": {}}


def test_an_arc_is_needed():
    with pytest.raises(SpecError, match="TorchArcNet needs 'arc'"):
        load_spec_dict(_spec_dict({"type": "TorchArcNet"}))


def test_actor_and_critic_arcs_are_the_actor_critics_and_no_one_elses():
    wide = {**MLP_ARC, "modules": {"body": {"Sequential": [{"LazyLinear": {"out_features": 32}}, {"ReLU": None}]}}}
    spec = load_spec_dict(_spec_dict({"type": "TorchArcNet", "actor_arc": MLP_ARC, "critic_arc": wide})).agent.net
    actor, critic = actor_critic_specs(spec)
    assert actor.arc == MLP_ARC and critic.arc == wide and actor.actor_arc is None
    assert TorchArcNet(critic, 3, 1).heads[0].in_features == 32
    with pytest.raises(LabError, match="actor_arc and critic_arc are read by the actor-critic"):
        TorchArcNet(spec, 3, 2)
