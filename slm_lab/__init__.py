"""SLM Lab: modular deep reinforcement learning (Foundations of Deep Reinforcement Learning).

From Python: `slm_lab.train(spec)` runs a spec, `slm_lab.load(run_dir)` gives a trained
`Policy` (see slm_lab/api.py and README, "From Python"). They are imported on first use, so
that `import slm_lab.cli` stays quick.
"""

from importlib import metadata

try:
    __version__ = metadata.version("slm-lab")
except metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "unknown"

_API = {"train": "slm_lab.api", "load": "slm_lab.api", "Result": "slm_lab.api", "Policy": "slm_lab.policy"}
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        import importlib

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'slm_lab' has no attribute '{name}'")
