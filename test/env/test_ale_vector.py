"""`ALE/…-v5` ids through ale-py's vector env (env/ale_vector.py), as v5 runs them."""

import numpy as np
import pytest

from slm_lab.env import make_env
from slm_lab.lib.error import SpecError
from slm_lab.spec.sections import EnvSpec

pytest.importorskip("ale_py")


def _env(name="ALE/Breakout-v5", num_envs=2, training=True, **kw):
    return make_env(EnvSpec(name=name, num_envs=num_envs, max_frame=10**9, **kw), seed=0, training=training)


def _play(env, steps, seed=0):
    """Random play; (terminated count, recorded game returns, max |reward| the learner saw)."""
    rng = np.random.default_rng(seed)
    env.reset()
    ends, biggest = 0, 0.0
    for _ in range(steps):
        _, reward, terminated, _, _ = env.step(rng.integers(env.action_dim, size=env.num_envs))
        ends += int(terminated.sum())
        biggest = max(biggest, float(np.abs(reward).max()))
    return ends, env.recent_returns(), biggest


def test_v5_ids_use_the_native_vector_env_and_book_ids_the_wrappers():
    native, book = _env(), _env("BreakoutNoFrameskip-v4")
    assert native.ale_native and not book.ale_native
    state = native.reset()
    assert state.shape == (2, 4, 84, 84) and state.dtype == np.uint8 and native.frame_op_len == 4
    # a new game's stack is zero-padded (ale-py), the book's repeats its first frame
    assert not state[:, :3].any() and state[:, 3].any()
    book_state = book.reset()
    assert (book_state[:, :3] == book_state[:, 3:]).all()
    assert _env(image_downsize=[64, 48], frame_op_len=2).reset().shape == (2, 2, 48, 64)
    native.close(), book.close()


def test_a_lost_life_ends_an_episode_not_the_game():
    """With life_loss_info the learner sees more episode ends, the lab records the same games."""
    lives_ends, lives_games, _ = _play(_env(life_loss_info=True), 800)
    game_ends, games, _ = _play(_env(life_loss_info=False), 800)
    assert len(games) >= 2 and lives_ends >= 3 * game_ends
    np.testing.assert_array_equal(lives_games, games)  # same seeds and actions: the same games
    # eval envs (training=False) play whole games even where the spec asks for life loss
    eval_ends, eval_games, _ = _play(_env(life_loss_info=True, training=False), 800)
    assert eval_ends == game_ends and np.array_equal(eval_games, games)


def test_rewards_are_clipped_for_the_learner_and_returns_stay_raw():
    """Pong scores ±1 a point: the learner's rewards are clipped (v5's [-1, 1] unless the spec's
    clip_reward says otherwise), the recorded game return is the raw score."""
    _, games, biggest = _play(_env("ALE/Pong-v5", num_envs=2), 1000)
    assert biggest == 1.0 and len(games) >= 1 and games.min() <= -15
    _, games_half, half = _play(_env("ALE/Pong-v5", num_envs=2, clip_reward=0.5), 1000)
    assert half == 0.5 and np.array_equal(games_half, games)


@pytest.mark.parametrize("key, hint", [("stack_num", "use env.frame_op_len"), ("reward_clipping", "clips rewards"),
                                       ("obs_type", "grayscale")])
def test_keys_the_lab_sets_are_refused_at_load(key, hint):
    with pytest.raises(SpecError, match=hint):
        EnvSpec(name="ALE/Pong-v5", max_frame=10, **{key: 1})


def test_keys_of_the_vector_env_pass_and_others_are_unknown():
    assert EnvSpec(name="ALE/Pong-v5", max_frame=10, noop_max=10).env_kwargs == {"noop_max": 10}
    with pytest.raises(SpecError, match="unknown key 'noop_mx'.*noop_max"):
        EnvSpec(name="ALE/Pong-v5", max_frame=10, noop_mx=10)


def test_frame_once_replay_stores_zero_padded_stacks_exactly():
    from test.agent.memory.test_frames import memory, run

    env = _env(num_envs=2, life_loss_info=True)
    frames, states = memory(env, max_size=400), memory(env, max_size=400, frame_once=False)
    for _ in run(env, [frames, states], 600):
        pass
    assert frames.frame_store.zero_pad is True
    idxs = np.arange(frames.size * env.num_envs)
    a, b = frames._gather(idxs), states._gather(idxs)
    for key in ("states", "next_states"):
        assert np.array_equal(a[key].numpy(), b[key].numpy()), key
