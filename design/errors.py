"""The one exception type for bad input, so the CLI can turn it into one clear line."""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any


class InputError(ValueError):
    """Bad user input: names the field, the value and what is allowed.

    The CLI prints ``str(err)`` as a single line and exits with status 2.
    """

    def __init__(self, field: str, value: Any, allowed: str, source: str | None = None):
        self.field = field
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field} = {value!r}: {allowed}")

    def __reduce__(self):
        # raised in a worker process of a study, it crosses back pickled: rebuilt from its
        # four fields (the default would call __init__ with the message alone and fail, and
        # the pool would report itself broken instead of the input)
        return type(self), (self.field, self.value, self.allowed, self.source)


def finite_number(field: str, value: Any, *, source: str | None = None,
                  positive: bool = False, nonnegative: bool = False, unit: str = "") -> float:
    """Return ``value`` as a float after checking it is a finite real number."""
    u = f" ({unit})" if unit else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(field, value, f"must be a number{u}", source)
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the floats (TOML integers are exact)
        v = math.inf
    if not math.isfinite(v):
        raise InputError(field, value, f"must be a finite number{u}", source)
    if positive and not v > 0:
        raise InputError(field, value, f"must be a positive number{u}", source)
    if nonnegative and v < 0:
        raise InputError(field, value, f"must be zero or positive{u}", source)
    return v


def positive_int(field: str, value: Any, *, source: str | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(field, value, "must be a positive integer", source)
    return int(value)


class MissingInput(InputError):
    """Input that was not given at all: the message leads with what to give.

    ``str(err)`` is ``"<what>: <give>"``, e.g. ``"no input: give a RIG.toml file or ..."``.
    """

    def __init__(self, what: str, give: str, source: str | None = None):
        self.field, self.value, self.allowed, self.source = what, None, give, source
        where = f"{source}: " if source else ""
        ValueError.__init__(self, f"{where}{what}: {give}")

    def __reduce__(self):
        return type(self), (self.field, self.allowed, self.source)


def did_you_mean(word: str, choices) -> str:
    """``" (did you mean 'x'?)"`` for the choice nearest to a mistyped ``word`` (difflib's
    similarity ratio of at least 0.6, case ignored), or ``""`` when none is near."""
    by_lower = {str(c).lower(): str(c) for c in choices}
    near = difflib.get_close_matches(str(word).lower(), list(by_lower), n=1, cutoff=0.6)
    return f" (did you mean {by_lower[near[0]]!r}?)" if near else ""


def check_table(section: str, table: Any, allowed: set[str], required: set[str],
                source: str | None = None, prefix: str | None = None) -> dict:
    """Check a parsed TOML table: a table, no unknown keys, every required key present.

    Field names in errors are ``<prefix><key>``, with the prefix ``"<section>."`` by default
    (give ``prefix=""`` for a file's top level).
    """
    if not isinstance(table, dict):
        raise InputError(section, table, "must be a TOML table", source)
    where = "at the top level" if prefix == "" else f"in [{section}]"
    prefix = f"{section}." if prefix is None else prefix
    for key in table:
        if key not in allowed:
            raise InputError(f"{prefix}{key}", table[key],
                             f"unknown key {key!r} {where}{did_you_mean(key, allowed)}; "
                             f"allowed keys are {', '.join(sorted(allowed))}", source)
    for key in sorted(required):
        if key not in table:
            raise InputError(f"{prefix}{key}", None, "missing; this field is required", source)
    return table


def read_text_file(path: str | Path, field: str) -> str:
    """The text of an input file the user wrote (UTF-8, a byte-order mark read past, as
    editors and spreadsheets may save it); a file that is not UTF-8 or cannot be read is
    one InputError naming ``field``."""
    try:
        return Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(field, str(path), f"is not a UTF-8 text file (byte "
                         f"0x{exc.object[exc.start]:02x} at offset {exc.start}); save it as "
                         "UTF-8") from None
    except OSError as exc:
        raise InputError(field, str(path), f"cannot be read ({exc.strerror or exc})") from None


def check_input_file(path: str | Path, field: str, missing: str = "no such file") -> None:
    """An input file that exists and is a file: one InputError naming ``field`` otherwise (a
    folder is named as one, not as missing)."""
    path = Path(path)
    try:
        if path.is_dir():
            raise InputError(field, str(path), "is a folder; give a file")
        if not path.is_file():
            raise InputError(field, str(path), missing)
    except OSError as exc:  # a name too long, say
        raise InputError(field, str(path), f"cannot be read ({exc.strerror or exc})") from None


def read_toml(path: str | Path, field: str, missing: str = "no such file") -> tuple[dict, str]:
    """Parse a TOML input file; a missing or unparsable file is one InputError naming ``field``.

    Returns the mapping and the path as a string (the ``source`` for later errors).
    """
    path = Path(path)
    src = str(path)
    check_input_file(path, field, missing)
    text = read_text_file(path, field)
    try:
        return tomllib.loads(text), src
    except tomllib.TOMLDecodeError as exc:
        raise InputError(field, src, f"is not valid TOML ({exc})") from None
