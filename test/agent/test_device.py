"""The GPU path (net.gpu true or auto) on a machine without one: the algorithms train with their
nets on a second device, torch's lazy-tensor TorchScript backend, which computes on the CPU but,
like CUDA, refuses a CPU tensor in an op on its tensors. So a state, a batch or a constant left
on the CPU fails here as it would on a GPU."""

from __future__ import annotations

import math

import pytest
import torch

from slm_lab.agent.agent import Agent
from slm_lab.agent.net import net_util
from test.agent.algorithm.learning import cartpole_spec, make_agent, train_agent

lazy = pytest.importorskip("torch._lazy")
_ts_backend = pytest.importorskip("torch._lazy.ts_backend")

# the lazy backend has no fused or foreach Adam kernels (CUDA has both): the plain step here
OPTIM = {"name": "Adam", "lr": 1e-3, "foreach": False}
NET = {"type": "MLPNet", "hid_layers": [16], "gpu": True, "optim_spec": OPTIM}
REPLAY = {"name": "Replay", "batch_size": 16, "max_size": 1000}


def dqn():
    algorithm = {"name": "DoubleDQN", "action_pdtype": "Argmax", "action_policy": "epsilon_greedy",
                 "training_start_step": 16, "training_iter": 1,
                 "explore_var_spec": {"name": "linear_decay", "start_val": 1.0, "end_val": 0.1, "end_step": 40}}
    memory = {**REPLAY, "name": "PrioritizedReplay", "alpha": 0.6, "epsilon": 1e-4}
    return cartpole_spec(algorithm, {**NET, "update_type": "replace", "update_frequency": 16}, memory, 24)


def reinforce():
    return cartpole_spec({"name": "Reinforce", "action_pdtype": "Categorical", "training_frequency": 1},
                         NET, {"name": "OnPolicyReplay"}, 40, num_envs=1)


def sac_pendulum():
    algorithm = {"name": "SoftActorCritic", "action_pdtype": "Normal", "training_start_step": 16, "training_iter": 1}
    return cartpole_spec(algorithm, {**NET, "update_type": "polyak", "polyak_coef": 0.005}, REPLAY, 28,
                         env="Pendulum-v1")


@pytest.fixture
def second_device(monkeypatch):
    if not getattr(_ts_backend, "_lab_ready", False):  # the backend registers once per process
        _ts_backend.init()
        _ts_backend._lab_ready = True
    device = torch.device("lazy")
    monkeypatch.setattr(net_util, "get_device", lambda gpu: device if gpu else torch.device("cpu"))
    update = Agent.update

    def update_and_run(self, *args):  # a lazy device runs its recorded ops at a step mark
        loss = update(self, *args)
        lazy.mark_step()
        return loss

    monkeypatch.setattr(Agent, "update", update_and_run)
    return device


# A2C's and PPO's updates and CrossQ's joint forward are not here: this backend lowers some of
# their ops wrongly (a scatter of mismatched dtypes; a view that detaches to the CPU), which no
# device does. They move states and batches by the same calls as these (Algorithm.as_input,
# Algorithm.to_device); a GPU machine runs them.
@pytest.mark.parametrize("make_spec", [dqn, reinforce, sac_pendulum])
def test_an_algorithm_trains_with_its_nets_on_another_device(second_device, make_spec):
    agent = make_agent(make_spec())
    alg = agent.algorithm
    assert alg.device == second_device and all(n.device == second_device for n in alg.nets.values())
    before = alg.clock.opt_step
    train_agent(agent)
    assert alg.clock.opt_step > before  # it trained, not only acted
    assert math.isfinite(float(alg.loss))
    assert all(p.device.type == "lazy" for n in alg.nets.values() for p in n.parameters())
