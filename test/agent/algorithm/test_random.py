"""Random: one uniform action per env in the action space (Discrete and Box); train never trains."""

from types import SimpleNamespace

import numpy as np
import torch

from slm_lab.agent.algorithm import ALGORITHMS, Random
from slm_lab.agent.memory import OnPolicyBatchReplay
from slm_lab.env import make_env
from slm_lab.spec.sections import EnvSpec


def make_random(env_name: str, num_envs: int, training_frequency: int = 1) -> Random:
    env = make_env(EnvSpec(name=env_name, num_envs=num_envs, max_frame=1000), seed=0)
    algorithm_spec = Random.Spec(name="Random", training_frequency=training_frequency)
    memory = OnPolicyBatchReplay(OnPolicyBatchReplay.Spec(name="OnPolicyBatchReplay"), env)
    return Random(SimpleNamespace(agent=SimpleNamespace(algorithm=algorithm_spec)), memory, env)


def store_step(algo: Random, state: np.ndarray) -> None:
    env = algo.env
    action = algo.act(state)
    next_state, reward, terminated, truncated, info = env.step(action)
    algo.memory.update(state, action, reward, info["final_obs"], terminated, truncated)


def test_registered():
    assert ALGORITHMS["Random"] is Random


def test_discrete_actions_are_one_per_env_in_the_space_and_cover_it():
    torch.manual_seed(0)
    algo = make_random("CartPole-v1", num_envs=3)
    state = algo.env.reset()
    actions = np.stack([algo.act(state) for _ in range(50)])
    assert isinstance(actions, np.ndarray) and actions.shape == (50, 3)
    assert np.issubdtype(actions.dtype, np.integer)
    assert all(algo.env.action_space.contains(int(a)) for a in actions.ravel())
    assert set(actions.ravel().tolist()) == {0, 1}


def test_box_actions_are_one_per_env_within_the_bounds():
    torch.manual_seed(0)
    algo = make_random("Pendulum-v1", num_envs=2)
    space = algo.env.action_space  # Box(-2, 2, (1,))
    actions = np.stack([algo.act(algo.env.reset()) for _ in range(200)])
    assert actions.shape == (200, 2, 1) and actions.dtype == np.float32
    assert all(space.contains(a) for a in actions.reshape(-1, 1))
    # uniform over [-2, 2]: spread over the range, not stuck at a point
    assert actions.min() < -1.5 and actions.max() > 1.5 and abs(actions.mean()) < 0.3


def test_actions_step_the_env():
    algo = make_random("Pendulum-v1", num_envs=2)
    state = algo.env.reset()
    next_state, *_ = algo.env.step(algo.act(state))
    assert next_state.shape == state.shape and algo.env.clock.frame == 2


def test_train_returns_nan_and_discards_the_batch_when_training_is_due():
    algo = make_random("CartPole-v1", num_envs=2, training_frequency=2)
    state = algo.env.reset()
    store_step(algo, state)
    assert not algo.schedule.due(algo.memory)
    assert torch.isnan(algo.train()) and algo.memory.head == 1  # not due: nothing sampled
    store_step(algo, state)
    assert algo.schedule.due(algo.memory)
    assert torch.isnan(algo.train()) and algo.memory.head == 0  # sampled, so cleared
    assert not algo.schedule.due(algo.memory) and algo.clock.opt_step == 0


def test_random_has_no_nets_to_save(tmp_path):
    algo = make_random("CartPole-v1", num_envs=1)
    assert algo.nets == {} and algo.state_dict()["nets"] == {}
    algo.save(str(tmp_path / "x"))
    assert list(tmp_path.iterdir()) == []
    assert np.isnan(algo.metrics()["lr"])

