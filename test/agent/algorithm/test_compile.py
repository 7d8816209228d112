"""`agent.algorithm.compile`: A2C's batch loss, PPO's minibatch loss and the DQN family's Q loss as one torch.compile
graph (SAC's and CrossQ's critics: test_sac.py). The compiled loss must give eager's numbers to
rounding, in one graph, compiled again at most once when a decaying coefficient moves."""

import shutil

import pytest
import torch

from slm_lab.agent.algorithm.base import has_cpp_compiler
from slm_lab.lib.error import SpecError
from slm_lab.spec.validate import load_spec_dict
from test.agent.algorithm.learning import cartpole_spec, learn, make_agent, train_agent
from test.agent.algorithm.test_actor_critic import A2C_NET, a2c
from test.agent.algorithm.test_dqn import dqn_spec
from test.agent.algorithm.test_ppo import PPO_NET

needs_cxx = pytest.mark.skipif(not has_cpp_compiler(), reason="torch.compile's CPU backend needs a C++ compiler")

PPO = {"name": "PPO", "gamma": 0.98, "lam": 0.8, "time_horizon": 32, "minibatch_size": 64, "training_epoch": 10,
       "val_loss_coef": 0.5, "clip_eps_spec": {"name": "no_decay", "start_val": 0.2},
       "entropy_coef_spec": {"name": "no_decay", "start_val": 0.01}}


def eager_and_compiled(eager, compiled, args, nets) -> list[list[torch.Tensor]]:
    """[losses, then every parameter's gradient of their sum] of each function from the same weights."""
    sides = []
    for fn in (eager, compiled):
        out = fn(*args)
        losses = [x for x in out if x.requires_grad]
        sum(losses).backward()
        sides.append([*(x.detach() for x in out), *(p.grad.clone() for net in nets for p in net.parameters())])
        for net in nets:
            net.zero_grad(set_to_none=True)
    return sides


def assert_one_graph_with_eagers_numbers(sides) -> None:
    for eager, compiled in zip(*sides):
        torch.testing.assert_close(compiled, eager, rtol=1e-4, atol=1e-5)
    assert dict(torch._dynamo.utils.counters["graph_break"]) == {}  # one graph: no Python between kernels


@needs_cxx
def test_ppo_minibatch_loss_compiled_gives_eagers_numbers_and_one_more_graph_when_coefficients_move():
    alg = make_agent(cartpole_spec({**PPO, "compile": True}, PPO_NET, max_frame=100)).algorithm
    n = 64
    mb = {"states": torch.randn(n, 4), "actions": torch.randint(2, (n,)), "advs": torch.randn(n),
          "v_targets": torch.randn(n), "old_log_probs": -torch.rand(n), "old_raw_v": torch.randn(n)}
    torch._dynamo.utils.counters.clear()
    args = (mb, torch.tensor(0.2))
    sides = eager_and_compiled(alg.calc_minibatch_loss, alg.minibatch_loss_fn, args, [alg.net, alg.critic_net])
    assert_one_graph_with_eagers_numbers(sides)
    # schedules move ε and β after every rollout; a graph per move would soon reach dynamo's
    # limit and run eager. ε is a tensor input (a float clamp bound is compiled in): no new graph
    for eps in (0.15, 0.1, 0.05):
        alg.minibatch_loss_fn(mb, torch.tensor(eps))
    assert torch._dynamo.utils.counters["stats"]["unique_graphs"] == 1
    # β's first move compiles a graph that takes it as an input (dynamo's automatic dynamic),
    # which later moves reuse
    for beta in (0.005, 0.002, 0.001):
        alg.entropy_coef.val = beta
        alg.minibatch_loss_fn(mb, torch.tensor(0.2))
    assert torch._dynamo.utils.counters["stats"]["unique_graphs"] == 2


@needs_cxx
def test_a2c_batch_loss_compiled_gives_eagers_numbers():
    # GAE here; n-step returns compile in test_compiled_loss_trains_in_the_loop
    alg = make_agent(cartpole_spec(a2c(lam=0.95, compile=True), A2C_NET, max_frame=100)).algorithm
    t, n = 8, 4  # a rollout of 8 vector steps of 4 envs, with terminations and truncations
    batch = {"states": torch.randn(t, n, 4), "next_states": torch.randn(t, n, 4), "actions": torch.randint(2, (t, n)),
             "rewards": torch.randn(t, n), "terminateds": torch.rand(t, n) < 0.2, "truncateds": torch.rand(t, n) < 0.2}
    torch._dynamo.utils.counters.clear()
    # V(s') of the truncated and last steps is an input: a forward over a data-dependent count of rows
    args = (batch, alg.calc_boot_v(batch))
    sides = eager_and_compiled(alg.calc_batch_loss, alg.batch_loss_fn, args, [alg.net, alg.critic_net])
    assert_one_graph_with_eagers_numbers(sides)
    batch["truncateds"] = torch.rand(t, n) < 0.5  # another rollout's episode ends: the same graph
    alg.batch_loss_fn(batch, alg.calc_boot_v(batch))
    assert torch._dynamo.utils.counters["stats"]["unique_graphs"] == 1


@needs_cxx
@pytest.mark.parametrize("name, memory", [
    ("DQN", {"name": "Replay", "batch_size": 32, "max_size": 100}),
    ("DoubleDQN", {"name": "PrioritizedReplay", "alpha": 0.6, "epsilon": 1e-4, "batch_size": 32, "max_size": 100}),
])
def test_dqn_q_loss_compiled_gives_eagers_numbers(name, memory):
    d = dqn_spec(name, memory=memory, net={"hid_layers": [16], "hid_layers_activation": "relu"}, compile=True)
    alg = make_agent(d).algorithm
    n = 32
    batch = {"states": torch.randn(n, 4), "actions": torch.randint(2, (n,)), "rewards": torch.randn(n),
             "next_states": torch.randn(n, 4), "terminateds": torch.rand(n) < 0.2, "truncateds": torch.zeros(n) > 1}
    if name == "DoubleDQN":
        batch["weights"] = torch.rand(n)  # PER's importance-sampling weights
    torch._dynamo.utils.counters.clear()
    assert_one_graph_with_eagers_numbers(eager_and_compiled(alg.calc_q_loss, alg.q_loss_fn, (batch,), [alg.net]))


@needs_cxx
@pytest.mark.parametrize("name", ["SoftActorCritic", "DoubleDQN", "ActorCritic"])
def test_compiled_loss_trains_in_the_loop(name):
    # SAC's critics' step (beside its eager actor step), DQN's with PER's priority updates and
    # A2C's on rollouts, a few hundred gradient steps through the loop, as a run makes them
    net = {"type": "MLPNet", "hid_layers": [16], "optim_spec": {"name": "Adam", "lr": 1e-3}}
    if name == "ActorCritic":
        d = cartpole_spec(a2c(num_step_returns=5, compile=True), net, max_frame=2400)
    elif name == "SoftActorCritic":
        d = cartpole_spec({"name": name, "action_pdtype": "Categorical", "training_start_step": 100,
                           "training_iter": 1, "compile": True}, net, {"name": "Replay", "batch_size": 32,
                                                                          "max_size": 1000}, max_frame=600)
    else:
        d = dqn_spec(name, memory={"name": "PrioritizedReplay", "batch_size": 32, "max_size": 1000}, max_frame=600,
                     num_envs=4, net=net, compile=True, training_start_step=100)
    agent = make_agent(d)
    torch._dynamo.utils.counters.clear()
    train_agent(agent)
    alg = agent.algorithm
    assert alg.clock.opt_step > 100 and torch.isfinite(alg.loss)
    assert dict(torch._dynamo.utils.counters["graph_break"]) == {}
    if name == "DoubleDQN":
        # beside the unfilled 0 and new transitions' max priority: priorities from TD errors
        assert len(set(agent.memory.tree.leaves().tolist())) > 2


@needs_cxx
def test_ppo_with_compile_learns_cartpole():
    # test_ppo_learns_cartpole's settings, β 0.01: seeds 0-3 gave 413, 500, 500, 500 (2026-12-24)
    assert learn(cartpole_spec({**PPO, "compile": True}, PPO_NET, max_frame=25000), seed=0) >= 150


@pytest.mark.parametrize("spec", [
    cartpole_spec({"name": "SoftActorCritic", "compile": True}, {"type": "MLPNet", "hid_layers": [8]},
                  {"name": "Replay", "batch_size": 8, "max_size": 100}),
    cartpole_spec({**PPO, "compile": True}, PPO_NET),
    cartpole_spec(a2c(compile=True), A2C_NET),
    dqn_spec("DoubleDQN", compile=True),
])
def test_compile_without_a_cpp_compiler_is_a_spec_error(monkeypatch, spec):
    monkeypatch.setattr(shutil, "which", lambda _: None)
    with pytest.raises(SpecError, match=r"agent\.algorithm\.compile.*C\+\+ compiler"):
        load_spec_dict(spec)


def test_compile_is_a_key_only_of_the_algorithms_that_compile():
    with pytest.raises(SpecError, match=r"agent\.algorithm\.compile"):
        load_spec_dict(cartpole_spec({"name": "Reinforce", "compile": True}, PPO_NET))
