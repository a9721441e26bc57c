"""Atomic result files with provenance: inputs, package versions, git commit, seed."""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import secrets
import stat
import sys
from dataclasses import asdict, is_dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .vcs import git_commit

_PACKAGES = ("isola-rig", "numpy", "scipy", "matplotlib", "drake")


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def provenance(inputs: Any = None, seed: int | None = None, command: list[str] | None = None) -> dict:
    """What produced a result: inputs, versions, commit, seed, command line, time."""
    return {
        "inputs": to_jsonable(inputs),
        "seed": seed,
        "command": command if command is not None else sys.argv,
        "versions": {n: _version(n) for n in _PACKAGES} | {"python": platform.python_version()},
        "git_commit": git_commit(),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


def to_jsonable(x: Any) -> Any:
    """Dataclasses, numpy arrays and scalars to plain JSON values (NaN -> null)."""
    if is_dataclass(x) and not isinstance(x, type):
        return to_jsonable(asdict(x))
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, Path):
        return str(x)
    return x


def distinct_digits(*values: float | None, least: int = 4, most: int = 8) -> int:
    """Significant digits (``least`` to ``most``) at which the differences between the given
    numbers (None ignored) print to within a tenth: an interval "0.165 .. 0.165" or a move
    "34 -> 34 mm" (or "34 -> 33.99", which reads 0.01 mm) of a free length by 2 µm says
    nothing."""
    nums = sorted({float(v) for v in values if v is not None and math.isfinite(v)})
    for d in range(least, most + 1):
        shown = [float(f"{x:.{d}g}") for x in nums]
        if all(abs((s1 - s0) - (x1 - x0)) <= 0.1 * (x1 - x0)
               for x0, x1, s0, s1 in zip(nums, nums[1:], shown, shown[1:])):
            return d
    return most


def interval_ends(ends, *also: float | None, scale: float = 1.0,
                  open_text: str = "open") -> tuple[str, str, int]:
    """(lo, hi, digits): an interval's ends (SI, None where open) times ``scale``, printed
    with the :func:`distinct_digits` of the ends and the numbers ``also`` (already scaled)
    printed beside them; ``open_text`` for an open end."""
    lo, hi = (None if e is None else e * scale for e in (ends or (None, None)))
    d = distinct_digits(lo, hi, *also)
    return tuple(open_text if e is None else f"{e:.{d}g}" for e in (lo, hi)) + (d,)


def check_writable(path: str | Path | None, flag: str = "output") -> Path | None:
    """Check before any work that an output file can be written (its folder exists)."""
    if path is None:
        return None
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(flag, str(path), "its folder does not exist")
    limit = name_limit(parent)
    if limit is not None and len(os.fsencode(p.name)) > limit:
        raise InputError(flag, str(path), f"its name is longer than the folder allows ({limit} bytes)")
    if p.is_dir():
        raise InputError(flag, str(path), "is a folder; give a file name")
    probe_folder(parent, flag, str(path))
    return p


def name_limit(folder: str | Path) -> int | None:
    """The longest file name (bytes) ``folder`` allows, where the system says (POSIX
    pathconf); None where it does not (Windows, or no limit)."""
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return None
    return limit if limit and limit > 0 else None


def head_bytes(name: str, n: int) -> str:
    """The longest start of ``name`` that is at most ``n`` bytes in the file system's
    encoding (UTF-8), cut between characters."""
    b = os.fsencode(name)
    if len(b) <= n:
        return name
    for k in range(4):  # a UTF-8 character is at most four bytes
        try:
            return b[:n - k].decode("utf-8")
        except UnicodeDecodeError:
            continue
    return os.fsdecode(b[:n])  # not UTF-8 (undecodable bytes kept as surrogate escapes)


def probe_folder(folder: str | Path, flag: str, value: str) -> None:
    """Fail before any work if no file can be created in ``folder``: a temporary file of the
    kind the atomic writes use is created and removed (a permission check alone passes for
    root on a read-only or immutable folder)."""
    try:
        fd, tmp = _create_temporary(Path(folder) / ".isola-rig-probe")
    except OSError as exc:
        raise InputError(flag, value, f"cannot be written there ({exc.strerror or exc})") from None
    os.close(fd)
    try:
        os.unlink(tmp)
    except OSError:
        pass


def _create_temporary(path: Path) -> tuple[int, Path]:
    """A new file beside ``path``, opened for writing, with the mode a plain ``open`` gives.

    Not ``tempfile.mkstemp``: its 0600 would survive the rename and leave every result file
    readable by its owner only. Created with 0666 minus the umask (0644 under umask 022) or,
    when ``path`` exists, with that file's permission bits, as rewriting it in place would.
    """
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
    except OSError:
        mode = None
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        # at most 120 bytes of the name: a long (valid) name plus the prefix and the suffix
        # would pass the folder's limit (255 bytes) and fail only after the work
        tmp = path.parent / f".{head_bytes(path.name, 120)}.{secrets.token_hex(6)}.tmp"
        try:
            fd = os.open(tmp, flags, 0o666)
        except FileExistsError:
            continue
        if mode is not None:
            try:
                os.chmod(tmp, mode)
            except OSError:
                pass
        return fd, tmp
    raise FileExistsError(f"no free temporary name beside {path}")


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write to a temporary file beside ``path`` and rename it into place.

    The file gets the mode the user's umask gives (or keeps the mode of the file it replaces).
    """
    path = Path(path)
    fd, tmp = _create_temporary(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, result: dict, prov: dict) -> None:
    """A JSON result with its provenance under the key ``provenance``."""
    body = dict(to_jsonable(result))
    body["provenance"] = prov
    atomic_write_text(path, json.dumps(body, indent=1, allow_nan=False) + "\n")


def write_csv(path: str | Path, header: list[str], rows, prov: dict) -> None:
    """CSV with the provenance as leading '#' comment lines."""
    lines = ["# " + line for line in json.dumps(prov, indent=None).splitlines()]
    lines.append(",".join(header))
    for row in rows:
        lines.append(",".join(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v)
                              for v in row))
    atomic_write_text(path, "\n".join(lines) + "\n")


def save_figure(fig, path: str | Path, prov: dict) -> None:
    """Save a matplotlib figure as PNG atomically, the provenance in its text chunk."""
    import io as _io

    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=150, bbox_inches="tight",
                metadata={"Software": "isola-rig", "Description": json.dumps(prov)})
    atomic_write_bytes(path, buf.getvalue())
