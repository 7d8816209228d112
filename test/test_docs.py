"""The repo's map stays inside the repo: docs/ARCHITECTURE.md, the code's citations of it, and
no pointers to files outside the repo (the design notes or the sibling spec folder)."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARCHITECTURE = ROOT / "docs" / "ARCHITECTURE.md"
OUTSIDE = ("DESIGN" + ".md", "../" + "shared")  # spelt apart so that this file does not match
BINARY = (".png", ".jpg", ".gif", ".mp4", ".pt", ".pdf")


def repo_files() -> list[str]:
    """Tracked files and untracked ones that git does not ignore, relative to the root."""
    try:
        out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [f for f in out.splitlines() if (ROOT / f).is_file() and not f.endswith(BINARY)]


def test_no_file_points_outside_the_repo():
    """Only tests that read the original lab's spec files from the sibling folder may name it."""
    found = []
    for name in repo_files():
        text = (ROOT / name).read_text(errors="replace")
        for ref in OUTSIDE:
            if ref in text and not (ref == OUTSIDE[1] and name.startswith("test/")):
                found.append(f"{name}: {ref}")
    assert not found, "point at docs/ARCHITECTURE.md or a PATH/TO/ placeholder instead:\n" + "\n".join(found)


def sections() -> set[str]:
    return set(re.findall(r"^## (\d+)\. ", ARCHITECTURE.read_text(), re.M))


def test_every_cited_section_exists():
    cited = {}
    for name in repo_files():
        text = (ROOT / name).read_text(errors="replace")
        for match in re.finditer(r"ARCHITECTURE\.md((?: §\d+,?)+)", text):
            for number in re.findall(r"\d+", match.group(1)):
                cited.setdefault(number, []).append(name)
    assert cited, "the code cites the page's sections"
    missing = {n: files for n, files in cited.items() if n not in sections()}
    assert not missing, f"sections cited but not in docs/ARCHITECTURE.md: {missing}"


def inline_code(markdown: str) -> set[str]:
    """The page's inline code spans (outside code blocks), a line break read as a space."""
    prose = re.sub(r"```.*?```", "", markdown, flags=re.S)
    return {" ".join(span.split()) for span in re.findall(r"`([^`]+)`", prose)}


def test_the_names_the_page_cites_exist():
    """Each identifier the page cites (`Session._save_dfs`, `NETS[type].Spec`) is a word of the
    lab's source, and each file it cites (`spec/validate.py`) is in the repo or in slm_lab/."""
    words = set(re.findall(r"\w+", "\n".join(p.read_text() for p in (ROOT / "slm_lab").rglob("*.py"))))
    unknown = []
    for span in inline_code(ARCHITECTURE.read_text()):
        if re.fullmatch(r"[\w./-]+\.(py|md|json)", span) and "/" in span:
            if not ((ROOT / span).exists() or (ROOT / "slm_lab" / span).exists()):
                unknown.append(span)
        elif re.fullmatch(r"[A-Za-z_][\w.]*(\[\w+\])?[\w.]*(\(\))?", span):
            unknown += [f"{span} ({part})" for part in re.findall(r"\w+", span) if part not in words]
    assert not unknown, f"docs/ARCHITECTURE.md cites names the code does not have: {unknown}"


def test_the_page_lists_every_package():
    text = ARCHITECTURE.read_text()
    packages = sorted(p.name for p in (ROOT / "slm_lab").iterdir() if (p / "__init__.py").is_file())
    assert [p for p in packages if f"`slm_lab/{p}/`" not in text] == []
