"""Target networks (Mnih et al. 2015), shared by the DQN family and SAC: frozen copies of online
nets that follow them, by the net spec's keys.

- "replace": target ← net, every `update_frequency` frames;
- "polyak": target ← polyak_coef · net + (1 − polyak_coef) · target (net_util.polyak_update).

When they follow is the algorithm's: the DQN family updates at every multiple of
`update_frequency` frames (either type), SAC after every gradient step (polyak) or at the
multiples (replace). CrossQ has none (an empty `TargetNets`). The algorithms read the net
spec's update keys themselves, so the keys each reads are visible in its code.
"""

from __future__ import annotations

from torch import nn

from slm_lab.agent.net import NETS, net_util, weights


def target_copies(nets: list[nn.Module], net_spec, in_dim, out_dim, spectral_norm: bool = False) -> list[nn.Module]:
    """A target for each online net, built alike (the same spectral-norm layers, so that copy
    and polyak pair the weights), starting as a copy, with no gradients."""
    targets = [NETS[net_spec.type](net_spec, in_dim, out_dim) for _ in nets]
    for net, target in zip(nets, targets):
        if spectral_norm:
            weights.spectral_norm_penultimate(target)
        net_util.copy(net, target)
        target.requires_grad_(False)
    return targets


class TargetNets:
    """(online, target) pairs and the net spec's update keys, which the algorithm hands over."""

    def __init__(self, pairs: list[tuple[nn.Module, nn.Module]], update_type: str = "replace",
                 update_frequency: int | float = 1, polyak_coef: float = 0.0):
        self.pairs = pairs
        self.update_type, self.update_frequency, self.polyak_coef = update_type, update_frequency, polyak_coef

    @property
    def targets(self) -> list[nn.Module]:
        return [target for _, target in self.pairs]

    def due(self, frame: int, num_envs: int) -> bool:
        """Whether the last vector step (num_envs frames) passed a multiple of update_frequency."""
        freq = self.update_frequency
        return frame // freq > (frame - num_envs) // freq

    def update(self) -> None:
        for net, target in self.pairs:
            if self.update_type == "replace":
                net_util.copy(net, target)
            else:
                net_util.polyak_update(net, target, self.polyak_coef)

    def state_dict(self) -> list[dict]:
        return [target.state_dict() for target in self.targets]

    def load_state_dict(self, state: list[dict]) -> None:
        for target, sd in zip(self.targets, state):
            target.load_state_dict(sd)
