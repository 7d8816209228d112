"""Errors the lab reports to the user as one clear line and exit code 2 (no traceback)."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class LabError(Exception):
    """A user-facing error: bad input, missing file, unavailable mode."""

    exit_code = 2


class SpecError(LabError):
    """A spec file that cannot be read or validated.

    The message names the file, the spec name and the key path, then says what was expected.
    """

    def __init__(self, message: str, file: str | None = None, spec_name: str | None = None,
                 key_path: str | None = None):
        self.file, self.spec_name, self.key_path, self.detail = file, spec_name, key_path, message
        where = [p for p in (file, f"spec '{spec_name}'" if spec_name else None,
                             f"key '{key_path}'" if key_path else None) if p]
        super().__init__(f"{': '.join(where)}: {message}" if where else message)

    def located(self, file: str, spec_name: str) -> SpecError:
        """This error (its class and attributes kept), also naming the file and spec it is in."""
        err = type(self).__new__(type(self))
        err.__dict__.update(self.__dict__)
        SpecError.__init__(err, self.detail, file, spec_name, self.key_path)
        return err


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """' (did you mean 'x'?)' for the closest choice, or '' when none is close."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""
