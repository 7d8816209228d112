import copy

import torch

from test.agent.algorithm.learning import cartpole_spec, learn, make_agent, train_agent

ARC = {"modules": {"body": {"Sequential": [{"LazyLinear": {"out_features": 64}},
                                             {"LazyBatchRenorm1d": {"momentum": 0.01, "warmup_steps": 100000}},
                                             {"ReLU": None}]}},
       "graph": {"input": "x", "modules": {"body": ["x"]}, "output": "body"}}
NET = {"type": "MLPNet", "hid_layers": [64, 64], "optim_spec": {"name": "Adam", "lr": 1e-3}}
CRITIC = {"type": "TorchArcNet", "arc": ARC, "optim_spec": {"name": "Adam", "lr": 1e-3}}
MEMORY = {"name": "Replay", "batch_size": 64, "max_size": 50000}


def spec(**kw) -> dict:
    algorithm = {"name": "CrossQ", "action_pdtype": "Categorical", "training_start_step": 500,
                 "training_iter": 2, "policy_delay": 3, "log_alpha_max": 2.0}
    d = cartpole_spec(algorithm, NET, MEMORY, **kw)
    d["agent"]["critic_net"] = CRITIC
    return d


def test_crossq_has_no_target_nets_and_one_joint_forward():
    alg = make_agent(spec(max_frame=100)).algorithm
    assert alg.targets.pairs == [] and set(alg.nets) == {"net", "q1_net", "q2_net"}
    s, s2 = torch.randn(8, 4), torch.randn(8, 4)
    before = copy.deepcopy(alg.q1_net)  # a training forward moves the running statistics
    q, q_next = alg.joint_q(alg.q1_net, s, None, s2, None)
    assert q.shape == (8, 2) and q_next.shape == (8, 2)
    # the halves share the batch statistics: the same as one forward of the concatenation
    assert torch.allclose(torch.cat([q, q_next]), before.train()(torch.cat([s, s2])))


def test_crossq_learns_discrete_cartpole():
    assert learn(spec(max_frame=8000), seed=0) >= 50  # random play scores about 22


def test_crossq_symlog_and_spectral_norm_train():
    d = spec(max_frame=700)
    d["agent"]["algorithm"].update(symlog=True, spectral_norm=True, alpha_lr=3e-5)
    d["agent"]["critic_net"] = {"type": "MLPNet", "hid_layers": [64, 64], "optim_spec": {"name": "Adam", "lr": 1e-3}}
    agent = make_agent(d)
    train_agent(agent)
    alg = agent.algorithm
    assert [hasattr(m, "weight_orig") for m in alg.q1_net.modules() if isinstance(m, torch.nn.Linear)] == \
        [False, True, False]
    assert alg.alpha_optim.param_groups[0]["lr"] == 3e-5
    assert alg.clock.opt_step > 0 and torch.isfinite(alg.loss)
