"""A trained algorithm's greedy policy as a torch module: states → the action it rates best.

Discrete actions: argmax of the logits (policy-gradient and SAC nets) or of the Q-values
(SARSA, DQN). Box actions: the mode of the action distribution, i.e. the Normal's (Gumbel's,
MultivariateNormal's) loc; the Beta's mean (its mode is undefined near concentration 1),
rescaled onto the Box; SAC's center + scale · tanh(loc). Then clipped to the Box, as the env
clips every action. `enjoy@` / `eval@` play it and `slm_lab.Policy` exports it with
`ObsNormalizer` in front, so that an exported policy takes the env's raw observations.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from slm_lab.agent.algorithm.sac import SoftActorCritic
from slm_lab.agent.net import net_util
from slm_lab.env.normalize import RunningNorm
from slm_lab.lib.error import LabError


class GreedyActor(nn.Module):
    """forward(states) → greedy actions: int64 (batch,) for Discrete, float32 (batch, dim) for a Box.

    The algorithm's own policy net is used, not a copy: the actor follows it as it trains.
    """

    def __init__(self, algorithm):
        super().__init__()
        if getattr(algorithm, "net", None) is None or not algorithm.nets:
            raise LabError(f"{type(algorithm).__name__} has no policy net, so no greedy action")
        self.net = algorithm.net
        self.shared = bool(getattr(algorithm, "shared", False))  # a shared actor-critic net adds V
        space = algorithm.env.action_space
        self.discrete = isinstance(space, spaces.Discrete)
        self.mode = "argmax" if self.discrete else self._box_mode(algorithm)
        if not self.discrete:
            low, high = (torch.as_tensor(b, dtype=torch.float32) for b in (space.low, space.high))
            self.register_buffer("low", low)
            self.register_buffer("high", high)
        self.to(self.net.device)

    @staticmethod
    def _box_mode(algorithm) -> str:
        if isinstance(algorithm, SoftActorCritic):
            return "tanh"
        pdtype = algorithm.algorithm_spec.action_pdtype
        return "beta" if pdtype == "Beta" else "loc"

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        out = self.net(states)
        if self.shared:  # [pdparam..., value]: the pdparam heads, as ActorCritic.forward splits them
            out = out[0] if len(out) == 2 else out[:-1]
        if self.discrete:
            return out.argmax(dim=-1)
        loc, raw = out if isinstance(out, (list, tuple)) else out.chunk(2, dim=-1)
        if self.mode == "tanh":
            action = (self.high + self.low) / 2 + (self.high - self.low) / 2 * torch.tanh(loc)
        elif self.mode == "beta":
            alpha, beta = 1.0 + F.softplus(loc), 1.0 + F.softplus(raw)
            action = self.low + (self.high - self.low) * alpha / (alpha + beta)
        else:
            action = loc
        return torch.clamp(action, self.low, self.high)

    def act(self, state: np.ndarray) -> np.ndarray:
        """What Agent.act gives, greedily: actions for a batch of env states (already normalised)."""
        with net_util.acting_mode(self.net.device):
            return self(torch.from_numpy(state).to(self.net.device)).cpu().numpy()


class ObsNormalizer(nn.Module):
    """The env's own observation processing (Env._process_obs): float32, then the training run's
    frozen running mean/std normalisation and clip where the spec had `normalize_state`; images
    without normalisation stay uint8 for the ConvNet to scale."""

    def __init__(self, obs_norm: RunningNorm | None, keep_uint8: bool):
        super().__init__()
        self.keep_uint8 = keep_uint8 and obs_norm is None
        self.normalize = obs_norm is not None
        if obs_norm is not None:
            self.register_buffer("mean", torch.as_tensor(obs_norm.mean, dtype=torch.float32))
            self.register_buffer("inv_std", torch.as_tensor(1.0 / np.sqrt(obs_norm.var + obs_norm.eps),
                                                            dtype=torch.float32))
            self.clip = float(obs_norm.clip)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if self.keep_uint8:
            return obs
        x = obs.to(torch.float32)
        if self.normalize:
            x = torch.clamp((x - self.mean) * self.inv_std, -self.clip, self.clip)
        return x


def policy_module(algorithm, obs_norm: RunningNorm | None, is_image: bool) -> nn.Sequential:
    """Raw env observations → greedy actions, in one module that needs only torch to run."""
    greedy = GreedyActor(algorithm)
    return nn.Sequential(ObsNormalizer(obs_norm, is_image), greedy).to(greedy.net.device)
