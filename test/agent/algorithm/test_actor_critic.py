import numpy as np
import pytest
import torch

from slm_lab.agent.algorithm.actor_critic import PercentileScale, RunningStd
from test.agent.algorithm.learning import cartpole_spec, learn, make_agent

A2C_NET = {"type": "MLPNet", "shared": False, "hid_layers": [64, 64], "hid_layers_activation": "tanh",
           "init_fn": "orthogonal_", "clip_grad_val": 0.5,
           "actor_optim_spec": {"name": "Adam", "lr": 1e-3}, "critic_optim_spec": {"name": "Adam", "lr": 3e-3}}


def a2c(**algorithm) -> dict:
    return {"name": "ActorCritic", "gamma": 0.5, "val_loss_coef": 0.5, **algorithm}


def fake_batch() -> dict[str, torch.Tensor]:
    """One env, 3 steps: V(s) is the state's first feature (set below); step 0 is truncated
    (its final obs has V 10), step 1 terminates (its terminal obs has V 99), step 2 is cut."""
    states = torch.tensor([[1.0], [2.0], [3.0]]).repeat(1, 4).unsqueeze(1)
    next_states = torch.tensor([[10.0], [99.0], [4.0]]).repeat(1, 4).unsqueeze(1)
    return {"states": states, "next_states": next_states, "rewards": torch.ones(3, 1),
            "terminateds": torch.tensor([[False], [True], [False]]),
            "truncateds": torch.tensor([[True], [False], [False]])}


@pytest.mark.parametrize("algorithm, advs, v_targets", [
    # n-step, γ 0.5: R2 = 1 + 0.5·4 = 3; R1 = 1 (terminated); R0 = 1 + 0.5·10 = 6 (truncated)
    (a2c(num_step_returns=3), [6 - 1, 1 - 2, 3 - 3], [6, 1, 3]),
    # GAE λ 0.5: δ = [1 + 5 − 1, 1 − 2, 1 + 2 − 3] = [5, −1, 0]; each step ends its sum
    # except step 2, the last: A = δ; V^tar = A + V = [6, 1, 3]
    (a2c(lam=0.5), [5, -1, 0], [6, 1, 3]),
])
def test_targets_bootstrap_through_truncation_not_termination(algorithm, advs, v_targets):
    agent = make_agent(cartpole_spec(algorithm, A2C_NET, max_frame=100))
    alg = agent.algorithm
    alg.calc_v = lambda s: s[..., 0]
    batch = fake_batch()
    adv, tar = alg.calc_advs_v_targets(batch, batch["states"][..., 0], alg.calc_boot_v(batch))
    assert torch.allclose(adv.squeeze(1), torch.tensor(advs, dtype=torch.float32))
    assert torch.allclose(tar.squeeze(1), torch.tensor(v_targets, dtype=torch.float32))


def test_next_values_reuse_the_next_rows_values_and_forward_only_the_rest():
    spec = cartpole_spec(a2c(lam=0.9, training_frequency=60), A2C_NET, max_frame=1000, num_envs=4)
    spec["env"]["max_t"] = 15  # truncations inside the batch, beside terminations
    agent = make_agent(spec)
    env, alg = agent.algorithm.env, agent.algorithm
    state = env.reset()
    while not agent.algorithm.schedule.due(agent.memory):
        action = agent.act(state)
        next_state, reward, terminated, truncated, info = env.step(action)
        agent.memory.update(state, action, reward, info["final_obs"], terminated, truncated)
        state = next_state
    batch = agent.memory.sample()
    assert batch["truncateds"].any() and batch["terminateds"].any()
    next_v = alg.calc_next_v(batch, alg.calc_v(batch["states"]), alg.calc_boot_v(batch))
    every = alg.calc_v(batch["next_states"])
    live = ~batch["terminateds"]  # at a termination V(s') is masked out
    assert torch.allclose(next_v[live], every[live], atol=1e-6)


def test_nstep_sets_the_rollout_length():
    agent = make_agent(cartpole_spec(a2c(num_step_returns=5, training_frequency=32), A2C_NET, max_frame=100))
    assert agent.algorithm.schedule.every == 5


@pytest.mark.parametrize("shared, use_same_optim, lrs", [
    (False, False, {"net": 1e-3, "critic_net": 3e-3}),
    (False, True, {"net": 1e-3, "critic_net": 1e-3}),
    (True, False, {"net": 1e-3}),
])
def test_actor_critic_nets_and_optimisers(shared, use_same_optim, lrs):
    net = {**A2C_NET, "shared": shared, "use_same_optim": use_same_optim}
    alg = make_agent(cartpole_spec(a2c(lam=0.9), net, max_frame=100)).algorithm
    assert {k: o.optim.param_groups[0]["lr"] for k, o in alg.optims.items()} == lrs
    pdparam, v = alg.forward(torch.zeros(3, 4))
    assert pdparam.shape == (3, 2) and v.shape == (3,)


def test_separate_nets_step_as_if_each_had_its_own_backward():
    spec = cartpole_spec(a2c(lam=0.9), A2C_NET, max_frame=100)
    one, ref = make_agent(spec).algorithm, make_agent(spec).algorithm  # same seed: same weights
    states, actions = torch.randn(8, 4), torch.randint(0, 2, (8,))

    def losses(alg):
        pdparam, v = alg.forward(states)
        pd = torch.distributions.Categorical(logits=pdparam)
        return -(pd.log_prob(actions) * torch.randn(8, generator=torch.Generator().manual_seed(0))).mean(), \
            (v ** 2).mean()

    one.step_nets(*losses(one))
    policy_loss, val_loss = losses(ref)
    ref.optims["net"].step(policy_loss)
    ref.optims["critic_net"].step(val_loss)
    for a, b in zip([*one.net.parameters(), *one.critic_net.parameters()],
                    [*ref.net.parameters(), *ref.critic_net.parameters()]):
        assert torch.equal(a, b)
    assert one.clock.opt_step == ref.clock.opt_step == 2
    fresh = make_agent(spec).algorithm
    for net in ("net", "critic_net"):
        assert not torch.equal(next(getattr(fresh, net).parameters()), next(getattr(one, net).parameters()))


def test_running_std_matches_numpy():
    rs, x = RunningStd(), np.random.default_rng(0).normal(3.0, 5.0, 1000).astype(np.float32)
    for chunk in np.split(x, 10):
        rs.update(torch.from_numpy(chunk))
    assert rs.mean == pytest.approx(x.mean(), rel=1e-4)
    assert np.sqrt(rs.m2 / rs.count) == pytest.approx(x.std(), rel=1e-4)
    assert rs.normalize(torch.tensor([x.std()])).item() == pytest.approx(1.0, rel=1e-4)


def test_a2c_gae_learns_cartpole():
    algorithm = a2c(gamma=0.99, lam=0.95, training_frequency=32,
                    entropy_coef_spec={"name": "no_decay", "start_val": 0.01})
    assert learn(cartpole_spec(algorithm, A2C_NET, max_frame=40000), seed=0) >= 150


def test_a2c_nstep_episodic_memory_runs():
    algorithm = a2c(gamma=0.99, training_frequency=1)
    ret = learn(cartpole_spec(algorithm, {**A2C_NET, "shared": True}, {"name": "OnPolicyReplay"},
                              max_frame=3000, num_envs=2))
    assert np.isfinite(ret)


def test_percentile_scale_by_hand():
    scale = PercentileScale()
    advs = 100.0 * torch.arange(11.0)  # 0, 100, ..., 1000: P5 = 50, P95 = 950 (linear interpolation)
    # EMAs from 0, decay 0.99: P5 0.5, P95 9.5 → divided by max(1, 9) = 9
    assert torch.allclose(scale(advs), advs / 9.0)
    # again: P5 0.99·0.5 + 0.5 = 0.995, P95 0.99·9.5 + 9.5 = 18.905 → 17.91
    assert torch.allclose(scale(advs), advs / 17.91)
    # advantages whose percentile spread is below 1 are left as they are (not centred either)
    small = torch.tensor([-0.2, 0.1, 0.3])
    assert torch.equal(PercentileScale()(small), small)


def test_normalizer_statistics_survive_state_dict():
    spec = cartpole_spec(a2c(lam=0.9, normalize_advantages="percentile", normalize_v_targets=True), A2C_NET,
                         max_frame=100)
    trained, fresh = make_agent(spec).algorithm, make_agent(spec).algorithm
    trained.adv_scale(100.0 * torch.arange(11.0))
    trained.v_norm.update(torch.tensor([1.0, 5.0, 9.0]))
    fresh.load_state_dict(trained.state_dict())
    assert (fresh.adv_scale.p5, fresh.adv_scale.p95) == pytest.approx((0.5, 9.5))
    assert (fresh.v_norm.count, fresh.v_norm.mean, fresh.v_norm.m2) == (3, 5.0, 32.0)


def test_a2c_percentile_advantages_scale_the_batch():
    alg = make_agent(cartpole_spec(a2c(lam=0.9, normalize_advantages="percentile"), A2C_NET,
                                   max_frame=100)).algorithm
    advs = 100.0 * torch.arange(11.0)
    assert torch.allclose(alg.normalize_advs(advs), advs / 9.0)
