"""The session callbacks of slm_lab/experiment/callbacks.py."""

import logging
import math

import numpy as np
import torch

from slm_lab.experiment.callbacks import LogLine, Report
from slm_lab.experiment.trackers import TensorBoardTracker
from slm_lab.lib.util import finite_scalars


def test_tensorboard_logs_each_train_row_at_its_frame_and_skips_nan(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = TensorBoardTracker(tmp_path)
    tb.log(finite_scalars({"frame": 10, "loss": 0.5, "total_reward": float("nan"), "lr": np.float32(1e-3),
                           "grad_norm": torch.tensor(2.0), "name": "x"}), 10)
    tb.log(finite_scalars({"frame": 20, "loss": 0.25, "total_reward": 1.0}), 20)
    tb.finish({}, 20, "FINISHED")
    acc = EventAccumulator(str(tmp_path))
    acc.Reload()
    assert sorted(acc.Tags()["scalars"]) == ["frame", "grad_norm", "loss", "lr", "total_reward"]
    assert [(e.step, e.value) for e in acc.Scalars("loss")] == [(10, 0.5), (20, 0.25)]
    assert [e.step for e in acc.Scalars("total_reward")] == [20]
    assert math.isclose(acc.Scalars("lr")[0].value, 1e-3, rel_tol=1e-6)


def test_the_log_line_says_no_update_yet_before_the_first_and_hides_behind_a_progress_line(caplog):
    row = {"frame": 100, "fps": 50.0, "total_reward": 9.0, "total_reward_ma": 8.5, "loss": float("nan"),
           "opt_step": 0}
    with caplog.at_level(logging.DEBUG, logger="slm_lab"):
        LogLine("a_t0_s0", quiet=False).on_log(None, row)
        LogLine("a_t0_s0", quiet=True).on_log(None, {**row, "opt_step": 3, "loss": 0.125})
    (info, debug) = caplog.records
    assert info.levelno == logging.INFO and info.getMessage().endswith("| ma     8.50 | no update yet")
    assert debug.levelno == logging.DEBUG and debug.getMessage().endswith("| loss 0.125")


class Loop:
    def __init__(self, eval_rows):
        self.agent = type("Agent", (), {"metrics": type("Metrics", (), {"rows": {"eval": eval_rows}})})()


def test_report_sends_the_train_rows_without_a_separate_eval_else_the_eval_rows():
    sent = []
    loop = Loop([{"frame": 10, "total_reward_ma": 2.0}])
    plain, separate = Report(sent.append, separate_eval=False), Report(sent.append, separate_eval=True)
    for report in (plain, separate):
        report.on_log(loop, {"frame": 5, "total_reward_ma": 1.0})
        report.on_checkpoint(loop)
    assert sent == [{"frame": 5, "total_reward_ma": 1.0}, {"frame": 10, "total_reward_ma": 2.0}]
