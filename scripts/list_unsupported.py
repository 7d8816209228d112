"""Write docs/UNSUPPORTED.md: the original lab's specs that cannot run here, and why.

    python scripts/list_unsupported.py ROOT > docs/UNSUPPORTED.md

ROOT holds the original lab's `book/` and `v5/` spec folders.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from slm_lab.spec.survey import render_page, unsupported_runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="folder holding the original's book/ and v5/ spec folders")
    root = parser.parse_args().root
    if not all((root / gen).is_dir() for gen in ("book", "v5")):
        sys.exit(f"list_unsupported: {root} has no book/ and v5/ spec folders")
    sys.stdout.write(render_page(unsupported_runs(root)))


if __name__ == "__main__":
    main()
