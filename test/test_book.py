"""docs/BOOK.md and the code cannot drift apart: every command in the page's code blocks runs.

Each `python run_lab.py ...` and `slm-lab run ...` line of a code block is parsed; the two forms
of a chapter must give the same arguments; each distinct spec then runs through the book's entry
point (run_lab.py, in-process) in dev mode on a tiny frame budget (`--set env.max_frame=...`).
Lines with placeholders (SPEC_FILE, RUN, ...) only have their mode checked.
"""

from __future__ import annotations

import json
import os
import re
import runpy
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from slm_lab.cli import DEMO
from slm_lab.experiment import lab
from slm_lab.lib import logger
from slm_lab.spec.validate import load_spec
from slm_lab.spec.loader import resolve_spec_path

ROOT = Path(__file__).resolve().parents[1]
BOOK = ROOT / "docs" / "BOOK.md"
CHAPTERS = {2, 3, 4, 5, 6, 7, 8}  # the chapters that train an agent
BUDGET = 1024  # frames per dev run (a multiple of every num_envs): each spec acts, checkpoints, mostly trains
PLACEHOLDER = re.compile(r"[A-Z][A-Z_]{2,}")  # SPEC_FILE, SPEC_NAME, RUN, NAME


@dataclass(frozen=True)
class Command:
    chapter: int | None
    form: str  # "run_lab" (the book's) or "slm-lab"
    args: tuple[str, ...]  # after `python run_lab.py` / `slm-lab run`
    line: str

    @property
    def positional(self) -> list[str]:
        return [a for a in self.args if not a.startswith("-")][:3]

    @property
    def is_template(self) -> bool:
        return any(PLACEHOLDER.search(a) for a in self.positional)

    @property
    def spec(self) -> tuple[str, str, str]:
        """(spec file, spec name, mode); no arguments is the demo."""
        if not self.args:
            return DEMO
        file, name, *mode = self.positional
        return file, name, (mode or ["train"])[0]


def book_commands() -> list[Command]:
    commands, chapter, in_block = [], None, False
    for line in BOOK.read_text(encoding="utf-8").splitlines():
        if line.startswith("#") and not in_block:
            match = re.match(r"#+ Chapter (\d+)\b", line)
            chapter = int(match.group(1)) if match else (chapter if line.startswith("###") else None)
        elif line.lstrip().startswith("```"):
            in_block = not in_block
        elif in_block and line.lstrip().startswith(("python run_lab.py", "slm-lab run")):
            tokens = shlex.split(line, comments=True)
            if tokens[:2] == ["python", "run_lab.py"]:
                commands.append(Command(chapter, "run_lab", tuple(tokens[2:]), line.strip()))
            elif tokens[:2] == ["slm-lab", "run"]:
                commands.append(Command(chapter, "slm-lab", tuple(tokens[2:]), line.strip()))
    return commands


COMMANDS = book_commands()
RUNNABLE = sorted({c.spec[:2] for c in COMMANDS if not c.is_template})  # each spec once, whatever its mode


def test_book_covers_the_training_chapters_in_both_forms():
    assert CHAPTERS <= {c.chapter for c in COMMANDS}
    for chapter in CHAPTERS:
        forms = {}
        for c in COMMANDS:
            if c.chapter == chapter:
                forms.setdefault(c.form, set()).add(c.args)
        assert forms.get("run_lab") and forms["run_lab"] == forms.get("slm-lab"), (
            f"chapter {chapter}: each `python run_lab.py ARGS` needs its `slm-lab run ARGS` and back: {forms}")


def test_book_specs_are_the_lab_library_and_modes_are_valid():
    for c in COMMANDS:
        file, name, mode = c.spec
        lab._check_mode(re.sub(r"@.*", "@x", mode))
        if c.is_template:
            continue
        path = resolve_spec_path(file)
        if c.chapter in CHAPTERS:
            assert path.is_relative_to(ROOT / "slm_lab" / "spec" / "benchmark"), c.line
        spec = load_spec(file, name)
        if mode == "search":
            assert spec.search, f"{c.line}: the spec has no search section"


def _ids(spec):
    return f"{spec[1]}-{Path(spec[0]).stem}"


@pytest.mark.parametrize("spec", RUNNABLE, ids=[_ids(s) for s in RUNNABLE])
def test_book_command_runs_in_dev_mode(spec, tmp_path, monkeypatch):
    """The book's entry point as the page gives it, in dev mode on BUDGET frames."""
    file, name = spec
    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(lab, "DATA_DIR", tmp_path / "data")
    monkeypatch.setattr(sys, "argv", ["run_lab.py", file, name, "dev", "--set", f"env.max_frame={BUDGET}"])
    try:
        runpy.run_path(str(ROOT / "run_lab.py"), run_name="__main__")
    finally:
        logger.set_level("INFO")  # dev mode turns on debug logging for the process
    (run,) = (tmp_path / "data").iterdir()
    metrics = json.loads((run / f"{name}_t0_trial_metrics_scalar.json").read_text())
    assert BUDGET <= metrics["frame"] < BUDGET + 16
    assert json.loads((run / f"{name}_spec.json").read_text())["_run"]["mode"] == "dev"


def test_slm_lab_console_script_runs_the_book_path_from_any_folder(tmp_path):
    """`slm-lab run slm_lab/spec/benchmark/...` as printed, from a folder that is not the repo root."""
    script = Path(sys.executable).with_name("slm-lab")
    if not script.exists():
        pytest.skip("the slm-lab console script is not installed beside this python")
    c = next(c for c in COMMANDS if c.form == "slm-lab" and c.chapter == 2)
    file, name, _ = c.spec
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    result = subprocess.run([str(script), "run", file, name, "dev", "--set", "env.max_frame=300"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"{name} done in " in result.stdout and ": final_return" in result.stdout
    assert list((tmp_path / "data").glob(f"{name}_*/{name}_t0_trial_metrics_scalar.json"))
