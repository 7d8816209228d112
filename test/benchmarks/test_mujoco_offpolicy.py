"""benchmarks/mujoco_offpolicy.py: the v5 files run as the script runs them, on a short budget."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
import mujoco_offpolicy  # noqa: E402  (a script folder, not a package)

V5 = Path(__file__).parents[3] / "shared" / "specs" / "v5"


@pytest.mark.skipif(not V5.is_dir(), reason=f"{V5} not present")
@pytest.mark.parametrize("side", ["sac", "crossq"])
def test_lab_side_trains_and_evaluates(side):
    # InvertedPendulum: an untrained actor's evaluation episodes end within a few dozen steps
    result = mujoco_offpolicy.run_lab(V5, side, "InvertedPendulum-v5", 320, seed=0)
    assert result["wall_s"] > 0 and 1 <= result["eval_return"] <= 1000
    assert result["updates"] == 0  # 320 frames stay before the files' first update
