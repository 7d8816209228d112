"""NetOptim: one gradient step by hand (zero, backward, clip, finite check, optimiser, lr
scheduler, clock), `step_jointly` for nets that share one backward pass, and Hogwild "synced"."""

import pytest
import torch

from slm_lab.agent.net import MLPNet, net_util
from slm_lab.agent.net.base import NonFiniteError
from slm_lab.agent.net.optim_step import NetOptim, step_jointly

from test.agent.net.test_base import W, X, loss_of, make_net, sgd


def step_of(net, optim, clock, sched=None) -> NetOptim:
    return NetOptim(net, optim, sched or net_util.NoOpLRScheduler(optim), clock, net.net_spec.clip_grad_val)


def test_step_takes_one_sgd_step_and_returns_the_grad_norm(clock):
    net = make_net()
    optim = sgd(net)
    grad_norm = step_of(net, optim, clock, net_util.NoOpLRScheduler(optim)).step(loss_of(net))
    assert isinstance(grad_norm, float) and grad_norm == pytest.approx(5.0)
    # w - lr * x = [1, 2, 3] - 0.1 * [3, 4, 0]
    assert net.layer.weight.detach()[0].tolist() == pytest.approx([0.7, 1.6, 3.0])
    assert clock.opt_step == 1


def test_own_grads_only_leaves_the_other_nets_of_the_loss_alone(clock):
    """A loss through a second net (SAC's actor loss through a critic): with own_grads_only the
    second net gets no gradient; the stepped net's is the same either way."""
    for own in (True, False):
        actor, critic = make_net(), make_net([2.0])  # loss = 2 · (w·x): d/dw = 2x, norm 10
        optim = sgd(actor)
        grad_norm = step_of(actor, optim, clock).step(critic(actor(torch.tensor([X]))).sum(), own_grads_only=own)
        assert grad_norm == pytest.approx(10.0)
        if own:
            assert critic.layer.weight.grad is None
        else:  # d/dc of c · (w·x) = w·x = 11
            assert critic.layer.weight.grad.item() == pytest.approx(11.0)


def test_step_clears_the_previous_gradients(clock):
    net = make_net()
    optim = sgd(net, lr=0.0)
    sched = net_util.NoOpLRScheduler(optim)
    norms = [step_of(net, optim, clock, sched).step(loss_of(net)) for _ in range(2)]
    assert norms == pytest.approx([5.0, 5.0])  # accumulated gradients would give 10 the second time


def test_clip_grad_val_steps_with_the_clipped_gradient_and_reports_the_unclipped_norm(clock):
    net = make_net(clip_grad_val=1.0)
    optim = sgd(net)
    grad_norm = step_of(net, optim, clock, net_util.NoOpLRScheduler(optim)).step(loss_of(net))
    assert grad_norm == pytest.approx(5.0)
    # the gradient x scaled to norm 1 is x / 5 = [0.6, 0.8, 0]: w - 0.1 * [0.6, 0.8, 0]
    assert net.layer.weight.grad[0].tolist() == pytest.approx([0.6, 0.8, 0.0], rel=1e-5)
    assert net.layer.weight.detach()[0].tolist() == pytest.approx([0.94, 1.92, 3.0], rel=1e-5)


def test_gradient_under_clip_grad_val_is_not_scaled(clock):
    net = make_net(clip_grad_val=10.0)
    optim = sgd(net)
    step_of(net, optim, clock, net_util.NoOpLRScheduler(optim)).step(loss_of(net))
    assert net.layer.weight.grad[0].tolist() == [3.0, 4.0, 0.0]


def test_lr_scheduler_steps_once_per_step(clock):
    net = make_net()
    optim = sgd(net, lr=0.1)
    sched = torch.optim.lr_scheduler.StepLR(optim, step_size=1, gamma=0.5)
    step_of(net, optim, clock, sched).step(loss_of(net))
    assert optim.param_groups[0]["lr"] == pytest.approx(0.05)
    step_of(net, optim, clock, sched).step(loss_of(net))
    assert optim.param_groups[0]["lr"] == pytest.approx(0.025)
    # steps of lr 0.1 then 0.05 on gradient x: w - 0.15 x
    assert net.layer.weight.detach()[0].tolist() == pytest.approx([0.55, 1.4, 3.0])
    assert clock.opt_step == 2


def test_nan_loss_raises_and_leaves_weights_clock_and_lr(clock):
    net = make_net()
    optim = sgd(net)
    sched = torch.optim.lr_scheduler.StepLR(optim, step_size=1, gamma=0.5)
    loss = net(torch.tensor([[float("nan"), 1.0, 1.0]])).sum()
    with pytest.raises(NonFiniteError, match="loss is nan at optimiser step 0"):
        step_of(net, optim, clock, sched).step(loss)
    assert net.layer.weight.detach()[0].tolist() == W
    assert clock.opt_step == 0 and optim.param_groups[0]["lr"] == 0.1


def test_infinite_gradient_of_a_finite_loss_raises_naming_the_gradient(clock):
    net = make_net(w=[1.0])
    optim = sgd(net)
    loss = torch.sqrt(net.layer.weight.sum() - 1.0)  # sqrt(0) = 0, its derivative 1 / (2 sqrt(0)) = inf
    with pytest.raises(NonFiniteError, match="gradient norm is inf"):
        step_of(net, optim, clock, net_util.NoOpLRScheduler(optim)).step(loss)
    assert net.layer.weight.item() == 1.0


def test_synced_step_steps_the_global_net_and_pulls_its_weights_back(clock):
    torch.manual_seed(0)
    spec = MLPNet.Spec(type="MLPNet", hid_layers=[4])
    local, global_net = MLPNet(spec, 3, 1), MLPNet(spec, 3, 1)
    global_optim = torch.optim.SGD(global_net.parameters(), lr=0.1)
    before = [p.clone() for p in global_net.parameters()]
    loss = local(torch.randn(8, 3)).pow(2).mean()
    loss.backward(retain_graph=True)
    expected = [b - 0.1 * p.grad for b, p in zip(before, local.parameters())]
    step = NetOptim(local, global_optim, net_util.NoOpLRScheduler(global_optim), clock, global_net=global_net)
    step.step(loss)
    for e, g, l in zip(expected, global_net.parameters(), local.parameters()):
        assert torch.allclose(g, e) and torch.equal(g, l)
    assert all(a is not b for a, b in zip(local.parameters(), global_net.parameters()))


def test_step_jointly_is_one_backward_then_each_nets_own_step(clock):
    """SAC's twin critics and a separate actor and critic: each net steps on the gradient of its
    own loss from one backward pass of the sum, and nothing outside the stepped nets gets one."""
    actor, critic, other = make_net(), make_net([1.0, 1.0, 1.0]), make_net([2.0])
    a_step, c_step = step_of(actor, sgd(actor), clock), step_of(critic, sgd(critic, lr=0.5), clock)
    x = torch.tensor([X])
    # gradients x (norm 5) and 2x (norm 10); the critic's loss also runs through `other`
    norms = step_jointly([(a_step, actor(x).sum()), (c_step, other(2 * critic(x)).sum() / 2)])
    assert norms == pytest.approx([5.0, 10.0])
    assert actor.layer.weight.detach()[0].tolist() == pytest.approx([0.7, 1.6, 3.0])  # w - 0.1 x
    assert critic.layer.weight.detach()[0].tolist() == pytest.approx([-2.0, -3.0, 1.0])  # 1 - 0.5 · 2x
    assert other.layer.weight.grad is None and clock.opt_step == 2
