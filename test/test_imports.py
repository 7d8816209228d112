"""Every module of slm_lab/ imports on its own, with no other module of the lab loaded first.

An import cycle can hide behind import order: `import a` works when `b` was imported before
it, and fails when `a` comes first. So each module is imported alone. A fresh `python -c` per
module would pay torch's start-up once per module (minutes on 2 cores); instead one fresh interpreter
loads the third-party modules the lab needs (found by a first child that imports everything),
then forks a child per module, each starting with no `slm_lab` module in `sys.modules`.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# runs in a fresh interpreter; prints one "module: error" block per failure
DRIVER = r'''
import importlib, os, sys, traceback

names = sys.argv[1:]  # the package first, then its modules


def in_child(fn):
    """Run fn in a forked child; (exit status, what it wrote)."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            out, code = fn(), 0
        except BaseException:
            out, code = traceback.format_exc(), 1
        os.write(write, out.encode())
        os._exit(code)
    os.close(write)
    with os.fdopen(read, "rb") as f:
        out = f.read().decode()
    return os.waitpid(pid, 0)[1], out


def third_party():
    """What the modules import outside the package; a module that fails is reported later."""
    before = set(sys.modules)
    for name in names:
        try:
            importlib.import_module(name)
        except Exception:
            pass
    return "\n".join(m for m in sys.modules if m not in before and m.partition(".")[0] != names[0])


_, out = in_child(third_party)
for name in out.split():  # in load order, so parents come first
    try:
        importlib.import_module(name)
    except Exception:  # a name that is no importable module (e.g. __mp_main__): the children load it
        pass
assert not any(m.partition(".")[0] == names[0] for m in sys.modules)
for name in names:
    status, out = in_child(lambda: importlib.import_module(name) and "")
    if status:
        print(f"{name}: {out or f'exit status {status}'}")
'''


def module_names() -> list[str]:
    """Dotted names of every module and package under slm_lab/, read from the files."""
    names = []
    for path in sorted((ROOT / "slm_lab").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def test_module_names_cover_the_package():
    names = module_names()
    assert {"slm_lab", "slm_lab.cli", "slm_lab.agent.algorithm", "slm_lab.agent.algorithm.base"} <= set(names)
    assert len(names) == len(set(names)) > 50


def failures(names: list[str], path: Path) -> str:
    """The driver's report on importing each of `names` alone, with `path` first on sys.path."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(path), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", DRIVER, *names], cwd=path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="the driver forks a child per module")


@needs_fork
def test_a_cycle_is_caught_whichever_module_comes_first(tmp_path):
    pkg = tmp_path / "cyc"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from cyc.b import B\nA = 1\n")
    (pkg / "b.py").write_text("from cyc.a import A\nB = 1\n")
    (pkg / "c.py").write_text("C = 1\n")
    report = failures(["cyc", "cyc.a", "cyc.b", "cyc.c"], tmp_path)
    assert [line.partition(":")[0] for line in report.splitlines() if line.startswith("cyc")] == ["cyc.a", "cyc.b"]
    assert "circular import" in report


@needs_fork
def test_every_module_imports_alone():
    report = failures(module_names(), ROOT)
    assert report == "", f"modules that fail to import alone:\n{report}"
