"""Hand a session of the original SLM Lab over to this lab: this lab's loop goes on from the
original's saved state (nets, optimisers, α, replay, clock).

    ORIGINAL_PYTHON benchmarks/original_handover.py dump WORK/session{S}.pkl OUT.pt
    python benchmarks/original_handover.py write OUT.pt RUN_FOLDER S

Where two labs' trials part late in a run, this tells apart the two places a gap can come
from: what each lab's loop does from a given state on, and the state its own run reached. From
the same state, both loops are run on: the original's own session, and this lab's after the
handover.

`dump` runs under the original's python (PYTHONPATH unset) on a session saved by
benchmarks/original_resumable.py, and writes plain tensors (weights_only-safe) in this
lab's layout: the actor's one `Linear(256, 2)` head of a 1-d action split into loc and scale
heads, batch renorm's `step` as `steps`, replay rows (time, env) with the final states of
ended episodes taken from the next row (the original's next-step autoreset stores them there),
actions in the env's units (the original stores them on [-1, 1], before its RescaleAction).

`write` puts that state into session S's resume checkpoint of RUN_FOLDER, a run of this lab
of the same spec made to hold one: `slm-lab run SPEC NAME train --set env.max_frame=1000 --set
meta.eval_frequency=1000 --set meta.checkpoint_memory=true`. It drops the session's
dataframes, whose rows are that short run's. Then `slm-lab run SPEC NAME train@RUN_FOLDER
--set env.max_frame=F --set meta.eval_frequency=...` trains on from the original's frame.
CrossQ only, the algorithm whose late trial this was made for (docs/PARITY.md). The clock's
frame and step counts carry over, its episode count and wall time start at 0, and the envs
start new episodes, as after any resume.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

NETS = {"net": "optim", "q1_net": "q1_optim", "q2_net": "q2_optim"}  # the original's optimiser of each net


def _innermost(env):
    while hasattr(env, "env"):
        env = env.env
    return env


def dump(pkl: str, out: str) -> None:
    import pickle

    sys.path.insert(0, str(Path(__file__).parent))
    import original_resumable as orig  # under the original's python: its slm_lab

    orig.allow_unpickling()
    with open(pkl, "rb") as f:
        session = pickle.load(f)["session"]
    alg, memory, env = session.agent.algorithm, session.agent.memory, session.env
    if type(alg).__name__ != "CrossQ":
        raise SystemExit(f"{pkl}: the handover knows CrossQ's state, not {type(alg).__name__}'s")
    space = _innermost(env).single_action_space
    state = {
        "nets": {k: _lab_net(getattr(alg, k).state_dict(), actor=k == "net") for k in NETS},
        "optims": {k: _lab_optim(getattr(alg, o).state_dict(), actor=k == "net") for k, o in NETS.items()},
        "alpha_optim": alg.alpha_optim.state_dict(), "log_alpha": alg.log_alpha.detach().clone(),
        "train_iter_count": int(alg._train_step), "policy_delay": int(alg.policy_delay),
        **_lab_replay(memory, env.num_envs, space.low, space.high),
        "seen_size": int(memory.seen_size), "frame": int(env.get("frame")), "t": int(env.get("t")),
    }
    torch.save(state, out)
    print(f"{out}: frame {state['frame']}, α {float(alg.log_alpha.detach().exp()):.4f}, "
          f"{state['states'].shape[0]} replay rows of {env.num_envs} envs")


def _lab_replay(memory, num_envs: int, low: np.ndarray, high: np.ndarray) -> dict[str, torch.Tensor]:
    """The original's flat ring (one transition per env and step, envs interleaved, the next
    state of a transition the state num_envs places on, else its `ns_buffer`) → this lab's
    (time, env) rows, oldest first, with final states where an episode ended."""
    n = memory.max_size
    start = (memory.head + 1 - memory.size) % n  # the oldest transition
    if start % num_envs or n % num_envs:
        raise SystemExit(f"the replay's transitions do not make whole rows of {num_envs} envs")
    order = (start + np.arange(memory.size)) % n

    def column(key, dtype):
        values = getattr(memory, key)
        return np.stack([np.asarray(values[i], dtype) for i in order]).reshape(len(order) // num_envs, num_envs, -1)

    states = column("states", np.float32)
    next_row = np.concatenate([states[1:], np.stack([np.asarray(s, np.float32) for s in memory.ns_buffer])[None]])
    done = column("dones", bool)[..., 0]
    low, high = np.asarray(low, np.float32), np.asarray(high, np.float32)
    replay = {"states": states, "final_states": np.where(done[..., None], next_row, 0).astype(np.float32),
              "actions": (low + high) / 2 + (high - low) / 2 * column("actions", np.float32),  # undo RescaleAction
              "rewards": column("rewards", np.float32)[..., 0], "terminateds": column("terminateds", bool)[..., 0],
              "truncateds": column("truncateds", bool)[..., 0], "latest_next": next_row[-1]}
    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in replay.items()}


def _lab_net(sd: dict, actor: bool) -> dict:
    """The original's parameter names → this lab's: tails → heads, batch renorm step → steps."""
    one_head = actor and "tails.1.weight" not in sd  # a 1-d action: [loc, scale] rows of one Linear
    out = {}
    for k, v in sd.items():
        k = k.replace("tails.", "heads.")
        if k.endswith(".step"):
            k += "s"
        if one_head and k.startswith("heads.0."):
            out[k], out[k.replace("heads.0.", "heads.1.")] = v[0:1].clone(), v[1:2].clone()
        else:
            out[k] = v.clone()
    return out


def _lab_optim(sd: dict, actor: bool) -> list[dict]:
    """Adam's per-parameter moments in the original's parameter order; the actor's 1-d-action
    head split into loc and scale as its weight and bias are (a list: `write` renumbers)."""
    states = [sd["state"][i] for i in sorted(sd["state"])]
    if actor and len(states) == 6 and states[4]["exp_avg"].shape[0] == 2:  # body (4), head weight, head bias
        w, b = states[4], states[5]
        half = [{k: (v[r:r + 1] if v.dim() else v).clone() for k, v in p.items()} for r in (0, 1) for p in (w, b)]
        states = states[:4] + half
    return states


def write(dump_pt: str, run_folder: str, s: int) -> Path:
    from slm_lab.experiment import checkpoint  # this lab's, so `write` runs under this lab's python
    from slm_lab.lib import util

    root = Path(run_folder)
    path = next(root.glob(f"model/*_t*_s{s}_resume.pt"), None)
    if path is None:
        raise SystemExit(f"{root}: no resume checkpoint of session {s} (make one with meta.checkpoint_memory=true)")
    ckpt = checkpoint.load(path)
    src = torch.load(dump_pt, weights_only=True)
    alg = ckpt["algorithm"]
    for name, sd in src["nets"].items():
        alg["nets"][name] = _like(alg["nets"][name], sd, name)
    for name, states in src["optims"].items():
        alg["optims"][name] = _like_optim(alg["optims"][name], states, name)
    alg["alpha_optim"] = _like_optim(alg["alpha_optim"], [src["alpha_optim"]["state"][0]], "alpha")
    alg["log_alpha"], alg["train_iter_count"] = src["log_alpha"], src["train_iter_count"]
    memory = ckpt["memory"]
    if memory is None or memory["buffers"] is None:
        raise SystemExit(f"{path}: holds no replay memory (make the run with meta.checkpoint_memory=true)")
    rows = src["states"].shape[0]
    if rows != memory["buffers"]["states"].shape[0]:
        raise SystemExit(f"{path}: {memory['buffers']['states'].shape[0]} replay rows here, {rows} in {dump_pt}")
    for k in memory["buffers"]:
        memory["buffers"][k] = src[k].to(memory["buffers"][k].dtype).reshape(memory["buffers"][k].shape)
    memory["counters"] = {"head": 0, "size": rows, "seen_size": src["seen_size"], "last_sample_seen": src["seen_size"]}
    steps = src["train_iter_count"]  # gradient steps; this lab's clock counts each net's optimiser steps
    ckpt["env"]["clock"].update(frame=src["frame"], t=src["t"], epi=0, wall_t=0.0,
                                opt_step=2 * steps + steps // src["policy_delay"])
    ckpt["session"] = {**ckpt["session"], "frame": src["frame"], "best_ma": float("-inf")}
    util.atomic_torch_save(ckpt, path)  # the session's only checkpoint: a kill mid-write must keep it whole
    for df in root.glob(f"info/*_t*_s{s}_session_df_*.csv"):
        df.unlink()
    print(f"{path}: session {s} resumes at the original's frame {src['frame']}")
    return path


def _like(template: dict, sd: dict, name: str) -> dict:
    if set(sd) != set(template):
        raise SystemExit(f"{name}: the original's parameters {sorted(sd)} are not this lab's {sorted(template)}")
    for k, v in template.items():
        if sd[k].shape != v.shape:
            raise SystemExit(f"{name}.{k}: shape {tuple(sd[k].shape)} in the original, {tuple(v.shape)} here")
    return type(template)((k, sd[k].to(v.dtype)) for k, v in template.items())


def _like_optim(template: dict, states: list[dict], name: str) -> dict:
    if len(states) != len(template["state"]):
        raise SystemExit(f"{name}: {len(states)} optimiser states in the original, {len(template['state'])} here")
    out = {}
    for i, st in enumerate(states):
        ref = template["state"][i]
        if st["exp_avg"].shape != ref["exp_avg"].shape:
            raise SystemExit(f"{name} optimiser state {i}: shape {tuple(st['exp_avg'].shape)}, here {tuple(ref['exp_avg'].shape)}")
        out[i] = {"step": st["step"].to(ref["step"].dtype).reshape(ref["step"].shape),
                  "exp_avg": st["exp_avg"].clone(), "exp_avg_sq": st["exp_avg_sq"].clone()}
    return {"state": out, "param_groups": template["param_groups"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("dump")
    p.add_argument("pkl")
    p.add_argument("out")
    p = sub.add_parser("write")
    p.add_argument("dump")
    p.add_argument("run_folder")
    p.add_argument("s", type=int)
    args = parser.parse_args(argv)
    if args.cmd == "dump":
        dump(args.pkl, args.out)
    else:
        write(args.dump, args.run_folder, args.s)
    return 0


if __name__ == "__main__":
    sys.exit(main())
