"""`slm-lab compare` (slm_lab/experiment/compare.py) on hand-made run folders (no training)."""

import pytest

from slm_lab.experiment import compare
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import util
from slm_lab.lib.error import LabError
from test.experiment.test_retro import SPEC


def run_with_strengths(tmp_path, name, strengths, env="CartPole-v1") -> RunDir:
    """A finished run folder of spec `name` whose sessions have these strengths."""
    spec = {**SPEC, "env": {**SPEC["env"], "name": env}}
    run_dir = RunDir.create(name, tmp_path)
    run_dir.write_spec(name, spec, name, mode="train")
    run_dir.write_spec(name, spec, RunDir.prename(name, 0), seeds=list(range(len(strengths))), trial=0)
    for s, x in enumerate(strengths):
        util.atomic_write_json(run_dir.session_metrics(f"{name}_t0_s{s}"),
                               {"strength": x, "final_return": 2 * x})
    return run_dir


def test_compare_two_runs(tmp_path):
    a = run_with_strengths(tmp_path, "a", [3, 4, 5, 6])
    b = run_with_strengths(tmp_path, "b", [1, 2, 3, 4])
    out = tmp_path / "profile.png"
    result = compare.compare(a.root, b.root, out)
    # pairs (a_i, b_j): 3 beats 1, 2, ties 3 → 2.5; 4: 3.5; 5 and 6 beat all → 4 + 4; 14/16
    point, low, high = result["probability_of_improvement"]
    assert point == pytest.approx(14 / 16) and low < point <= high <= 1.0
    assert result["a"].iqm[0] == 4.5 and result["b"].iqm[0] == 2.5  # middle two of each
    assert out.stat().st_size > 1000
    lines = compare.format_comparison(result)
    assert lines[0].startswith("a (Reinforce on CartPole-v1, 4 sessions): strength IQM 4.5, 95% CI [")
    assert lines[2].startswith("P(a > b) = 0.875, 95% CI [")
    assert lines[-1] == f"performance profile → {out}"


def test_compare_of_clearly_separated_runs_says_which_is_better(tmp_path):
    a = run_with_strengths(tmp_path, "a", [10, 11, 12])
    b = run_with_strengths(tmp_path, "b", [1, 2, 3])
    result = compare.compare(b.root, a.root, tmp_path / "p.png", metric="final_return")
    assert result["probability_of_improvement"] == (0.0, 0.0, 0.0)
    assert "  the interval excludes 0.5: a is better on final_return at this confidence" in \
        compare.format_comparison(result)


def test_compare_names_two_runs_of_one_spec_by_folder(tmp_path):
    a = run_with_strengths(tmp_path / "x", "a", [1, 2])
    b = run_with_strengths(tmp_path / "y", "a", [1, 2])
    result = compare.compare(a.root, b.root, tmp_path / "p.png")
    assert result["a"].label == f"a ({a.root.name})" and result["probability_of_improvement"][0] == 0.5
    assert "cannot tell which is better" in "\n".join(compare.format_comparison(result))


def test_compare_refuses_what_it_cannot_compare(tmp_path):
    a = run_with_strengths(tmp_path, "a", [1, 2])
    with pytest.raises(LabError, match="compare needs runs of one env: .* ran CartPole-v1, .* ran Acrobot-v1"):
        compare.compare(a.root, run_with_strengths(tmp_path, "b", [1, 2], env="Acrobot-v1").root, tmp_path / "p.png")
    with pytest.raises(LabError, match="--metric 'strenght': expected a session metric.*did you mean 'strength'"):
        compare.compare(a.root, a.root, tmp_path / "p.png", metric="strenght")
    with pytest.raises(LabError, match="has no trial 3"):
        compare.compare(a.root, a.root, tmp_path / "p.png", trial_b=3)
    with pytest.raises(LabError, match="no session of c_t0 has a finite strength"):
        compare.compare(a.root, run_with_strengths(tmp_path, "c", []).root, tmp_path / "p.png")


def test_compare_command(tmp_path):
    from test.test_cli import run_cli

    a = run_with_strengths(tmp_path, "a", [3, 4, 5, 6])
    b = run_with_strengths(tmp_path, "b", [1, 2, 3, 4])
    result = run_cli("compare", str(a.root), str(b.root), "--out", "p.png", cwd=tmp_path, cli=True)
    assert result.returncode == 0, result.stderr
    assert "P(a > b) = 0.875, 95% CI [" in result.stdout and (tmp_path / "p.png").stat().st_size > 1000
    result = run_cli("compare", str(a.root), str(tmp_path), cwd=tmp_path, cli=True)
    assert result.returncode == 2 and "is not a run folder" in result.stderr and "Traceback" not in result.stderr
