"""The book's entry point: `python run_lab.py SPEC_FILE SPEC_NAME MODE` (same as `slm-lab run`)."""

import sys

from slm_lab.cli import main

if __name__ == "__main__":
    main(["run", *sys.argv[1:]])
