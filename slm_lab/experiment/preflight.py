"""What a valid spec still asks of its env, checked before the run folder is made.

The env is built once (so a custom env module is imported once, and its spaces are known) and
the agent on it: an algorithm that does not fit the action space (DQN on a Box), a net that does
not fit the observations (ConvNet on vectors) or an action_pdtype of the other kind of space
ends as one error line before any session starts, instead of once per crashed session.
"""

from __future__ import annotations

import contextlib
import logging
import traceback
from collections.abc import Iterator

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment.trackers import check_trackers
from slm_lab.lib import logger
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.validate import Spec

log = logger.get_logger(__name__)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """The probe's env and agent log what the sessions will log again: only warnings are shown."""
    root = logging.getLogger("slm_lab")
    level = root.level
    root.setLevel(max(level, logging.WARNING))
    try:
        yield
    finally:
        root.setLevel(level)


def check_runnable(spec: Spec) -> None:
    """Build the spec's env and agent once, on the CPU, and close them; a SpecError naming the spec
    file and name if they do not fit; first, that the packages of its `meta.trackers` are installed."""
    check_trackers(spec)
    probe = spec.model_copy(deep=True)
    for net_spec in (probe.agent.net, probe.agent.critic_net):
        if net_spec is not None and getattr(net_spec, "gpu", False):
            net_spec.gpu = False  # no CUDA context in the lab's main process; devices do not change fit
    with _quiet():
        try:
            _build(probe)
        except LabError as err:
            raise SpecError(str(err), file=spec.spec_file, spec_name=spec.name) from err


def _build(spec: Spec) -> None:
    env = make_env(spec.env, seed=0)
    try:
        Agent(spec, env)
    except LabError:
        raise
    except Exception as err:  # noqa: BLE001 - a valid spec whose parts do not fit together
        log.debug(traceback.format_exc())
        raise LabError(f"{spec.agent.algorithm.name} cannot be built on env {spec.env.name} (observations "
                       f"{env.state_dim}, actions {env.action_space}): {type(err).__name__}: {err}") from err
    finally:
        env.close()
