"""Algorithms, by the class name a spec's `algorithm.name` gives."""

from slm_lab.agent.algorithm.base import Algorithm, AlgorithmSpec
from slm_lab.agent.algorithm.random import Random
from slm_lab.agent.algorithm.reinforce import Reinforce

ALGORITHMS: dict[str, type[Algorithm]] = {cls.__name__: cls for cls in (Random, Reinforce)}
# the original lab's algorithms that later issues bring
PLANNED_ALGORITHMS = {"SARSA", "VanillaDQN", "DQN", "DoubleDQN", "ActorCritic", "PPO", "SIL",
                      "PPOSIL", "SoftActorCritic", "CrossQ", "DQNBase", "HydraDQN"}

__all__ = ["ALGORITHMS", "PLANNED_ALGORITHMS", "Algorithm", "AlgorithmSpec"]
