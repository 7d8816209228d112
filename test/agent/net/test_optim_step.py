import warnings

import pytest
import torch
from torch import nn

from slm_lab.agent.net import net_util
from slm_lab.agent.net.optim_step import _direct_groups, optim_step


@pytest.mark.parametrize("name, kwargs", [("Adam", {}), ("Adam", {"weight_decay": 0.1}),
                                          ("AdamW", {"weight_decay": 0.1}),
                                          ("RMSprop", {"alpha": 0.99, "eps": 1e-5})])
def test_optim_step_is_torchs_step_bit_for_bit(name, kwargs):
    def trained(step_fn):
        torch.manual_seed(0)
        net = nn.Sequential(nn.Linear(3, 8), nn.ReLU(), nn.Linear(8, 2))
        optim = net_util.get_optim(net, {"name": name, "lr": 0.01, **kwargs})
        sched = torch.optim.lr_scheduler.StepLR(optim, step_size=2, gamma=0.5)  # lr changes between steps
        for i in range(6):
            net.zero_grad(set_to_none=True)
            net(torch.randn(4, 3)).square().mean().backward()
            step_fn(optim)
            sched.step()
            if i == 2:  # a resumed optimiser: its state tensors are new objects
                optim.load_state_dict(optim.state_dict())
        return [p.detach() for p in net.parameters()], optim

    ours, optim = trained(optim_step)
    theirs, _ = trained(lambda o: o.step())
    assert _direct_groups(optim) is not None  # the direct path ran
    assert all(torch.equal(a, b) for a, b in zip(ours, theirs))


def test_optim_step_leaves_other_cases_to_torch():
    net = nn.Linear(3, 2)
    adam = net_util.get_optim(net, {"name": "Adam", "lr": 0.01})
    assert _direct_groups(adam) is None  # no state before torch's first step
    net(torch.randn(4, 3)).sum().backward()
    optim_step(adam)
    assert _direct_groups(adam) is not None
    net.bias.grad = None  # a parameter without a gradient sits the step out in torch's step
    assert _direct_groups(adam) is None
    for spec in ({"name": "Adam", "lr": 0.01, "amsgrad": True}, {"name": "Adam", "lr": 0.01, "fused": False},
                 {"name": "RMSprop", "lr": 0.01, "momentum": 0.9}, {"name": "RMSprop", "lr": 0.01, "centered": True},
                 {"name": "RMSprop", "lr": 0.01, "weight_decay": 0.1}, {"name": "RMSprop", "lr": 0.01, "foreach": False},
                 {"name": "SGD", "lr": 0.01}):
        optim = net_util.get_optim(net, spec)
        net(torch.randn(4, 3)).sum().backward()
        optim.step()
        assert _direct_groups(optim) is None


def test_a_first_step_that_is_direct_counts_as_the_optimisers_for_its_lr_scheduler():
    """A resumed run's or a Hogwild worker's optimiser has its state before its first step, so
    that step is direct; torch's scheduler must see it as a step (else it warns it came first)."""
    net = nn.Linear(3, 2)
    adam = net_util.get_optim(net, {"name": "Adam", "lr": 0.01})
    net(torch.randn(4, 3)).sum().backward()
    adam.step()
    resumed = net_util.get_optim(net, {"name": "Adam", "lr": 0.01})
    resumed.load_state_dict(adam.state_dict())
    sched = torch.optim.lr_scheduler.StepLR(resumed, step_size=1, gamma=0.5)
    assert _direct_groups(resumed) is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        optim_step(resumed)
        sched.step()
    assert resumed.param_groups[0]["lr"] == pytest.approx(0.005)
