"""SLM Lab's PPO and A2C against Stable-Baselines3's on CartPole-v1, same hyperparameters.

The hyperparameters are rl-zoo3's tuned sets for CartPole-v1 (hyperparams/ppo.yml, a2c.yml); the
lab's side is the library's own specs, which hold those sets:
- PPO (benchmark/ppo/ppo_cartpole.json): 8 envs, n_steps 32, batch 256, 20 epochs, gae_lambda 0.8,
  gamma 0.98, lr 1e-3 and clip 0.2 both decayed linearly to 0, 1e5 steps.
- A2C (benchmark/a2c/a2c_gae_cartpole.json `a2c_nstep_cartpole`): 8 envs, ent_coef 0 and SB3's A2C
  defaults: 5-step returns (gae_lambda 1), RMSprop lr 7e-4 (alpha 0.99, eps 1e-5), vf_coef 0.5,
  max_grad_norm 0.5, no advantage normalisation, 5e5 steps.
Both run on one CPU thread, seeds interleaved so that a busy machine slows both alike. Each trained
agent is then evaluated DETERMINISTICALLY (argmax action) for 10 episodes on fresh, seeded envs.
`--plain` adds a third side, the same algorithms as a plain CleanRL-style PyTorch loop
(benchmarks/plain_torch.py): the speed this machine gives a hand-written loop over the same env.
The floor line adds two costs measured in isolation on the same thread: the env alone (the lab's
8-env vector env stepped with random actions) and the nets alone on random batches of the same
shapes (the acting forward and sample of each step; per rollout the critic on its states and
successors and every update step: forwards, loss, backward, the norm clip, the optimiser).
Stable-Baselines3 is an optional extra:

    pip install -e '.[benchmark]'
    python benchmarks/ppo_a2c_vs_sb3.py [--seeds 3] [--first-seed 0] [--steps N] [--algos ppo a2c] [--plain]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from bench_util import (add_flush_denormal_flag, add_seed_flags, before_sb3, env_alone, floor_line, optim_step,
                        pin_one_thread, seed_range, timed_session, wall_ratio_line)
from cartpole_eval import evaluate, learn_sb3
from plain_torch import MAX_GRAD_NORM, NUM_ENVS, VF_COEF, mlp, run_plain

ENV = "CartPole-v1"
# (spec file, spec name, rl-zoo3's n_timesteps)
LAB_SPECS = {"ppo": ("benchmark/ppo/ppo_cartpole.json", "ppo_cartpole", 100_000),
             "a2c": ("benchmark/a2c/a2c_gae_cartpole.json", "a2c_nstep_cartpole", 500_000)}
ROLLOUT = {"ppo": 32, "a2c": 5}  # n_steps per env
EPOCHS = {"ppo": 20, "a2c": 1}  # PPO's one minibatch of 256 is the whole rollout


def lab_spec(algo: str, steps: int):
    """The library spec with the run shortened to `steps` and its linear decays ending there."""
    from slm_lab.spec.validate import load_spec, load_spec_dict

    spec_file, spec_name, _ = LAB_SPECS[algo]
    d = load_spec(spec_file, spec_name).model_dump()
    d["env"]["max_frame"] = steps
    d["meta"].update(max_session=1, eval_frequency=steps, log_frequency=steps)
    a, net = d["agent"]["algorithm"], d["agent"]["net"]
    if a.get("clip_eps_spec") and a["clip_eps_spec"]["name"] == "linear_decay":
        a["clip_eps_spec"]["end_step"] = steps
    if net.get("lr_scheduler_spec"):
        net["lr_scheduler_spec"]["frame"] = steps
    return load_spec_dict(d)


def run_lab(algo: str, seed: int, steps: int) -> tuple[float, float]:
    wall, session = timed_session(lab_spec(algo, steps), seed)
    net = session.agent.algorithm.net  # the actor: logits of the Categorical policy

    @torch.no_grad()
    def act(obs):
        return int(net(torch.as_tensor(obs, dtype=torch.float32)).argmax())

    return wall, evaluate(act, seed)


def run_sb3(algo: str, seed: int, steps: int) -> tuple[float, float]:
    from stable_baselines3 import A2C, PPO
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env(ENV, n_envs=8, seed=seed)
    if algo == "ppo":
        model = PPO("MlpPolicy", env, n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20,
                    ent_coef=0.0, learning_rate=lambda p: 1e-3 * p, clip_range=lambda p: 0.2 * p,
                    seed=seed, device="cpu", verbose=0)
    else:
        model = A2C("MlpPolicy", env, ent_coef=0.0, seed=seed, device="cpu", verbose=0)
    return learn_sb3(model, steps, seed)


def nets_alone(algo: str, steps: int) -> float:
    """Seconds for the acting passes and the update steps of `steps` env frames on random rollouts:
    the algorithm's arithmetic on these nets ([64, 64] tanh actor and critic) with nothing around it."""
    actor, critic = mlp(2), mlp(1)
    params = [*actor.parameters(), *critic.parameters()]
    optim = (torch.optim.Adam(params, lr=1e-3, eps=1e-5, fused=True) if algo == "ppo"
             else torch.optim.RMSprop(params, lr=7e-4, alpha=0.99, eps=1e-5))
    n = ROLLOUT[algo]
    obs, advs, returns = torch.randn(n, NUM_ENVS, 4), torch.randn(n * NUM_ENVS), torch.randn(n * NUM_ENVS)
    actions, old_log_probs = torch.zeros(n, NUM_ENVS, dtype=torch.long), torch.zeros(n, NUM_ENVS)
    start = time.perf_counter()
    for _ in range(steps // (n * NUM_ENVS)):
        with torch.no_grad():  # not inference_mode: the actions are stored and reach the loss
            for t, o in enumerate(obs):
                pd = torch.distributions.Categorical(logits=actor(o))
                actions[t] = pd.sample()
                old_log_probs[t] = pd.log_prob(actions[t])
            critic(obs), critic(obs)  # V(s_t) and V(s'_t) for the advantages
        flat_obs, flat_actions, flat_old = obs.flatten(0, 1), actions.flatten(), old_log_probs.flatten()
        for _ in range(EPOCHS[algo]):
            log_probs = torch.distributions.Categorical(logits=actor(flat_obs)).log_prob(flat_actions)
            if algo == "ppo":
                ratio = (log_probs - flat_old).exp()
                policy_loss = -torch.min(ratio * advs, ratio.clamp(0.8, 1.2) * advs).mean()
            else:
                policy_loss = -(log_probs * advs).mean()
            value_loss = (critic(flat_obs).squeeze(-1) - returns).pow(2).mean()
            optim_step(optim, params, policy_loss + VF_COEF * value_loss, MAX_GRAD_NORM)
    return time.perf_counter() - start


def floor(algo: str, steps: int, seed: int) -> tuple[float, float]:
    """(env alone s, nets alone s) for `steps` frames of 8 envs."""
    env = {"name": ENV, "num_envs": NUM_ENVS, "max_frame": steps}
    return env_alone(env, steps // NUM_ENVS, seed), nets_alone(algo, steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_seed_flags(parser)
    parser.add_argument("--steps", type=int, default=None,
                        help="env steps for every algo (default: rl-zoo3's, PPO 1e5, A2C 5e5)")
    parser.add_argument("--algos", nargs="+", choices=list(LAB_SPECS), default=list(LAB_SPECS))
    parser.add_argument("--plain", action="store_true", help="also run the plain PyTorch loops (plain_torch.py)")
    add_flush_denormal_flag(parser)
    args = parser.parse_args()
    pin_one_thread()
    impls = (("slm_lab", run_lab), ("sb3", run_sb3), *((("plain", run_plain),) if args.plain else ()))
    results: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for seed in seed_range(args):
        for algo in args.algos:
            steps = args.steps or LAB_SPECS[algo][2]
            for name, fn in impls:
                if name == "sb3":
                    before_sb3(args.sb3_flush_denormal)
                wall, ret = fn(algo, seed, steps)
                results.setdefault((algo, name), []).append((wall, ret))
                print(f"{algo} {name:8s} seed {seed}: wall {wall:7.1f} s | {steps / wall:7.0f} steps/s | "
                      f"eval return {ret:6.1f}", flush=True)
    print(f"\n{'algo':4s} {'impl':8s} {'steps':>7s} {'wall s':>8s} {'steps/s':>8s} {'eval return (mean ± std)':>26s}")
    for algo in args.algos:
        steps = args.steps or LAB_SPECS[algo][2]
        for name, _ in impls:
            walls, rets = np.array(results[(algo, name)]).T
            print(f"{algo:4s} {name:8s} {steps:7d} {walls.mean():8.1f} {steps / walls.mean():8.0f} "
                  f"{rets.mean():17.1f} ± {rets.std():5.1f}")
        lab_walls = [w for w, _ in results[(algo, "slm_lab")]]
        for name, _ in impls[1:]:
            print(wall_ratio_line(algo, lab_walls, [w for w, _ in results[(algo, name)]], name))
        torch.set_flush_denormal(True)
        print(floor_line(algo, *floor(algo, steps, args.first_seed), lab_walls,
                         [w for w, _ in results[(algo, "sb3")]]))


if __name__ == "__main__":
    main()
