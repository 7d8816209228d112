"""Pong frames per second: the env alone, SLM Lab's PPO and A2C, and Stable-Baselines3's (issue 5).

One run reports, on PongNoFrameskip-v4 with N envs (default 8):
- env: random-policy frames per second of the lab's Env (the book's preprocessing: no-op reset,
  max-and-skip 4, episodic life, fire reset, 84×84 grayscale, 4-frame stack) and of SB3's
  make_atari_env (AtariWrapper: the same steps, resized with OpenCV) + VecFrameStack(4);
- train: frames per second of a fixed frame budget (--frames, default 20k) of the lab's PPO and
  A2C, each a Session built from the book's spec (ppo/ppo_pong.json, a2c/a2c_gae_pong.json in the
  book branch's spec folder, --book-specs) with overrides (num_envs, max_frame, checkpoints;
  --set k=v for more), and of SB3's PPO and A2C with the same hyperparameters, read from those
  specs: n_steps (time_horizon / training_frequency), batch 256, epochs 4, gamma, GAE lambda,
  clip, entropy and value coefficients, grad-norm clip, lr, RMSprop for A2C, advantage
  normalisation, and the specs' CNN (conv 32×8/4, 64×4/2, 32×3/1, fc 512, shared by actor and
  critic, orthogonal init, pixels / 255) as an SB3 features extractor. With --bf16 the lab also
  trains with the specs' ConvNet in bfloat16 autocast (`agent.net.precision`), row lab_bf16: SB3
  has no such option;
- floor: frames per second of the env alone (the env row above) plus the nets alone: the specs'
  ConvNet as plain PyTorch on random uint8 batches of the same shapes, one acting forward and
  sample per vector step and every update step of the run (PPO: epochs × minibatches of each
  rollout; A2C: one step on each rollout), forward, loss, backward, the norm clip and the
  spec's optimiser. Each side's fps / floor fps is how far it stays under that ceiling.
"frames" are agent steps × envs on both sides (the emulator runs 4× as many). Training FPS is
measured after a warm-up (the first tenth of the budget, whole rollouts): from the lab's log
checkpoint at the end of the warm-up to its last one, and for SB3 from the rollout that starts
after the warm-up to the end of learn(). Both use one torch thread (OMP_NUM_THREADS=1 for the
lab's Session) and the CPU unless --gpu. Stable-Baselines3 and OpenCV are an optional extra:

    pip install -e '.[benchmark]'
    nice python benchmarks/pong_fps.py --book-specs PATH/TO/book/benchmark [--frames 20000]
        [--num-envs 8] [--algos ppo a2c] [--repeats 3] [--no-sb3] [--bf16] [--gpu]
        [--set agent.algorithm.training_epoch=2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from atari_env_fps import env_fps
from bench_util import add_flush_denormal_flag, before_sb3, pin_one_thread

ENV = "PongNoFrameskip-v4"
# (file in the book branch's slm_lab/spec/benchmark/, spec name)
SPECS = {"ppo": ("ppo/ppo_pong.json", "ppo_pong"), "a2c": ("a2c/a2c_gae_pong.json", "a2c_gae_pong")}


def rollout_frames(spec) -> int:
    """Frames per training round: one rollout of every env."""
    a = spec.agent.algorithm
    return (a.time_horizon if spec.agent.name == "PPO" else a.training_frequency) * spec.env.num_envs


def lab_spec(book: Path, algo: str, frames: int, num_envs: int, gpu: bool, sets: dict[str, str]):
    """The book spec with the run cut to about `frames` (rounded up to whole warm-ups of whole
    rollouts), a log checkpoint after every warm-up's worth of frames, one eval checkpoint at the end."""
    from slm_lab.spec.validate import load_spec

    rel_path, spec_name = SPECS[algo]
    spec_file = book / rel_path
    base = {"env.num_envs": str(num_envs), "agent.net.gpu": str(gpu).lower(), **sets}
    spec = load_spec(spec_file, spec_name, sets=base)
    per_round = rollout_frames(spec)
    warmup = max(per_round, round(frames / 10 / per_round) * per_round)  # whole rollouts
    frames = -(-frames // warmup) * warmup  # so that the last log checkpoint is the run's end
    return load_spec(spec_file, spec_name, sets={**base, "env.max_frame": str(frames), "meta.max_session": "1",
                                                 "meta.log_frequency": str(warmup),
                                                 "meta.eval_frequency": str(frames)}), warmup


def lab_train_fps(book: Path, algo: str, frames: int, num_envs: int, seed: int, gpu: bool,
                  sets: dict[str, str]) -> dict:
    from slm_lab.experiment.control import Session
    from slm_lab.experiment.run_data import RunDir

    spec, warmup = lab_spec(book, algo, frames, num_envs, gpu, sets)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        session = Session(spec, RunDir.create(spec.name, tmp), 0, 0, seed=seed)
        session.run()
        total = time.perf_counter() - start
    rows = session.agent.metrics.rows["train"]
    (f0, w0), (f1, w1) = ((rows[i]["frame"], rows[i]["wall_t"]) for i in (0, -1))
    assert f0 == warmup, (f0, warmup)
    return {"frames": int(f1), "fps": (f1 - f0) / (w1 - w0), "wall_s": total}


def conv_trunk(conv_layers: list[list[int]], fc_layers: list[int], obs_shape: tuple[int, ...]):
    """The specs' ConvNet trunk in plain PyTorch: (conv part, fc part, width of its output)."""
    from torch import nn

    layers, c = [], obs_shape[0]
    for out, kernel, stride, padding, dilation in conv_layers:
        layers += [nn.Conv2d(c, out, kernel, stride, padding, dilation), nn.ReLU()]
        c = out
    cnn = nn.Sequential(*layers, nn.Flatten())
    with torch.no_grad():
        n = cnn(torch.zeros(1, *obs_shape)).shape[1]
    fc = []
    for width in fc_layers:
        fc += [nn.Linear(n, width), nn.ReLU()]
        n = width
    return cnn, nn.Sequential(*fc), n


class BookCNN:
    """The specs' ConvNet trunk as an SB3 features extractor (made lazily: SB3 is optional)."""

    @staticmethod
    def make(conv_layers: list[list[int]], fc_layers: list[int]):
        from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

        class Extractor(BaseFeaturesExtractor):
            def __init__(self, observation_space):
                cnn, linear, width = conv_trunk(conv_layers, fc_layers, observation_space.shape)
                super().__init__(observation_space, width)
                self.cnn, self.linear = cnn, linear

            def forward(self, obs):
                return self.linear(self.cnn(obs))

        return Extractor


def spec_optim(net) -> dict:
    """The optimiser spec of a shared actor-critic net, as a dict."""
    return dict(net.actor_optim_spec if not net.use_same_optim and net.actor_optim_spec else net.optim_spec)


def nets_alone(spec, n_actions: int, obs_shape: tuple[int, ...]) -> float:
    """Seconds for the acting passes and the update steps of the spec's run (spec.env.max_frame
    frames) of its shared ConvNet on random uint8 states: its arithmetic with nothing around it,
    after one untimed round, as the sides' fps are taken after a warm-up."""
    from bench_util import optim_step
    from torch import nn

    a, net, n_envs = spec.agent.algorithm, spec.agent.net, spec.env.num_envs
    cnn, fc, width = conv_trunk(net.conv_hid_layers, net.fc_hid_layers, obs_shape)
    body, pi, v = nn.Sequential(cnn, fc), nn.Linear(width, n_actions), nn.Linear(width, 1)
    params = [*body.parameters(), *pi.parameters(), *v.parameters()]
    optim_kwargs = dict(spec_optim(net))
    optim = getattr(torch.optim, optim_kwargs.pop("name"))(params, **optim_kwargs)
    ppo, per_round = spec.agent.name == "PPO", rollout_frames(spec)
    batch = a.minibatch_size if ppo else per_round
    steps_per_round = a.training_epoch * (per_round // batch) if ppo else 1
    states = torch.randint(256, (per_round, *obs_shape), dtype=torch.uint8)
    acts, advs, returns = torch.randint(n_actions, (batch,)), torch.randn(batch), torch.randn(batch)

    body.to(memory_format=torch.channels_last)  # oneDNN's fast conv layout, as the lab's ConvNet keeps it

    def heads(x):
        h = body(x.contiguous(memory_format=torch.channels_last).float().div_(255))
        return torch.distributions.Categorical(logits=pi(h)), v(h).squeeze(-1)

    rounds, start = spec.env.max_frame // per_round, time.perf_counter()
    for r in range(rounds + 1):  # round 0 is a warm-up (oneDNN builds its kernels for each new shape), untimed
        if r == 1:
            start = time.perf_counter()
        with torch.no_grad():
            for t in range(per_round // n_envs):
                pd, _ = heads(states[t * n_envs:(t + 1) * n_envs])
                pd.log_prob(pd.sample())
        for i in range(steps_per_round):
            pd, values = heads(states[i % (per_round // batch) * batch:][:batch])
            log_probs = pd.log_prob(acts)
            if ppo:
                ratio = (log_probs - log_probs.detach()).exp()
                clip = a.clip_eps_spec.start_val
                policy_loss = -torch.min(ratio * advs, ratio.clamp(1 - clip, 1 + clip) * advs).mean()
            else:
                policy_loss = -(log_probs * advs).mean()
            loss = (policy_loss - a.entropy_coef_spec.start_val * pd.entropy().mean()
                    + a.val_loss_coef * (values - returns).pow(2).mean())
            optim_step(optim, params, loss, net.clip_grad_val)
    return time.perf_counter() - start


def floor_fps(book: Path, algo: str, frames: int, num_envs: int, env_fps_: float, sets: dict[str, str]) -> dict:
    """Frames per second of the env alone (at `env_fps_`) plus the nets alone over the run's frames."""
    spec, _ = lab_spec(book, algo, frames, num_envs, False, sets)
    nets_s = nets_alone(spec, 6, (4, 84, 84))  # Pong: 6 actions, 4 stacked 84×84 frames
    wall = spec.env.max_frame / env_fps_ + nets_s
    return {"frames": spec.env.max_frame, "fps": spec.env.max_frame / wall, "wall_s": wall}


def sb3_env(num_envs: int, seed: int):
    import ale_py
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_atari_env
    from stable_baselines3.common.vec_env import VecFrameStack

    gym.register_envs(ale_py)
    return VecFrameStack(make_atari_env(ENV, n_envs=num_envs, seed=seed), n_stack=4)


def sb3_env_fps(num_envs: int, steps: int, seed: int = 0) -> dict:
    env = sb3_env(num_envs, seed)
    rng = np.random.default_rng(seed)
    env.reset()
    for _ in range(10):
        env.step(rng.integers(env.action_space.n, size=num_envs))
    start = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(env.action_space.n, size=num_envs))
    wall = time.perf_counter() - start
    env.close()
    return {"frames": steps * num_envs, "fps": steps * num_envs / wall, "wall_s": wall}


def sb3_model(algo: str, spec, seed: int, gpu: bool):
    """SB3's PPO or A2C with the lab spec's hyperparameters and CNN."""
    from stable_baselines3 import A2C, PPO

    a, net = spec.agent.algorithm, spec.agent.net
    optim = spec_optim(net)
    policy_kwargs = {"features_extractor_class": BookCNN.make(net.conv_hid_layers, net.fc_hid_layers),
                     "net_arch": [], "ortho_init": net.init_fn == "orthogonal_"}
    common = {"gamma": a.gamma, "gae_lambda": a.lam if a.lam is not None else 1.0,
              "ent_coef": a.entropy_coef_spec.start_val, "vf_coef": a.val_loss_coef,
              "max_grad_norm": net.clip_grad_val, "learning_rate": optim["lr"], "seed": seed,
              "device": "cuda" if gpu else "cpu", "verbose": 0, "policy_kwargs": policy_kwargs}
    env = sb3_env(spec.env.num_envs, seed)
    if algo == "ppo":
        return PPO("CnnPolicy", env, n_steps=a.time_horizon, batch_size=a.minibatch_size, n_epochs=a.training_epoch,
                   clip_range=a.clip_eps_spec.start_val, normalize_advantage=a.normalize_advantages, **common)
    policy_kwargs["optimizer_kwargs"] = {"alpha": optim.get("alpha", 0.99), "eps": optim.get("eps", 1e-5),
                                         "weight_decay": 0}
    return A2C("CnnPolicy", env, n_steps=a.training_frequency, normalize_advantage=a.normalize_advantages,
               use_rms_prop=optim["name"] == "RMSprop", **common)


def sb3_train_fps(book: Path, algo: str, frames: int, num_envs: int, seed: int, gpu: bool,
                  sets: dict[str, str]) -> dict:
    from stable_baselines3.common.callbacks import BaseCallback

    spec, warmup = lab_spec(book, algo, frames, num_envs, gpu, sets)

    class Mark(BaseCallback):
        """(timesteps, time) at the first rollout start after the warm-up and at the end."""

        def __init__(self):
            super().__init__()
            self.marks: list[tuple[int, float]] = []

        def _on_rollout_start(self) -> None:
            if not self.marks and self.num_timesteps >= warmup:
                self.marks.append((self.num_timesteps, time.perf_counter()))

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.marks.append((self.num_timesteps, time.perf_counter()))

    start = time.perf_counter()
    model = sb3_model(algo, spec, seed, gpu)
    mark = Mark()
    model.learn(total_timesteps=spec.env.max_frame, callback=mark)
    total = time.perf_counter() - start
    (f0, t0), (f1, t1) = mark.marks
    model.get_env().close()
    return {"frames": int(f1), "fps": (f1 - f0) / (t1 - t0), "wall_s": total}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--book-specs", type=Path, required=True, metavar="DIR",
                        help="the original lab's book branch slm_lab/spec/benchmark folder (ppo/, a2c/)")
    parser.add_argument("--frames", type=int, default=20_000, help="training frames per run (agent steps × envs)")
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--env-steps", type=int, default=500, help="vector steps of the random-policy env runs")
    parser.add_argument("--algos", nargs="+", choices=list(SPECS), default=list(SPECS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=1,
                        help="rounds, each running every row once (interleaved, so a busy machine slows all "
                             "alike); the table gives medians")
    parser.add_argument("--no-sb3", action="store_true", help="the lab's side only")
    parser.add_argument("--bf16", action="store_true",
                        help="also the lab with agent.net.precision bfloat16 (autocast), row lab_bf16")
    parser.add_argument("--gpu", action="store_true", help="train on CUDA (both sides)")
    add_flush_denormal_flag(parser)
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="a dotted override of the lab specs, e.g. agent.algorithm.training_epoch=2")
    args = parser.parse_args()
    sets = dict(s.split("=", 1) for s in args.sets)
    pin_one_thread()
    fps: dict[str, dict[str, list[float]]] = {}

    def report(what: str, impl: str, result: dict) -> None:
        fps.setdefault(what, {}).setdefault(impl, []).append(result["fps"])
        print(f"{what:10s} {impl:8s} {result['frames']:>8d} frames  {result['fps']:8.1f} fps  "
              f"({result['wall_s']:.1f} s)", flush=True)

    labs = {"slm_lab": sets, **({"lab_bf16": {**sets, "agent.net.precision": "bfloat16"}} if args.bf16 else {})}
    for _ in range(args.repeats):
        lab_env = env_fps(ENV, args.num_envs, args.env_steps, args.seed)
        report("env", "slm_lab", {k: lab_env[k] for k in ("frames", "fps", "wall_s")})
        if not args.no_sb3:
            report("env", "sb3", sb3_env_fps(args.num_envs, args.env_steps, args.seed))
        for algo in args.algos:
            torch.set_flush_denormal(True)
            report(f"{algo} train", "floor", floor_fps(args.book_specs, algo, args.frames, args.num_envs,
                                                        lab_env["fps"], sets))
            for impl, lab_sets in labs.items():
                report(f"{algo} train", impl, lab_train_fps(args.book_specs, algo, args.frames, args.num_envs,
                                                            args.seed, args.gpu, lab_sets))
            if not args.no_sb3:
                before_sb3(args.sb3_flush_denormal)
                report(f"{algo} train", "sb3", sb3_train_fps(args.book_specs, algo, args.frames, args.num_envs,
                                                             args.seed, args.gpu, sets))
    print(f"\n{ENV}, {args.num_envs} envs, {'CUDA' if args.gpu else 'CPU'}, 1 torch thread, "
          f"{'median of ' + str(args.repeats) if args.repeats > 1 else 'one run'}\n"
          f"{'':10s}" + "".join(f"{i + ' fps':>15s}" for i in [*labs, "sb3", "floor"])
          + "".join(f"{i + ' / sb3':>16s}" for i in labs) + "".join(f"{'floor / ' + i:>16s}" for i in [*labs, "sb3"]))
    for what, by_impl in fps.items():
        med = {i: float(np.median(by_impl[i])) if i in by_impl else float("nan") for i in [*labs, "sb3", "floor"]}
        print(f"{what:10s}" + "".join(f"{v:15.1f}" for v in med.values())
              + "".join(f"{med[i] / med['sb3']:15.2f}x" for i in labs)
              + "".join(f"{med['floor'] / med[i]:15.2f}x" for i in [*labs, "sb3"]))


if __name__ == "__main__":
    main()
