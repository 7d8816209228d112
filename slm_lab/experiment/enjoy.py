"""`enjoy@` and `eval@`: play a trained session's best checkpoint without training, greedily unless
asked to sample (`--stochastic`)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from slm_lab.agent.agent import Agent
from slm_lab.agent.greedy import GreedyActor
from slm_lab.env import Env, make_env
from slm_lab.experiment import checkpoint
from slm_lab.experiment.evaluate import EVAL_SEED_OFFSET, run_episodes
from slm_lab.experiment.random_baseline import get_random_baseline
from slm_lab.experiment.run_data import SPEC_SUFFIX, RunDir
from slm_lab.lib import util
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import Spec


CHECKPOINTS = {"best": True, "last": False}  # model files: the best eval checkpoint's, the last one's


def session_spec_path(mode: str, spec_file: str) -> Path:
    """`enjoy@X`: X is a session spec file, or a prename like `name_t0_s0` beside SPEC_FILE."""
    target = mode.partition("@")[2]
    for path in (Path(target), Path(spec_file).parent / f"{target}{SPEC_SUFFIX}"):
        if path.is_file():
            return path
    raise LabError(f"{mode}: no session spec file {target} (nor {target}{SPEC_SUFFIX} beside {spec_file})")


def enjoy(spec: Spec, spec_path: Path, episodes: int, record: bool, stochastic: bool = False) -> list[float]:
    """Play `episodes` episodes, print their returns, and with `record` write an MP4."""
    run_dir, prename = RunDir(spec_path.parent), spec_path.name.removesuffix(SPEC_SUFFIX)
    agent, env = trained_agent(spec, run_dir, prename, num_envs=1, render=record)
    actor, how = _actor(agent, stochastic)
    print(f"{prename}: playing the best checkpoint {how}")
    returns, frames = run_episodes(actor, env, episodes, render=record)
    for i, ret in enumerate(returns):
        print(f"{prename} episode {i}: return {ret:.2f}")
    print(f"{prename}: mean return {np.mean(returns):.2f} over {episodes} episodes")
    if record:
        video = run_dir.enjoy_video(prename)
        _write_video(frames, video, env.u_env.metadata.get("render_fps", 30))
        print(f"video: {video}")
    env.close()
    return returns


def evaluate(spec: Spec, spec_path: Path, episodes: int, stochastic: bool = False) -> dict:
    """Score the best checkpoint over `episodes` fresh episodes into info/{prename}_eval_metrics.json."""
    run_dir, prename = RunDir(spec_path.parent), spec_path.name.removesuffix(SPEC_SUFFIX)
    agent, env = trained_agent(spec, run_dir, prename, num_envs=spec.env.num_envs, render=False)
    actor, how = _actor(agent, stochastic)
    returns = np.array(run_episodes(actor, env, episodes)[0])
    env.close()
    metrics = {"episodes": episodes, "greedy": isinstance(actor, GreedyActor),
               "mean_return": returns.mean(), "std_return": returns.std(),
               "min_return": returns.min(), "max_return": returns.max(),
               "strength": returns.mean() - get_random_baseline(env.name)}
    path = run_dir.eval_metrics(prename)
    util.atomic_write_json(path, metrics)
    print(f"{prename}: mean return {metrics['mean_return']:.2f} ± {metrics['std_return']:.2f} over "
          f"{episodes} episodes, played {how} → {path}")
    return metrics


def _actor(agent: Agent, stochastic: bool) -> tuple[Agent | GreedyActor, str]:
    """What plays: the greedy policy by default, else the agent's own action policy; and how, in words."""
    if stochastic:
        return agent, f"stochastically (its action policy '{agent.algorithm.algorithm_spec.action_policy}')"
    if not agent.algorithm.nets:
        return agent, f"as it acts ({agent.algorithm.algorithm_spec.name} has no policy net to be greedy with)"
    return GreedyActor(agent.algorithm).eval(), "greedily (the best-rated action; --stochastic samples instead)"


def trained_agent(spec: Spec, run_dir: RunDir, prename: str, num_envs: int, render: bool = False,
                  checkpoint_name: str = "best") -> tuple[Agent, Env]:
    """The agent of a checkpoint ("best", or "last": the latest eval checkpoint's model files) on a
    fresh env, set to act as its training left it."""
    if checkpoint_name not in CHECKPOINTS:
        raise LabError(f"checkpoint '{checkpoint_name}': expected one of {', '.join(CHECKPOINTS)}")
    trained_num_envs = spec.env.num_envs
    spec = spec.model_copy(deep=True)
    spec.env.num_envs = num_envs
    env = make_env(spec.env, seed=EVAL_SEED_OFFSET, render_mode="rgb_array" if render else None,
                   training=False)
    agent = Agent(spec, env)
    prepath = str(run_dir.model_prepath(prename, best=CHECKPOINTS[checkpoint_name]))
    try:
        agent.load(prepath)
    except FileNotFoundError as err:
        raise LabError(f"no checkpoint to play: {err.filename} does not exist") from err
    except Exception as err:  # noqa: BLE001 - any unreadable checkpoint means the same to the user
        raise LabError(f"checkpoint {prepath}_*.pt is corrupt or does not fit the spec ({err})") from err
    resume_path = run_dir.resume_file(prename)
    resume = checkpoint.load(resume_path) if resume_path.exists() else None
    if env.obs_norm is not None and resume is not None:  # the statistics the policy was trained on
        env.obs_norm.load_state_dict(resume["env"]["obs_norm"])
        env.obs_norm.frozen = True
    # the clock at the frame training reached (max_frame without a resume checkpoint), so that
    # decay schedules (ε, τ) hold their last values and SAC's random warm-up is over, as in training
    frame = resume["env"]["clock"]["t"] * trained_num_envs if resume is not None else spec.env.max_frame
    env.clock.t = -(-frame // num_envs)
    agent.algorithm.update()
    return agent, env


def _write_video(frames: list[np.ndarray], path: Path, fps: int) -> None:
    import imageio.v2 as imageio

    # libx264 encodes only even sizes (with an odd one it writes an empty file and no error)
    h, w = frames[0].shape[:2]
    if h % 2 or w % 2:
        pad = [(0, h % 2), (0, w % 2)] + [(0, 0)] * (frames[0].ndim - 2)
        frames = [np.pad(f, pad, mode="edge") for f in frames]
    # the encoder writes as it goes: into a temp file, renamed when whole
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    imageio.mimwrite(tmp, frames, fps=fps, macro_block_size=1)
    os.replace(tmp, path)
