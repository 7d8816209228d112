"""benchmarks/install_original.sh: it parses, and what it installs is what its header says. Running
it needs the network (the original's repository, PyPI), so the end-to-end check is by hand:
`bash benchmarks/install_original.sh DIR`, then `benchmarks/vs_original.py ... --original-python
DIR/venv/bin/python`."""

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).parents[2]
SCRIPT = REPO / "benchmarks" / "install_original.sh"


def test_the_script_parses():
    subprocess.run(["bash", "-n", str(SCRIPT)], check=True)


def test_it_takes_this_labs_torch_pin_and_leaves_out_what_its_header_says():
    text = SCRIPT.read_text()
    pins = re.findall(r'"torch==[^"]*"', (REPO / "pyproject.toml").read_text())
    assert len(pins) == 1  # the script's grep must find exactly one pin
    installs = " ".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))
    for left_out in ("lightning-thunder", "nvfuser", "nvidia-cudnn", "kaleido"):  # GPU-only, and the browser
        assert left_out not in installs
    assert '"torcharc>=2"' in installs and '"$TORCH"' in installs
