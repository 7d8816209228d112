"""`enjoy@`: replay a trained session's best checkpoint without training, optionally on video."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment import checkpoint
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger
from slm_lab.lib.error import LabError
from slm_lab.spec import Spec

log = logger.get_logger(__name__)


def session_spec_path(target: str, spec_file: str) -> Path:
    """`enjoy@X`: X is a session spec file, or a prename like `name_t0_s0` beside SPEC_FILE."""
    for path in (Path(target), Path(spec_file).parent / f"{target}_spec.json"):
        if path.is_file():
            return path
    raise LabError(f"enjoy@{target}: no session spec file {target} (nor {target}_spec.json beside {spec_file})")


def enjoy(spec: Spec, spec_path: Path, episodes: int, record: bool) -> list[float]:
    """Run `episodes` episodes with the best checkpoint of the session `spec_path` names."""
    run_dir = RunDir(spec_path.parent)
    prename = spec_path.name.removesuffix("_spec.json")
    spec = spec.model_copy(deep=True)
    spec.env.num_envs = 1
    env = make_env(spec.env, seed=0, render_mode="rgb_array" if record else None)
    agent = Agent(spec, env)
    prepath = run_dir.path("model", f"{prename}_ckpt-best")
    _load(agent, env, str(prepath), run_dir.path("model", f"{prename}_resume.pt"))
    returns, frames = _play(agent, env, episodes, record)
    for i, ret in enumerate(returns):
        print(f"{prename} episode {i}: return {ret:.2f}")
    print(f"{prename}: mean return {np.mean(returns):.2f} over {episodes} episodes")
    if record:
        video = run_dir.path("", f"{prename}_enjoy.mp4")
        _write_video(frames, video, env.u_env.metadata.get("render_fps", 30))
        print(f"video: {video}")
    env.close()
    return returns


def _load(agent: Agent, env, prepath: str, resume_path: Path) -> None:
    try:
        agent.load(prepath)
    except FileNotFoundError as err:
        raise LabError(f"no checkpoint to enjoy: {err.filename} does not exist") from err
    except Exception as err:  # noqa: BLE001 - any unreadable checkpoint means the same to the user
        raise LabError(f"checkpoint {prepath}_*.pt is corrupt or does not fit the spec ({err})") from err
    if env.obs_norm is not None and resume_path.exists():  # the statistics the policy was trained on
        env.load_state_dict({**checkpoint.load(resume_path)["env"], "clock": env.clock.state_dict()})


@torch.no_grad()
def _play(agent: Agent, env, episodes: int, record: bool) -> tuple[list[float], list[np.ndarray]]:
    returns, frames = [], []
    state = env.reset()
    while len(returns) < episodes:
        if record:
            frames.append(env.u_env.envs[0].render())
        state, _, terminated, truncated, _ = env.step(agent.act(state))
        if terminated[0] or truncated[0]:
            returns.append(float(env.last_returns[0]))
    return returns, frames


def _write_video(frames: list[np.ndarray], path: Path, fps: int) -> None:
    import imageio.v2 as imageio

    imageio.mimwrite(path, frames, fps=fps, macro_block_size=1)
