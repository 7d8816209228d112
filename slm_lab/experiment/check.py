"""`slm-lab validate`: every check `slm-lab run` makes before a run folder exists, and no run."""

from __future__ import annotations

import sys
from typing import Any

from slm_lab.experiment.preflight import check_runnable
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import fan_out_sets, load_spec
from slm_lab.spec.loader import read_spec_file, resolve_spec_path


def validate_spec(spec_file: str, spec_name: str, sets: dict[str, Any] | None = None) -> list[str]:
    """One line per run the spec makes (one per `spec_params` combination): what it runs; a bad
    one raises its LabError."""
    lines = []
    for run_sets in fan_out_sets(spec_file, spec_name, sets):
        spec = load_spec(spec_file, spec_name, run_sets)
        if spec.search:
            from slm_lab.experiment.search import check_search

            check_search(spec)
        check_runnable(spec)
        search = f", search over {len(spec.search)} key(s)" if spec.search else ""
        lines.append(f"{spec_name}: ok ({spec.agent.algorithm.name} on {spec.env.name}, {spec.meta.max_session} "
                     f"session(s), {spec.env.max_frame} frames{search})")
    return lines


def validate_specs(spec_file: str, spec_name: str | None = None, sets: dict[str, Any] | None = None) -> int:
    """Validate `spec_name` (its LabError raised), or every spec of the file, each bad one's error
    printed; a line for each good one. Returns the number of bad specs."""
    if spec_name:
        print("\n".join(validate_spec(spec_file, spec_name, sets)))
        return 0
    bad = 0
    for name in read_spec_file(resolve_spec_path(spec_file)):
        try:
            print("\n".join(validate_spec(spec_file, name, sets)))
        except LabError as err:
            bad += 1
            print(f"slm-lab: error: {err}", file=sys.stderr)
    return bad
