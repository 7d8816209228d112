"""Weight settings applied to a built net: the actor/critic head stds and spectral norm.

Both follow the original lab's v5 (net_util.init_tails and apply_spectral_norm_penultimate).
"""

from __future__ import annotations

from torch import nn

from slm_lab.lib import logger
from slm_lab.lib.error import LabError

log = logger.get_logger(__name__)


def init_heads(heads: nn.ModuleList, actor_std: float | None, critic_std: float | None) -> None:
    """Re-initialise the first head's Linear orthogonally with gain actor_std and the last
    head's with critic_std, biases 0 (CleanRL's layer_init: 0.01 gives a near-uniform first
    policy, 1.0 an unscaled value).

    Only nets with two heads or more, as in the original: with one head nothing changes. So
    the "actor" and "critic" heads are the first and last of out_dim: logits and value of a
    shared actor-critic, loc and scale of a Gaussian policy.
    """
    if len(heads) < 2:
        return
    for head, std in ((heads[0], actor_std), (heads[-1], critic_std)):
        if std is None:
            continue
        for m in head.modules():
            if isinstance(m, nn.Linear):
                nn.init.orthogonal_(m.weight, gain=std)
                nn.init.zeros_(m.bias)


def spectral_norm_penultimate(net: nn.Module) -> None:
    """Spectral norm (Miyato et al. 2018) on the net's second-to-last Linear, the last one
    before the output head: it bounds a critic's Lipschitz constant without smoothing the
    output layer (Gogianu et al. 2021). The Linear's weight Parameter becomes `weight_orig`
    (the same tensor, so an optimiser built before keeps training it).
    """
    linears = [name for name, m in net.named_modules() if isinstance(m, nn.Linear)]
    if len(linears) < 2:
        raise LabError(f"spectral_norm needs a net with 2 Linear layers or more; "
                       f"{type(net).__name__} has {len(linears)}")
    *path, attr = linears[-2].split(".")
    parent = net.get_submodule(".".join(path))
    setattr(parent, attr, nn.utils.spectral_norm(getattr(parent, attr)))
    # weight_orig is registered last: a parameter list cached before (Net.param_list) would
    # now be in another order than a target net's, and copy() pairs them by position
    net.__dict__.pop("_param_list", None)
    log.info(f"spectral norm on {type(net).__name__}.{linears[-2]}")
