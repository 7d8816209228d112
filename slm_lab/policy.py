"""`Policy`: a trained session's agent as a plain policy, for use and export outside the lab."""

from __future__ import annotations

import copy
import importlib.util
import json
import logging
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from slm_lab.agent.agent import Agent
from slm_lab.agent.greedy import policy_module
from slm_lab.agent.net import net_util
from slm_lab.env import Env
from slm_lab.lib.error import LabError


class Policy:
    """Actions for observations from a trained agent (made by `slm_lab.load`).

    Observations are the env's raw observations (after the env's own wrappers, such as Atari's
    preprocessing and frame stacking); the run's observation normalisation is applied here.
    `observation_space` / `action_space` are the single-env gymnasium spaces.
    """

    def __init__(self, agent: Agent, env: Env, name: str):
        self.name = name
        self.algorithm = agent.algorithm
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.obs_shape = tuple(env.state_dim)
        self.obs_dtype = np.uint8 if env.is_image else np.float32
        self._obs_norm = env.obs_norm
        self.module = None if not agent.algorithm.nets else \
            policy_module(agent.algorithm, env.obs_norm, env.is_image).eval()

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        """The action for one observation, or actions for a batch (leading dim).

        deterministic: the greedy action (slm_lab.agent.greedy: argmax, or the distribution's
        mode); else a sample of the agent's action policy, as in training.
        """
        x = np.asarray(obs, dtype=self.obs_dtype)
        single = x.shape == self.obs_shape
        if not single and x.shape[1:] != self.obs_shape:
            raise LabError(f"{self.name}: expected an observation of shape {self.obs_shape} or a batch of "
                           f"them, got shape {x.shape}")
        batch = x[None] if single else x
        if deterministic and self.module is None:
            raise LabError(f"{self.name}: {type(self.algorithm).__name__} has no policy net, so no greedy "
                           f"action; use deterministic=False")
        actions = self._greedy(batch) if deterministic else self._sample(batch)
        return actions[0] if single else actions

    def _greedy(self, batch: np.ndarray) -> np.ndarray:
        device = self.module[1].net.device
        with net_util.acting_mode(device):
            return self.module(torch.from_numpy(np.ascontiguousarray(batch)).to(device)).cpu().numpy()

    def _sample(self, batch: np.ndarray) -> np.ndarray:
        states = batch if self._obs_norm is None else self._obs_norm.normalize(batch.astype(np.float32))
        if self.module is None:  # a Random agent acts for as many envs as it was built with
            from slm_lab.agent.algorithm.policy_util import random_action

            return random_action(self.action_space, len(batch)).numpy()
        actions = self.algorithm.act(np.ascontiguousarray(states))
        if hasattr(self.action_space, "low"):  # the env clips Box actions
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        return actions

    def export(self, path: str | Path) -> Path:
        """Write the greedy policy as TorchScript (`.pt`, any other suffix too) or ONNX (`.onnx`,
        with the `onnx` and `onnxscript` packages: the `export` extra). Either takes a float32
        (uint8 for images) batch of raw observations, input `obs` of shape (batch, *obs_shape),
        and gives the actions; its `policy.json` (an extra file; in ONNX, metadata) describes the spaces.

        TorchScript: `torch.jit.load(path)(torch.as_tensor(obs))`, with only torch installed.
        ONNX: `onnxruntime.InferenceSession(path).run(None, {"obs": obs})[0]`, without torch.
        """
        if self.module is None:
            raise LabError(f"{self.name}: {type(self.algorithm).__name__} has no policy net to export")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        module = copy.deepcopy(self.module).cpu().eval()
        for m in module.modules():  # lab nets keep their device as an attribute too
            if isinstance(getattr(m, "device", None), torch.device):
                m.device = torch.device("cpu")
        example = self._example(2)
        if path.suffix == ".onnx":
            self._export_onnx(module, example, path)
        else:  # torch deprecates TorchScript for torch.export, but it is what a bare torch.jit.load runs
            with torch.no_grad(), warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                traced = torch.jit.trace(module, example, check_inputs=[(self._example(3),)])
                torch.jit.save(traced, str(path), _extra_files={"policy.json": json.dumps(self.describe())})
        return path

    def _export_onnx(self, module: nn.Module, example: torch.Tensor, path: Path) -> None:
        """torch's exporter (torch.export, then onnxscript's translation), the batch dim left free,
        the weights inside the one file."""
        missing = [m for m in ("onnx", "onnxscript") if importlib.util.find_spec(m) is None]
        if missing:
            raise LabError(f"exporting {path} to ONNX needs the {' and '.join(missing)} package(s): pip install "
                           f"'slm-lab[export]' (or pip install onnx onnxscript; or export to TorchScript, a .pt path)")
        exporter_log = logging.getLogger("torch.onnx")
        level = exporter_log.level
        exporter_log.setLevel(logging.ERROR)  # its warnings name torchvision ops a policy never has
        try:
            torch.onnx.export(module, (example,), str(path), input_names=["obs"], output_names=["action"],
                              dynamic_shapes=({0: torch.export.Dim("batch")},), external_data=False)
        finally:
            exporter_log.setLevel(level)
        import onnx

        model = onnx.load(str(path))
        onnx.helper.set_model_props(model, {"policy.json": json.dumps(self.describe())})
        onnx.save(model, str(path))

    def _example(self, n: int) -> torch.Tensor:
        rng = np.random.default_rng(0)
        if self.obs_dtype == np.uint8:
            return torch.from_numpy(rng.integers(0, 256, (n, *self.obs_shape), dtype=np.uint8))
        return torch.from_numpy(rng.standard_normal((n, *self.obs_shape)).astype(np.float32))

    def describe(self) -> dict:
        """The policy's spaces in plain numbers (what an exported file records)."""
        info = {"name": self.name, "obs_shape": list(self.obs_shape), "obs_dtype": np.dtype(self.obs_dtype).name,
                "algorithm": type(self.algorithm).__name__}
        if hasattr(self.action_space, "n"):
            info["action"] = {"discrete": int(self.action_space.n)}
        else:
            info["action"] = {"low": self.action_space.low.tolist(), "high": self.action_space.high.tolist()}
        return info

    def __repr__(self) -> str:
        return f"Policy({self.name}: {type(self.algorithm).__name__}, obs {self.obs_shape}, actions {self.action_space})"
