"""Checkpoints: a long computation's progress on disk, keyed by what decides its result.

Two forms, one rule: a checkpoint carries the *key*, the SHA-256 of the canonical JSON of
everything that decides the result (:func:`inputs_key`), and is used only by a computation
with the same key. A file whose key differs, that is not valid JSON (cut short, edited) or
whose content does not fit is ignored, never an error, and the work it held is redone.

* :func:`read_keyed` / :func:`write_keyed`: one JSON file rewritten atomically as a whole
  (the stepped sine, :class:`design.simulation.stepped.Checkpoint`, after every step);
* :class:`StudyCheckpoint`: a folder for a study made of many independent items (the samples
  of a Monte Carlo, the proposals to verify): one small file per completed chunk of items,
  written atomically when the chunk comes back, so the cost of a checkpoint does not grow
  with the study and results arriving in any order (a process pool, a cluster) are kept as
  they arrive. The items of a chunk are stored, not the chunk: a study resumed with another
  chunk size recomputes exactly the items that are missing.

Values go through JSON with ``repr`` floats, which round-trip exactly (NaN and ±inf
included), and a study uses the values *as stored* also when it was never interrupted
(:meth:`StudyCheckpoint.save` returns them), so a resumed run and an uninterrupted one
compute their final result from identical numbers.

Where: ``--checkpoint DIR`` names the folder that holds a study's checkpoint folders;
without it the folder is beside the output (``FILE.json`` -> ``FILE.checkpoint/``), or
``.isola-checkpoints/`` in the working folder (:func:`default_checkpoint_root`). Inside, each study has its own folder
``<kind>-<first 16 hex digits of the key>``; the caller removes it once the result is
safely written (:meth:`StudyCheckpoint.remove`).

Floor 0: imports only :mod:`design.io` and :mod:`design.errors`.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import InputError
from .io import atomic_write_text, probe_folder, to_jsonable

FORMAT = 1  # of the study checkpoint files


def inputs_key(inputs: dict) -> str:
    """SHA-256 of the canonical JSON of everything that determines a result."""
    text = json.dumps(to_jsonable(inputs), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def array_digest(x) -> str:
    """SHA-256 of an array's dtype, shape and bytes (for a key that covers drawn samples)."""
    a = np.ascontiguousarray(x)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()


def code_version() -> dict:
    """The package version and the git commit of the running code (None when installed)."""
    from . import __version__
    from .io import git_commit

    return {"version": __version__, "git_commit": git_commit()}


def _plain(x: Any) -> Any:
    # json's fallback for what it cannot encode itself; floats keep NaN/inf (unlike to_jsonable)
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if is_dataclass(x) and not isinstance(x, type):
        return asdict(x)
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"{type(x).__name__} cannot be stored in a checkpoint")


def dumps(x: Any) -> str:
    """JSON text of ``x`` that :func:`json.loads` turns back into the same floats."""
    return json.dumps(x, default=_plain, allow_nan=True, separators=(",", ":"))


# ----------------------------------------------------------------------------------------
# One file, rewritten as a whole
# ----------------------------------------------------------------------------------------

def read_keyed(path: str | Path, key: str) -> dict | None:
    """The JSON object in ``path`` if its ``key`` is ``key``; None if missing, unreadable,
    not a JSON object, or written by other inputs."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(data, dict) or data.get("key") != key:
        return None
    return data


def write_keyed(path: str | Path, key: str, body: dict) -> None:
    """Write ``{"key": key, **body}`` atomically (floats as ``repr``: exact on reading)."""
    atomic_write_text(path, json.dumps({"key": key, **body}))


# ----------------------------------------------------------------------------------------
# A folder of chunks
# ----------------------------------------------------------------------------------------

_CHUNK = re.compile(r"items-(\d+)-(\d+)\.json")


DEFAULT_ROOT = ".isola-checkpoints"


def default_checkpoint_root(output: str | Path | None) -> Path:
    """Where a study's checkpoints go without ``--checkpoint``: beside its output
    (``FILE.json`` -> ``FILE.checkpoint``, a report folder ``DIR`` -> ``DIR.checkpoint``),
    else ``.isola-checkpoints`` in the working folder."""
    if output:
        p = Path(output)
        stem = p.stem if p.suffix.lower() == ".json" else p.name
        if len(os.fsencode(stem)) > 200:  # within a folder's 255-byte names, and its own
            from .io import head_bytes

            stem = f"{head_bytes(stem, 180)}-{hashlib.sha256(os.fsencode(stem)).hexdigest()[:12]}"
        return p.with_name(stem + ".checkpoint")
    return Path(DEFAULT_ROOT)


def check_checkpoint_root(root: str | Path, flag: str = "--checkpoint") -> Path:
    """Fail before any work if ``root`` cannot hold checkpoints (a file, or no parent)."""
    r = Path(root)
    if len(os.fsencode(r.name)) > 255:
        raise InputError(flag, str(root), "its name is longer than a folder allows (255 bytes)")
    if r.exists() and not r.is_dir():
        raise InputError(flag, str(root), "is a file; give a folder for the checkpoints")
    parent = r.parent if str(r.parent) else Path(".")
    if not r.exists() and not parent.is_dir():
        raise InputError(flag, str(root), "its parent folder does not exist")
    probe_folder(r if r.is_dir() else parent, flag, str(root))
    return r


class StudyCheckpoint:
    """The completed items of one study, one file per chunk (see the module docstring).

    Parameters
    ----------
    root : folder that holds checkpoints (``--checkpoint DIR``, or beside the output)
    kind : short name of the study ("montecarlo", "propose-verify"), part of the folder name
    key : :func:`inputs_key` of everything that decides the items' results
    total : number of items of the study
    describe : a few plain values written to ``study.json`` for people (not read back)
    """

    def __init__(self, root: str | Path, kind: str, key: str, total: int,
                 describe: dict | None = None):
        self.root = Path(root)
        self.kind = kind
        self.key = key
        self.total = int(total)
        self.folder = self.root / f"{kind}-{key[:16]}"
        self.describe = describe or {}

    def __repr__(self) -> str:
        return f"StudyCheckpoint({str(self.folder)!r})"

    # -- reading
    def _read_chunk(self, path: Path) -> tuple[int, list] | None:
        m = _CHUNK.fullmatch(path.name)
        data = read_keyed(path, self.key)
        if m is None or data is None:
            return None
        a, b, res = data.get("start"), data.get("stop"), data.get("results")
        ok = (data.get("format") == FORMAT and data.get("total") == self.total
              and isinstance(a, int) and isinstance(b, int) and isinstance(res, list)
              and 0 <= a < b <= self.total and len(res) == b - a
              and (a, b) == (int(m.group(1)), int(m.group(2))))
        return (a, res) if ok else None

    def load(self) -> dict[int, Any]:
        """``{item index: result}`` of every item stored by this study (same key); files of
        other inputs, cut short or malformed are skipped."""
        out: dict[int, Any] = {}
        if not self.folder.is_dir():
            return out
        for path in sorted(self.folder.glob("items-*.json")):
            got = self._read_chunk(path)
            if got is not None:
                a, res = got
                out.update(zip(range(a, a + len(res)), res))
        return out

    # -- writing
    def open(self) -> None:
        """Create the folder (and ``root``) and describe the study in ``study.json``."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.folder / "study.json", json.dumps(
                {"key": self.key, "kind": self.kind, "total": self.total,
                 **to_jsonable(self.describe)}, indent=1) + "\n")
        except OSError as exc:
            raise InputError("--checkpoint", str(self.root),
                             f"cannot be written ({exc.strerror or exc}); give --checkpoint DIR "
                             "in a writable place") from None

    def save(self, start: int, results: Sequence[Any]) -> list:
        """Store the results of items ``start .. start+len-1``; return them as stored (the
        values the study must use, see the module docstring)."""
        b = start + len(results)
        text = dumps({"key": self.key, "format": FORMAT, "total": self.total, "start": int(start),
                      "stop": int(b), "results": list(results)})
        if not self.folder.is_dir():
            self.open()
        atomic_write_text(self.folder / f"items-{start:09d}-{b:09d}.json", text)
        return json.loads(text)["results"]

    def remove(self) -> None:
        """Delete this study's folder, and ``root`` too if that leaves it empty."""
        shutil.rmtree(self.folder, ignore_errors=True)
        try:
            self.root.rmdir()  # only if empty
        except OSError:
            pass

    def stale(self) -> list[Path]:
        """Folders of the same kind in ``root`` written by other inputs."""
        if not self.root.is_dir():
            return []
        return sorted(p for p in self.root.glob(f"{self.kind}-*")
                      if p.is_dir() and p != self.folder)

    def remove_stale(self) -> int:
        """Delete :meth:`stale` folders (for a root that belongs to one output); how many."""
        old = self.stale()
        for p in old:
            shutil.rmtree(p, ignore_errors=True)
        return len(old)
