"""TargetNets and target_copies: built as copies without gradients, the frame grid of their updates, replace and polyak by hand."""

import pytest
import torch

from slm_lab.agent.algorithm.target_net import TargetNets, target_copies
from slm_lab.agent.net import MLPNet


def spec(**kw) -> MLPNet.Spec:
    return MLPNet.Spec.model_validate({"type": "MLPNet", "hid_layers": [4], **kw})


def fill(net, value: float) -> None:
    with torch.no_grad():
        for p in net.parameters():
            p.fill_(value)


def test_targets_start_as_frozen_copies_of_their_online_nets():
    torch.manual_seed(0)
    nets = [MLPNet(spec(), 3, 2), MLPNet(spec(), 3, 2)]
    targets = target_copies(nets, spec(), 3, 2)
    assert [t is not n for n, t in zip(nets, targets)] == [True, True]
    for net, target in zip(nets, targets):
        assert all(torch.equal(a, b) for a, b in zip(net.parameters(), target.parameters()))
        assert not any(p.requires_grad for p in target.parameters())


@pytest.mark.parametrize("freq, num_envs, due_at", [(3, 1, [3, 6]), (3, 2, [4, 6]), (0.5, 1, [1, 2, 3, 4, 5, 6])])
def test_due_where_the_last_vector_step_passed_a_multiple_of_update_frequency(freq, num_envs, due_at):
    targets = TargetNets([], update_frequency=freq)
    frames = range(num_envs, 7, num_envs)
    assert [f for f in frames if targets.due(f, num_envs)] == due_at


def test_replace_copies_and_polyak_weighs_the_online_net_by_its_coef():
    net, target = MLPNet(spec(), 3, 2), MLPNet(spec(), 3, 2)
    fill(net, 1.0)
    fill(target, 0.0)
    TargetNets([(net, target)], "polyak", polyak_coef=0.25).update()
    assert all(torch.allclose(p, torch.tensor(0.25)) for p in target.parameters())  # 0.25 · 1 + 0.75 · 0
    TargetNets([(net, target)], "replace").update()
    assert all(torch.equal(p, torch.ones_like(p)) for p in target.parameters())


def test_state_dict_round_trip():
    torch.manual_seed(0)
    nets = [MLPNet(spec(), 3, 2), MLPNet(spec(), 3, 2)]
    a, b = (TargetNets([(n, t) for n, t in zip([net], target_copies([net], spec(), 3, 2))]) for net in nets)
    b.load_state_dict(a.state_dict())
    assert all(torch.equal(x, y) for x, y in zip(a.targets[0].parameters(), b.targets[0].parameters()))
