"""Would compiling, or one batched matmul for both critics, speed up the lab's hot paths here?

Eager PyTorch against `torch.compile` (its default inductor backend, which writes and builds C++
for the CPU) on the pieces that take a session's time, on one torch thread:

- `dqn`: one DQN gradient step on rl-zoo3's CartPole nets (4-256-256-2, batch 64): the target
  net's max, the Huber loss, backward, the gradient-norm clip at 10 and Adam;
- `sac`: one SAC critic step with SB3's Pendulum defaults (twin critics 4-256-256-1 and their
  targets, an actor 3-256-256-2 for the next action, batch 256): the soft target, both MSE
  losses, backward and Adam;
- `sac_bmm`: the same step with both critics (and both targets) as one net whose layers are
  one batched matmul (`torch.baddbmm` over the two critics' stacked weights), eager;
- `sac_compiled_nets`: the same step with each net's forward compiled on its own
  (`net.forward = torch.compile(net.forward)`, what a per-net compile switch would do) and the
  loss, backward and Adam eager; two untimed steps first, for the compiling;
- `sac_lab`: the lab's own SAC gradient step (`SoftActorCritic.train_step`: both critics, the
  actor, α and the polyak update) with SB3's Pendulum defaults on a random batch;
  `sac_lab_compile`: the same agent with the spec key `compile: true`, whose critics' loss
  torch.compile builds (its first two calls, the compiling, timed apart);
- `ppo_lab`: the lab's own PPO minibatch step (`PPO.step_nets` of `minibatch_loss_fn`: both
  nets' forwards, the clipped loss, entropy and value loss, one backward, the clips and Adam)
  with the library's `ppo_lunar` settings (8-64-64-4 actor and 8-64-64-1 critic, tanh,
  minibatch 64) on a random minibatch; `ppo_lab_compile`: the same with `compile: true`;
- `a2c_lab`: the lab's own A2C update (`ActorCritic.train`'s: V(s') of the batch's last step,
  `batch_loss_fn`, the clip and RMSprop) with the library's `a2c_nstep_cartpole` settings (8 envs ×
  5 steps, 4-64-64-2 actor and 4-64-64-1 critic) on a random rollout; `a2c_lab_compile`: with
  `compile: true`;
- `clip_adam_lab`: the gradient clip and Adam step of ppo_lunar's actor, as the lab makes them
  (a foreach norm, then fused Adam's kernel called directly); `clip_adam_compile`: both as one
  compiled function;
- `act`: the greedy forward of one observation through the DQN net under `torch.no_grad`, as
  acting does each step; `act_inference`: the same under `torch.inference_mode`, eager.

Each piece runs in interleaved rounds of `--steps` calls, so that a busy machine slows all
alike. A compiled piece's first two calls (tracing and the C++ build) are timed apart and
printed; `total` adds them to the per-call time over `--horizon` calls, the length of a run.

    python benchmarks/compile_check.py [--steps 2000] [--rounds 3] [--horizon 50000]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from bench_util import mlp, optim_step, pin_one_thread
from dqn_vs_sb3 import ZOO
from sac_vs_sb3 import SB3, lab_spec, squashed_sample
from torch import nn
from torch.nn import functional as F

LAB_SPECS = Path(__file__).resolve().parents[1] / "slm_lab" / "spec" / "benchmark"


class TwinMLP(nn.Module):
    """Two `bench_util.mlp` nets of one shape as one, with their weights: each layer is one batched
    matmul over the two nets' stacked weights. Input (2, B, d_in) or (B, d_in), shared by both;
    output (2, B, d_out)."""

    def __init__(self, nets: tuple[nn.Sequential, nn.Sequential]):
        super().__init__()
        pairs = zip(*([m for m in net if isinstance(m, nn.Linear)] for net in nets))
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for pair in pairs:
            self.weights.append(nn.Parameter(torch.stack([lin.weight.detach().T for lin in pair])))
            self.biases.append(nn.Parameter(torch.stack([lin.bias.detach()[None] for lin in pair])))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x.expand(2, *x.shape) if x.dim() == 2 else x
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            x = x if i == last else F.relu(x)
        return x


def dqn_step() -> Callable[[], torch.Tensor]:
    q, target = mlp(4, ZOO["net_arch"], 2), mlp(4, ZOO["net_arch"], 2)
    params = list(q.parameters())
    optim = torch.optim.Adam(params, ZOO["learning_rate"])
    b = ZOO["batch_size"]
    s, s2, a, r = torch.randn(b, 4), torch.randn(b, 4), torch.randint(2, (b, 1)), torch.ones(b)

    def step() -> torch.Tensor:
        with torch.no_grad():
            y = r + ZOO["gamma"] * target(s2).max(-1).values
        loss = F.smooth_l1_loss(q(s).gather(1, a).squeeze(1), y)
        optim_step(optim, params, loss, max_norm=10.0)
        return loss.detach()

    return step


def sac_step(batched: bool = False, compiled_nets: bool = False) -> Callable[[], torch.Tensor]:
    torch.manual_seed(0)
    h, b = SB3["net_arch"], SB3["batch_size"]
    actor = mlp(3, h, 2)
    critics = (mlp(4, h, 1), mlp(4, h, 1))
    targets = (mlp(4, h, 1), mlp(4, h, 1))
    twin, twin_target = TwinMLP(critics), TwinMLP(targets)
    params = list(twin.parameters()) if batched else [p for c in critics for p in c.parameters()]
    optim = torch.optim.Adam(params, SB3["learning_rate"])
    s, a, r, s2 = torch.randn(b, 3), torch.rand(b, 1) * 2 - 1, torch.randn(b, 1), torch.randn(b, 3)
    alpha = 0.2
    for net in (actor, *critics, *targets) if compiled_nets else ():
        net.forward = torch.compile(net.forward)

    def q_values(nets, sa: torch.Tensor) -> torch.Tensor:
        return nets(sa) if batched else torch.stack([net(sa) for net in nets])

    def step() -> torch.Tensor:
        with torch.no_grad():
            a2, logp = squashed_sample(actor, s2)
            next_q = q_values(twin_target if batched else targets, torch.cat([s2, a2], -1)).amin(0)
            y = r + SB3["gamma"] * (next_q - alpha * logp[:, None])
        q = q_values(twin if batched else critics, torch.cat([s, a], -1))
        loss = F.mse_loss(q, y.expand_as(q), reduction="none").mean((1, 2)).sum()
        optim_step(optim, params, loss)
        return loss.detach()

    for _ in range(2 if compiled_nets else 0):
        step()
    return step


def lab_algorithm(spec):
    """The algorithm of a loaded spec, built in its env with seed 0."""
    from slm_lab.agent.agent import Agent
    from slm_lab.env import make_env
    from slm_lab.lib import util

    util.set_random_seed(0)
    return Agent(spec, make_env(spec.env, 0)).algorithm


def library_spec(file: str, name: str, compile_key: bool):
    """A library spec with `compile` as given."""
    from slm_lab.spec.validate import load_spec

    spec = load_spec(str(LAB_SPECS / file), name)
    spec.agent.algorithm.compile = compile_key
    return spec


def lab_sac_step(compile_key: bool) -> Callable[[], torch.Tensor]:
    from slm_lab.spec.validate import load_spec_dict

    alg = lab_algorithm(load_spec_dict(lab_spec(1000, compile_key)))
    b = SB3["batch_size"]
    batch = {"states": torch.randn(b, 3), "actions": torch.rand(b, 1) * 4 - 2, "rewards": torch.randn(b),
             "next_states": torch.randn(b, 3), "terminateds": torch.zeros(b, dtype=torch.bool)}
    return lambda: alg.train_step(batch)


def lab_ppo_step(compile_key: bool) -> Callable[[], torch.Tensor]:
    alg = lab_algorithm(library_spec("ppo/ppo_lunar.json", "ppo_lunar", compile_key))
    n = alg.algorithm_spec.minibatch_size
    mb = {"states": torch.randn(n, 8), "actions": torch.randint(4, (n,)), "advs": torch.randn(n),
          "v_targets": torch.randn(n), "old_log_probs": -torch.rand(n), "old_raw_v": torch.randn(n)}
    eps = torch.tensor(alg.algorithm_spec.clip_eps_spec.start_val)
    return lambda: alg.step_nets(*alg.minibatch_loss_fn(mb, eps))


def lab_a2c_step(compile_key: bool) -> Callable[[], torch.Tensor]:
    alg = lab_algorithm(library_spec("a2c/a2c_gae_cartpole.json", "a2c_nstep_cartpole", compile_key))
    t, n = alg.algorithm_spec.num_step_returns, alg.env.num_envs
    batch = {"states": torch.randn(t, n, 4), "next_states": torch.randn(t, n, 4), "actions": torch.randint(2, (t, n)),
             "rewards": torch.ones(t, n), "terminateds": torch.rand(t, n) < 0.05,
             "truncateds": torch.zeros(t, n, dtype=torch.bool)}
    return lambda: alg.step_nets(*alg.batch_loss_fn(batch, alg.calc_boot_v(batch)))


def clip_adam_step(compiled: bool) -> Callable[[], torch.Tensor]:
    """The gradient clip (at 0.5) and fused Adam step (lr 3e-4) of ppo_lunar's 8-64-64-4 actor on
    fixed gradients: the lab's (`net_util.clip_grad_norm`, then `optim_step`'s direct kernel), or
    one compiled function of both (a functional Adam with lr as a tensor, on the same state)."""
    from slm_lab.agent.net import net_util
    from slm_lab.agent.net.optim_step import optim_step as lab_optim_step

    net = mlp(8, [64, 64], 4, nn.Tanh)
    params = list(net.parameters())
    opt = torch.optim.Adam(params, lr=3e-4, eps=1e-5, fused=True)
    for p in params:
        p.grad = torch.randn_like(p)
    opt.step()  # torch makes the optimiser state at its first step
    if not compiled:
        def step() -> torch.Tensor:
            norm = net_util.clip_grad_norm(params, 0.5)
            lab_optim_step(opt)
            return torch.tensor(norm)
        return step
    states = [opt.state[p] for p in params]
    m, v, t = ([st[k] for st in states] for k in ("exp_avg", "exp_avg_sq", "step"))
    lr, (b1, b2) = torch.tensor(3e-4), opt.param_groups[0]["betas"]

    @torch.compile(fullgraph=True)
    def clip_adam(grads: list[torch.Tensor]) -> torch.Tensor:
        norm = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))
        coef = (0.5 / (norm + 1e-6)).clamp(max=1.0)
        for p, g, m_i, v_i, t_i in zip(params, grads, m, v, t):
            g = g * coef
            t_i.add_(1)
            m_i.lerp_(g, 1 - b1)
            v_i.mul_(b2).addcmul_(g, g, value=1 - b2)
            p.sub_(lr * m_i / ((1 - b1 ** t_i) * (v_i.sqrt() / (1 - b2 ** t_i).sqrt() + 1e-5)))
        return norm

    def step() -> torch.Tensor:
        with torch.no_grad():
            norm = clip_adam([p.grad for p in params])
        float(norm)  # the lab reads the norm for its NaN check
        return norm

    return step


def act_step(grad_mode: Callable = torch.no_grad) -> Callable[[], torch.Tensor]:
    q = mlp(4, [256, 256], 2)
    obs = torch.randn(1, 4)

    def step() -> torch.Tensor:
        with grad_mode():
            return q(obs).argmax(-1)

    return step


PIECES: dict[str, tuple[Callable[[], Callable], str]] = {
    # name: (builder, how): "both" eager and under torch.compile; "eager" alone; "self" compiles
    # itself at its first calls, which are timed apart
    "dqn": (dqn_step, "both"),
    "sac": (sac_step, "both"),
    "sac_bmm": (lambda: sac_step(batched=True), "eager"),
    "sac_compiled_nets": (lambda: sac_step(compiled_nets=True), "eager"),
    "sac_lab": (lambda: lab_sac_step(False), "eager"),
    "sac_lab_compile": (lambda: lab_sac_step(True), "self"),
    "ppo_lab": (lambda: lab_ppo_step(False), "eager"),
    "ppo_lab_compile": (lambda: lab_ppo_step(True), "self"),
    "a2c_lab": (lambda: lab_a2c_step(False), "eager"),
    "a2c_lab_compile": (lambda: lab_a2c_step(True), "self"),
    "clip_adam_lab": (lambda: clip_adam_step(False), "eager"),
    "clip_adam_compile": (lambda: clip_adam_step(True), "self"),
    "act": (act_step, "both"),
    "act_inference": (lambda: act_step(torch.inference_mode), "eager"),
}
# a variant's reference piece
BASE = {"sac_bmm": "sac", "sac_compiled_nets": "sac", "sac_lab_compile": "sac_lab",
        "ppo_lab_compile": "ppo_lab", "a2c_lab_compile": "a2c_lab",
        "clip_adam_compile": "clip_adam_lab", "act_inference": "act"}


def _timed(fn: Callable[[], torch.Tensor], n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return time.perf_counter() - start


def measure(names: list[str], steps: int, rounds: int, compile_too: bool = True) -> dict[str, dict[str, float]]:
    """Per piece and side: ms per call (median over rounds) and, compiled, the first two calls' s.
    `compile_too` False: the eager sides only (where no C++ compiler is at hand)."""
    sides: dict[str, Callable] = {}
    first: dict[str, float] = {}
    for name in names:
        build, how = PIECES[name]
        if how == "self":
            if compile_too:
                sides[name] = build()
                first[name] = _timed(sides[name], 2)
            continue
        sides[f"{name} eager" if how == "both" else name] = build()
        if how == "both" and compile_too:
            fn = torch.compile(build())
            first[f"{name} compiled"] = _timed(fn, 2)
            sides[f"{name} compiled"] = fn
    per_call: dict[str, list[float]] = {side: [] for side in sides}
    for _ in range(rounds):
        for side, fn in sides.items():
            per_call[side].append(_timed(fn, steps) / steps * 1e3)
    return {side: {"ms": float(np.median(ms)), "first_s": first.get(side, 0.0)} for side, ms in per_call.items()}


def report(results: dict[str, dict[str, float]], horizon: int) -> list[str]:
    lines = [f"{'piece':18s} {'ms / call':>10s} {'first 2 calls s':>16s} {f'total for {horizon} calls s':>26s}"]
    for side, r in results.items():
        total = r["first_s"] + r["ms"] * horizon / 1e3
        lines.append(f"{side:18s} {r['ms']:10.3f} {r['first_s']:16.2f} {total:26.1f}")
    for side, r in results.items():
        name = side.rsplit(" ", 1)[0]
        base = BASE.get(name, name)
        ref = f"{base} eager" if f"{base} eager" in results else base
        if side != ref and ref in results:  # a variant alone (--pieces sac_bmm) has no reference
            lines.append(f"{side}: {results[ref]['ms'] / r['ms']:.2f}x the speed of {ref} per call")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pieces", nargs="+", default=list(PIECES), choices=list(PIECES))
    parser.add_argument("--steps", type=int, default=2000, help="calls per round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--horizon", type=int, default=50_000, help="calls in a run, for the total column")
    args = parser.parse_args(argv)
    pin_one_thread()
    torch.set_flush_denormal(True)  # as the lab's Session does
    print("\n".join(report(measure(args.pieces, args.steps, args.rounds), args.horizon)))


if __name__ == "__main__":
    main()
