"""benchmarks/replay_returns.py: episode returns from a replay ring, by hand-counted rows."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
spec_ = importlib.util.spec_from_file_location("replay_returns", ROOT / "benchmarks" / "replay_returns.py")
rr = importlib.util.module_from_spec(spec_)
spec_.loader.exec_module(rr)

# 6 time rows (oldest first) of 2 envs. env 0 ends at rows 1 and 4: one whole episode, rows 2-4,
# 3 + 4 + 5 = 12. env 1 ends at rows 0, 2, 5: rows 1-2, 20 + 30 = 50, and rows 3-5, 40 + 50 + 60 = 150.
REWARDS = np.array([[1, 10], [2, 20], [3, 30], [4, 40], [5, 50], [6, 60]], np.float32)
DONE = np.zeros((6, 2), bool)
DONE[[1, 4], 0] = True
DONE[[0, 2, 5], 1] = True
FRAME = 1000  # the newest row's; a row is 2 frames back


def resume_checkpoint(tmp_path, rows, head):
    """The 6 rows in a ring of `rows` whose next write goes to `head`, the oldest 6 rows before it."""
    where = (head - 6 + np.arange(6)) % rows
    rewards, done = np.full((rows, 2), -99.0, np.float32), np.ones((rows, 2), bool)  # rows never written
    rewards[where], done[where] = REWARDS, DONE
    buffers = {"rewards": torch.from_numpy(rewards), "terminateds": torch.zeros(rows, 2, dtype=torch.bool),
               "truncateds": torch.from_numpy(done)}
    path = tmp_path / "s0_resume.pt"
    torch.save({"memory": {"buffers": buffers, "counters": {"head": head, "size": 6}},
                "env": {"clock": {"frame": FRAME}}}, path)
    return path


@pytest.mark.parametrize("rows, head", [(6, 2), (8, 6)], ids=["full ring, wrapped", "part-filled ring"])
def test_a_ring_reads_back_oldest_first(tmp_path, rows, head):
    rewards, done, frame = rr.replay_of(str(resume_checkpoint(tmp_path, rows, head)))
    assert frame == FRAME and rewards.tolist() == REWARDS.tolist() and done.tolist() == DONE.tolist()


def test_an_original_handover_dump_reads_as_it_is(tmp_path):
    path = tmp_path / "dump.pt"
    torch.save({"rewards": torch.from_numpy(REWARDS), "terminateds": torch.from_numpy(DONE),
                "truncateds": torch.zeros(6, 2, dtype=torch.bool), "frame": FRAME}, path)
    rewards, done, frame = rr.replay_of(str(path))
    assert frame == FRAME and rewards.tolist() == REWARDS.tolist() and done.tolist() == DONE.tolist()


def test_only_whole_episodes_count_with_the_frame_of_their_last_row():
    eps = rr.episodes(REWARDS.astype(np.float64), DONE, FRAME)
    assert sorted(map(tuple, eps.tolist())) == [(994.0, 50.0), (998.0, 12.0), (1000.0, 150.0)]
    short_left_out = rr.episodes(REWARDS.astype(np.float64), DONE, FRAME, min_len=3)
    assert sorted(short_left_out[:, 1].tolist()) == [12.0, 150.0]


def test_windows_count_the_tail_below_each_threshold():
    eps = np.array([[994.0, 50.0], [998.0, 12.0], [1000.0, 150.0]])
    rows = rr.by_window(eps, window=4, below=[20.0, 100.0])
    assert [(r["from"], r["to"], r["n"]) for r in rows] == [(992, 996, 1), (996, 1000, 2)]
    assert rows[1]["mean"] == 81.0 and rows[1]["median"] == 81.0 and rows[1]["worst"] == 12.0
    assert rows[1]["<20"] == 0.5 and rows[1]["<100"] == 0.5 and rows[0]["<100"] == 1.0


def test_a_checkpoint_without_a_replay_is_refused_by_name(tmp_path):
    path = tmp_path / "s0_resume.pt"
    torch.save({"memory": None, "env": {"clock": {"frame": 5}}}, path)
    with pytest.raises(SystemExit, match="checkpoint_memory=true"):
        rr.replay_of(str(path))
