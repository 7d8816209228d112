import multiprocessing as mp
import pickle

import pandas as pd
import pytest
import torch

from slm_lab.agent.hogwild import GlobalNets, share_optim_state
from slm_lab.agent.net import net_util
from slm_lab.agent.net.mlp import MLPNet
from slm_lab.agent.net.optim_step import NetOptim
from slm_lab.env.clock import Clock
from slm_lab.experiment.control import Trial
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import load_spec_dict

from test.agent.algorithm.learning import cartpole_spec, make_agent

STEPS = 20


def make_net(seed=0):
    torch.manual_seed(seed)
    return MLPNet(MLPNet.Spec(type="MLPNet", hid_layers=[8]), 3, 2)


class _Algorithm:
    """What GlobalNets.from_algorithm reads from an algorithm: its nets and their optimiser steps."""

    def __init__(self, optim="SGD", **kwargs):
        self.nets = {"net": make_net()}
        torch_optim = net_util.get_optim(self.nets["net"], {"name": optim, "lr": 0.05, **kwargs})
        self.optims = {"net": NetOptim(self.nets["net"], torch_optim, net_util.NoOpLRScheduler(torch_optim),
                                       Clock(max_frame=1))}


def _worker(global_nets: GlobalNets, head: int, seed: int, steps: int = STEPS) -> None:
    """One Hogwild worker: `steps` gradient steps on a loss that only head `head` of the output feeds."""
    torch.manual_seed(seed)
    net, optim, global_net = global_nets.attach("net", make_net(seed))
    step = NetOptim(net, optim, net_util.NoOpLRScheduler(optim), Clock(max_frame=1), global_net=global_net)
    for _ in range(steps):
        step.step(net(torch.randn(16, 3))[:, head].pow(2).mean())


@pytest.mark.parametrize("mode", ["shared", "synced"])
def test_two_hogwild_workers_update_one_shared_net(mode):
    global_nets = GlobalNets.from_algorithm(_Algorithm(optim="Adam"), mode)
    head = global_nets.nets["net"].heads[0]
    before = head.weight.detach().clone()
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_worker, args=(global_nets, h, 10 + h)) for h in (0, 1)]
    for proc in procs:
        proc.start()
    for proc in procs:
        proc.join(timeout=120)
    assert [proc.exitcode for proc in procs] == [0, 0]  # both finished: no deadlock, no crash
    assert not ctx.active_children()
    moved = (head.weight.detach() - before).abs().sum(dim=1)
    assert (moved > 1e-3).all()  # row 0 moved only through worker 0's steps, row 1 through worker 1's
    steps = global_nets.optims["net"].state[head.weight]["step"]
    assert 2 * STEPS * 0.5 <= float(steps) <= 2 * STEPS  # one shared count (races may lose a few ticks)


def test_shared_optimiser_state_starts_fresh_and_lives_in_shared_memory():
    algorithm = _Algorithm(optim="Adam", weight_decay=0.1)
    net, optim = algorithm.nets["net"], algorithm.optims["net"].optim
    reference = make_net()
    ref_optim = torch.optim.Adam(reference.parameters(), lr=0.05, weight_decay=0.1)
    weights = [p.detach().clone() for p in net.parameters()]
    share_optim_state(optim)
    assert all(torch.equal(w, p) for w, p in zip(weights, net.parameters()))
    for p in net.parameters():
        state = optim.state[p]
        assert float(state["step"]) == 0 and not state["exp_avg"].any() and not state["exp_avg_sq"].any()
        assert state["exp_avg"].is_shared() and state["step"].is_shared()
    assert optim.param_groups[0]["weight_decay"] == 0.1
    x = torch.randn(5, 3)
    for n, o in ((net, optim), (reference, ref_optim)):  # the first real step is Adam's first step
        o.zero_grad()
        n(x).pow(2).mean().backward()
        o.step()
    assert all(torch.allclose(a, b) for a, b in zip(net.parameters(), reference.parameters()))


def test_an_optimiser_whose_fresh_state_is_not_zero_cannot_be_shared():
    with pytest.raises(LabError, match="NAdam cannot be shared"):
        share_optim_state(_Algorithm(optim="NAdam").optims["net"].optim)


def test_lookahead_travels_to_a_worker_with_its_inner_optimiser_and_slow_weights():
    algorithm = _Algorithm(optim="Lookahead", optimizer="RAdam", k=2)
    global_nets = GlobalNets.from_algorithm(algorithm, "shared")
    copy = pickle.loads(pickle.dumps(global_nets))
    optim = copy.optims["net"]
    assert global_nets.optims["net"].slow[0].is_shared()
    assert optim.steps == 0 and len(optim.slow) == len(list(copy.nets["net"].parameters()))
    assert optim.inner.param_groups is optim.param_groups
    assert optim.param_groups[0]["params"][0] is next(copy.nets["net"].parameters())


def test_lookahead_workers_count_their_own_steps_as_the_original_lab():
    global_nets = GlobalNets.from_algorithm(_Algorithm(optim="Lookahead", optimizer="SGD", k=2), "shared")
    slow = global_nets.optims["net"].slow
    before = [w.clone() for w in slow]
    ctx = mp.get_context("spawn")
    for h in (0, 1):  # one step each, one after the other: two global steps, but neither worker's k-th
        proc = ctx.Process(target=_worker, args=(global_nets, h, 10 + h, 1))
        proc.start()
        proc.join(timeout=120)
        assert proc.exitcode == 0
    assert all(torch.equal(a, b) for a, b in zip(before, slow))  # a shared count would have synced
    assert not all(torch.equal(a, p) for a, p in zip(before, global_nets.nets["net"].parameters()))


def test_synced_worker_starts_from_the_global_weights_and_keeps_its_own_parameters():
    global_nets = GlobalNets.from_algorithm(_Algorithm(), "synced")
    local, optim, global_net = global_nets.attach("net", make_net(seed=3))
    assert global_net is global_nets.nets["net"]
    assert all(torch.equal(a, b) for a, b in zip(local.parameters(), global_nets.nets["net"].parameters()))
    assert all(a is not b for a, b in zip(local.parameters(), global_nets.nets["net"].parameters()))
    assert optim is global_nets.optims["net"]
    shared = GlobalNets.from_algorithm(_Algorithm(), "shared")
    net, optim, global_net = shared.attach("net", make_net(seed=3))
    assert net is shared.nets["net"] and optim is shared.optims["net"] and global_net is None  # nothing to sync


def _algorithm_worker(spec_dict, global_nets):
    """A worker agent built on global nets, as a Hogwild session builds it."""
    from slm_lab.agent.agent import Agent
    from slm_lab.env import make_env

    spec = load_spec_dict(spec_dict)
    return Agent(spec, make_env(spec.env, 1), global_nets)


@pytest.mark.parametrize("mode", ["shared", "synced"])
@pytest.mark.parametrize("algorithm, memory, net", [
    ({"name": "SoftActorCritic", "action_pdtype": "Categorical", "training_start_step": 0},
     {"name": "Replay", "batch_size": 8, "max_size": 100},
     {"type": "MLPNet", "hid_layers": [8], "update_type": "polyak", "polyak_coef": 0.01}),
    ({"name": "DQN", "action_policy": "boltzmann", "training_start_step": 0,
      "explore_var_spec": {"name": "linear_decay", "start_val": 5.0, "end_val": 0.5, "start_step": 0, "end_step": 100}},
     {"name": "Replay", "batch_size": 8, "max_size": 100}, {"type": "MLPNet", "hid_layers": [8]}),
])
def test_a_worker_algorithm_trains_the_global_nets_and_its_targets_start_from_them(mode, algorithm, memory, net):
    spec_dict = cartpole_spec(algorithm, {**net, "optim_spec": {"name": "Adam", "lr": 0.01}}, memory,
                              max_frame=200, num_envs=2)
    global_nets = GlobalNets.from_algorithm(make_agent(spec_dict, seed=0).algorithm, mode)
    before = {k: [p.detach().clone() for p in n.parameters()] for k, n in global_nets.nets.items()}
    worker = _algorithm_worker(spec_dict, global_nets)
    alg = worker.algorithm
    for name, target in [("net", "target_net"), ("q1_net", "target_q1_net"), ("q2_net", "target_q2_net")]:
        if hasattr(alg, target):  # a target net is a copy of the global net, not of a local init
            assert all(torch.equal(a, b) for a, b in zip(getattr(alg, target).parameters(), before[name]))
    env = alg.env
    state = env.reset()
    for _ in range(20):
        action = worker.act(state)
        next_state, reward, terminated, truncated, info = env.step(action)
        worker.update(state, action, reward, info["final_obs"], terminated, truncated)
        state = next_state
    for name, net in global_nets.nets.items():
        assert any(not torch.equal(a, b) for a, b in zip(net.parameters(), before[name])), name
        assert (alg.nets[name] is net) == (mode == "shared")


AC_NET = {"type": "MLPNet", "hid_layers": [64, 64], "hid_layers_activation": "tanh", "init_fn": "orthogonal_",
          "clip_grad_val": 0.5, "use_same_optim": True, "optim_spec": {"name": "Adam", "lr": 0.001}}


def _hogwild_cartpole_spec(mode: str, algorithm: dict, max_frame: int, net: dict = AC_NET,
                           memory: dict | None = None) -> dict:
    """Two workers of one global agent on CartPole-v1, 2 envs each (the lab's A3C/DPPO nets by default)."""
    spec = cartpole_spec(algorithm, net, memory, max_frame=max_frame, num_envs=2)
    spec["meta"] = {"distributed": mode, "eval_frequency": 1000, "max_session": 2, "random_seed": 0}
    return spec


def _global_agent_returns(tmp_path, spec_dict: dict) -> pd.Series:
    """Train the trial; the global agent's return at each checkpoint."""
    name = spec_dict["name"]
    run_dir = RunDir.create(name, tmp_path)
    Trial(load_spec_dict(spec_dict), run_dir).run()
    return pd.read_csv(run_dir.path("info", f"{name}_t0_global_df_eval.csv"))["total_reward"]


def _global_agent_return(tmp_path, spec_dict: dict) -> float:
    """The global agent's mean return over its last 5 checkpoints."""
    return float(_global_agent_returns(tmp_path, spec_dict).iloc[-5:].mean())


def test_a3c_learns_cartpole(tmp_path):
    """A3C (Mnih et al. 2016): ActorCritic with 10-step returns on two Hogwild workers, each
    with its own copy of the global net ("synced", the paper's form); DPPO's and async SAC's
    tests learn through shared nets.

    Hogwild races, so no two runs are alike: the threshold sits far below what the global
    agent reached in 16 runs (278-500; random play gets 22).
    """
    algorithm = {"name": "ActorCritic", "gamma": 0.99, "num_step_returns": 10, "val_loss_coef": 0.5,
                 "normalize_advantages": False,
                 "entropy_coef_spec": {"name": "no_decay", "start_val": 0.01}}
    assert _global_agent_return(tmp_path, _hogwild_cartpole_spec("synced", algorithm, 80000)) >= 100


def test_dppo_learns_cartpole(tmp_path):
    """DPPO (Heess et al. 2017): PPO's clipped objective on two Hogwild workers.

    Judged on the best 3 checkpoints in a row: PPO at a constant lr with no entropy bonus can
    collapse after it has learned (Dohare et al. 2023), as one CI run did (each worker at 500
    for 3-4 of its 1k-frame logs, then near 117 to the end). The 22 runs recorded in full all
    held 500 over their last 6 or more checkpoints; 43 of 45 earlier ones ended at 400-500.
    Annealing lr and ε to 0 instead (the lab's dppo_cartpole spec) traded that for slow
    starts: 1 of 30 runs never passed 170.
    """
    algorithm = {"name": "PPO", "gamma": 0.98, "lam": 0.8, "val_loss_coef": 0.5, "time_horizon": 32,
                 "minibatch_size": 64, "training_epoch": 10, "entropy_coef_spec": None,
                 "clip_eps_spec": {"name": "no_decay", "start_val": 0.2}}
    returns = _global_agent_returns(tmp_path, _hogwild_cartpole_spec("shared", algorithm, 30000))
    assert returns.rolling(3).mean().max() >= 300


def test_async_sac_learns_cartpole(tmp_path):
    """Async SAC: SoftActorCritic's nets trained by two Hogwild workers (12 runs: 201.7-272.9)."""
    from test.agent.algorithm.test_sac import SAC_MEMORY, SAC_NET

    algorithm = {"name": "SoftActorCritic", "action_pdtype": "Categorical", "gamma": 0.99,
                 "training_start_step": 500, "training_iter": 1}
    spec = _hogwild_cartpole_spec("shared", algorithm, 16000, SAC_NET, SAC_MEMORY)
    assert _global_agent_return(tmp_path, spec) >= 100
