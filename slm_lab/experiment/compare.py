"""`slm-lab compare RUN_A RUN_B`: is A better than B, and how sure can four seeds make us?

Each run folder's trial gives one score per session (a session metric, default `strength`).
The comparison reports each run's IQM with its 95% bootstrap interval, the probability of
improvement P(A > B) (the chance that a session of A scores above a session of B) with its
interval, and writes a performance-profile graph: the fraction of each run's sessions above
every score threshold, with a bootstrap band (slm_lab/lib/stats.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slm_lab.experiment import analysis, retro
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import plot, plot_search, stats, util
from slm_lab.lib.error import LabError, did_you_mean

PROFILE_POINTS = 200


@dataclass
class RunScores:
    label: str
    algorithm: str
    env: str
    max_frame: int
    scores: np.ndarray  # one per session

    @property
    def iqm(self) -> tuple[float, float, float]:
        return stats.iqm_interval(self.scores)


def run_scores(root: str | Path, metric: str, trial: int = 0) -> RunScores:
    """The session scores of trial `trial` of a run folder, from its session metrics files."""
    if metric not in analysis.INTERVAL_METRICS:
        raise LabError(f"--metric {metric!r}: expected a session metric, one of "
                       f"{', '.join(analysis.INTERVAL_METRICS)}{did_you_mean(metric, analysis.INTERVAL_METRICS)}")
    run_dir = RunDir(root)
    if not run_dir.root.joinpath("info").is_dir():
        raise LabError(f"{root} is not a run folder (no info/ in it)")
    spec_name = retro.find_spec_name(run_dir)
    prename = RunDir.prename(spec_name, trial)
    spec_path = run_dir.spec_file(prename)
    if not spec_path.exists():
        raise LabError(f"{root} has no trial {trial} ({spec_path.name} is missing)")
    spec = util.read_json(spec_path)[spec_name]
    paths = run_dir.session_metrics_files(prename)
    scores = np.array([util.read_json(p)[metric] for p in paths], dtype=float)
    if not np.isfinite(scores).any():
        raise LabError(f"{root}: no session of {prename} has a finite {metric} "
                       f"(no session metrics in info/: did the run finish? `slm-lab retro {root}` rebuilds them)")
    label = spec_name if trial == 0 else prename
    return RunScores(label, spec["agent"]["algorithm"]["name"], spec["env"]["name"], spec["env"]["max_frame"], scores)


def compare(root_a: str | Path, root_b: str | Path, out: str | Path, metric: str = "strength",
            trial_a: int = 0, trial_b: int = 0) -> dict:
    """P(A > B) over `metric` with its interval, both runs' IQM intervals; writes the profile PNG."""
    a, b = run_scores(root_a, metric, trial_a), run_scores(root_b, metric, trial_b)
    if a.env != b.env:
        raise LabError(f"compare needs runs of one env: {root_a} ran {a.env}, {root_b} ran {b.env}; "
                       f"their {metric} is not on one scale")
    if a.label == b.label:
        a.label, b.label = f"{a.label} ({Path(root_a).name})", f"{b.label} ({Path(root_b).name})"
    improvement = stats.improvement_interval([a.scores], [b.scores])
    finite = np.concatenate([a.scores, b.scores])
    finite = finite[np.isfinite(finite)]
    span = max(finite.max() - finite.min(), 1e-9)
    taus = np.linspace(finite.min() - 0.05 * span, finite.max() + 0.05 * span, PROFILE_POINTS)
    profiles = {f"{r.label} ({r.algorithm}, {np.isfinite(r.scores).sum()} sessions)":
                (taus, *stats.performance_profile([r.scores], taus)) for r in (a, b)}
    frames = plot.format_frames(a.max_frame) if a.max_frame == b.max_frame else \
        f"{plot.format_frames(a.max_frame)} / {plot.format_frames(b.max_frame)}"
    title = (f"Performance profile: {a.label} vs {b.label} on {a.env}, {frames} frames\n"
             f"P({a.label} > {b.label}) = {_fmt(improvement[0])}, 95% CI [{_fmt(improvement[1])}, "
             f"{_fmt(improvement[2])}]")
    plot_search.plot_profiles(profiles, out, title, f"session {metric} (score threshold τ)")
    return {"metric": metric, "a": a, "b": b, "probability_of_improvement": improvement, "graph": Path(out)}


def _fmt(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.3g}"


def format_comparison(result: dict) -> list[str]:
    """The lines `slm-lab compare` prints."""
    a, b, metric = result["a"], result["b"], result["metric"]
    lines = []
    for r in (a, b):
        value, low, high = r.iqm
        n = int(np.isfinite(r.scores).sum())
        lines.append(f"{r.label} ({r.algorithm} on {r.env}, {n} sessions): {metric} IQM {_fmt(value)}, "
                     f"95% CI [{_fmt(low)}, {_fmt(high)}]")
    p, low, high = result["probability_of_improvement"]
    lines.append(f"P({a.label} > {b.label}) = {_fmt(p)}, 95% CI [{_fmt(low)}, {_fmt(high)}] "
                 f"(chance that a session of {a.label} scores a higher {metric} than one of {b.label})")
    if np.isfinite(low) and (low > 0.5 or high < 0.5):
        better = a.label if low > 0.5 else b.label
        lines.append(f"  the interval excludes 0.5: {better} is better on {metric} at this confidence")
    elif np.isfinite(low):
        lines.append("  the interval contains 0.5: these sessions cannot tell which is better")
    lines.append(f"performance profile → {result['graph']}")
    return lines
