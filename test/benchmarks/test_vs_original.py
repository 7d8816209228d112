"""benchmarks/vs_original.py on small hand-made run folders of both layouts: no original lab needed.

Both labs' commands are played by small fake pythons that record what they were given and
copy a hand-made run folder where each lab would write its own.
"""

import json
import shutil
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
import vs_original  # noqa: E402  (a script folder, not a package)

NAME = "a2c_toy"
SPEC = {"agent": {"algorithm": {"name": "ActorCritic"}}, "env": {"name": "CartPole-v1", "max_frame": 2000},
        "meta": {"max_session": 4}}


def _df(returns: list[float], wall: float) -> pd.DataFrame:
    frames = [500 * (i + 1) for i in range(len(returns))]
    ma = pd.Series(returns).expanding().mean()
    return pd.DataFrame({"frame": frames, "wall_t": [wall * (i + 1) / len(returns) for i in range(len(returns))],
                         "total_reward": returns, "total_reward_ma": ma})


def make_ours(root: Path, tr_ma: list[float], final: list[float], walls: list[float]) -> Path:
    (root / "info").mkdir(parents=True)
    (root / f"{NAME}_t0_spec.json").write_text(json.dumps({"_run": {"seeds": [5, 6, 7, 8]}, NAME: SPEC}))
    for s, (m, f, w) in enumerate(zip(tr_ma, final, walls)):
        (root / "info" / f"{NAME}_t0_s{s}_session_metrics_scalar.json").write_text(
            json.dumps({"total_reward_ma": m, "final_return": f}))
        _df([10.0, f], w).to_csv(root / "info" / f"{NAME}_t0_s{s}_session_df_eval.csv", index=False)
    trial = {"total_reward_ma": sum(tr_ma) / len(tr_ma), "final_return": sum(final) / len(final)}
    (root / f"{NAME}_t0_trial_metrics_scalar.json").write_text(json.dumps(trial))
    return root


def make_original(root: Path, tr_ma: list[float], returns: list[list[float]], walls: list[float]) -> Path:
    (root / "info").mkdir(parents=True)
    (root / f"{NAME}_t0_spec.json").write_text(json.dumps({"name": NAME, **SPEC}))
    for s, (m, r, w) in enumerate(zip(tr_ma, returns, walls)):
        (root / "info" / f"{NAME}_t0_s{s}_session_metrics_scalar_eval.json").write_text(json.dumps({"total_reward_ma": m}))
        _df(r, w).to_csv(root / "info" / f"{NAME}_t0_s{s}_session_df_eval.csv", index=False)
    (root / f"{NAME}_t0_trial_metrics_scalar.json").write_text(json.dumps({"total_reward_ma": sum(tr_ma) / len(tr_ma)}))
    return root


@pytest.fixture
def runs(tmp_path):
    ours = make_ours(tmp_path / "ours", [100, 200, 300, 400], [500, 400, 300, 200], [10, 30, 20, 15])
    # the last checkpoint of session 1 has no return (nan): its final_return is the one before
    original = make_original(tmp_path / "orig", [50, 60, 250, 260],
                             [[5, 100], [5, 90, float("nan")], [5, 80], [5, 70]], [40, 35, 20, 25])
    return ours, original


def test_readers_take_each_labs_layout(runs):
    ours, original = vs_original.read_ours(runs[0]), vs_original.read_original(runs[1])
    assert ours.scores["total_reward_ma"].tolist() == [100, 200, 300, 400]
    assert ours.trial == {"total_reward_ma": 250, "final_return": 350}
    assert ours.seeds == [5, 6, 7, 8] and ours.session_wall_s == 30
    assert original.scores["final_return"].tolist() == [100, 90, 80, 70]
    assert original.trial == {"total_reward_ma": 155, "final_return": 85}
    assert original.session_wall_s == 40


def test_a_trial_without_a_finished_episode_is_a_clear_error(tmp_path):
    ours = make_ours(tmp_path / "ours", [100], [500], [10])
    (ours / f"{NAME}_t0_trial_metrics_scalar.json").write_text(json.dumps({"total_reward_ma": None,
                                                                          "final_return": None}))
    with pytest.raises(vs_original.ParityError, match="no checkpoint of a2c_toy_t0 saw a finished episode"):
        vs_original.read_ours(ours)


def test_read_only_prints_figures_and_draws(runs, tmp_path, capsys):
    out = tmp_path / "both.png"
    assert vs_original.main(["--read-only", str(runs[0]), str(runs[1]), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "s3: total_reward_ma  400.0  final_return  200.0  wall 15 s" in text
    assert "s1: total_reward_ma   60.0  final_return   90.0  wall 35 s" in text
    # IQM of 4 sessions: the mean of the middle two
    assert "IQM [95% CI]: total_reward_ma 250.0 [" in text and "IQM [95% CI]: total_reward_ma 155.0 [" in text
    # ours above the original in 2 + 2 + 4 + 4 of the 16 pairs
    assert "P(ours > original) on total_reward_ma: 0.75 [" in text
    # final_return: 500, 400 beat all four; 300, 200 beat none (100, 90, 80, 70 are all below 200)
    assert "P(ours > original) on final_return: 1.00 [1.00, 1.00]  → ours better beyond the interval" in text
    assert "wall ratio ours / original (slowest session): 0.75" in text
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_verdict_needs_the_interval_to_leave_out_a_half():
    assert vs_original.verdict(0.1, 0.45).startswith("→ ours WORSE")
    assert vs_original.verdict(0.2, 0.9) == "→ no difference the interval can tell"
    assert vs_original.verdict(0.55, 0.9) == "→ ours better beyond the interval"


def test_runs_of_different_envs_are_refused(runs, tmp_path, capsys):
    spec = json.loads((runs[1] / f"{NAME}_t0_spec.json").read_text())
    spec["env"]["name"] = "Acrobot-v1"
    (runs[1] / f"{NAME}_t0_spec.json").write_text(json.dumps(spec))
    assert vs_original.main(["--read-only", str(runs[0]), str(runs[1]), "--out", str(tmp_path / "x.png")]) == 2
    assert "different envs: ours CartPole-v1, original Acrobot-v1" in capsys.readouterr().err


def test_an_unfinished_folder_is_one_error_line(runs, tmp_path, capsys):
    shutil.rmtree(runs[1] / "info")
    (runs[1] / "info").mkdir()
    assert vs_original.main(["--read-only", str(runs[0]), str(runs[1]), "--out", str(tmp_path / "x.png")]) == 2
    assert "session_metrics_scalar_eval.json: did the run finish?" in capsys.readouterr().err


FAKE = """\
    import json, os, shutil, sys
    from pathlib import Path
    if sys.argv[1:3] == ["-c", {root_code!r}]:
        # `python -c` imports slm_lab from its working folder first: it must not be this lab's
        sys.exit(3) if Path("slm_lab/__init__.py").exists() else print({root!r})
        sys.exit(0)
    copy = Path("slm_lab/spec/spec.json")
    record = {{"argv": sys.argv[1:], "cwd": os.getcwd(), "pythonpath": os.environ.get("PYTHONPATH"),
              "omp": os.environ.get("OMP_NUM_THREADS"),
              "spec_copy": json.loads(copy.read_text()) if copy.exists() else None}}
    Path({record!r}).write_text(json.dumps(record))
    shutil.copytree({fixture!r}, Path({data!r}) / "{name}_2026_01_01_000000")
"""


def fake_python(path: Path, fixture: Path, data: str, root: str = "") -> Path:
    body = textwrap.dedent(FAKE).format(root_code=vs_original.ORIGINAL_ROOT, root=root, record=str(path) + ".json",
                                        fixture=str(fixture), data=data, name=NAME)
    path.write_text(f"#!{sys.executable}\n{body}")
    path.chmod(0o755)
    return path


def test_run_mode_gives_each_lab_its_own_command_line(runs, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", "/somewhere/else")
    monkeypatch.chdir(vs_original.REPO)  # where a user runs it from, beside this lab's slm_lab/
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps({NAME: SPEC, "other": SPEC}))
    original_root = tmp_path / "orig_install"
    ours_py = fake_python(tmp_path / "ours_py", runs[0], "data")  # ours writes data/ under its cwd
    orig_py = fake_python(tmp_path / "orig_py", runs[1], str(original_root / "data"), str(original_root))
    work = tmp_path / "work"
    code = vs_original.main([str(spec_file), NAME, "--original-python", str(orig_py), "--ours-python", str(ours_py),
                             "--sessions", "2", "--frames", "3000", "--seed", "7", "--set", "env=CartPole-v1",
                             "--original-threads", "1",
                             "--work", str(work), "--out", str(tmp_path / "g.png")])
    assert code == 0, capsys.readouterr().err
    ours = json.loads(Path(f"{ours_py}.json").read_text())
    assert ours["argv"] == ["-m", "slm_lab.cli", "run", str(spec_file), NAME, "train",
                            "--set", "meta.max_session=2", "--set", "env.max_frame=3000",
                            "--set", "meta.random_seed=7", "--set", "env=CartPole-v1"]
    assert ours["pythonpath"].split(":") == [str(vs_original.REPO), "/somewhere/else"]
    orig = json.loads(Path(f"{orig_py}.json").read_text())
    assert orig["argv"] == ["-c", vs_original.ORIGINAL_CLI, "run", "spec.json", NAME, "train", "-s", "env=CartPole-v1",
                            "--no-optimize-perf"]  # else it raises its threads back to all cores
    assert orig["cwd"] == str(work / "original") and orig["pythonpath"] is None and orig["omp"] == "1"
    # the copy carries the overrides; the user's file and the file's other specs are untouched
    assert orig["spec_copy"][NAME]["meta"]["max_session"] == 2 and orig["spec_copy"][NAME]["env"]["max_frame"] == 3000
    assert orig["spec_copy"]["other"] == SPEC and json.loads(spec_file.read_text())[NAME] == SPEC
    text = capsys.readouterr().out
    assert f"original: {original_root / 'data'}/{NAME}_2026_01_01_000000" in text
    assert "1 torch thread(s) per session" in text and "; process " in text and (work / "ours.log").exists() and (work / "original.log").exists()


def test_a_failed_lab_run_names_its_log(tmp_path, capsys):
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps({NAME: SPEC}))
    failing = tmp_path / "fail_py"
    failing.write_text(f"#!{sys.executable}\nimport sys\nsys.exit(3)\n")
    failing.chmod(0o755)
    code = vs_original.main([str(spec_file), NAME, "--original-python", str(failing), "--ours-python", str(failing),
                             "--work", str(tmp_path / "w")])
    assert code == 2
    assert f"exited 3; its output is in {tmp_path / 'w' / 'ours.log'}" in capsys.readouterr().err
