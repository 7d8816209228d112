import numpy as np

from slm_lab.agent.memory.cross_entropy import best_episodes


def test_keeps_episodes_at_or_above_the_quantile_of_returns():
    # one env, four finished episodes with returns 1, 3, 2, 5 (lengths 1, 2, 1, 2) and an unfinished tail
    rewards = np.array([[1.], [1.], [2.], [2.], [2.], [3.], [7.]])
    dones = np.array([[1], [0], [1], [1], [0], [1], [0]], dtype=bool)
    valid = np.array([[1], [1], [1], [1], [1], [1], [0]], dtype=bool)
    # median of [1, 3, 2, 5] is 2.5: the episodes returning 3 and 5 stay
    kept = best_episodes(rewards, dones, valid, 0.5)
    assert kept[:, 0].tolist() == [False, True, True, False, True, True, False]


def test_columns_are_separate_episodes():
    rewards = np.array([[1., 4.], [1., 4.]])
    dones = np.array([[0, 0], [1, 1]], dtype=bool)
    valid = np.ones((2, 2), dtype=bool)
    # returns 2 (env 0) and 8 (env 1); the 0.5 quantile is 5
    assert best_episodes(rewards, dones, valid, 0.5).tolist() == [[False, True], [False, True]]


def test_nothing_finished_keeps_the_mask():
    valid = np.zeros((3, 1), dtype=bool)
    assert not best_episodes(np.ones((3, 1)), np.zeros((3, 1), dtype=bool), valid, 0.5).any()
