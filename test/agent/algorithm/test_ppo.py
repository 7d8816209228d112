import math

import pytest
import torch

from slm_lab.agent.algorithm.ppo import clip_loss, clipped_val_loss
from test.agent.algorithm.learning import cartpole_spec, learn, make_agent


def test_clip_loss_four_samples_by_hand():
    ratios = torch.tensor([0.5, 1.0, 1.5, 0.5])
    advs = torch.tensor([1.0, -1.0, 1.0, -2.0])
    old = torch.zeros(4)
    # eps 0.2, min(r·A, clip(r, 0.8, 1.2)·A) per sample:
    #   r 0.5, A  1: min(0.5, 0.8)   =  0.5   (below the clip range a positive A is not clipped)
    #   r 1.0, A −1: min(−1, −1)     = −1
    #   r 1.5, A  1: min(1.5, 1.2)   =  1.2   (clipped: no gain from moving further)
    #   r 0.5, A −2: min(−1.0, −1.6) = −1.6   (clipped: the pessimistic bound)
    # L = −mean = −(0.5 − 1 + 1.2 − 1.6) / 4 = 0.225
    loss = clip_loss(ratios.log(), old, advs, 0.2)
    assert loss.item() == pytest.approx(0.225, abs=1e-6)


def test_clip_loss_gradient_vanishes_where_clipped():
    log_probs = torch.tensor([math.log(1.5), math.log(1.0)], requires_grad=True)
    clip_loss(log_probs, torch.zeros(2), torch.tensor([1.0, 1.0]), 0.2).backward()
    # sample 0 is clipped (r 1.5 > 1.2 with A > 0): no gradient; sample 1: −r·A / 2 = −0.5
    assert torch.allclose(log_probs.grad, torch.tensor([0.0, -0.5]))


def test_clipped_val_loss_by_hand():
    v, old_v, target = torch.tensor([2.0, 0.0]), torch.tensor([1.0, 0.0]), torch.tensor([3.0, 0.5])
    # eps 0.2: V_clip = [1.2, 0.0]; squared errors unclipped [1, 0.25], clipped [3.24, 0.25]
    # ½ mean(max) = ½ (3.24 + 0.25) / 2 = 0.8725
    assert clipped_val_loss(v, old_v, target, 0.2).item() == pytest.approx(0.8725)


PPO_NET = {"type": "MLPNet", "shared": False, "hid_layers": [64, 64], "hid_layers_activation": "tanh",
           "clip_grad_val": 0.5, "actor_optim_spec": {"name": "Adam", "lr": 1e-3},
           "critic_optim_spec": {"name": "Adam", "lr": 1e-3}}


def test_ppo_learns_cartpole():
    algorithm = {"name": "PPO", "gamma": 0.98, "lam": 0.8, "time_horizon": 32, "minibatch_size": 64,
                 "training_epoch": 10, "val_loss_coef": 0.5,
                 "clip_eps_spec": {"name": "no_decay", "start_val": 0.2},
                 "entropy_coef_spec": {"name": "no_decay", "start_val": 0.0}}
    # seeds 0-5 gave 478, 186, 440, 486, 500, 265 (2026-12-15): 150 is well below all of them
    assert learn(cartpole_spec(algorithm, PPO_NET, max_frame=25000), seed=0) >= 150


def test_ppo_shared_net_learns():
    algorithm = {"name": "PPO", "gamma": 0.98, "lam": 0.8, "time_horizon": 32, "minibatch_size": 64,
                 "training_epoch": 10, "val_loss_coef": 0.5,
                 "clip_eps_spec": {"name": "no_decay", "start_val": 0.2}}
    net = {**PPO_NET, "shared": True}
    assert learn(cartpole_spec(algorithm, net, max_frame=25000), seed=1) >= 150


def test_ppo_needs_batch_memory():
    from slm_lab.lib.error import LabError
    algorithm = {"name": "PPO", "clip_eps_spec": {"name": "no_decay", "start_val": 0.2}}
    with pytest.raises(LabError, match="OnPolicyBatchReplay"):
        learn(cartpole_spec(algorithm, PPO_NET, memory={"name": "OnPolicyReplay"}, max_frame=100))


def collect_rollout(agent) -> None:
    """Step the env until the memory holds one rollout (training is due)."""
    env = agent.algorithm.env
    state = env.reset()
    while not agent.algorithm.schedule.due(agent.memory):
        action = agent.act(state)
        next_state, reward, term, trunc, info = env.step(action)
        agent.memory.update(state, action, reward, info["final_obs"], term, trunc)
        state = next_state


def test_ppo_logs_the_entropy_of_its_last_minibatch_at_zero_coefficient():
    """β = 0 keeps the entropy out of the loss, but the logs still get it (of the last minibatch)."""
    algorithm = {"name": "PPO", "time_horizon": 4, "minibatch_size": 8, "training_epoch": 2,
                 "clip_eps_spec": {"name": "no_decay", "start_val": 0.2},
                 "entropy_coef_spec": {"name": "no_decay", "start_val": 0.0}}
    agent = make_agent(cartpole_spec(algorithm, PPO_NET, max_frame=1000))
    assert math.isnan(agent.algorithm.metrics()["entropy"])  # nothing trained yet
    for p in agent.algorithm.net.parameters():
        torch.nn.init.zeros_(p)  # logits 0 before training: H = log 2
    collect_rollout(agent)  # 4 steps of 4 envs, two minibatches of 8 per epoch
    agent.algorithm.train()
    pd = agent.algorithm.entropy_bonus.pd
    assert pd.logits.shape[0] == 8  # the last minibatch's policy, before its optimiser step
    # three Adam steps moved the zero net away from uniform, so H < log 2, but barely
    entropy = agent.algorithm.metrics()["entropy"]
    assert entropy == pytest.approx(float(pd.entropy().mean().detach())) and 0.68 < entropy < math.log(2)


@pytest.mark.parametrize("minibatch_size, calls", [(64, 3), (4, 12)])
def test_ppo_percentile_scale_moves_with_every_minibatch(monkeypatch, minibatch_size, calls):
    """As in the original, the scale's EMAs take every minibatch of every epoch, also when one
    minibatch is the whole rollout (whose standardisation would be done once)."""
    from slm_lab.agent.algorithm.actor_critic import PercentileScale

    seen, original = [], PercentileScale.__call__

    def counted(self, advs):
        seen.append(advs.numel())
        return original(self, advs)

    monkeypatch.setattr(PercentileScale, "__call__", counted)
    algorithm = {"name": "PPO", "time_horizon": 4, "minibatch_size": minibatch_size, "training_epoch": 3,
                 "normalize_advantages": "percentile", "clip_eps_spec": {"name": "no_decay", "start_val": 0.2}}
    agent = make_agent(cartpole_spec(algorithm, PPO_NET, max_frame=1000))
    collect_rollout(agent)  # 4 steps × 4 envs: 1 minibatch of 16 or 4 of 4 per epoch
    agent.algorithm.train()
    assert len(seen) == calls and sum(seen) == 16 * 3
