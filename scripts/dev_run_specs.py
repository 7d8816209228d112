"""Run every spec name of the given spec files in dev mode and print which pass.

Each spec runs in its own `run_lab.py FILE NAME dev` subprocess (at most 10k frames, one
session), so one crash or hang cannot stop the others. Specs whose nets are RecurrentNet are
listed apart: that net type is another issue's work.

    python scripts/dev_run_specs.py PATH/TO/book/experimental/{a2c,ppo,sac,sil}/*.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from slm_lab.spec.loader import read_spec_file

ROOT = Path(__file__).resolve().parents[1]


def is_recurrent(spec: dict) -> bool:
    """True when any net of the spec is a RecurrentNet."""
    return "RecurrentNet" in json.dumps(spec)


def run_one(spec_file: str, spec_name: str, timeout: int) -> tuple[bool, float, str]:
    """(passed, wall seconds, last stderr/stdout line) of one dev-mode run."""
    start = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "run_lab.py", spec_file, spec_name, "dev"], cwd=ROOT,
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, time.perf_counter() - start, f"timeout after {timeout} s"
    lines = (proc.stderr + proc.stdout).strip().splitlines()
    return proc.returncode == 0, time.perf_counter() - start, lines[-1] if lines else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec_files", nargs="+")
    parser.add_argument("--timeout", type=int, default=900, help="seconds per spec")
    parser.add_argument("--only", default=None, help="run only spec names containing this")
    args = parser.parse_args()
    failed = 0
    for spec_file in args.spec_files:
        spec_file = str(Path(spec_file).resolve())
        for name, spec in read_spec_file(spec_file).items():
            if args.only and args.only not in name:
                continue
            passed, wall, last = run_one(spec_file, name, args.timeout)
            failed += not passed
            tag = "recurrent " if is_recurrent(spec) else ""
            print(f"{'PASS' if passed else 'FAIL'} {tag}{Path(spec_file).name}:{name} ({wall:.0f} s)"
                  + ("" if passed else f"\n    {last}"), flush=True)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
