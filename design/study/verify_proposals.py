"""The Drake verification of several proposals at once: in parallel, checkpointed, resumable.

``isola-rig propose --verify`` verifies every proposal it shows (``--top N``, default 3):
each design is one task, the Drake modes (lowest tilt/lateral mode against the analytic
wobble estimate) and :func:`design.study.verify.verify_rig`, sent to the executors of the
Monte Carlo (:func:`design.study.executors.open_executor`: a process pool, or a Dask
cluster). Each design's result is stored as it comes back
(:class:`design.checkpoint.StudyCheckpoint`), keyed by everything that decides it: the
designs' rig files, the analytic wobble estimates, quick/full, the code's version and
commit. Killed and run again, the command verifies only the designs that are missing; the
result is computed from the stored values in either case, so it is the same bit for bit
(apart from the seconds each check took).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..checkpoint import StudyCheckpoint, code_version, inputs_key
from ..rig import Rig
from .executors import map_chunks
from .progress import ProgressLine
from .proposal import design_rig
from .search import SearchResult


def verify_design(rig: Rig, wobble_hz: float, wobble_mode: str, quick: bool) -> dict[str, Any]:
    """One design: Drake's linearised modes with gravity, then the verification
    (:func:`design.study.verify.verify_rig`). Plain JSON values."""
    from ..multibody.modes import rig_modes
    from .verify import verify_rig

    drake = rig_modes(rig, gravity=True)
    wob = [m.f_hz for m in drake.modes if m.label in ("lateral", "tilt/wobble")]
    modes = {"analytic_wobble_hz": wobble_hz, "analytic_wobble_mode": wobble_mode,
             "drake_wobble_hz": min(wob) if wob else None,
             "drake_modes": [m.to_json() for m in drake.modes]}
    out = verify_rig(rig, quick=quick, progress=False)  # the study's own line tells progress
    return {"rig": rig.name, "verdict": bool(out.verdict), "summary": out.summary(),
            "reasons": list(out.reasons), "quick": bool(quick), "seconds": out.seconds,
            "result": out.to_json(), "modes": modes}


def verify_designs(items, quick: bool, verify=None) -> list[dict[str, Any]]:
    """The unit of work sent to executors: ``verify`` (default :func:`verify_design`) of
    each (rig, wobble_hz, wobble_mode) of ``items``."""
    fn = verify_design if verify is None else verify
    return [fn(rig, hz, mode, quick) for rig, hz, mode in items]


@dataclass
class ProposalVerification:
    ranks: list[int]
    quick: bool
    results: list[dict]  # one per rank, from verify_design
    resumed: int = 0  # designs taken from the checkpoint
    checkpoint: StudyCheckpoint | None = field(repr=False, default=None)

    @property
    def verified(self) -> list[int]:
        return [r for r, v in zip(self.ranks, self.results) if v["verdict"]]

    @property
    def not_verified(self) -> list[int]:
        return [r for r, v in zip(self.ranks, self.results) if not v["verdict"]]

    def to_json(self) -> dict[str, Any]:
        """The summary that goes under the result's ``verification`` key (each proposal's
        own result goes under its ``verification``)."""
        return {"ranks": self.ranks, "quick": self.quick, "verified": self.verified,
                "not_verified": self.not_verified, "note": ranking_note(self)}


def ranking_note(v: ProposalVerification) -> str:
    """E.g. "Drake verification (full check): proposals 1, 3 verified; 2 NOT verified"."""
    kind = "quick" if v.quick else "full"
    parts = []
    if v.verified:
        parts.append(f"{_ranks(v.verified)} verified")
    if v.not_verified:
        parts.append(f"{_ranks(v.not_verified)} NOT verified")
    return f"Drake verification ({kind} check): " + "; ".join(parts)


def _ranks(ranks: list[int]) -> str:
    return ("proposal " if len(ranks) == 1 else "proposals ") + ", ".join(map(str, ranks))


def verification_items(res: SearchResult, ranks: list[int]) -> list[tuple[Rig, float, str]]:
    """(rig, analytic wobble Hz, wobble mode) of each proposal rank (1-based)."""
    out = []
    for r in ranks:
        ev = res.best[r - 1]
        out.append((design_rig(ev, res, name=f"proposal-{r}"), float(ev.x["wobble_hz"]),
                    str(ev.x["wobble_mode"])))
    return out


def verification_key(items, quick: bool, verify=None) -> str:
    """The checkpoint key: the designs, quick/full, the code (and a caller's own check)."""
    own = None if verify is None else f"{verify.__module__}.{verify.__qualname__}"
    return inputs_key({"study": "propose-verify", "code": code_version(), "quick": bool(quick),
                       "designs": [{"rig": rig.to_dict(), "wobble_hz": hz, "wobble_mode": mode}
                                   for rig, hz, mode in items], "verify": own})


class _Tally:
    def __init__(self):
        self.yes = self.no = 0

    def add(self, results) -> None:
        for v in results:
            self.yes += bool(v["verdict"])
            self.no += not v["verdict"]

    def text(self) -> str:
        return f"{self.yes} verified, {self.no} NOT verified"


def verify_proposals(res: SearchResult, ranks: list[int] | None = None, *, quick: bool = False,
                     executor=None, checkpoint: str | Path | None = None, progress=None,
                     on_result=None, verify=None) -> ProposalVerification:
    """Verify proposals ``ranks`` (1-based; default all) in Drake, one task per design.

    Parameters
    ----------
    res : the search result
    ranks : proposals to verify, e.g. [1, 2, 3]
    quick : the quick check of :func:`design.study.verify.verify_rig`
    executor : where the designs run (:func:`design.study.executors.open_executor`)
    checkpoint : folder for the study's checkpoint (resumed from when the key matches);
        left in place: the caller removes it once the result is written
    progress : a :class:`~design.study.progress.ProgressLine` or a callable (done, total)
    on_result : called ``(rank, result)`` as each design's result comes back
    verify : a picklable ``(rig, wobble_hz, wobble_mode, quick) -> dict`` instead of
        :func:`verify_design` (the same keys; for tests)
    """
    ranks = list(ranks) if ranks is not None else list(range(1, len(res.best) + 1))
    items = verification_items(res, ranks)
    store = None
    done: dict[int, Any] = {}
    if checkpoint is not None:
        store = StudyCheckpoint(checkpoint, "propose-verify", verification_key(items, quick, verify),
                                len(items), describe={"ranks": ranks, "quick": quick})
        done = store.load()
    tally = _Tally()
    tally.add(done.values())

    def save(a, results):
        results = store.save(a, results) if store is not None else results
        tally.add(results)
        if on_result is not None:
            for k, v in enumerate(results):
                on_result(ranks[a + k], v)
        return results

    line = progress if isinstance(progress, ProgressLine) else None
    if line is not None:
        line.begin(len(items), len(done), tally.text)
    try:
        results = map_chunks(verify_designs, items, quick, verify, executor=executor, chunk_size=1,
                             progress=progress, done=done, save=save)
    finally:
        if line is not None:
            line.end()
    return ProposalVerification(ranks=ranks, quick=bool(quick), results=results,
                                resumed=len(done), checkpoint=store)
