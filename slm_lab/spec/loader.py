"""Find and read spec files: JSON with trailing commas (book) and YAML with anchors (v5)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from slm_lab.lib.error import SpecError, did_you_mean

SPEC_DIR = Path(__file__).resolve().parent
DICT_SOURCE = "<spec dict>"  # how errors name a spec built in code


class _SpecYamlLoader(yaml.SafeLoader):
    """YAML 1.1 (PyYAML) reads `3e-4`, without a dot, as a string; a spec means the number, as
    JSON and YAML 1.2 do."""


_SpecYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+$"), list("-+.0123456789"))


def resolve_spec_path(spec_file: str | Path) -> Path:
    """The spec file as an absolute path: as given, relative to the cwd, to `slm_lab/spec/`, or
    (for the book's `slm_lab/spec/benchmark/...` paths run outside the repo root) to the folder
    that holds the `slm_lab` package."""
    path = Path(spec_file).expanduser()
    candidates = [path] if path.is_absolute() else [Path.cwd() / path, SPEC_DIR / path]
    if not path.is_absolute() and path.parts[:2] == ("slm_lab", "spec"):
        candidates.append(SPEC_DIR.parents[1] / path)
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    tried = ", ".join(str(c) for c in candidates)
    raise SpecError(f"spec file not found (tried {tried})", file=str(spec_file))


def strip_trailing_commas(text: str) -> str:
    """Blank out commas that follow a value and precede a closing bracket, outside strings.

    The comma becomes a space so that line and column numbers of later errors stay true; a comma
    right after `{`, `[`, `:` or `,` is left for the JSON parser to report.
    """
    out = list(text)
    in_string = escaped = False
    pending = None  # index of a trailing-comma candidate with only whitespace after it
    last = ""  # the last significant character outside strings
    for i, ch in enumerate(text):
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string, last = False, ch
            continue
        if ch.isspace():
            continue
        if ch in "]}" and pending is not None:
            out[pending] = " "
        pending = i if ch == "," and last not in ("", "{", "[", ":", ",") else None
        in_string = ch == '"'
        last = ch
    return "".join(out)


def _parse_json(text: str, file: str) -> Any:
    try:
        return json.loads(strip_trailing_commas(text))
    except json.JSONDecodeError as e:
        raise SpecError(f"invalid JSON at line {e.lineno}, column {e.colno}: {e.msg}", file=file) from None


def _parse_yaml(text: str, file: str) -> Any:
    try:
        return yaml.load(text, Loader=_SpecYamlLoader)  # a SafeLoader: builds no objects
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise SpecError(f"invalid YAML{where}: {e.problem or e.context}", file=file) from None
    except yaml.YAMLError as e:
        raise SpecError(f"invalid YAML: {e}", file=file) from None


def read_spec_file(path: str | Path) -> dict[str, dict]:
    """All specs in a file, by name (see `spec_mapping`)."""
    path = Path(path)
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise SpecError(f"cannot read spec file: {e.strerror}", file=file) from None
    is_yaml = path.suffix.lower() in (".yaml", ".yml")
    return spec_mapping(_parse_yaml(text, file) if is_yaml else _parse_json(text, file), file)


def from_python(obj: Any) -> Any:
    """A spec mapping built in code as a file would give it: JSON types only (tuples → lists), so
    that it is validated exactly like a file. numpy scalars count as the numbers they hold."""
    try:
        return json.loads(json.dumps(obj, default=_plain))
    except (TypeError, ValueError) as e:
        raise SpecError(f"a spec built in code must hold JSON values only: {e}", file=DICT_SOURCE) from None


def _plain(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{obj!r} ({type(obj).__name__}) is not a JSON value")


def spec_mapping(data: Any, file: str) -> dict[str, dict]:
    """The specs of a parsed file, by name; names starting with `_` only hold anchors and are dropped."""
    if not isinstance(data, dict):
        raise SpecError("a spec file must map spec names to specs", file=file)
    specs = {name: spec for name, spec in data.items() if not str(name).startswith("_")}
    for name, spec in specs.items():
        if not isinstance(spec, dict):
            raise SpecError(f"expected a mapping of sections, got {type(spec).__name__}",
                            file=file, spec_name=str(name))
    return specs


def select_spec(specs: dict[str, dict], spec_name: str, file: str | None = None) -> dict:
    """The spec called `spec_name`, or a SpecError listing the names the file has."""
    if spec_name in specs:
        return specs[spec_name]
    available = ", ".join(sorted(specs)) or "none"
    raise SpecError(f"no spec named '{spec_name}'{did_you_mean(spec_name, specs)}; "
                    f"available: {available}", file=file)
