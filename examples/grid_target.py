"""GridTarget: walk to a target on a small grid. A custom environment designed along the
guidelines of the book's Part IV (ch. 14 states, 15 actions, 16 rewards, 17 transition function).

The agent (A) and the target (T) sit on distinct cells of a `size` × `size` grid; each step the
agent moves one cell; the episode ends when it stands on the target.

    . . . . .
    . A . . .
    . . . . .      size 5: the agent needs 4 steps here (Manhattan distance)
    . . . T .
    . . . . .

Design choices
--------------
State (ch. 14). A float32 vector of 4 numbers, each in [-1, 1]:
``[x_agent, y_agent, x_target - x_agent, y_target - y_agent] / (size - 1)``.
It is complete (agent, target and walls are determined by it, so the problem is Markov) and
compact: the relative offset is what the policy needs and makes it translation-invariant, the
absolute position tells where the walls are. A one-hot image of the grid (size²·2 numbers) would
carry the same information in a form a small MLP learns from more slowly. Scaling to [-1, 1]
keeps the inputs in the range the nets' initialisations assume, without state normalisation.

Action (ch. 15). ``Discrete(4)``: up, down, left, right. Complete (every cell is reachable) and
minimal: no no-op (it could only waste time) and no diagonal moves. Discrete actions suit every
algorithm of the lab (REINFORCE, SARSA, DQN, A2C, PPO).

Reward (ch. 16). +1 on reaching the target, -``step_cost`` (0.04) on every other step.
The goal reward is what the designer wants; the small step cost makes shorter paths better
(a discount alone would too, but more weakly) and keeps the return bounded:
optimal ≈ 1 - 0.04·(distance - 1), about 0.9 on average on 5×5; a random walk that never arrives
gets -0.04·max_steps = -1.2. Rewards are not shaped by distance: such shaping invites agents to
exploit it (hover near the target) unless it is potential-based; this task needs none.

Transition function (ch. 17). Deterministic moves; a move into a wall leaves the agent where it
is. Start and target are drawn uniformly (distinct cells) at every reset from the env's seeded
RNG, so the agent must learn a general policy rather than one path, and runs are reproducible.
The episode *terminates* on the target (no bootstrapping past it) and is *truncated* at
``max_steps`` (4·size·1.5 = 30 on 5×5) by gymnasium's TimeLimit: a time limit is not part of the
task, so learners bootstrap through it. ``slip`` > 0 makes the transition stochastic: with that
probability the move is a uniformly random one (a test of robustness; 0 by default).

Use it from a spec in one of two forms (run from the repo root, which the lab puts on sys.path):
``"env": {"name": "examples.grid_target:GridTarget-v0"}`` (gymnasium's ``module:EnvId`` form: the
module is imported, which registers the id) or ``"examples.grid_target:GridTarget"`` (the class).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

MOVES = np.array([[0, -1], [0, 1], [-1, 0], [1, 0]])  # up, down, left, right as (dx, dy)


class GridTarget(gym.Env):
    """Reach the target cell of a size × size grid; see the module docstring for the design."""

    metadata = {"render_modes": ["ansi"]}

    def __init__(self, size: int = 5, step_cost: float = 0.04, slip: float = 0.0, render_mode: str | None = None):
        if size < 2:
            raise ValueError(f"size must be at least 2, got {size}")
        self.size, self.step_cost, self.slip = size, step_cost, slip
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.action_space = gym.spaces.Discrete(len(MOVES))
        self.agent = np.zeros(2, dtype=np.int64)
        self.target = np.zeros(2, dtype=np.int64)

    def _obs(self) -> np.ndarray:
        return (np.concatenate([self.agent, self.target - self.agent]) / (self.size - 1)).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cells = self.np_random.choice(self.size * self.size, size=2, replace=False)
        self.agent = np.array(divmod(int(cells[0]), self.size))
        self.target = np.array(divmod(int(cells[1]), self.size))
        return self._obs(), {"distance": int(np.abs(self.target - self.agent).sum())}

    def step(self, action):
        action = int(action)
        if self.slip and self.np_random.random() < self.slip:
            action = int(self.np_random.integers(len(MOVES)))
        self.agent = np.clip(self.agent + MOVES[action], 0, self.size - 1)
        reached = bool((self.agent == self.target).all())
        reward = 1.0 if reached else -self.step_cost
        return self._obs(), reward, reached, False, {}

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        grid = [["." for _ in range(self.size)] for _ in range(self.size)]
        grid[self.target[1]][self.target[0]] = "T"
        grid[self.agent[1]][self.agent[0]] = "A"
        return "\n".join(" ".join(row) for row in grid)


# gymnasium's `module:EnvId` form imports this module, which registers the id (with its time limit)
if "GridTarget-v0" not in gym.registry:
    gym.register("GridTarget-v0", entry_point=GridTarget, max_episode_steps=30)
