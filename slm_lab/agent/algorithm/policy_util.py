"""Action distributions, action policies and decay schedules (book ch. 2 and 4).

Everything is batched over the leading dim num_envs: one call gives one action per env,
with no `.item()` and no Python loop over envs.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import distributions as D

from slm_lab.lib import math_util
from slm_lab.lib.error import LabError
from slm_lab.spec.base import ScheduleSpec

# log-std is clamped before exp so that a diverging net cannot give 0 or inf scale (CleanRL range)
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
# torch's per-construction argument checks cost 10% of a PPO minibatch step on CartPole; the lab
# already stops at the first non-finite loss or gradient norm (NonFiniteError), so they are off
NO_CHECKS = {"validate_args": False}


class Categorical(D.Categorical):
    """torch's Categorical from logits, built and sampled with fewer kernels (the act and loss path).

    The logits are normalised by one log_softmax (torch's logsumexp runs six kernels), and a
    sample is a Gumbel-max draw, argmax(logits − log E) with E ~ Exp(1): exact, and 2× faster
    than torch's multinomial on a batch of envs. log_prob, entropy and probs are torch's.
    """

    def __init__(self, logits: torch.Tensor, validate_args: bool | None = None):
        # what D.Categorical.__init__ sets, less its logsumexp
        self.logits = self._param = F.log_softmax(logits, dim=-1)
        self._num_events = logits.shape[-1]
        D.Distribution.__init__(self, logits.shape[:-1], validate_args=validate_args)

    def sample(self, sample_shape: torch.Size = torch.Size()) -> torch.Tensor:
        shape = torch.Size(sample_shape) + self.logits.shape
        with torch.no_grad():
            noise = torch.empty(shape, dtype=self.logits.dtype, device=self.logits.device).exponential_()
            return (self.logits - noise.log()).argmax(dim=-1)


class Argmax(Categorical):
    """The greedy policy as a distribution: sample() is argmax of logits (DQN's greedy action).

    log_prob and entropy are those of softmax(logits), so they stay informative for logging.
    """

    def sample(self, sample_shape: torch.Size = torch.Size()) -> torch.Tensor:
        greedy = self.logits.argmax(dim=-1)
        return greedy.expand(torch.Size(sample_shape) + greedy.shape)


class GumbelSoftmax(D.RelaxedOneHotCategorical):
    """Gumbel-softmax relaxation (Jang et al. 2017) at temperature 1.

    sample() gives hard action indices; rsample() the relaxed one-hot for reparameterised
    gradients (discrete SAC). log_prob and entropy are those of the underlying Categorical.
    """

    def __init__(self, logits: torch.Tensor, validate_args: bool | None = None):
        super().__init__(torch.tensor(1.0, device=logits.device), logits=logits,
                         validate_args=validate_args)

    def sample(self, sample_shape: torch.Size = torch.Size()) -> torch.Tensor:
        return super().sample(sample_shape).argmax(dim=-1)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        return Categorical(self.logits, **NO_CHECKS).log_prob(value)

    def entropy(self) -> torch.Tensor:
        return Categorical(self.logits, **NO_CHECKS).entropy()


class BoxBeta(D.TransformedDistribution):
    """Independent Betas rescaled onto a Box: a = low + (high − low) · x, x ~ Beta(α, β) (Chou
    et al. 2017), so the samples, and the actions the memory keeps, are the env's own.

    log_prob includes the rescaling's log-Jacobian, and H(a) = H(x) + Σ log(high − low).
    """

    def __init__(self, concentration1: torch.Tensor, concentration0: torch.Tensor, low: torch.Tensor,
                 high: torch.Tensor):
        base = D.Independent(D.Beta(concentration1, concentration0, **NO_CHECKS), 1, **NO_CHECKS)
        super().__init__(base, [D.AffineTransform(low, high - low, event_dim=1)], **NO_CHECKS)
        self._log_scale = (high - low).log().sum()

    def entropy(self) -> torch.Tensor:
        return self.base_dist.entropy() + self._log_scale


DISCRETE_PDS = {"Categorical": Categorical, "Argmax": Argmax, "GumbelSoftmax": GumbelSoftmax}
CONTINUOUS_PDS = {"Normal": D.Normal, "Beta": BoxBeta, "MultivariateNormal": D.MultivariateNormal,
                  "Gumbel": D.Gumbel}
DEFAULT_PDTYPE = {spaces.Discrete: "Categorical", spaces.Box: "Normal"}
ACTION_POLICIES = ("default", "random", "epsilon_greedy", "boltzmann")
DECAY_KWARGS = {"rate_decay": ("decay_rate", "frequency"), "periodic_decay": ("frequency",)}


def _space_kind(action_space: spaces.Space) -> type[spaces.Space]:
    """Discrete or Box; other spaces (MultiDiscrete, Dict...) are not supported yet."""
    if isinstance(action_space, spaces.Discrete):
        if action_space.start != 0:
            raise LabError(f"action space {action_space}: Discrete with start != 0 is not supported")
        return spaces.Discrete
    if isinstance(action_space, spaces.Box):
        if len(action_space.shape) != 1:
            raise LabError(f"action space {action_space}: only 1-D Box action spaces are supported")
        return spaces.Box
    raise LabError(f"action space {action_space} is not supported; use Discrete or a 1-D Box")


def _resolve_pdtype(action_pdtype: str, action_space: spaces.Space) -> tuple[str, bool]:
    """(pdtype name with 'default' resolved, is_discrete). A constant of the spec and the env,
    which `prepare_for_compile` marks so that torch.compile reads it once instead of tracing
    the space's numpy fields into its graph."""
    kind = _space_kind(action_space)
    name = DEFAULT_PDTYPE[kind] if action_pdtype == "default" else action_pdtype
    options = DISCRETE_PDS if kind is spaces.Discrete else CONTINUOUS_PDS
    if name not in options:
        raise LabError(f"action_pdtype '{action_pdtype}' does not fit action space {action_space}; "
                       f"options: {['default', *options]}")
    return name, kind is spaces.Discrete


def prepare_for_compile() -> None:
    """Mark this module's constants of the spec and the env for torch.compile, before an
    algorithm compiles a function that builds action distributions. Marked here, on demand,
    not at import: marking loads torch._dynamo, 2 s added to every command."""
    torch.compiler.assume_constant_result(_resolve_pdtype)


def get_action_pd_cls(action_pdtype: str, action_space: spaces.Space) -> type[D.Distribution]:
    """The distribution class for an action_pdtype ('default': Categorical or Normal)."""
    name, is_discrete = _resolve_pdtype(action_pdtype, action_space)
    return (DISCRETE_PDS if is_discrete else CONTINUOUS_PDS)[name]


def get_pdparam_dim(action_pdtype: str, action_space: spaces.Space) -> int | list[int]:
    """The net's out_dim: n logits for Discrete, [dim, dim] heads (loc, raw scale) for a Box."""
    _, is_discrete = _resolve_pdtype(action_pdtype, action_space)
    if is_discrete:
        return int(action_space.n)
    dim = int(action_space.shape[0])
    return [dim, dim]


def _split_pdparam(pdparam: torch.Tensor | list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """[loc, raw_scale] from a two-head list, or from one tensor whose last dim is 2 * dim."""
    if isinstance(pdparam, (list, tuple)):
        loc, raw = pdparam
        return loc, raw
    loc, raw = pdparam.chunk(2, dim=-1)
    return loc, raw


def init_action_pd(action_pdtype: str, action_space: spaces.Space,
                   pdparam: torch.Tensor | list[torch.Tensor]) -> D.Distribution:
    """Build the action distribution from the net's output (book ch. 2.4).

    Discrete: pdparam are logits (num_envs, n). Box: pdparam is [loc, raw_scale], each
    (num_envs, dim); Normal/Gumbel/MultivariateNormal scale = exp(clamp(raw, -5, 2)), Beta
    concentrations = 1 + softplus(raw) (unimodal), its samples rescaled onto the Box (BoxBeta).
    Box distributions are over the whole action vector: log_prob and entropy are (num_envs,).
    """
    name, is_discrete = _resolve_pdtype(action_pdtype, action_space)
    if is_discrete:
        return DISCRETE_PDS[name](logits=pdparam, **NO_CHECKS)
    a, raw = _split_pdparam(pdparam)
    if name == "Beta":
        low, high = (torch.as_tensor(b, dtype=a.dtype, device=a.device) for b in (action_space.low, action_space.high))
        if not (torch.isfinite(low).all() and torch.isfinite(high).all()):
            raise LabError(f"action_pdtype 'Beta' needs a bounded Box, got {action_space}")
        return BoxBeta(1.0 + F.softplus(a), 1.0 + F.softplus(raw), low, high)
    scale = raw.clamp(LOG_STD_MIN, LOG_STD_MAX).exp()
    if name == "MultivariateNormal":
        return D.MultivariateNormal(a, scale_tril=torch.diag_embed(scale), **NO_CHECKS)
    return D.Independent(CONTINUOUS_PDS[name](a, scale, **NO_CHECKS), 1, **NO_CHECKS)


def entropy_bonus(pd: D.Distribution, coef: float) -> torch.Tensor | float:
    """β · mean H[π], the bonus a policy loss subtracts; 0 when β = 0, with no entropy in the graph."""
    return coef * pd.entropy().mean() if coef != 0 else 0.0


class EntropyBonus:
    """The policy-gradient algorithms' entropy bonus and its logging, in one place.

    `bonus(pd)` is β · mean H[π] with β the `coef` schedule's value; the training (mini)batch's
    policy is kept so that `entropy`, its mean entropy, is computed only when logged (PPO's
    epochs then do not each compute one).
    """

    def __init__(self, coef: Schedule):
        self.coef = coef
        self.pd: D.Distribution | None = None

    def __call__(self, pd: D.Distribution) -> torch.Tensor | float:
        self.pd = pd
        return entropy_bonus(pd, self.coef.val)

    @property
    def entropy(self) -> torch.Tensor:
        """Mean entropy of the last training batch's policy (nan before any training)."""
        if self.pd is None:
            return torch.tensor(float("nan"))
        with torch.no_grad():
            return self.pd.entropy().mean()

    def metrics(self) -> dict[str, float]:
        return {"entropy": float(self.entropy), "entropy_coef": self.coef.val}


def _first(pdparam: torch.Tensor | list[torch.Tensor]) -> torch.Tensor:
    """The first head of pdparam: its leading dim is num_envs, its device the net's."""
    return pdparam[0] if isinstance(pdparam, (list, tuple)) else pdparam


def random_action(action_space: spaces.Space, num_envs: int,
                  device: torch.device | str = "cpu") -> torch.Tensor:
    """Uniform random actions (num_envs, ...) from torch's RNG, so torch.manual_seed fixes them.

    Box dims with an infinite bound are sampled from a standard normal, as gymnasium does.
    """
    if _space_kind(action_space) is spaces.Discrete:
        return torch.randint(int(action_space.n), (num_envs,), device=device)
    low = torch.as_tensor(action_space.low, dtype=torch.float32, device=device)
    high = torch.as_tensor(action_space.high, dtype=torch.float32, device=device)
    bounded = torch.isfinite(low) & torch.isfinite(high)
    uniform = low + (high - low) * torch.rand((num_envs, *low.shape), device=device)
    return torch.where(bounded, uniform, torch.randn_like(uniform))


def _require_discrete(action_policy: str, action_space: spaces.Space) -> None:
    if _space_kind(action_space) is not spaces.Discrete:
        raise LabError(f"action_policy '{action_policy}' needs a Discrete action space, "
                       f"got {action_space}")


def sample_action(action_policy: str, action_pdtype: str, action_space: spaces.Space,
                  pdparam: torch.Tensor | list[torch.Tensor], explore_var: float) -> torch.Tensor:
    """One action per env (book ch. 4.4 policies).

    - default: sample from the action pd.
    - random: uniform random actions (explore_var unused).
    - epsilon_greedy: per env, a uniform random action with probability explore_var (epsilon),
      else argmax of pdparam (Q-values). Discrete only.
    - boltzmann: sample from softmax(pdparam / tau), tau = explore_var; it is always a
      Categorical over the scaled logits, whatever the pdtype. Discrete only.
    """
    if action_policy == "default":
        return init_action_pd(action_pdtype, action_space, pdparam).sample()
    if action_policy == "random":
        head = _first(pdparam)
        return random_action(action_space, head.shape[0], head.device)
    if action_policy == "boltzmann":
        _require_discrete(action_policy, action_space)
        return Categorical(pdparam / explore_var, **NO_CHECKS).sample()
    if action_policy == "epsilon_greedy":
        _require_discrete(action_policy, action_space)
        greedy = pdparam.argmax(dim=-1)
        explore = torch.rand(greedy.shape, device=greedy.device) < explore_var
        rand = torch.randint_like(greedy, int(action_space.n))
        return torch.where(explore, rand, greedy)
    raise LabError(f"unknown action_policy '{action_policy}'; options: {list(ACTION_POLICIES)}")


class Schedule:
    """A value decayed over steps by the decay function the spec names (book ch. 4.4.1).

    With no spec the value is fixed at `default` (e.g. explore_var of a policy that
    does not explore, or an entropy_coef left out of the spec).
    """

    def __init__(self, schedule_spec: ScheduleSpec | None, default: float = 0.0):
        self.spec = schedule_spec
        self.val = default if schedule_spec is None else schedule_spec.start_val
        if schedule_spec is not None:
            self._fn = getattr(math_util, schedule_spec.name)
            # unset frequency/decay_rate keep the decay function's own defaults
            self._kwargs = {k: getattr(schedule_spec, k)
                            for k in DECAY_KWARGS.get(schedule_spec.name, ())
                            if getattr(schedule_spec, k) is not None}

    def update(self, step: int) -> float:
        """Set and return the value at `step` (a clock count: frame, or epi where the spec says)."""
        s = self.spec
        if s is not None and s.name != "no_decay":
            end_val = s.start_val if s.end_val is None else s.end_val
            self.val = float(self._fn(s.start_val, end_val, s.start_step, s.end_step, step,
                                      **self._kwargs))
        return self.val

    def state_dict(self) -> dict[str, float]:
        return {"val": self.val}

    def load_state_dict(self, state: dict[str, float]) -> None:
        self.val = state["val"]
