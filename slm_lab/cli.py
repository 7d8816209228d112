"""The `slm-lab` command line (typer). Bad input ends with one clear line and exit code 2."""

from __future__ import annotations

import sys

import typer

from slm_lab.lib import logger
from slm_lab.lib.error import LabError

log = logger.get_logger(__name__)
DEMO = ("benchmark/ppo/ppo_cartpole.json", "ppo_cartpole", "train")  # PPO on CartPole: README's Quick start

app = typer.Typer(add_completion=False, no_args_is_help=False, help=(
    "SLM Lab: modular deep reinforcement learning (Foundations of Deep Reinforcement Learning).\n\n"
    "Examples:\n\n"
    "  slm-lab run                      # the demo: PPO learns CartPole in about a minute\n\n"
    "  slm-lab run slm_lab/spec/benchmark/reinforce/reinforce_cartpole.json reinforce_cartpole train\n\n"
    "  slm-lab run benchmark/reinforce/reinforce_cartpole.json reinforce_cartpole dev\n\n"
    "  slm-lab run my_spec.yaml my_ppo train --set env=CartPole-v1 --set env.max_frame=50000\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME train@latest       # resume the newest run of SPEC_NAME\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME enjoy@latest --record   # play its best checkpoint greedily\n\n"
    "  slm-lab validate SPEC_FILE [SPEC_NAME]            # check specs without running them\n\n"
    "  slm-lab show SPEC_FILE SPEC_NAME                  # the spec with every default filled in\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME search [--ray-address HOST:PORT]   # Ray Tune experiment\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME dev --set env.max_frame=2000   # a quick check of a spec\n\n"
    "  slm-lab plot data/RUN_A data/RUN_B --out both.png --band ci   # overlay trial curves\n\n"
    "  slm-lab compare data/RUN_A data/RUN_B   # P(A > B) with its interval, performance profile\n\n"
    "  slm-lab retro data/RUN                 # regenerate a run folder's metrics and graphs\n\n"
    "  slm-lab benchmark                      # finished train runs under data/ → docs/BENCHMARKS.md"))


def _version(value: bool) -> None:
    if value:
        import slm_lab

        typer.echo(f"slm-lab {slm_lab.__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the lab's version and exit")) -> None:
    """The commands below; `slm-lab --version` prints the version."""


@app.command(help=(
    "Run SPEC_NAME from SPEC_FILE in MODE (default train). No arguments: the demo.\n\n"
    "Modes: dev | train | search | train@{run_dir|latest} | enjoy@{run_dir|latest|session_spec_file} | "
    "eval@{run_dir|latest|session_spec_file} (see MODE below).\n\n"
    "Examples:\n\n"
    "  slm-lab run slm_lab/spec/benchmark/reinforce/reinforce_cartpole.json reinforce_cartpole train\n\n"
    "  python run_lab.py benchmark/reinforce/reinforce_cartpole.json reinforce_cartpole dev\n\n"
    "  slm-lab run my_spec.yaml my_spec train --set env=CartPole-v1\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME train --set env.max_frame=20000 --set meta.max_session=1\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME search --ray-address HEAD_IP:6379\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME search --tracker mlflow --tracker wandb   # also to MLflow, W&B\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME train@latest --set env.max_frame=200000   # resume, train on\n\n"
    "  slm-lab run SPEC_FILE SPEC_NAME enjoy@latest --episodes 3 --record\n\n"
    "  slm-lab run data/RUN/NAME_t0_spec.json NAME eval@NAME_t0_s1 --episodes 10 --stochastic"))
def run(
    spec_file: str = typer.Argument(None, help="JSON or YAML spec file: a path, or relative to slm_lab/spec/"),
    spec_name: str = typer.Argument(None, help="name of the spec inside the file"),
    mode: str = typer.Argument("train", help=(
        "dev (1 session, ≤10k frames, verbose), train (one Trial), search (an Experiment of trials "
        "on Ray Tune), train@{run_dir|latest} (resume from the run's own spec, possibly with a larger "
        "--set env.max_frame), enjoy@{run_dir|latest|session_spec_file} (play the best checkpoint of "
        "a session, session 0 of a run folder), eval@{...} (score it over --episodes)")),
    sets: list[str] = typer.Option([], "--set", "-s", help=(
        "--set var=value fills ${var} in the spec; a dotted key sets that spec key, e.g. "
        "--set env.max_frame=20000 --set meta.max_session=1 (repeatable); a key that is neither "
        "is an error")),
    episodes: int = typer.Option(5, help="enjoy@ / eval@: episodes to play"),
    record: bool = typer.Option(False, "--record", help="enjoy@: write an MP4 video beside the session spec"),
    stochastic: bool = typer.Option(False, "--stochastic", help=(
        "enjoy@ / eval@: sample actions from the agent's action policy, as in training, instead of "
        "playing the greedy (best-rated) action")),
    use_spec_file: bool = typer.Option(False, "--use-spec-file", help=(
        "train@: resume with SPEC_FILE as it is now (plus the run's --set values) instead of the "
        "spec the run recorded")),
    ray_address: str = typer.Option(None, "--ray-address", envvar="RAY_ADDRESS", help=(
        "search: run on the Ray cluster at this address (e.g. 10.0.0.5:6379) instead of in-process")),
    trackers: list[str] = typer.Option([], "--tracker", help=(
        "also log to this experiment tracker: mlflow | wandb (repeatable; as --set meta.trackers=...); "
        "needs pip install 'slm-lab[trackers]'")),
    mlflow_uri: str = typer.Option(None, "--mlflow-uri", help=(
        "the MLflow store or server, e.g. sqlite:///mlflow.db or http://HOST:5000 (switches the mlflow "
        "tracker on; as --set meta.mlflow_uri=...); unset: MLFLOW_TRACKING_URI, else ./mlflow.db")),
) -> None:
    if spec_file is None:
        spec_file, spec_name, mode = DEMO
        log.info("no spec given: running the demo (PPO on CartPole); see `slm-lab run --help`")
    elif spec_name is None:
        raise LabError("give SPEC_NAME after SPEC_FILE (or no arguments for the demo)")
    from slm_lab.experiment.lab import run_lab

    run_lab(spec_file, spec_name, mode, _tracker_sets(_parse_sets(sets), trackers, mlflow_uri), episodes=episodes,
            record=record, ray_address=ray_address, stochastic=stochastic, use_spec_file=use_spec_file)


@app.command(help=(
    "Check SPEC_NAME of SPEC_FILE (every spec of the file without SPEC_NAME) as `run` would before "
    "it starts, env and agent built once, without running anything. Exit 2 if one is bad."))
def validate(
    spec_file: str = typer.Argument(..., help="JSON or YAML spec file"),
    spec_name: str = typer.Argument(None, help="one spec of the file (default: all of them)"),
    sets: list[str] = typer.Option([], "--set", "-s", help="as for run (repeatable)"),
) -> None:
    from slm_lab.experiment.check import validate_specs

    bad = validate_specs(spec_file, spec_name, _parse_sets(sets))
    if bad:
        raise LabError(f"{bad} spec(s) of {spec_file} are bad (above)")


@app.command(help="Print SPEC_NAME of SPEC_FILE as the lab runs it: normalised, every default filled in (JSON).")
def show(
    spec_file: str = typer.Argument(..., help="JSON or YAML spec file"),
    spec_name: str = typer.Argument(..., help="the spec's name in the file"),
    sets: list[str] = typer.Option([], "--set", "-s", help="as for run (repeatable)"),
) -> None:
    import json

    from slm_lab.spec.validate import load_spec, spec_to_dict

    typer.echo(json.dumps(spec_to_dict(load_spec(spec_file, spec_name, _parse_sets(sets))), indent=2))


@app.command(help=(
    "Overlay the mean curve of a session dataframe column (default total_reward_ma) of every trial of the "
    "run folders in one PNG, with a band over sessions. Curves are named by spec name and searched values."))
def plot(
    run_dirs: list[str] = typer.Argument(..., help="run folders, e.g. data/ppo_cartpole_2026_01_01_120000"),
    out: str = typer.Option("multi_trial_graph.png", "--out", "-o", help="PNG file to write"),
    title: str = typer.Option(None, help="graph title"),
    metric: str = typer.Option("total_reward_ma", help="column to draw: total_reward (smoothed), loss, entropy, ..."),
    labels: list[str] = typer.Option([], "--label", help="legend name of each curve, in order (repeatable)"),
    band: str = typer.Option("std", help="band over sessions: std | ci (95% bootstrap of the mean) | minmax | none"),
) -> None:
    from slm_lab.experiment.retro import plot_runs

    count = plot_runs(run_dirs, out, title, metric=metric, labels=labels, band=band)
    typer.echo(f"{count} trial curve(s) → {out}")


@app.command(help=(
    "Compare two runs of one env: each run's IQM over sessions with its 95% bootstrap interval, the "
    "probability of improvement P(A > B) with its interval, and a performance-profile PNG."))
def compare(
    run_a: str = typer.Argument(..., help="run folder A"),
    run_b: str = typer.Argument(..., help="run folder B"),
    metric: str = typer.Option("strength", help="session metric to compare (strength, final_return, ...)"),
    out: str = typer.Option("performance_profile.png", "--out", "-o", help="PNG file to write"),
    trial_a: int = typer.Option(0, help="trial of run A (a search run has several)"),
    trial_b: int = typer.Option(0, help="trial of run B"),
) -> None:
    from slm_lab.experiment.compare import compare as compare_runs, format_comparison

    result = compare_runs(run_a, run_b, out, metric=metric, trial_a=trial_a, trial_b=trial_b)
    typer.echo("\n".join(format_comparison(result)))


@app.command(help="Retro-analysis: regenerate a finished run folder's metrics and graphs from its files.")
def retro(run_dir: str = typer.Argument(..., help="a run folder under data/")) -> None:
    from slm_lab.experiment.retro import retro_analyse

    summary = retro_analyse(run_dir)
    typer.echo(f"{summary['spec_name']}: {len(summary['trials'])} trial(s) analysed in {run_dir}")


@app.command(help=(
    "The benchmark almanac: the newest full train run of each spec under DATA_DIRS (default data/) "
    "→ a Markdown page with a table per env family (classic control, Box2D, MuJoCo, Atari) and "
    "the trial graphs copied beside it. Dev and search runs, runs with --set key.path overrides "
    "and unfinished runs are left out."))
def benchmark(
    data_dirs: list[str] = typer.Argument(None, help="folders of run folders (default: data)"),
    out: str = typer.Option("docs/BENCHMARKS.md", "--out", "-o", help="Markdown page to write"),
    graph_dir: str = typer.Option(None, "--graph-dir", help="where the trial graphs go (default: benchmarks/ beside --out)"),
) -> None:
    from slm_lab.experiment.benchmark import benchmark as run_benchmark

    rows = run_benchmark(data_dirs or ["data"], out, graph_dir)
    typer.echo(f"{len(rows)} spec(s) from runs → {out}")


@app.command("random-baseline", help="Measure random-policy returns of envs into the lab's baseline table.")
def random_baseline(
    env_ids: list[str] = typer.Argument(..., help="gymnasium ids, e.g. CartPole-v1 ALE/Pong-v5"),
    episodes: int = typer.Option(100, help="episodes per env"),
    seed: int = typer.Option(0, help="seed of the first episode"),
) -> None:
    from slm_lab.experiment.random_baseline import update_table

    for env_id, row in update_table(env_ids, episodes, seed).items():
        if env_id in env_ids:
            typer.echo(f"{env_id}: mean {row['mean']:.3f} std {row['std']:.3f} over {row['episodes']} episodes")


def _parse_sets(sets: list[str]) -> dict[str, str]:
    pairs = {}
    for item in sets:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise LabError(f"--set expects key=value, got '{item}'")
        pairs[key] = value
    return pairs


def _tracker_sets(sets: dict[str, str], trackers: list[str], mlflow_uri: str | None) -> dict[str, str]:
    """--tracker and --mlflow-uri as the --set keys they stand for, added to any given."""
    if mlflow_uri:
        sets["meta.mlflow_uri"] = mlflow_uri
        trackers = [*trackers, "mlflow"]
    if trackers:
        given = [t for t in sets.get("meta.trackers", "").split(",") if t.strip()]
        sets["meta.trackers"] = ",".join(dict.fromkeys(t.strip() for t in [*given, *trackers]))
    return sets


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors print one line and exit 2; bugs keep their traceback."""
    try:
        app(args=argv, standalone_mode=False)
    except LabError as err:
        typer.echo(f"slm-lab: error: {err}", err=True)
        sys.exit(err.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("slm-lab: interrupted", err=True)
        sys.exit(130)
    except Exception as err:
        import click

        if isinstance(err, click.ClickException):
            err.show()
            sys.exit(2)
        raise


if __name__ == "__main__":
    main()
