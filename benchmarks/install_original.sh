#!/usr/bin/env bash
# Install the original SLM Lab v5.3 (kengz/SLM-Lab, master) from its source into a virtual
# environment of its own, for benchmarks/vs_original.py. Nothing of it reaches this lab's .venv
# or its dependencies.
#
#   bash benchmarks/install_original.sh [DIR]        # default DIR: ../slm_lab_original
#   python benchmarks/vs_original.py SPEC_FILE SPEC_NAME --original-python DIR/venv/bin/python
#
# SLM_ORIGINAL_SRC: the original's git repository (a URL or a local clone; default GitHub's);
# SLM_ORIGINAL_REF: the branch, tag or commit to check out (default master); PYTHON: the
# interpreter of the new environment (default python3).
#
# What goes in, and why it differs from the original's own lock file:
# - torch is this lab's pin, the CPU build; the original's lock file takes a CUDA 12.8 build;
# - only what its training imports: its core packages without kaleido (a bundled browser, for
#   exporting graphs as images: without it the original warns and writes no PNGs), and of its
#   `ml` group everything but the GPU-only packages (lightning-thunder, nvfuser, cuDNN);
#   opencv's headless build stands in for opencv-python (the same cv2, no GUI libraries);
# - its `requires-python` (and torcharc 2's) says 3.12; both run on 3.11, the Python of this
#   lab's pinned CPU torch wheel here, so the check is waived for those two.
set -euo pipefail
DIR=$(realpath -m "${1:-$(dirname "$0")/../../slm_lab_original}")
SRC=${SLM_ORIGINAL_SRC:-https://github.com/kengz/SLM-Lab}
REF=${SLM_ORIGINAL_REF:-master}
PY=${PYTHON:-python3}
TORCH=$(grep -o '"torch==[^"]*"' "$(dirname "$0")/../pyproject.toml" | tr -d '"')

mkdir -p "$DIR"
[ -d "$DIR/src/.git" ] || git clone --quiet "$SRC" "$DIR/src"
git -C "$DIR/src" checkout --quiet "$REF"
[ -x "$DIR/venv/bin/python" ] || "$PY" -m venv "$DIR/venv"
log="$DIR/install.log"
echo "install_original: installing into $DIR/venv (log: $log)"
pip() { "$DIR/venv/bin/python" -m pip install -q "$@" >>"$log" 2>&1 || { tail -30 "$log"; exit 1; }; }
pip --upgrade pip
pip "$TORCH"
pip colorlover huggingface-hub loguru pandas pillow plotly pydash pyyaml regex typer ujson \
    ale-py gputil "gymnasium[box2d,classic-control,mujoco]" opencv-python-headless optuna psutil \
    pygame "ray[tune]" tensorboard
pip --ignore-requires-python "torcharc>=2"  # its TorchArcNet specs need 2.x, which says 3.12 too
pip --no-deps --ignore-requires-python -e "$DIR/src"
# from $DIR: run from here, `python -c` would find this lab's slm_lab/ first
(cd "$DIR" && env -u PYTHONPATH "$DIR/venv/bin/python" -c "import slm_lab.experiment.control, slm_lab.cli")
echo "install_original: done; pass --original-python $DIR/venv/bin/python to benchmarks/vs_original.py"
