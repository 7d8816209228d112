"""benchmarks/alpha_by_frame.py: α and the return every N frames, from this lab's TensorBoard
folder (a resumed session's two event files) and from the original's session_df CSV."""

import importlib.util
import os
import time
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]
spec_ = importlib.util.spec_from_file_location("alpha_by_frame", ROOT / "benchmarks" / "alpha_by_frame.py")
abf = importlib.util.module_from_spec(spec_)
spec_.loader.exec_module(abf)


def write_events(folder, rows, mtime):
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(folder), filename_suffix=f".{mtime}")
    for frame, alpha, ret in rows:
        for tag, value in (("frame", frame), ("alpha", alpha), ("total_reward", ret)):
            writer.add_scalar(tag, value, global_step=frame)
    writer.close()
    (events,) = [p for p in folder.iterdir() if p.name.endswith(f".{mtime}")]
    os.utime(events, (mtime, mtime))


def test_a_resumed_session_of_this_lab_reads_in_order(tmp_path, capsys):
    folder = tmp_path / "log" / "s_t0_s0"
    write_events(folder, [(5000, 0.9, -1200), (10000, 0.5, -900), (15000, 0.4, -800)], time.time() - 100)
    write_events(folder, [(15000, 0.25, -700), (20000, 0.125, -150)], time.time())  # resumed at 15k
    assert abf.main([str(folder)]) == 0
    assert capsys.readouterr().out == f"{folder}: 10k 0.500/-900  20k 0.125/-150\n"
    abf.main([str(folder), "--every", "5000"])
    assert "15k 0.250/-700  20k" in capsys.readouterr().out  # the later run's value of a frame logged twice


def test_the_originals_session_df_and_a_bad_path(tmp_path, capsys):
    csv = tmp_path / "s_t0_s0_session_df_train.csv"
    pd.DataFrame({"frame": [500, 10000, 20000], "alpha": [1.0, 0.75, 0.5], "total_reward": [-1300.0, -1000.4, -160.6],
                  "loss": [1.0, 2.0, 3.0]}).to_csv(csv, index=False)
    abf.main([str(csv)])
    assert capsys.readouterr().out == f"{csv}: 10k 0.750/-1000  20k 0.500/-161\n"
    pd.DataFrame({"frame": [10000], "total_reward": [-1.0]}).to_csv(csv, index=False)
    with pytest.raises(SystemExit, match="has no alpha"):
        abf.main([str(csv)])
    with pytest.raises(SystemExit, match="neither a session's TensorBoard folder nor a session_df CSV"):
        abf.main([str(tmp_path / "nothing.pt")])
