"""Algorithms, by the class name a spec's `algorithm.name` gives."""

from slm_lab.agent.algorithm.actor_critic import ActorCritic
from slm_lab.agent.algorithm.base import Algorithm, AlgorithmSpec
from slm_lab.agent.algorithm.crossq import CrossQ
from slm_lab.agent.algorithm.dqn import DQN, DoubleDQN, VanillaDQN
from slm_lab.agent.algorithm.ppo import PPO
from slm_lab.agent.algorithm.random import Random
from slm_lab.agent.algorithm.reinforce import Reinforce
from slm_lab.agent.algorithm.sac import SoftActorCritic
from slm_lab.agent.algorithm.sarsa import SARSA
from slm_lab.agent.algorithm.sil import SIL, PPOSIL

ALGORITHMS: dict[str, type[Algorithm]] = {cls.__name__: cls for cls in (Random, Reinforce, ActorCritic, PPO, SoftActorCritic,
                                                                  SIL, PPOSIL, CrossQ)}
ALGORITHMS.update({cls.__name__: cls for cls in (SARSA, VanillaDQN, DQN, DoubleDQN)})
# the original lab's algorithms that later issues bring
PLANNED_ALGORITHMS = {"DQNBase", "HydraDQN"}

__all__ = ["ALGORITHMS", "PLANNED_ALGORITHMS", "Algorithm", "AlgorithmSpec"]
