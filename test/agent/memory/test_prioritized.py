import numpy as np
import pytest
import torch

from slm_lab.agent.memory import MEMORIES
from slm_lab.agent.memory.prioritized import PrioritizedReplay, SumTree
from test.agent.memory.test_replay import make, step


def test_registered():
    assert MEMORIES["PrioritizedReplay"] is PrioritizedReplay


def test_sum_tree_root_is_the_sum_of_leaves_after_random_updates():
    rng = np.random.default_rng(0)
    tree = SumTree(1000)
    assert tree.cap == 1024
    for _ in range(500):
        idxs = rng.integers(0, 1000, size=rng.integers(1, 64))
        tree.update(idxs, rng.random(len(idxs)) * 10)
    leaves = tree.leaves()
    assert tree.total == pytest.approx(leaves.sum(), rel=1e-12)
    # every inner node is the sum of its two children
    inner = np.arange(1, tree.cap)
    np.testing.assert_allclose(tree.tree[inner], tree.tree[2 * inner] + tree.tree[2 * inner + 1])


def test_sum_tree_find_by_prefix_sum():
    tree = SumTree(4)
    tree.update(np.arange(4), np.array([1.0, 0.0, 2.0, 3.0]))
    # prefix sums: [0,1) -> 0, [1,3) -> 2 (leaf 1 is empty), [3,6) -> 3
    assert tree.find(np.array([0.0, 0.99, 1.0, 2.9, 3.0, 5.99])).tolist() == [0, 0, 2, 2, 3, 3]


def test_sampling_frequencies_follow_priorities():
    np.random.seed(0)
    mem = make(max_size=4, batch_size=50, cls=PrioritizedReplay, alpha=1.0, epsilon=0.0)
    for t in range(4):
        step(mem, t)
    mem.tree.update(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]))
    counts = np.zeros(4)
    for _ in range(400):  # 20,000 draws
        counts += np.bincount(mem.sample_idxs(50), minlength=4)
    freqs = counts / counts.sum()
    # P(i) = p_i / Σp = [0.1, 0.2, 0.3, 0.4]
    np.testing.assert_allclose(freqs, [0.1, 0.2, 0.3, 0.4], atol=0.01)


def test_priorities_from_td_errors():
    mem = make(max_size=4, batch_size=2, cls=PrioritizedReplay, alpha=0.5, epsilon=0.01)
    for t in range(4):
        step(mem, t)
    mem.batch_idxs = np.array([1, 3])
    mem.update_priorities(torch.tensor([0.99, -3.99]))
    # p = (|δ| + ε)^α: (0.99 + 0.01)^0.5 = 1, (3.99 + 0.01)^0.5 = 2; new rows keep max priority 1
    np.testing.assert_allclose(mem.tree.leaves(4), [1.0, 1.0, 1.0, 2.0], rtol=1e-6)  # float32 δ
    assert mem.max_priority == pytest.approx(2.0)
    step(mem, 4)  # overwrites row 0 with the largest priority seen
    assert mem.tree.leaves(4)[0] == pytest.approx(2.0)


def test_importance_sampling_weights():
    mem = make(max_size=4, batch_size=2, cls=PrioritizedReplay, importance_sampling=True, beta=0.5,
               beta_anneal_frame=100)
    for t in range(4):
        step(mem, t)
    mem.tree.update(np.arange(4), np.array([1.0, 1.0, 1.0, 5.0]))
    # P = [1/8, 1/8, 1/8, 5/8], N = 4: (N P)^-β = (0.5)^-0.5 = 1.41421, (2.5)^-0.5 = 0.63246
    # normalised by the batch max: [1, 0.44721]
    np.testing.assert_allclose(mem.is_weights(np.array([0, 3])), [1.0, 0.4472136], rtol=1e-6)
    # β anneals linearly to 1 over beta_anneal_frame frames
    mem.clock.t = 50
    assert mem.beta == pytest.approx(0.75)
    mem.clock.t = 200
    assert mem.beta == 1.0
    # with β = 1: (0.5)^-1 = 2, (2.5)^-1 = 0.4 -> [1, 0.2]
    np.testing.assert_allclose(mem.is_weights(np.array([0, 3])), [1.0, 0.2], rtol=1e-6)


def test_importance_sampling_is_off_by_default_as_in_the_original_lab():
    mem = make(max_size=4, batch_size=2, cls=PrioritizedReplay)
    for t in range(4):
        step(mem, t)
    assert mem.sample()["weights"].tolist() == [1.0, 1.0]


def test_cer_and_state_dict():
    mem = make(max_size=8, batch_size=3, cls=PrioritizedReplay, use_cer=True)
    for t in range(5):
        step(mem, t)
    assert mem.sample()["states"][-3:, 0].tolist() == [2.0, 3.0, 4.0]
    other = make(max_size=8, batch_size=3, cls=PrioritizedReplay, use_cer=True)
    other.load_state_dict(mem.state_dict())
    assert other.tree.total == mem.tree.total == 5.0


def test_sample_batches_draws_each_batch_after_the_last_priority_update():
    mem = make(max_size=4, batch_size=8, cls=PrioritizedReplay, alpha=1.0, epsilon=0.0)
    for t in range(4):
        step(mem, t)
    mem.tree.update(np.arange(4), np.array([1.0, 0.0, 0.0, 0.0]))
    drawn = []
    for _ in mem.sample_batches(2):
        drawn.append(sorted(set(mem.batch_idxs.tolist())))
        mem.tree.update(np.array([0, 2]), np.array([0.0, 5.0]))  # as a training step would: row 2 only
    assert drawn == [[0], [2]]
