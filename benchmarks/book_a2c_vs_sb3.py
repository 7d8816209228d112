"""The book's A2C (GAE) CartPole spec run by SLM Lab and by Stable-Baselines3 with its settings.

A fidelity check, not a race: does the spec itself reach the book's score, or only this lab's
reading of it? Stable-Baselines3's A2C is given every setting of the book branch's
`benchmark/a2c/a2c_gae_cartpole.json` (CartPole-v0, 4 envs, 32 steps per update, GAE λ 0.95,
γ 0.99, entropy 0.001, value coefficient 0.5, gradient norm 0.5, RMSprop lr 5e-3 with α 0.99 and
ε 1e-5, separate [64] SELU actor and critic with torch's default init, standardised advantages,
30k frames). Both sides are scored alike, as the lab scores a session: every 500 frames, the mean
over the envs of each one's last finished episode; `final_return` is the last of these
checkpoints and `total_reward_ma` their mean (the lab's window of 100 holds all 60).
Stable-Baselines3 is an optional extra:

    pip install -e '.[benchmark]'
    python benchmarks/book_a2c_vs_sb3.py PATH/TO/book/benchmark/a2c/a2c_gae_cartpole.json [--seeds 8]
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np
from bench_util import add_seed_flags, pin_one_thread, seed_range

SPEC_NAME = "a2c_gae_cartpole"
# the book spec's settings, as SB3 names them; check_spec() confirms the file says the same
SETTINGS = {"gamma": 0.99, "lam": 0.95, "entropy": 0.001, "val_loss_coef": 0.5, "training_frequency": 32,
            "num_envs": 4, "max_frame": 30_000, "lr": 5e-3, "hid_layers": [64], "activation": "selu"}
CHECKPOINT = 500  # the spec's log_frequency


def load_book_spec(path: str):
    from slm_lab.spec.validate import load_spec

    spec = load_spec(path, SPEC_NAME)
    a, net, env = spec.agent.algorithm, spec.agent.net, spec.env
    found = {"gamma": a.gamma, "lam": a.lam, "entropy": a.entropy_coef_spec.start_val,
             "val_loss_coef": a.val_loss_coef, "training_frequency": a.training_frequency,
             "num_envs": env.num_envs, "max_frame": env.max_frame, "lr": net.actor_optim_spec["lr"],
             "hid_layers": net.hid_layers, "activation": net.hid_layers_activation}
    if found != SETTINGS:
        raise SystemExit(f"{path} '{SPEC_NAME}' is not the book's spec: {found} != {SETTINGS}")
    return spec


def run_lab(spec_file: str, seed: int) -> tuple[float, float]:
    from slm_lab.experiment.control import Session
    from slm_lab.experiment.run_data import RunDir
    from slm_lab.spec.validate import load_spec_dict

    d = load_book_spec(spec_file).model_dump()
    d["meta"]["max_session"] = 1
    spec = load_spec_dict(d)
    with tempfile.TemporaryDirectory() as tmp:
        metrics = Session(spec, RunDir.create(spec.name, tmp), 0, 0, seed=seed, progress=False).run()
    return metrics["final_return"], metrics["total_reward_ma"]


def run_sb3(seed: int) -> tuple[float, float]:
    from stable_baselines3 import A2C
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from torch import nn

    s = SETTINGS

    class Checkpoints(BaseCallback):
        """The lab's train checkpoints: each env's last finished return, averaged, every 500 frames."""

        def __init__(self):
            super().__init__()
            self.last, self.rows = np.full(s["num_envs"], np.nan), []

        def _on_step(self) -> bool:
            for i, info in enumerate(self.locals["infos"]):
                if "episode" in info:
                    self.last[i] = info["episode"]["r"]
            if self.num_timesteps % CHECKPOINT == 0:
                self.rows.append(np.nanmean(self.last))
            return True

    env = make_vec_env("CartPole-v0", n_envs=s["num_envs"], seed=seed)
    model = A2C("MlpPolicy", env, n_steps=s["training_frequency"], gamma=s["gamma"], gae_lambda=s["lam"],
                ent_coef=s["entropy"], vf_coef=s["val_loss_coef"], max_grad_norm=0.5,
                learning_rate=s["lr"], use_rms_prop=True, rms_prop_eps=1e-5, normalize_advantage=True,
                policy_kwargs=dict(net_arch=dict(pi=s["hid_layers"], vf=s["hid_layers"]),
                                   activation_fn=nn.SELU, ortho_init=False),
                seed=seed, device="cpu", verbose=0)
    checkpoints = Checkpoints()
    model.learn(total_timesteps=s["max_frame"], callback=checkpoints)
    rows = checkpoints.rows
    return float(rows[-1]), float(np.mean(rows[-100:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec_file", help="the book branch's benchmark/a2c/a2c_gae_cartpole.json")
    add_seed_flags(parser)
    args = parser.parse_args()
    load_book_spec(args.spec_file)
    pin_one_thread()
    results: dict[str, list[tuple[float, float]]] = {"slm_lab": [], "sb3": []}
    for seed in seed_range(args):
        for name, score in (("slm_lab", run_lab(args.spec_file, seed)), ("sb3", run_sb3(seed))):
            results[name].append(score)
            print(f"{name:8s} seed {seed}: final_return {score[0]:6.1f} | total_reward_ma {score[1]:6.1f}", flush=True)
    print(f"\n{'impl':8s} {'final_return (mean ± std)':>26s} {'total_reward_ma (mean ± std)':>29s}")
    for name, scores in results.items():
        final, ma = np.array(scores).T
        print(f"{name:8s} {final.mean():17.1f} ± {final.std():5.1f} {ma.mean():20.1f} ± {ma.std():5.1f}")


if __name__ == "__main__":
    main()
