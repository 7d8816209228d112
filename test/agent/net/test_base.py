"""Net base: param_list, heads, NetSpec keys; the gradient step is NetOptim's (test_net_optim.py)."""

import pytest
import torch
from pydantic import ValidationError
from torch import nn

from slm_lab.agent.net import MLPNet
from slm_lab.agent.net.base import LayersSpec, Net, NetSpec, NonFiniteError, actor_critic_specs
from slm_lab.lib.error import LabError

W = [1.0, 2.0, 3.0]
X = [3.0, 4.0, 0.0]  # loss = w·x: the gradient is x, of norm 5


class LinearNet(Net):
    """y = w·x, no bias: the gradient of y.sum() with respect to w is x."""

    def __init__(self, net_spec: NetSpec, w: list[float] = W):
        super().__init__(net_spec, len(w), 1)
        self.layer = nn.Linear(len(w), 1, bias=False)
        with torch.no_grad():
            self.layer.weight.copy_(torch.tensor([w]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layer(x)


def make_net(w: list[float] = W, **spec) -> LinearNet:
    return LinearNet(NetSpec.model_validate({"type": "LinearNet", **spec}), w)


def sgd(net: Net, lr: float = 0.1) -> torch.optim.Optimizer:
    return torch.optim.SGD(net.parameters(), lr=lr)


def loss_of(net: Net) -> torch.Tensor:
    return net(torch.tensor([X])).sum()


def test_non_finite_error_is_a_lab_error():
    assert issubclass(NonFiniteError, LabError)


def test_param_list_lists_every_parameter_once_and_keeps_them_across_to_and_load():
    class Tied(Net):
        def __init__(self):
            super().__init__(NetSpec(type="Tied"), 2, 2)
            self.a = nn.Linear(2, 2)
            self.b = self.a  # one module registered twice
            self.c = nn.Linear(2, 1)

    net = Tied()
    params = net.param_list
    assert len(params) == 4 and len({id(p) for p in params}) == 4
    assert [id(p) for p in params] == [id(p) for p in net.parameters()]
    net.to("cpu")
    net.load_state_dict(Tied().state_dict())
    assert net.param_list is params and [id(p) for p in net.parameters()] == [id(p) for p in params]


def test_build_heads_and_head_outputs_with_lead_dims():
    net = Net(LayersSpec(type="X", out_layer_activation=["tanh", None]), 4, [3, 1])
    net.heads = net.build_heads(4)
    assert net.multi_head and [type(h) for h in net.heads] == [nn.Sequential, nn.Linear]
    a, v = net.head_outputs(torch.zeros(6, 4), lead=(2, 3))
    assert a.shape == (2, 3, 3) and v.shape == (2, 3, 1)
    assert (a.abs() < 1).all()  # through tanh
    single = Net(LayersSpec(type="X"), 4, 2)
    single.heads = single.build_heads(4)
    out = single.head_outputs(torch.zeros(5, 4))
    assert not single.multi_head and isinstance(out, torch.Tensor) and out.shape == (5, 2)


def test_net_spec_defaults():
    spec = NetSpec(type="MLPNet")
    assert spec.loss_spec == {"name": "MSELoss"} and spec.optim_spec == {"name": "Adam"} and spec.lr_scheduler_spec is None
    assert (spec.update_type, spec.update_frequency, spec.polyak_coef) == ("replace", 1, 0.0)
    assert spec.clip_grad_val is None and spec.gpu is False and not spec.shared
    assert make_net().device == torch.device("cpu")


@pytest.mark.parametrize("key, value", [
    ("clip_grad_val", 0.0), ("update_frequency", 0), ("polyak_coef", 1.5), ("polyak_coef", -0.1),
    ("gpu", "cuda"), ("update_type", "soft"),
])
def test_net_spec_bounds_name_the_key(key, value):
    with pytest.raises(ValidationError) as info:
        NetSpec.model_validate({"type": "MLPNet", key: value})
    assert {e["loc"][0] for e in info.value.errors()} == {key}


def test_out_layer_activation_list_entries_are_checked():
    assert LayersSpec(type="X", out_layer_activation=["tanh", None]).out_layer_activation == ["tanh", None]
    with pytest.raises(ValidationError, match=r"out_layer_activation[\s\S]*did you mean 'relu'"):
        LayersSpec(type="X", out_layer_activation=["tanh", "rleu"])


def test_actor_critic_specs_split_actor_and_critic_keys():
    actor_optim, critic_optim = {"name": "Adam", "lr": 1e-3}, {"name": "SGD", "lr": 1e-2}
    spec = MLPNet.Spec.model_validate({
        "type": "MLPNet", "hid_layers": [8], "actor_optim_spec": actor_optim, "critic_optim_spec": critic_optim,
        "actor_init_std": 0.01, "critic_init_std": 1.0})
    actor, critic = actor_critic_specs(spec)
    assert actor.optim_spec == actor_optim and critic.optim_spec == critic_optim
    # as the original: its split renamed the stds to init_std, which no net read
    for s in (actor, critic):
        assert s.actor_init_std is None and s.critic_init_std is None and s.actor_optim_spec is None
    assert spec.actor_init_std == 0.01  # the spec itself is not changed


def test_actor_critic_specs_use_same_optim_builds_the_critic_from_the_actor():
    spec = MLPNet.Spec.model_validate({"type": "MLPNet", "hid_layers": [8], "use_same_optim": True,
                                       "critic_optim_spec": {"name": "SGD", "lr": 1e-2}})
    actor, critic = actor_critic_specs(spec)
    assert critic is actor and actor.optim_spec == {"name": "Adam"}
