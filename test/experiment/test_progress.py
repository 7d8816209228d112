from slm_lab.experiment import progress
from slm_lab.experiment.progress import ProgressLine


def test_progress_line_in_a_terminal(capsys, monkeypatch):
    line = ProgressLine("s0", 1000, active=True)
    times = iter([10.0, 10.5])
    monkeypatch.setattr(progress.time, "perf_counter", lambda: next(times))
    line._last = (8.0, 0)
    line.update(500, 42.0)  # 500 frames in 2 s: 250 fps, 500 frames left: 2 s
    err = capsys.readouterr().err
    assert err.startswith("\r") and "frame 500/1000" in err and "fps 250" in err and "return 42.00" in err
    assert "ETA 0:00:02" in err
    line.update(600, 42.0)  # within a second of the last refresh: nothing written
    assert capsys.readouterr().err == ""


def test_no_progress_line_outside_a_terminal(capsys):
    line = ProgressLine("s0", 1000, active=False)
    line.update(500, 1.0)
    line.close()
    assert capsys.readouterr().err == ""
