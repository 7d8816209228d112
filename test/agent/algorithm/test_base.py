"""Algorithm base: the nets/optims (NetOptim) registry, metrics, state_dict round trip, save and load."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from slm_lab.agent.algorithm.base import NAN, Algorithm, AlgorithmSpec
from slm_lab.agent.algorithm.policy_util import Schedule
from slm_lab.agent.memory import OnPolicyBatchReplay
from slm_lab.agent.net import MLPNet, net_util
from slm_lab.agent.net.optim_step import NetOptim
from slm_lab.env.clock import Clock
from slm_lab.spec.base import ScheduleSpec

SCHEDULE = ScheduleSpec(name="linear_decay", start_val=1.0, end_val=0.0, start_step=0, end_step=10)


class FakeAlgorithm(Algorithm):
    """The least an algorithm defines, plus one decay schedule."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.explore_var = Schedule(SCHEDULE)

    def act(self, state: np.ndarray) -> np.ndarray:
        return np.zeros(len(state), np.int64)

    def train(self) -> torch.Tensor:
        return NAN


def make_algorithm(seed: int = 0, nets: tuple[str, ...] = ("net",), **net) -> FakeAlgorithm:
    torch.manual_seed(seed)
    spec = SimpleNamespace(agent=SimpleNamespace(algorithm=AlgorithmSpec(name="FakeAlgorithm")))
    env = SimpleNamespace(clock=Clock(100), num_envs=1)
    memory = OnPolicyBatchReplay(OnPolicyBatchReplay.Spec(name="OnPolicyBatchReplay"), env)
    algorithm = FakeAlgorithm(spec, memory=memory, env=env)
    for name in nets:
        algorithm.add_net(name, net_spec(**net), 3, 2)
    return algorithm


def net_spec(**kw) -> MLPNet.Spec:
    return MLPNet.Spec.model_validate({"type": "MLPNet", "hid_layers": [4],
                                       "optim_spec": {"name": "SGD", "lr": 0.1, "momentum": 0.9}, **kw})


def train_once(algorithm: Algorithm) -> None:
    """One gradient step of every net, and a schedule update: optimiser, scheduler and schedule all move."""
    for name, net in algorithm.nets.items():
        algorithm.optims[name].step(net(torch.ones(5, 3)).pow(2).sum())
    algorithm.explore_var.update(5)


def same_weights(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))


def test_algorithm_is_abstract():
    spec = SimpleNamespace(agent=SimpleNamespace(algorithm=AlgorithmSpec(name="X")))
    env = SimpleNamespace(clock=Clock(10))
    with pytest.raises(TypeError, match="abstract"):
        Algorithm(spec, None, env)

    class NoTrain(Algorithm):
        def act(self, state):
            return state

    with pytest.raises(TypeError, match="train"):
        NoTrain(spec, None, env)


def test_new_algorithm_has_empty_registries_and_nan_metrics():
    algorithm = make_algorithm(nets=())
    assert algorithm.nets == algorithm.optims == {}
    assert algorithm.algorithm_spec.name == "FakeAlgorithm" and algorithm.clock is algorithm.env.clock
    metrics = algorithm.metrics()
    assert set(metrics) == {"loss", "grad_norm", "lr"} and all(np.isnan(v) for v in metrics.values())


def test_add_net_registers_the_net_and_its_optimiser_step_under_its_name():
    algorithm = make_algorithm(lr_scheduler_spec={"name": "StepLR", "step_size": 1, "gamma": 0.5}, clip_grad_val=2.0)
    net, step = algorithm.nets["net"], algorithm.optims["net"]
    assert isinstance(net, MLPNet) and net(torch.zeros(1, 3)).shape == (1, 2)
    assert isinstance(step, NetOptim) and step.net is net and step.clock is algorithm.clock
    assert step.clip_grad_val == 2.0 and step.global_net is None
    optim = step.optim
    assert isinstance(optim, torch.optim.SGD) and optim.defaults["lr"] == 0.1
    assert [id(p) for g in optim.param_groups for p in g["params"]] == [id(p) for p in net.parameters()]
    assert isinstance(step.lr_scheduler, torch.optim.lr_scheduler.StepLR) and step.lr_scheduler.optimizer is optim


def test_add_net_without_lr_scheduler_spec_gets_a_no_op_scheduler():
    sched = make_algorithm().optims["net"].lr_scheduler
    assert isinstance(sched, net_util.NoOpLRScheduler) and sched.get_last_lr() == [0.1]


def test_metrics_reports_loss_grad_norm_and_the_current_lr():
    algorithm = make_algorithm(lr_scheduler_spec={"name": "StepLR", "step_size": 1, "gamma": 0.5})
    algorithm.loss, algorithm.grad_norm = torch.tensor(0.25), 2.0
    assert algorithm.metrics() == {"loss": 0.25, "grad_norm": 2.0, "lr": 0.1}
    train_once(algorithm)
    assert algorithm.metrics()["lr"] == pytest.approx(0.05)
    assert all(isinstance(v, float) for v in algorithm.metrics().values())


def test_state_dict_round_trip_restores_nets_optims_lr_schedulers_and_schedules():
    kw = {"nets": ("net", "critic_net"), "lr_scheduler_spec": {"name": "StepLR", "step_size": 1, "gamma": 0.5}}
    trained, fresh = make_algorithm(0, **kw), make_algorithm(1, **kw)
    train_once(trained)
    state = trained.state_dict()
    assert set(state) == {"nets", "optims", "lr_schedulers", "schedules"}
    assert set(state["nets"]) == {"net", "critic_net"} and state["schedules"] == {"explore_var": {"val": 0.5}}
    fresh.load_state_dict(state)
    for name in ("net", "critic_net"):
        assert same_weights(fresh.nets[name], trained.nets[name])
        got, want = fresh.optims[name].optim.state_dict()["state"], trained.optims[name].optim.state_dict()["state"]
        assert len(got) == 4 and all(torch.equal(got[i]["momentum_buffer"], want[i]["momentum_buffer"]) for i in want)
        assert fresh.optims[name].optim.param_groups[0]["lr"] == pytest.approx(0.05)
        assert fresh.optims[name].lr_scheduler.last_epoch == 1
    assert fresh.explore_var.val == 0.5


def test_hogwild_worker_load_keeps_its_nets_and_restores_the_rest():
    step_lr = {"name": "StepLR", "step_size": 1, "gamma": 0.5}
    trained, worker = make_algorithm(0, lr_scheduler_spec=step_lr), make_algorithm(1, lr_scheduler_spec=step_lr)
    train_once(trained)
    before = {k: v.clone() for k, v in worker.nets["net"].state_dict().items()}
    assert not same_weights(worker.nets["net"], trained.nets["net"])
    worker.global_nets = SimpleNamespace()  # a worker: the trial restored the global nets
    worker.load_state_dict(trained.state_dict())
    assert all(torch.equal(v, worker.nets["net"].state_dict()[k]) for k, v in before.items())
    assert not worker.optims["net"].optim.state  # the optimiser state was not loaded either
    assert worker.optims["net"].lr_scheduler.last_epoch == 1 and worker.explore_var.val == 0.5


def test_save_writes_model_and_optim_files_per_net_and_load_restores_them(tmp_path):
    trained, fresh = make_algorithm(0, nets=("net", "critic_net")), make_algorithm(1, nets=("net", "critic_net"))
    train_once(trained)
    prepath = str(tmp_path / "s_t0_s0")
    trained.save(prepath)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "s_t0_s0_critic_net_model.pt", "s_t0_s0_critic_net_optim.pt", "s_t0_s0_net_model.pt", "s_t0_s0_net_optim.pt"]
    assert not same_weights(fresh.nets["net"], trained.nets["net"])
    fresh.load(prepath)
    for name in ("net", "critic_net"):
        assert same_weights(fresh.nets[name], trained.nets[name])
        assert len(fresh.optims[name].optim.state) == 4


def test_algorithm_spec_defaults_and_required_name():
    spec = AlgorithmSpec(name="X")
    assert (spec.gamma, spec.training_frequency) == (0.99, 1)
    assert (spec.action_pdtype, spec.action_policy) == ("default", "default")
    assert spec.explore_var_spec is None
    with pytest.raises(ValueError, match="name"):
        AlgorithmSpec()


def test_every_algorithm_has_one_parent():
    """Shallow inheritance: each class reads top to bottom; shared pieces are helpers."""
    from slm_lab.agent.algorithm import ALGORITHMS

    assert {name: len(cls.__bases__) for name, cls in ALGORITHMS.items()} == dict.fromkeys(ALGORITHMS, 1)
    assert ALGORITHMS["ActorCritic"].__bases__ == (Algorithm,)
