"""SLM Lab's DQN against Stable-Baselines3's DQN on CartPole-v1, same hyperparameters.

The hyperparameters are rl-zoo3's tuned set for DQN on CartPole-v1 (hyperparams/dqn.yml). Both
run on one CPU thread, seeds interleaved so that a busy machine slows both alike; each trained
agent is then evaluated greedily for 10 episodes.

The floor line adds two costs measured in isolation on the same thread: the env alone (the lab's
vector env of the spec stepped with random actions) and plain-PyTorch DQN on random batches of
the same shapes: a greedy forward for each step that does not explore (SB3 skips the net on random
actions), and per gradient step the target net's max, the Huber loss, backward, the norm clip and
Adam, plus the target copies. Stable-Baselines3 is an optional extra:

    pip install -e '.[benchmark]'
    python benchmarks/dqn_vs_sb3.py [--seeds 3] [--first-seed 0] [--steps 50000]
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np
import torch
from bench_util import main_with_floor, mlp, optim_step, timed_session
from cartpole_eval import evaluate, learn_sb3
from torch.nn import functional as F

ZOO = {"learning_rate": 2.3e-3, "batch_size": 64, "buffer_size": 100_000, "learning_starts": 1000,
       "gamma": 0.99, "target_update_interval": 10, "train_freq": 256, "gradient_steps": 128,
       "exploration_fraction": 0.16, "exploration_final_eps": 0.04, "net_arch": [256, 256]}


def lab_spec(steps: int) -> dict:
    """ZOO in the lab's keys: SB3's max_grad_norm 10 and Huber loss are its DQN defaults."""
    return {
        "name": "dqn_zoo_cartpole",
        "agent": {"name": "DQN",
                  "algorithm": {"name": "DQN", "action_pdtype": "Argmax", "action_policy": "epsilon_greedy",
                                "explore_var_spec": {"name": "linear_decay", "start_val": 1.0,
                                                     "end_val": ZOO["exploration_final_eps"], "start_step": 0,
                                                     "end_step": int(ZOO["exploration_fraction"] * steps)},
                                "gamma": ZOO["gamma"], "training_frequency": ZOO["train_freq"],
                                "training_iter": ZOO["gradient_steps"], "training_batch_iter": 1,
                                "training_start_step": ZOO["learning_starts"]},
                  "memory": {"name": "Replay", "batch_size": ZOO["batch_size"], "max_size": ZOO["buffer_size"]},
                  "net": {"type": "MLPNet", "hid_layers": ZOO["net_arch"], "hid_layers_activation": "relu",
                          "clip_grad_val": 10.0, "loss_spec": {"name": "SmoothL1Loss"},
                          "optim_spec": {"name": "Adam", "lr": ZOO["learning_rate"]},
                          "update_type": "replace", "update_frequency": ZOO["target_update_interval"]}},
        "env": {"name": "CartPole-v1", "num_envs": 1, "max_frame": steps},
        "meta": {"eval_frequency": steps, "log_frequency": steps, "max_session": 1},
    }


def run_lab(seed: int, steps: int) -> tuple[float, float]:
    wall, session = timed_session(lab_spec(steps), seed)
    net = session.agent.algorithm.net

    @torch.no_grad()
    def act(obs):
        return int(net(torch.as_tensor(obs, dtype=torch.float32)).argmax())

    return wall, evaluate(act, seed)


def run_sb3(seed: int, steps: int) -> tuple[float, float]:
    from stable_baselines3 import DQN

    kwargs = {k: v for k, v in ZOO.items() if k != "net_arch"}
    model = DQN("MlpPolicy", gym.make("CartPole-v1"), policy_kwargs={"net_arch": ZOO["net_arch"]},
                seed=seed, device="cpu", verbose=0, **kwargs)
    return learn_sb3(model, steps, seed)


def greedy_steps(steps: int) -> int:
    """Expected steps that act through the net: after learning_starts, 1 − ε of them, ε decaying
    linearly from 1 to its final value over exploration_fraction of the run (SB3's schedule)."""
    t = np.arange(ZOO["learning_starts"], steps)
    eps = np.maximum(1 - t / (ZOO["exploration_fraction"] * steps) * (1 - ZOO["exploration_final_eps"]),
                     ZOO["exploration_final_eps"])
    return int((1 - eps).sum())


def nets_alone(steps: int) -> float:
    """Seconds for the acting forwards and the gradient steps of `steps` env steps on random
    batches: DQN's arithmetic on these nets with nothing around it."""
    q, target = mlp(4, ZOO["net_arch"], 2), mlp(4, ZOO["net_arch"], 2)
    params, target_params = list(q.parameters()), list(target.parameters())
    optim = torch.optim.Adam(params, ZOO["learning_rate"], fused=True)  # torch's fastest Adam on CPU
    b = ZOO["batch_size"]
    s, s2, a, r = torch.randn(b, 4), torch.randn(b, 4), torch.randint(2, (b, 1)), torch.ones(b)
    not_done = torch.ones(b)
    obs = torch.randn(greedy_steps(steps), 1, 4)
    updates = (steps - ZOO["learning_starts"]) // ZOO["train_freq"] * ZOO["gradient_steps"]
    start = time.perf_counter()
    with torch.inference_mode():
        for o in obs:
            q(o).argmax()
    for _ in range(updates):
        with torch.no_grad():
            y = r + ZOO["gamma"] * not_done * target(s2).max(-1).values
        optim_step(optim, params, F.smooth_l1_loss(q(s).gather(1, a).squeeze(1), y), max_norm=10.0)
    with torch.no_grad():
        for _ in range(steps // ZOO["target_update_interval"]):
            torch._foreach_copy_(target_params, params)
    return time.perf_counter() - start


def main() -> None:
    main_with_floor("dqn", __doc__.splitlines()[0], 50_000, "env steps (rl-zoo3: 5e4)", run_lab, run_sb3,
                    lambda steps: lab_spec(steps)["env"], nets_alone)


if __name__ == "__main__":
    main()
