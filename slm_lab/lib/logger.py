"""The lab's logging: one format for the console and the run's text log."""

from __future__ import annotations

import logging
import sys

FORMAT = "[%(asctime)s %(levelname)s %(name)s] %(message)s"
_root = logging.getLogger("slm_lab")
if not _root.handlers:
    _handler = logging.StreamHandler(sys.stderr)
    _handler.setFormatter(logging.Formatter(FORMAT, "%Y-%m-%d %H:%M:%S"))
    _root.addHandler(_handler)
    _root.setLevel(logging.INFO)
    _root.propagate = False


def get_logger(name: str) -> logging.Logger:
    """A logger under the lab's root, e.g. get_logger(__name__)."""
    return logging.getLogger(name if name.startswith("slm_lab") else f"slm_lab.{name}")


def add_file_handler(path: str) -> logging.Handler:
    """Also write the lab's log to `path` (the run's log/ folder); returns the handler to remove."""
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter(FORMAT, "%Y-%m-%d %H:%M:%S"))
    _root.addHandler(handler)
    return handler


def set_level(level: str) -> None:
    _root.setLevel(level.upper())


def remove_handler(handler: logging.Handler) -> None:
    _root.removeHandler(handler)
    handler.close()
