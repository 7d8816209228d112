"""Every module of slm_lab/ imports on its own, with no other module of the lab loaded first.

An import cycle can hide behind import order: `import a` works when `b` was imported before
it, and fails when `a` comes first. So each module is imported alone. A fresh `python -c` per
module would pay torch's start-up once per module (minutes on 2 cores); instead one fresh interpreter
loads the third-party modules the lab needs (found by a first child that imports everything),
then forks a child per module (one per core at a time), each starting with no `slm_lab` module in
`sys.modules`.
"""

import ast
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


def start(fn):
    """Run fn in a forked child; (its pid, the read end of what it writes)."""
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
    return pid, read


def finish(pid, read):
    """A started child's (exit status, what it wrote)."""
    with os.fdopen(read, "rb") as f:
        out = f.read().decode()
    return os.waitpid(pid, 0)[1], out


def in_child(fn):
    return finish(*start(fn))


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
def report(name, child):
    status, out = finish(*child)
    if status:
        print(f"{name}: {out or f'exit status {status}'}")


running = []  # a child per core at a time, reported in the modules' order
for name in names:
    running.append((name, start(lambda name=name: importlib.import_module(name) and "")))
    if len(running) >= (os.cpu_count() or 1):
        report(*running.pop(0))
for item in running:
    report(*item)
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


# Modules that import by name on purpose, not to dodge a cycle: the package's lazy API (so that
# `import slm_lab.cli` stays quick) and `env.name = "package.module:Class"` (the user's module).
IMPORTLIB_USERS = {"slm_lab", "slm_lab.env.base"}
# The one import that still runs against the layers, from inside a function: EnvSpec checks the
# env's keyword arguments against its constructor (env/kwargs.py), and the env package imports
# EnvSpec. Moving that check above the env (spec/validate.py) changes where EnvSpec raises.
KNOWN_BACK_EDGES = {("slm_lab.spec.sections", "slm_lab.env.kwargs")}


def imported_names(path: Path, module: str) -> set[str]:
    """Every slm_lab module a file's import statements name, those inside functions included,
    with the packages above each (importing a.b.c runs a/__init__ and a/b/__init__ first)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package `level - 1` above this one
                parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            names |= {base} | {f"{base}.{a.name}" for a in node.names}
    return {".".join(n.split(".")[:i]) for n in names if n.split(".")[0] == "slm_lab"
            for i in range(1, n.count(".") + 2)}


def import_graph() -> dict[str, set[str]]:
    """module → the lab modules its import statements load (its own packages left out)."""
    paths = {name: ROOT.joinpath(*name.split(".")).with_suffix(".py") for name in module_names()}
    paths = {n: p if p.exists() else p.with_suffix("") / "__init__.py" for n, p in paths.items()}
    return {m: {t for t in imported_names(p, m) if t in paths and t != m and not m.startswith(t + ".")}
            for m, p in paths.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of the graph as a path that ends where it starts, or []."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt, path + [nxt])):
                return cycle
        state[node] = 2
        return []

    return next((c for n in sorted(graph) if n not in state and (c := visit(n, [n]))), [])


def test_the_cycle_finder_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) == []


def test_the_import_graph_has_no_cycle_even_through_function_local_imports():
    """A function-local import runs late, so it can hide a cycle that `test_every_module_imports_alone`
    never sees: here every import statement counts."""
    graph = import_graph()
    assert "slm_lab.agent.algorithm" in graph["slm_lab.spec.validate"]  # a plain import of the registries
    assert graph["slm_lab.spec"] == set()  # the ground floor loads without the floor above
    for source, target in KNOWN_BACK_EDGES:
        assert target in graph[source], f"{source} no longer imports {target}: drop it from KNOWN_BACK_EDGES"
        graph[source] -= {t for t in graph[source] if target == t or target.startswith(t + ".")}
    assert find_cycle(graph) == []


def test_no_module_imports_by_name_but_those_that_must():
    """importlib.import_module or __import__ hides an import from readers and from the graph above."""
    users = set()
    for name in module_names():
        path = ROOT.joinpath(*name.split(".")).with_suffix(".py")
        path = path if path.exists() else path.with_suffix("") / "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            called = node.func if isinstance(node, ast.Call) else None
            if getattr(called, "attr", getattr(called, "id", None)) in ("import_module", "__import__"):
                users.add(name)
    assert users == IMPORTLIB_USERS
