"""scripts/results_gallery.py, which regenerates docs/results/, on tiny runs."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRAPHS = ["demo_trial_graph.png", "demo_session_graph.png", "search_experiment_graph.png",
          "search_multi_trial_graph.png", "compare_performance_profile.png"]


def test_results_gallery_on_tiny_runs(tmp_path):
    out = tmp_path / "results"
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "results_gallery.py"), "--out", str(out), "--work", str(tmp_path / "work"),
         "--frames", "600", "--sessions", "2", "--trials", "2"],
        capture_output=True, text=True, timeout=800)
    assert result.returncode == 0, result.stderr[-3000:]
    assert sorted(p.name for p in out.iterdir()) == sorted([*GRAPHS, "summary.txt"])
    for name in GRAPHS:
        assert (out / name).read_bytes().startswith(b"\x89PNG") and f"{name}: " in result.stdout
    summary = (out / "summary.txt").read_text()
    assert "ppo_cartpole done in " in summary and ": final_return" in summary and "IQM over 2 sessions" in summary
    assert "P(ppo_cartpole > a2c_gae_cartpole) = " in summary
    assert str(tmp_path) not in summary  # run folders named as the lab prints them, from data/
