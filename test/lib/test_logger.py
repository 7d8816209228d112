"""slm_lab/lib/logger.py: loggers under the 'slm_lab' root, one console handler, the format, levels, file handlers."""

import importlib
import logging
import re
import subprocess
import sys

import pytest

from slm_lab.lib import logger

LINE = r"\[\d\d\d\d-\d\d-\d\d \d\d:\d\d:\d\d {level} {name}\] {message}"


@pytest.fixture
def root_level():
    """Restores the lab root logger's level after a test that changes it."""
    root = logging.getLogger("slm_lab")
    level = root.level
    yield root
    root.setLevel(level)


def test_get_logger_puts_names_under_the_lab_root():
    assert logger.get_logger("foo").name == "slm_lab.foo"
    assert logger.get_logger("foo.bar").name == "slm_lab.foo.bar"
    assert logger.get_logger("slm_lab.env.base").name == "slm_lab.env.base"  # get_logger(__name__) unchanged
    assert logger.get_logger("slm_lab").name == "slm_lab"
    assert logger.get_logger("foo") is logger.get_logger("slm_lab.foo")  # one logger per name


def test_root_has_one_console_handler_and_does_not_propagate():
    root = logging.getLogger("slm_lab")
    consoles = [h for h in root.handlers if type(h) is logging.StreamHandler]
    assert len(consoles) == 1 and consoles[0].formatter._fmt == logger.FORMAT
    assert root.propagate is False  # a handler on Python's root logger does not print lab lines twice


def test_reimport_adds_no_duplicate_handler():
    root = logging.getLogger("slm_lab")
    before = list(root.handlers)
    importlib.reload(logger)
    importlib.reload(logger)
    assert root.handlers == before


def test_fresh_import_logs_info_to_stderr_in_the_lab_format():
    code = ("import importlib, logging\n"
            "from slm_lab.lib import logger\n"
            "importlib.reload(logger)\n"  # a second import must not add a second console handler
            "log = logger.get_logger('probe')\n"
            "log.info('hello %s', 'world')\n"
            "log.debug('hidden')\n"  # INFO by default
            "logging.basicConfig()\n"  # a handler on Python's root: lab lines must not reach it
            "log.warning('once')\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 2, lines
    assert re.fullmatch(LINE.format(level="INFO", name=r"slm_lab\.probe", message="hello world"), lines[0])
    assert re.fullmatch(LINE.format(level="WARNING", name=r"slm_lab\.probe", message="once"), lines[1])


def test_set_level_is_case_insensitive_and_applies_to_children(root_level):
    child = logger.get_logger("test_logger_level_probe")
    logger.set_level("debug")
    assert root_level.level == logging.DEBUG and child.getEffectiveLevel() == logging.DEBUG
    logger.set_level("WARNING")
    assert root_level.level == logging.WARNING and not child.isEnabledFor(logging.INFO)
    with pytest.raises(ValueError):
        logger.set_level("loud")


def test_file_handler_writes_the_lab_format_until_removed(tmp_path, root_level):
    logger.set_level("INFO")
    path = tmp_path / "run.log"
    handler = logger.add_file_handler(str(path))
    try:
        assert handler in root_level.handlers
        log = logger.get_logger("test_logger_file_probe")
        log.info("step %d", 5)
        log.debug("not at INFO")
    finally:
        logger.remove_handler(handler)
    assert handler not in root_level.handlers
    log.info("after removal")
    lines = path.read_text().splitlines()
    assert len(lines) == 1, lines
    assert re.fullmatch(LINE.format(level="INFO", name=r"slm_lab\.test_logger_file_probe", message="step 5"), lines[0])
