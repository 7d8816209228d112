import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch import distributions as D

from slm_lab.agent.algorithm import policy_util
from slm_lab.lib.error import LabError
from slm_lab.spec.base import ScheduleSpec

DISCRETE = spaces.Discrete(3)
BOX = spaces.Box(low=-2.0, high=2.0, shape=(2,), dtype=np.float32)


@pytest.mark.parametrize("pdtype, space, cls", [
    ("default", DISCRETE, policy_util.Categorical),
    ("Categorical", DISCRETE, policy_util.Categorical),
    ("Argmax", DISCRETE, policy_util.Argmax),
    ("GumbelSoftmax", DISCRETE, policy_util.GumbelSoftmax),
    ("default", BOX, D.Normal),
    ("Normal", BOX, D.Normal),
    ("Beta", BOX, policy_util.BoxBeta),
    ("MultivariateNormal", BOX, D.MultivariateNormal),
])
def test_get_action_pd_cls(pdtype, space, cls):
    assert policy_util.get_action_pd_cls(pdtype, space) is cls


@pytest.mark.parametrize("pdtype, space", [("Normal", DISCRETE), ("Argmax", BOX), ("Foo", BOX)])
def test_wrong_pdtype_names_pdtype_and_space(pdtype, space):
    with pytest.raises(LabError, match=f"'{pdtype}'.*{type(space).__name__}"):
        policy_util.get_action_pd_cls(pdtype, space)


def test_unsupported_space():
    with pytest.raises(LabError, match="MultiDiscrete"):
        policy_util.get_pdparam_dim("default", spaces.MultiDiscrete([2, 3]))


def test_get_pdparam_dim():
    assert policy_util.get_pdparam_dim("default", DISCRETE) == 3
    assert policy_util.get_pdparam_dim("Normal", BOX) == [2, 2]
    assert policy_util.get_pdparam_dim("Beta", BOX) == [2, 2]


def test_init_action_pd_discrete():
    logits = torch.tensor([[0.0, 1.0, 2.0], [3.0, 0.0, 0.0]])
    pd = policy_util.init_action_pd("Categorical", DISCRETE, logits)
    assert torch.allclose(pd.probs, torch.softmax(logits, dim=-1))
    argmax_pd = policy_util.init_action_pd("Argmax", DISCRETE, logits)
    assert torch.equal(argmax_pd.sample(), torch.tensor([2, 0]))
    assert argmax_pd.sample((4,)).shape == (4, 2)


def test_categorical_matches_torch():
    logits = torch.tensor([[0.0, 1.0, 2.0], [3.0, 0.0, 0.0], [1e4, 0.0, -1e4]])
    ours, torchs = policy_util.Categorical(logits), D.Categorical(logits=logits)
    actions = torch.tensor([2, 0, 1])
    for name in ("logits", "probs"):
        assert torch.allclose(getattr(ours, name), getattr(torchs, name))
    assert torch.allclose(ours.log_prob(actions), torchs.log_prob(actions))
    assert torch.allclose(ours.entropy(), torchs.entropy())
    assert ours.batch_shape == torchs.batch_shape and ours.sample((5,)).shape == (5, 3)


def test_categorical_gumbel_max_samples_follow_the_probs():
    torch.manual_seed(0)
    probs = torch.tensor([0.1, 0.2, 0.7])
    draws = policy_util.Categorical(probs.log().expand(4, 3)).sample((50_000,))
    freq = torch.bincount(draws.flatten(), minlength=3).float() / draws.numel()
    # 200k draws: the standard error of each frequency is under 0.0011
    assert torch.allclose(freq, probs, atol=0.005)


def test_entropy_bonus_by_hand():
    logits = torch.tensor([[0.0, 0.0], [0.0, float(np.log(3.0))]], requires_grad=True)
    pd = policy_util.init_action_pd("Categorical", spaces.Discrete(2), logits)
    # H(1/2, 1/2) = log 2 = 0.693147; H(1/4, 3/4) = -(0.25 log 0.25 + 0.75 log 0.75) = 0.562335
    mean_h = (0.693147 + 0.562335) / 2
    bonus = policy_util.entropy_bonus(pd, 0.1)
    assert bonus.item() == pytest.approx(0.1 * mean_h, abs=1e-6) and bonus.requires_grad
    assert policy_util.entropy_bonus(pd, 0.0) == 0.0  # no bonus: nothing for the backward pass


def test_entropy_bonus_keeps_the_batch_policy_for_the_logged_entropy():
    coef = policy_util.Schedule(ScheduleSpec(name="linear_decay", start_val=0.1, end_val=0.0, start_step=0, end_step=10))
    bonus = policy_util.EntropyBonus(coef)
    assert np.isnan(bonus.metrics()["entropy"]) and bonus.metrics()["entropy_coef"] == 0.1  # before training
    logits = torch.tensor([[0.0, 0.0], [0.0, float(np.log(3.0))]], requires_grad=True)
    pd = policy_util.init_action_pd("Categorical", spaces.Discrete(2), logits)
    mean_h = (0.693147 + 0.562335) / 2  # as above
    assert bonus(pd).item() == pytest.approx(0.1 * mean_h, abs=1e-6) and bonus.pd is pd
    coef.update(5)  # β follows its schedule: 0.05 at step 5 of 10
    assert bonus(pd).item() == pytest.approx(0.05 * mean_h, abs=1e-6)
    assert bonus.metrics() == {"entropy": pytest.approx(mean_h, abs=1e-6), "entropy_coef": 0.05}
    assert not bonus.entropy.requires_grad


def test_init_action_pd_normal_sums_log_prob_over_action_dims():
    loc = torch.tensor([[0.0, 1.0], [0.5, -0.5]])
    log_std = torch.tensor([[0.0, float(np.log(2.0))], [0.0, 0.0]])
    pd = policy_util.init_action_pd("default", BOX, [loc, log_std])
    action = torch.tensor([[0.0, 1.0], [0.5, -0.5]])
    # at the mean, log N = -log(std) - 0.5 log(2 pi); env 0: -(0 + log 2) - log(2 pi)
    expected = torch.tensor([-np.log(2.0) - np.log(2 * np.pi), -np.log(2 * np.pi)],
                            dtype=torch.float32)
    assert pd.log_prob(action).shape == (2,)
    assert torch.allclose(pd.log_prob(action), expected)
    assert torch.allclose(pd.stddev, torch.tensor([[1.0, 2.0], [1.0, 1.0]]))


def test_init_action_pd_scale_is_clamped():
    loc = torch.zeros(1, 2)
    pd = policy_util.init_action_pd("Normal", BOX, [loc, torch.tensor([[-100.0, 100.0]])])
    assert torch.allclose(pd.stddev, torch.tensor([[np.exp(-5.0), np.exp(2.0)]], dtype=torch.float32))


def test_init_action_pd_beta_and_mvn():
    raw = torch.zeros(4, 2)
    beta = policy_util.init_action_pd("Beta", BOX, [raw, raw])
    sample = beta.sample()
    assert sample.shape == (4, 2) and ((sample >= -2) & (sample <= 2)).all()
    mvn = policy_util.init_action_pd("MultivariateNormal", BOX, [raw, raw])
    assert mvn.log_prob(sample).shape == (4,)


def test_beta_lives_on_the_box_by_hand():
    # raw = softplus⁻¹(1): concentrations 1 + 1 = 2 in both dims, x ~ Beta(2, 2), a = −2 + 4x
    raw = torch.full((1, 2), float(np.log(np.e - 1)))
    pd = policy_util.init_action_pd("Beta", BOX, [raw, raw])
    # density of Beta(2, 2) at x = ½ is 6 · ½ · ½ = 1.5; a = 0 ↔ x = ½, Jacobian 4 per dim:
    # log p(a) = 2 (ln 1.5 − ln 4) = −1.961658
    assert pd.log_prob(torch.zeros(1, 2)).item() == pytest.approx(2 * (np.log(1.5) - np.log(4)), abs=1e-5)
    # H(Beta(2, 2)) = ln B(2, 2) − 2ψ(2) + 2ψ(4) = −1.791759 − 0.845569 + 2.512236 = −0.125093;
    # H(a) = 2 (−0.125093 + ln 4) = 2.522403
    assert pd.entropy().item() == pytest.approx(2 * (-0.125093 + np.log(4)), abs=1e-5)
    draws = pd.sample((20000,))
    assert draws.min() >= -2 and draws.max() <= 2 and abs(draws.mean().item()) < 0.03  # symmetric
    assert pd.log_prob(draws[:5]).shape == (5, 1)


def test_beta_needs_a_bounded_box():
    unbounded = spaces.Box(low=-np.inf, high=np.inf, shape=(2,), dtype=np.float32)
    with pytest.raises(LabError, match="Beta' needs a bounded Box"):
        policy_util.init_action_pd("Beta", unbounded, [torch.zeros(1, 2), torch.zeros(1, 2)])


def test_default_policy_shapes():
    action = policy_util.sample_action("default", "default", DISCRETE, torch.zeros(5, 3), 0.0)
    assert action.shape == (5,) and action.dtype == torch.int64
    action = policy_util.sample_action("default", "default", BOX, [torch.zeros(5, 2)] * 2, 0.0)
    assert action.shape == (5, 2)


def test_epsilon_greedy_eps_zero_is_argmax():
    q = torch.tensor([[1.0, 5.0, 2.0], [9.0, 0.0, 1.0], [0.0, 0.0, 3.0]])
    action = policy_util.sample_action("epsilon_greedy", "Argmax", DISCRETE, q, 0.0)
    assert torch.equal(action, torch.tensor([1, 0, 2]))


def test_epsilon_greedy_eps_one_is_uniform():
    torch.manual_seed(0)
    q = torch.tensor([[0.0, 10.0, 0.0]]).repeat(30000, 1)
    action = policy_util.sample_action("epsilon_greedy", "Argmax", DISCRETE, q, 1.0)
    freq = torch.bincount(action, minlength=3).float() / len(action)
    assert torch.allclose(freq, torch.full((3,), 1 / 3), atol=0.02)


def test_epsilon_greedy_mixes_per_env():
    torch.manual_seed(0)
    q = torch.tensor([[0.0, 10.0, 0.0]]).repeat(30000, 1)
    action = policy_util.sample_action("epsilon_greedy", "Argmax", DISCRETE, q, 0.3)
    # greedy 1 with prob 0.7 + 0.3 / 3 = 0.8
    assert (action == 1).float().mean() == pytest.approx(0.8, abs=0.02)


def test_boltzmann_probs_are_softmax_over_tau():
    x = torch.tensor([[1.0, 2.0, 4.0]])
    # softmax([0.5, 1, 2]) = exp([0.5, 1, 2]) / (1.6487 + 2.7183 + 7.3891)
    expected = torch.tensor([[1.6487, 2.7183, 7.3891]]) / 11.7561
    torch.manual_seed(0)
    action = policy_util.sample_action("boltzmann", "Categorical", DISCRETE, x.repeat(30000, 1), 2.0)
    freq = torch.bincount(action, minlength=3).float() / len(action)
    assert torch.allclose(freq, expected[0], atol=0.02)


def test_random_policy_shapes_and_bounds():
    torch.manual_seed(1)
    action = policy_util.sample_action("random", "default", DISCRETE, torch.zeros(6, 3), 0.0)
    assert action.shape == (6,) and ((action >= 0) & (action < 3)).all()
    action = policy_util.sample_action("random", "default", BOX, [torch.zeros(6, 2)] * 2, 0.0)
    assert action.shape == (6, 2) and ((action >= -2) & (action <= 2)).all()


def test_random_action_is_seeded_by_torch():
    torch.manual_seed(3)
    a = policy_util.random_action(BOX, 4)
    torch.manual_seed(3)
    assert torch.equal(a, policy_util.random_action(BOX, 4))


def test_discrete_only_policies_reject_box():
    with pytest.raises(LabError, match="epsilon_greedy"):
        policy_util.sample_action("epsilon_greedy", "default", BOX, [torch.zeros(1, 2)] * 2, 0.1)


def test_unknown_policy():
    with pytest.raises(LabError, match="unknown action_policy"):
        policy_util.sample_action("greedy", "default", DISCRETE, torch.zeros(1, 3), 0.1)


def test_schedule_none_is_fixed():
    schedule = policy_util.Schedule(None, default=0.01)
    assert schedule.val == 0.01 and schedule.update(10 ** 6) == 0.01


def test_schedule_linear_decay():
    spec = ScheduleSpec(name="linear_decay", start_val=1.0, end_val=0.1, start_step=0,
                        end_step=1000)
    schedule = policy_util.Schedule(spec)
    assert schedule.val == 1.0
    assert schedule.update(500) == pytest.approx(0.55)  # 1.0 - 0.9 / 1000 * 500
    assert schedule.val == pytest.approx(0.55)
    assert schedule.update(2000) == pytest.approx(0.1)


def test_schedule_rate_decay_reads_spec_kwargs():
    spec = ScheduleSpec(name="rate_decay", start_val=1.0, end_val=0.0, start_step=0,
                        end_step=100, decay_rate=0.5, frequency=10)
    # 10 steps per decay: step 20 is 2 decays, 0.5^2
    assert policy_util.Schedule(spec).update(20) == pytest.approx(0.25)


def test_schedule_state_dict_round_trip():
    spec = ScheduleSpec(name="linear_decay", start_val=1.0, end_val=0.0, end_step=10)
    schedule = policy_util.Schedule(spec)
    schedule.update(5)
    other = policy_util.Schedule(spec)
    other.load_state_dict(schedule.state_dict())
    assert other.val == pytest.approx(0.5)
