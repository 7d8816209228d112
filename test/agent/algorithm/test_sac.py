import copy
import math
from multiprocessing.reduction import ForkingPickler

import numpy as np
import pytest
import torch
from torch import distributions as D

from slm_lab.agent.algorithm.sac import calc_alpha_loss, calc_q_targets, symlog_loss, tanh_log_prob
from test.agent.algorithm import test_crossq
from test.agent.algorithm.learning import cartpole_spec, learn, make_agent, train_agent
from test.agent.algorithm.test_compile import assert_one_graph_with_eagers_numbers, eager_and_compiled, needs_cxx


def test_q_target_bootstraps_unless_terminated():
    # y = r + γ (1 − term) V(s'): γ 0.9 → [1 + 0.9·3, 2 (terminated), 0 + 0.9·5 (truncated bootstraps)]
    y = calc_q_targets(torch.tensor([1.0, 2.0, 0.0]), torch.tensor([False, True, False]),
                       torch.tensor([3.0, 5.0, 5.0]), 0.9)
    assert torch.allclose(y, torch.tensor([3.7, 2.0, 4.5]))


def test_alpha_loss_by_hand():
    log_alpha = torch.tensor([math.log(2.0)], requires_grad=True)
    log_probs = torch.tensor([-1.0, -3.0])
    # α 2, H̄ −1: log π + H̄ = [−2, −4]; J = −mean(2·[−2, −4]) = 6; dJ/dlog α = J = 6 > 0, so a
    # policy whose entropy (2) is above the target lowers α
    loss = calc_alpha_loss(log_alpha, log_probs, -1.0)
    loss.backward()
    assert loss.item() == pytest.approx(6.0)
    assert log_alpha.grad.item() == pytest.approx(6.0)


def test_tanh_log_prob_correction_by_hand():
    pd = D.Independent(D.Normal(torch.zeros(1, 1), torch.ones(1, 1)), 1)
    # u 0: log N(0) = −½ ln 2π = −0.918939; log(1 − tanh² 0) = 0 → −0.918939
    assert tanh_log_prob(pd, torch.zeros(1, 1)).item() == pytest.approx(-0.918939, abs=1e-5)
    # u 1: log N(1) = −1.418939; 1 − tanh² 1 = 1 − 0.761594² = 0.419974, ln = −0.867562
    #   → −1.418939 + 0.867562 = −0.551377
    assert tanh_log_prob(pd, torch.ones(1, 1)).item() == pytest.approx(-0.551377, abs=1e-5)
    # stays finite where 1 − tanh² u underflows to 0 in float32
    assert torch.isfinite(tanh_log_prob(pd, torch.full((1, 1), 30.0))).all()


SAC_NET = {"type": "MLPNet", "hid_layers": [64, 64], "optim_spec": {"name": "Adam", "lr": 1e-3},
           "update_type": "polyak", "polyak_coef": 0.01}
SAC_MEMORY = {"name": "Replay", "batch_size": 64, "max_size": 50000}


def test_sac_discrete_v_next_is_exact_expectation():
    agent = make_agent(cartpole_spec({"name": "SoftActorCritic", "action_pdtype": "Categorical"},
                                     SAC_NET, SAC_MEMORY, max_frame=100))
    alg = agent.algorithm
    s = torch.randn(3, 4)
    pd = alg.action_pd(s)
    q = torch.min(alg.target_q1_net(s), alg.target_q2_net(s))
    expected = (pd.probs * (q - alg.alpha * pd.probs.log())).sum(-1)  # Σ_a π (min Q̄ − α log π)
    assert torch.allclose(alg.calc_v_next(s), expected, atol=1e-6)


def test_a_resume_keeps_the_policy_delay_phase():
    spec = cartpole_spec({"name": "SoftActorCritic", "action_pdtype": "Categorical", "policy_delay": 3},
                         SAC_NET, SAC_MEMORY, max_frame=100)
    trained, fresh = make_agent(spec).algorithm, make_agent(spec).algorithm
    trained.train_iter_count = 7  # next critic step is the 8th: the actor steps on the 9th
    fresh.load_state_dict(trained.state_dict())
    assert fresh.train_iter_count == 7


def test_sac_continuous_acts_inside_the_box():
    agent = make_agent(cartpole_spec({"name": "SoftActorCritic", "training_start_step": 0}, SAC_NET,
                                     SAC_MEMORY, max_frame=100, env="Pendulum-v1"))
    action = agent.act(torch.randn(4, 3).numpy() * 100)
    assert action.shape == (4, 1) and (abs(action) <= 2.0).all()


def test_sac_learns_discrete_cartpole():
    algorithm = {"name": "SoftActorCritic", "action_pdtype": "Categorical", "gamma": 0.99,
                 "training_start_step": 500, "training_iter": 1}
    assert learn(cartpole_spec(algorithm, SAC_NET, SAC_MEMORY, max_frame=8000), seed=0) >= 100


def test_symlog_loss_by_hand():
    mse = torch.nn.MSELoss()
    q, y = torch.tensor([math.e - 1, 0.0]), torch.tensor([0.0, 1 - math.e])
    # plain: ((e − 1)² + (e − 1)²) / 2 = 2.952492; symlog: symlog q = [1, 0], symlog y = [0, −1] → 1
    assert symlog_loss(mse, q, y, symlog=False).item() == pytest.approx((math.e - 1) ** 2, rel=1e-6)
    assert symlog_loss(mse, q, y, symlog=True).item() == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("bounds, start, after", [({}, -9.0, -5.0), ({}, 4.0, 2.0), ({}, 1.0, 1.0),
                                                   ({"log_alpha_min": None, "log_alpha_max": None}, -9.0, -9.0),
                                                   ({"log_alpha_min": -3.0, "log_alpha_max": 0.5}, 4.0, 0.5)])
def test_log_alpha_is_clamped_after_each_step(bounds, start, after):
    # the original v5's defaults: log α in [-5, 2] after each α step (α from 0.0067 to 7.4); a zero
    # loss leaves log α where it was, so only the clamp moves it
    agent = make_agent(cartpole_spec({"name": "SoftActorCritic", "action_pdtype": "Categorical", **bounds},
                                     SAC_NET, SAC_MEMORY, max_frame=100))
    alg = agent.algorithm
    alg.log_alpha.data.fill_(start)
    alg.step_alpha(alg.log_alpha.sum() * 0.0)
    assert alg.log_alpha.item() == after and alg.alpha.item() == pytest.approx(math.exp(after))


@pytest.mark.parametrize("alpha_lr, lr", [(None, 1e-3), (3e-5, 3e-5)])
def test_alpha_lr_sets_the_alpha_optimiser_lr(alpha_lr, lr):
    algorithm = {"name": "SoftActorCritic", "action_pdtype": "Categorical", "alpha_lr": alpha_lr}
    alg = make_agent(cartpole_spec(algorithm, SAC_NET, SAC_MEMORY, max_frame=100)).algorithm
    assert alg.alpha_optim.param_groups[0]["lr"] == lr
    assert alg.optims["net"].optim.param_groups[0]["lr"] == 1e-3  # the actor keeps its own


def test_spectral_norm_on_each_critics_penultimate_linear():
    algorithm = {"name": "SoftActorCritic", "action_pdtype": "Categorical", "spectral_norm": True,
                 "training_start_step": 64}
    alg = make_agent(cartpole_spec(algorithm, SAC_NET, SAC_MEMORY, max_frame=100)).algorithm
    for net in (alg.q1_net, alg.q2_net, alg.target_q1_net, alg.target_q2_net):
        linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
        # 4 → 64 → 64 → 2 actions: only the 64 → 64 layer is normalised
        assert [hasattr(m, "weight_orig") for m in linears] == [False, True, False]
        ForkingPickler.dumps(net)  # Hogwild's spawned workers get the fresh nets pickled
    assert not any(hasattr(m, "weight_orig") for m in alg.net.modules())  # the actor is left alone
    layer = [m for m in alg.q1_net.modules() if isinstance(m, torch.nn.Linear)][1]
    for _ in range(50):  # each training forward is one power iteration towards the top singular value
        alg.q1_net(torch.randn(8, 4))
    assert torch.linalg.matrix_norm(layer.weight.detach(), ord=2).item() == pytest.approx(1.0, abs=1e-3)


def test_sac_with_symlog_and_spectral_norm_trains():
    algorithm = {"name": "SoftActorCritic", "action_pdtype": "Categorical", "spectral_norm": True,
                 "symlog": True, "alpha_lr": 1e-4, "training_start_step": 64, "training_iter": 1}
    agent = make_agent(cartpole_spec(algorithm, SAC_NET, SAC_MEMORY, max_frame=400))
    train_agent(agent)
    assert agent.algorithm.clock.opt_step > 0 and torch.isfinite(agent.algorithm.loss)


@needs_cxx
@pytest.mark.parametrize("name, env", [("SoftActorCritic", "Pendulum-v1"), ("CrossQ", "CartPole-v1")])
def test_compile_builds_the_critic_loss_as_one_graph_with_eagers_numbers(name, env):
    # inductor's own RNG draws other numbers than eager's: fallback_random makes the sampled
    # next actions the same, so compiled and eager losses and gradients must agree to rounding
    d = cartpole_spec({"name": name, "compile": True}, SAC_NET, SAC_MEMORY, max_frame=100, env=env)
    if name == "CrossQ":
        d["agent"]["critic_net"] = test_crossq.CRITIC
    alg = make_agent(d).algorithm
    n, dim = 32, int(np.prod(alg.env.state_dim))
    batch = {"states": torch.randn(n, dim), "next_states": torch.randn(n, dim), "rewards": torch.randn(n),
             "terminateds": torch.rand(n) < 0.1,
             "actions": torch.randint(2, (n,)).float() if alg.is_discrete else torch.rand(n, 1) * 4 - 2}
    state = copy.deepcopy((alg.q1_net.state_dict(), alg.q2_net.state_dict()))  # batch renorm's statistics

    def from_the_same_start(fn):
        def run(batch):
            alg.q1_net.load_state_dict(state[0]), alg.q2_net.load_state_dict(state[1])
            torch.manual_seed(1)
            with torch._inductor.config.patch(fallback_random=True):
                return fn(batch)
        return run

    torch._dynamo.utils.counters.clear()
    sides = eager_and_compiled(from_the_same_start(alg.calc_q_losses), from_the_same_start(alg.q_losses_fn),
                               (batch,), [alg.q1_net, alg.q2_net])
    assert_one_graph_with_eagers_numbers(sides)
