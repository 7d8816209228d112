import pytest
import torch

from slm_lab.agent.algorithm.sil import sil_losses
from slm_lab.spec.validate import load_spec_dict
from test.agent.algorithm.learning import cartpole_spec, learn


def test_sil_losses_by_hand():
    log_probs = torch.tensor([-1.0, -2.0, -0.5])
    v = torch.tensor([1.0, 5.0, 0.0])
    rets = torch.tensor([3.0, 4.0, 1.0])
    # max(R − V, 0) = [2, 0, 1]: policy −mean(log π · A) = −(−2 + 0 − 0.5)/3 = 0.833333
    # value ½ mean(A²) = ½ (4 + 0 + 1)/3 = 0.833333
    policy_loss, val_loss = sil_losses(log_probs, v, rets)
    assert policy_loss.item() == pytest.approx(2.5 / 3)
    assert val_loss.item() == pytest.approx(2.5 / 3)


NET = {"type": "MLPNet", "shared": False, "hid_layers": [64, 64], "hid_layers_activation": "tanh",
       "clip_grad_val": 0.5, "actor_optim_spec": {"name": "Adam", "lr": 1e-3},
       "critic_optim_spec": {"name": "Adam", "lr": 1e-3}}
SIL_MEMORY = {"name": "OnPolicyBatchReplay", "sil_replay_name": "Replay", "batch_size": 64,
              "max_size": 10000, "use_cer": True}


def test_ppo_sil_learns_cartpole():
    algorithm = {"name": "PPOSIL", "gamma": 0.98, "lam": 0.8, "time_horizon": 32, "minibatch_size": 64,
                 "training_epoch": 10, "val_loss_coef": 0.5, "sil_policy_loss_coef": 1.0,
                 "sil_val_loss_coef": 0.01, "training_iter": 2, "training_batch_iter": 1,
                 "clip_eps_spec": {"name": "no_decay", "start_val": 0.2}}
    assert learn(cartpole_spec(algorithm, NET, SIL_MEMORY, max_frame=25000), seed=1) >= 150


def test_sil_on_episodic_memory_learns():
    algorithm = {"name": "SIL", "gamma": 0.99, "lam": 0.95, "training_frequency": 1,
                 "val_loss_coef": 0.5, "sil_val_loss_coef": 0.01, "training_iter": 2}
    memory = {**SIL_MEMORY, "name": "OnPolicyReplay"}
    assert learn(cartpole_spec(algorithm, {**NET, "shared": True}, memory, max_frame=15000, num_envs=1),
                 seed=0) >= 50


def test_sil_keys_are_legacy_only_where_the_algorithm_lacks_them():
    """The book's lunar "ppo_sil" specs name PPO with SIL's keys: the original's PPO never read
    them, so they are dropped there; SIL reads them."""
    keys = {"sil_policy_loss_coef": 0.5, "sil_val_loss_coef": 0.1, "training_batch_iter": 3}
    sil = load_spec_dict(cartpole_spec({"name": "SIL", **keys}, NET, SIL_MEMORY))
    assert (sil.agent.algorithm.sil_policy_loss_coef, sil.agent.algorithm.training_batch_iter) == (0.5, 3)
    ppo = load_spec_dict(cartpole_spec({"name": "PPO", **keys}, NET))
    assert not any(hasattr(ppo.agent.algorithm, k) for k in keys)
