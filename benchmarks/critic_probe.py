"""How much of the critic's loss and gradient the rows after an episode's end carry, measured on a
checkpoint's own replay.

    python benchmarks/critic_probe.py RUN_FOLDER/NAME_spec.json NAME RESUME.pt [--batches 60] [--seed 0]

The original lab's vector env resets an env on the step after its episode ends (gymnasium's
next-step autoreset), and its replay keeps that step: the final observation, an action the env
ignores, reward 0, the reset observation, not done. Its target bootstraps from a random start
state, far from the value of the final state, so one such row can outweigh a batch. This lab's
replay has no such rows; there the row after an episode's end is the new episode's first
transition, which makes this lab's own replay the control.

RESUME.pt is a session's resume checkpoint with its replay (`meta.checkpoint_memory=true`),
one of this lab or one that `benchmarks/original_handover.py write` filled with the original's
state; the spec is the run folder's. On `--batches` uniform batches of the spec's batch size,
the first critic's loss as the algorithm computes it (train mode, so CrossQ's joint forward and
batch renorm's batch statistics are the training step's), it prints: the mean squared TD error
of the rows after an episode's end and of the others, and their share of the loss; then the
loss, the gradient norm and the RMS over batches of each weight's gradient (Adam's
normaliser, median over weights), with those rows in the batches and with them drawn again
from the other rows. The algorithm's state is restored before each batch.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment import checkpoint
from slm_lab.spec.validate import load_spec


def build(spec_file: str, spec_name: str, resume: str):
    spec = load_spec(spec_file, spec_name)
    agent = Agent(spec, make_env(spec.env, seed=0))
    state = checkpoint.load(Path(resume))
    if state["memory"] is None:
        raise SystemExit(f"{resume}: holds no replay (the run needs meta.checkpoint_memory=true)")
    agent.memory.load_state_dict(state["memory"])
    return agent.algorithm, state["algorithm"]


def after_end(memory) -> np.ndarray:
    """Flat indices (row * num_envs + env) of the rows right after a row where an episode ended."""
    b, n, size = memory.buffers, memory.rows, memory.size
    rows = (memory.head - size + np.arange(size)) % n  # oldest first
    done = (b["terminateds"] | b["truncateds"])[rows]
    t, e = np.nonzero(done[:-1])
    return rows[t + 1] * memory.num_envs + e


def probe(alg, alg_state: dict, idx: np.ndarray, seed: int) -> tuple[np.ndarray, torch.Tensor]:
    """Per-row squared TD errors of the first critic, and the gradient of their mean."""
    alg.load_state_dict(alg_state)
    torch.manual_seed(seed)
    q1_loss, _ = alg.calc_q_losses(alg.to_device(alg.memory._gather(idx)))  # the batch of these rows
    alg.q1_net.zero_grad(set_to_none=True)
    q1_loss.mean().backward()
    grad = torch.cat([p.grad.reshape(-1) for p in alg.q1_net.parameters() if p.grad is not None])
    return q1_loss.detach().cpu().numpy(), grad


def measure(alg, alg_state: dict, batches: int, seed: int) -> dict:
    """The figures the module's docstring lists, on `batches` uniform batches."""
    alg.q_loss_fn = torch.nn.MSELoss(reduction="none")  # per-row errors; their mean is the training loss
    memory = alg.memory
    marked = np.zeros(memory.rows * memory.num_envs, bool)
    marked[after_end(memory)] = True
    filled = memory.size * memory.num_envs
    rng = np.random.default_rng(seed)
    err_in, err_out, loss, grads = [], [], {"in": [], "out": []}, {"in": [], "out": []}
    for i in range(batches):
        idx = rng.integers(0, filled, memory.batch_size)
        clean = idx.copy()
        while marked[clean].any():
            clean[marked[clean]] = rng.integers(0, filled, int(marked[clean].sum()))
        for key, ix in (("in", idx), ("out", clean)):
            e2, grad = probe(alg, alg_state, ix, seed + i)
            loss[key].append(e2.mean())
            grads[key].append(grad)
            if key == "in":
                err_in.append(e2[marked[ix]])
                err_out.append(e2[~marked[ix]])
    e_in, e_out = np.concatenate(err_in), np.concatenate(err_out)
    out = {"rows": int(marked.sum()), "of": filled, "n_in": e_in.size, "n_out": e_out.size,
           "td_in": float(e_in.mean()) if e_in.size else float("nan"), "td_out": float(e_out.mean()),
           "share": float(e_in.sum() / (e_in.sum() + e_out.sum()))}
    for key in ("in", "out"):
        g = torch.stack(grads[key])
        out[key] = {"loss": float(np.mean(loss[key])), "grad_norm": float(g.norm(dim=1).mean()),
                    "grad_rms": float(g.pow(2).mean(0).sqrt().median())}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("spec_file")
    parser.add_argument("spec_name")
    parser.add_argument("resume")
    parser.add_argument("--batches", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    alg, alg_state = build(args.spec_file, args.spec_name, args.resume)
    if not hasattr(alg, "q1_net"):
        raise SystemExit(f"{args.spec_name}: {type(alg).__name__} has no q1_net critic to probe")
    r = measure(alg, alg_state, args.batches, args.seed)
    print(f"{args.resume}: {r['rows']} rows after an episode's end of {r['of']}")
    print(f"  squared TD error: those rows {r['td_in']:.4g} (n {r['n_in']}), the others {r['td_out']:.4g} "
          f"(n {r['n_out']}); those rows' share of the loss {r['share']:.3f}")
    for key, what in (("in", "with those rows"), ("out", "those rows drawn again")):
        print(f"  {what:22s} loss {r[key]['loss']:9.4g}  gradient norm {r[key]['grad_norm']:9.4g}  "
              f"gradient RMS over batches (median weight) {r[key]['grad_rms']:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
