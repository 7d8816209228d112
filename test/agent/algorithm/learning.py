"""Learning tests train with the lab's loop (slm_lab/experiment/loop.py), without checkpoints or files."""

from __future__ import annotations

import numpy as np

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment.loop import Loop
from slm_lab.lib import util
from slm_lab.spec.validate import load_spec_dict


def make_agent(spec_dict: dict, seed: int = 0) -> Agent:
    util.set_random_seed(seed)
    util.init_torch(1)
    spec = load_spec_dict(spec_dict)
    return Agent(spec, make_env(spec.env, seed))


def learn(spec_dict: dict, seed: int = 0) -> float:
    """Train to max_frame; return the mean return of the last 10 finished episodes."""
    return train_agent(make_agent(spec_dict, seed))


def train_agent(agent: Agent) -> float:
    """`learn` for an agent made already (a test that inspects it afterwards)."""
    env = agent.algorithm.env
    Loop(agent, env).run()
    return float(np.mean(env.recent_returns()[-10:]))


def cartpole_spec(algorithm: dict, net: dict, memory: dict | None = None, max_frame: int = 20000,
                  num_envs: int = 4, env: str = "CartPole-v1") -> dict:
    return {"name": "test", "agent": {"name": algorithm["name"], "algorithm": algorithm,
                                      "memory": memory or {"name": "OnPolicyBatchReplay"}, "net": net},
            "env": {"name": env, "num_envs": num_envs, "max_frame": max_frame},
            "meta": {"eval_frequency": max_frame, "max_session": 1}}
