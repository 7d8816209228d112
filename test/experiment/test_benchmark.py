"""`slm-lab benchmark`: the almanac page from fabricated run folders."""

import json
import os

import pandas as pd
import pytest

from slm_lab.cli import main
from slm_lab.experiment import benchmark

MACHINE = {"cpu": "Test CPU 3000", "cores": 8, "os": "Linux 6", "arch": "x86_64"}


def fake_run(data, name, ts, *, env="CartPole-v1", algo="PPO", mode="train", sets=None, max_frame=1000,
             frame=None, sessions=2, walls=(10.0, 12.5), ma=150.0, machine=MACHINE,
             spec_file="/x/slm_lab/spec/benchmark/ppo/ppo_cartpole.json", finished=True):
    run = data / f"{name}_{ts}"
    (run / "info").mkdir(parents=True)
    spec = {"name": name, "agent": {"name": algo, "algorithm": {"name": algo}}, "spec_file": spec_file,
            "env": {"name": env, "max_frame": max_frame}, "meta": {"max_session": sessions}}
    record = {"mode": mode, "sets": sets or {}, **({"machine": machine} if machine else {})}
    (run / f"{name}_spec.json").write_text(json.dumps({"_run": record, name: spec}))
    if finished:
        metrics = {"frame": frame or max_frame, "total_reward_ma": ma, "final_return": ma + 10,
                   "sessions": list(range(sessions)), "total_reward_ma_iqm": ma + 1,
                   "total_reward_ma_ci_low": ma - 5 if sessions > 1 else None,
                   "total_reward_ma_ci_high": ma + 5 if sessions > 1 else None}
        (run / f"{name}_t0_trial_metrics_scalar.json").write_text(json.dumps(metrics))
        (run / f"{name}_t0_trial_graph_mean_returns.png").write_bytes(b"\x89PNG fake " + ts.encode())
    for s, wall in zip(range(sessions), walls):
        pd.DataFrame({"frame": [500, max_frame], "wall_t": [wall / 2, wall]}).to_csv(
            run / "info" / f"{name}_t0_s{s}_session_df_eval.csv", index=False)
    return run


@pytest.fixture
def data(tmp_path):
    data = tmp_path / "data"
    fake_run(data, "ppo_cartpole", "2026_01_01_000000", ma=100.0)  # older: superseded
    fake_run(data, "ppo_cartpole", "2026_01_02_000000", ma=480.0, walls=(70.0, 65.0))  # the newest full run
    fake_run(data, "ppo_cartpole", "2026_01_03_000000", mode="dev", ma=20.0)  # dev: ignored
    fake_run(data, "ppo_cartpole", "2026_01_04_000000", mode="search", ma=30.0)  # search: ignored
    fake_run(data, "ppo_cartpole", "2026_01_05_000000", sets={"env.max_frame": "100"}, ma=40.0)  # overridden
    fake_run(data, "ppo_cartpole", "2026_01_06_000000", finished=False)  # killed: no trial metrics
    fake_run(data, "ppo_cartpole", "2026_01_07_000000", frame=500, ma=50.0)  # stopped early
    fake_run(data, "ppo_cartpole", "2026_01_01_000000_1", spec_file="/elsewhere/my_specs.json", ma=321.0,
             machine=None)  # same name, other spec file: its own row
    fake_run(data, "ddqn_per_lunar", "2026_01_01_000000", env="LunarLander-v3", algo="DoubleDQN",
             max_frame=300000, sessions=4, walls=(4000, 3990, 3900, 3950), ma=230.0,
             spec_file="/x/slm_lab/spec/benchmark/dqn/ddqn_per_lunar.json")
    fake_run(data, "ppo_pong", "2026_01_01_000000", env="ALE/Pong-v5", ma=20.5, sessions=1, walls=(7300,))
    fake_run(data, "ppo_hopper", "2026_01_01_000000", env="Hopper-v5", ma=2000.0, sessions=1, walls=(59,))
    (data / "not_a_run").mkdir()
    return data


@pytest.mark.parametrize("env_id, family", [
    ("CartPole-v0", "Classic control"), ("Pendulum-v1", "Classic control"), ("Acrobot-v1", "Classic control"),
    ("LunarLander-v3", "Box2D"), ("BipedalWalker-v3", "Box2D"), ("Hopper-v5", "MuJoCo"),
    ("HalfCheetah-v4", "MuJoCo"), ("ALE/Pong-v5", "Atari"), ("PongNoFrameskip-v4", "Atari"),
    ("BreakoutNoFrameskip-v4", "Atari"), ("examples.grid_target:GridTarget-v0", "Other")])
def test_env_family(env_id, family):
    assert benchmark.env_family(env_id) == family


def test_collect_picks_the_newest_full_train_run(data):
    rows = {(r.spec_file, r.spec_name): r for r in benchmark.collect([data])}
    assert len(rows) == 5
    # a spec file outside the lab's library and the working directory is shown relative to the latter
    label = os.path.relpath("/x/slm_lab/spec/benchmark/ppo/ppo_cartpole.json")
    ppo = rows[(label, "ppo_cartpole")]
    assert ppo.run_dir.name == "ppo_cartpole_2026_01_02_000000"
    assert (ppo.total_reward_ma, ppo.final_return, ppo.max_frame, ppo.sessions) == (480.0, 490.0, 1000, 2)
    assert ppo.wall_s == 70.0 and ppo.machine == MACHINE and ppo.family == "Classic control"
    assert rows[(os.path.relpath("/elsewhere/my_specs.json"), "ppo_cartpole")].total_reward_ma == 321.0


def test_benchmark_command_writes_the_page_and_graphs(data, tmp_path, capsys):
    out = tmp_path / "docs" / "BENCHMARKS.md"
    main(["benchmark", str(data), "--out", str(out)])
    assert "5 spec(s)" in capsys.readouterr().out
    page = out.read_text()
    sections = [line for line in page.splitlines() if line.startswith("## ")]
    assert sections == ["## Classic control", "## Box2D", "## MuJoCo", "## Atari"]
    ppo_line = next(line for line in page.splitlines() if "480" in line)
    for part in ("`ppo_cartpole`", "PPO", "CartPole-v1", "1,000", "| 2 |", "| 480 | 481 [475, 485] | 490 |",
                 "1 min 10 s", "Test CPU 3000, 8 cores"):
        assert part in ppo_line, ppo_line
    assert "| 20.5 | 21.5 | 30.5 |" in page  # one session: the IQM, no interval
    lunar_line = next(line for line in page.splitlines() if "LunarLander-v3" in line)
    assert "300,000" in lunar_line and "| 4 |" in lunar_line and "1 h 06 min" in lunar_line
    assert "not recorded" in next(line for line in page.splitlines() if "321" in line)
    for skipped in ("| 20 |", "| 40 |", "| 50 |", "| 100 |"):
        assert skipped not in page
    graphs = sorted(p.name for p in (out.parent / "benchmarks").iterdir())
    assert len(graphs) == 5  # one per row, the two ppo_cartpole ones under distinct names
    for name in graphs:
        assert f"(benchmarks/{name})" in page
    newest = next(g for g in graphs if g.startswith("ppo_cartpole__") and "elsewhere" not in g)
    assert (out.parent / "benchmarks" / newest).read_bytes().endswith(b"2026_01_02_000000")


def test_graphs_of_rows_gone_from_the_page_are_removed(data, tmp_path):
    graph_dir = tmp_path / "benchmarks"
    graph_dir.mkdir()
    (graph_dir / "old_spec_trial_graph.png").write_bytes(b"stale")
    (graph_dir / "diagram.png").write_bytes(b"not a trial graph")
    benchmark.benchmark([data], tmp_path / "BENCHMARKS.md")
    names = {p.name for p in graph_dir.iterdir()}
    assert "old_spec_trial_graph.png" not in names and "diagram.png" in names
    assert len(names) == 6


def test_rows_of_specs_without_runs_are_kept_from_the_page(data, tmp_path):
    out = tmp_path / "BENCHMARKS.md"
    benchmark.benchmark([data], out)
    before = out.read_text().splitlines()
    lunar = next(line for line in before if "ddqn_per_lunar" in line)
    newer = tmp_path / "newer"
    fake_run(newer, "ppo_cartpole", "2026_02_01_000000", ma=499.0)  # replaces its row
    rows = benchmark.benchmark([newer], out)
    after = out.read_text().splitlines()
    assert len(rows) == 1 and lunar in after  # kept as written, with its graph
    assert (tmp_path / "benchmarks" / "ddqn_per_lunar_trial_graph.png").exists()
    assert any("499" in line for line in after) and not any("| 480 |" in line for line in after)
    assert any("321" in line for line in after)  # the other spec file's ppo_cartpole stays too
    assert len([line for line in after if line.startswith("| `")]) == 5
    graphs = {p.name for p in (tmp_path / "benchmarks").iterdir()}
    assert len(graphs) == 5 and all(f"(benchmarks/{g})" in out.read_text() for g in graphs)


def test_rows_written_before_the_interval_column_get_a_dash_in_it(data, tmp_path):
    out = tmp_path / "BENCHMARKS.md"
    benchmark.benchmark([data], out)
    page = out.read_text().splitlines()
    lunar = next(i for i, line in enumerate(page) if "ddqn_per_lunar" in line)
    cells = page[lunar].split(" | ")
    old = " | ".join(cells[:6] + cells[7:])  # the row as the page wrote it without the column
    page[lunar] = old
    out.write_text("\n".join(page))
    (kept,) = [k for k in benchmark.read_page(out) if k.spec_name == "ddqn_per_lunar"]
    assert kept.line.split(" | ")[6] == "–" and kept.line.split(" | ")[5] == "230"
    assert len(kept.line.split(" | ")) == len(cells)


def test_rows_of_specs_gone_from_the_library_are_dropped(tmp_path):
    """A kept row of the lab's own library whose spec was renamed would list a command that fails."""
    data = tmp_path / "data"
    lib = "slm_lab/spec/benchmark/ppo/ppo_cartpole.json"
    for name in ("ppo_cartpole", "ppo_cartpole_renamed_away"):
        fake_run(data, name, "2026_01_01_000000", spec_file=f"/x/{lib}")
    out = tmp_path / "B.md"
    benchmark.benchmark([data], out)
    page = out.read_text().replace(f"`{os.path.relpath('/x/' + lib)}`", f"`{lib}`")  # as library rows read
    out.write_text(page)
    rows = benchmark.benchmark([tmp_path / "none"], out)
    assert rows == [] and "`ppo_cartpole`" in out.read_text() and "renamed_away" not in out.read_text()


def test_no_runs_gives_a_page_that_says_so(tmp_path):
    out = tmp_path / "B.md"
    assert benchmark.benchmark([tmp_path / "missing"], out) == []
    assert "No full train run" in out.read_text()


@pytest.mark.parametrize("seconds, text", [(5.4, "5 s"), (67, "1 min 07 s"), (3725, "1 h 02 min"), (None, "?")])
def test_format_wall(seconds, text):
    assert benchmark.format_wall(seconds) == text


def test_runs_record_their_mode_and_machine(tmp_path):
    from slm_lab.experiment.run_data import RunDir, machine_info

    run = RunDir.create("a", tmp_path)
    path = run.write_spec("a", {"x": 1}, "a", mode="dev")
    record = json.loads(path.read_text())["_run"]
    assert record["mode"] == "dev" and record["machine"] == machine_info()
    assert record["machine"]["cores"] >= 1 and record["machine"]["cpu"]


@pytest.mark.parametrize("path, label", [
    ("/anywhere/specs/v5/benchmark/ppo/ppo_cartpole.json", "original v5: benchmark/ppo/ppo_cartpole.json"),
    ("/home/u/specs/book/experimental/a3c/a3c_cartpole.json", "original book: experimental/a3c/a3c_cartpole.json"),
])
def test_the_original_libraries_are_labelled_by_generation(path, label):
    """A file of the original lab's libraries is named by generation, not by where it sits."""
    assert benchmark._spec_file_label(path) == label
