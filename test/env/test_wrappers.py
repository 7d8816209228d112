"""Atari wrappers on a tiny fake ALE game whose frames encode the step index."""

import gymnasium as gym
import numpy as np
import pytest

from slm_lab.env import Env, make_env, wrappers
from slm_lab.spec.sections import EnvSpec

H, W = 6, 4  # fake screen size


class _Ale:
    def __init__(self, game: "FakeGame"):
        self.game = game

    def lives(self) -> int:
        return self.game.lives


class FakeGame(gym.Env):
    """Raw frame t is filled with t (mod 256) on even t and 0 on odd t (sprite flicker);
    reward 1 on every frame; a life is lost every `life_len` frames; game over with the last.
    Actions are recorded so tests can see no-ops and FIRE presses."""

    observation_space = gym.spaces.Box(0, 255, (H, W), np.uint8)
    action_space = gym.spaces.Discrete(4)

    def __init__(self, lives: int = 3, life_len: int = 10, meanings=("NOOP", "FIRE", "RIGHT", "LEFT"),
                 **_ale_kwargs):  # frameskip, obs_type: what base.py passes an ALE game
        self.start_lives, self.life_len, self.meanings = lives, life_len, list(meanings)
        self.ale = _Ale(self)
        self.t, self.lives, self.actions, self.resets = 0, lives, [], 0

    def get_action_meanings(self) -> list[str]:
        return self.meanings

    def _frame(self) -> np.ndarray:
        return np.full((H, W), self.t % 256 if self.t % 2 == 0 else 0, np.uint8)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.lives, self.actions = 0, self.start_lives, []
        self.resets += 1
        return self._frame(), {}

    def step(self, action):
        self.t += 1
        self.actions.append(int(action))
        if self.t % self.life_len == 0:
            self.lives -= 1
        return self._frame(), 1.0, self.lives == 0, False, {"lives": self.lives}


def test_max_and_skip_sums_rewards_and_maxes_last_two_frames():
    env = wrappers.MaxAndSkip(FakeGame(life_len=100), skip=4)
    env.reset()
    obs, reward, *_ = env.step(2)
    assert reward == 4.0 and env.unwrapped.actions == [2, 2, 2, 2]
    assert (obs == 4).all()  # frames 3 (flickered to 0) and 4: the max keeps the sprite
    obs, *_ = env.step(2)
    assert (obs == 8).all()


def test_noop_reset_takes_1_to_30_noops():
    counts = set()
    env = wrappers.NoopReset(FakeGame(life_len=1000), noop_max=30)
    for seed in range(40):
        env.reset(seed=seed)
        actions = env.unwrapped.actions
        assert 1 <= len(actions) <= 30 and set(actions) == {wrappers.NOOP}
        counts.add(len(actions))
    assert len(counts) > 5  # random, not fixed


def test_fire_reset_presses_fire_then_2():
    env = wrappers.FireReset(FakeGame())
    env.reset()
    assert env.unwrapped.actions == [wrappers.FIRE, 2]


def test_episodic_life_terminates_on_life_loss_but_game_continues():
    game = FakeGame(lives=3, life_len=5)
    env = wrappers.EpisodicLife(game)
    env.reset()
    terms = [env.step(2)[2] for _ in range(5)]
    assert terms == [False] * 4 + [True] and game.lives == 2
    env.reset()  # a lost life: one no-op, no emulator reset
    assert game.resets == 1 and game.actions[-1] == wrappers.NOOP and game.t == 6
    env.reset(options={"new_game": True})  # the lab's Env.reset: a new game anyway
    assert game.resets == 2 and game.t == 0


def test_game_return_spans_lives_below_episodic_life():
    env = wrappers.EpisodicLife(wrappers.GameReturn(FakeGame(lives=3, life_len=5)))
    env.reset()
    ends, game_returns, seen = 0, [], 0.0
    for _ in range(13):
        _, reward, terminated, _, info = env.step(2)
        seen += reward
        if terminated:
            ends += 1
            game_returns.append(info.get("game_return"))
            env.reset()
    # 3 life-loss episodes, one game of 15 raw frames: the agent saw 13 rewards, the game
    # return also counts the 2 no-ops that moved on from the lost lives
    assert ends == 3 and game_returns == [None, None, 15.0] and seen == 13.0


def test_resize_frame_area_averages():
    env = wrappers.ResizeFrame(FakeGame(), size=(2, 2))
    frame = np.zeros((H, W), np.uint8)
    frame[:3, :2] = 200  # the top-left quarter of the screen
    out = env.observation(frame)
    assert out.shape == (2, 2) and out.dtype == np.uint8
    np.testing.assert_array_equal(out, [[200, 0], [0, 0]])
    frame[:, :] = 0
    frame[1, 0] = 255  # one pixel of 6: its output pixel averages to 255 / 6
    assert env.observation(frame)[0, 0] == int(255 / 6 + 0.5)


def test_area_weights_rows_sum_to_one_for_atari_sizes():
    for n_in in (210, 160):
        np.testing.assert_allclose(wrappers.area_weights(n_in, 84).sum(axis=1), 1.0, rtol=1e-5)
        idx, w = wrappers.sparse_area_weights(n_in, 84)
        dense = np.zeros((84, n_in), np.float32)
        np.add.at(dense, (np.arange(84)[:, None], idx), w)
        np.testing.assert_allclose(dense, wrappers.area_weights(n_in, 84), atol=1e-6)


def test_frame_stack_ring_order_and_reset_keeps_final_obs():
    env = wrappers.FrameStack(FakeGame(life_len=1000), "concat", 3)
    assert env.observation_space.shape == (3, H, W)
    obs, _ = env.reset()
    assert [int(f[0, 0]) for f in obs] == [0, 0, 0]
    seen = []
    for _ in range(5):
        obs, *_ = env.step(2)
        seen.append([int(f[0, 0]) for f in obs])
    # frames encode t on even t, 0 on odd t; oldest first
    assert seen == [[0, 0, 0], [0, 0, 2], [0, 2, 0], [2, 0, 4], [0, 4, 0]]
    final = obs
    env.reset()
    assert [int(f[0, 0]) for f in final] == [0, 4, 0]  # a fresh ring: the old view is untouched


def test_frame_stack_vectors_stack_and_concat():
    class Vec(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        action_space = gym.spaces.Discrete(2)

        def reset(self, seed=None, options=None):
            self.t = 0
            return np.zeros(2, np.float32), {}

        def step(self, action):
            self.t += 1
            return np.full(2, self.t, np.float32), 0.0, False, False, {}

    stacked = wrappers.FrameStack(Vec(), "stack", 3)
    stacked.reset()
    stacked.step(0)
    obs, *_ = stacked.step(0)
    np.testing.assert_array_equal(obs, [[0, 0], [1, 1], [2, 2]])
    assert stacked.observation_space.shape == (3, 2) and stacked.observation_space.low.min() == -1.0
    concat = wrappers.FrameStack(Vec(), "concat", 2)
    concat.reset()
    obs, *_ = concat.step(0)
    np.testing.assert_array_equal(obs, [0, 0, 1, 1])


def _fake_atari_env(monkeypatch, training: bool, **kw) -> Env:
    """The fake game behind an id that is_atari accepts: Env builds base.py's whole Atari chain."""
    if "SlmFakeAtari-v0" not in gym.registry:
        gym.register("SlmFakeAtari-v0", entry_point=FakeGame, kwargs={"lives": 3, "life_len": 100})
    monkeypatch.setattr(wrappers, "is_atari", lambda name: name == "SlmFakeAtari-v0")
    return make_env(EnvSpec(name="SlmFakeAtari-v0", num_envs=2, max_frame=10_000, **kw), seed=0,
                    training=training)


@pytest.mark.parametrize("training", [True, False])
def test_env_reports_full_game_return_across_lives(monkeypatch, training):
    env = _fake_atari_env(monkeypatch, training)
    env.reset()
    lab_episodes = 0
    while env.num_episodes < 2:
        _, reward, terminated, truncated, _ = env.step(np.full(2, 2))
        lab_episodes += int((terminated | truncated).sum())
        assert reward.dtype == np.float32
    # every game is 300 raw frames of reward 1 (3 lives × 100), whatever the lab's episodes;
    # lives are long enough that none is lost inside a reset's no-ops or FIRE presses
    assert np.all(env.last_returns == 300.0) and env.clock.epi == 2
    assert env.state_dim == (4, 84, 84) and env.is_image
    assert lab_episodes == (6 if training else 2)  # training: one lab episode per life
