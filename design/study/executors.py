"""Where the samples of a study run: in this process, on a process pool, or on a Dask cluster.

Every study builds all its samples first (from its seed) and then evaluates them in
chunks through a :class:`concurrent.futures.Executor`; results come back in the order
of the samples, so a study gives the same numbers serially, on a process pool or on
Dask. ``open_executor`` picks the executor:

* ``workers=1``: :class:`SerialExecutor` (no processes; best for small studies and
  debugging);
* ``dask="tcp://host:port"``: the ``concurrent.futures`` face of a
  ``distributed.Client`` connected to that scheduler (``client.get_executor()``);
* otherwise a :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
  processes (default: the machine's cores), started from a fork server.

:func:`map_chunks` hands each chunk's results to the caller as it comes back (a study's
checkpoint stores it at once) and skips the items a checkpoint already holds. On Dask, a
worker that dies while it holds a chunk costs nothing but time: the scheduler gives the
chunk to another worker (``distributed.scheduler.allowed-failures``, default 3, is how many
workers may die holding one task before it is reported failed).

Functions sent to an executor must be importable module-level functions and their
arguments picklable (a :class:`design.rig.Rig` is).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
from typing import Any, Callable, Iterator, Sequence

from ..errors import InputError


# Local worker processes: at most MAX_WORKERS_PER_CORE per core. The studies are CPU-bound
# (beyond the cores, processes only take turns) and every process holds its own numpy and
# scipy (with --verify pydrake too, some 0.3 GB): --workers 100000 forked thousands of
# processes until the machine stalled. A few per core still let a user oversubscribe a
# machine whose core count the container understates.
MAX_WORKERS_PER_CORE = 4


def check_workers(workers) -> int | None:
    """--workers: None (all cores) or an integer from 1 to MAX_WORKERS_PER_CORE x the cores."""
    if workers is None:
        return None
    cores = os.cpu_count() or 1
    top = MAX_WORKERS_PER_CORE * cores
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= top:
        raise InputError("--workers", workers, f"must be an integer from 1 to {top} "
                         f"({MAX_WORKERS_PER_CORE} per core, {cores} cores here: the work is "
                         "CPU-bound, more processes only take turns)")
    return workers


# What a study's workers import (``open_executor(preload=...)``): the analytic studies, and
# with Drake verification pydrake and the multibody model code as well.
STUDY_PRELOAD = ("design.study.montecarlo", "design.study.verify_proposals")
DRAKE_PRELOAD = ("pydrake.systems.framework", "pydrake.systems.analysis",
                 "pydrake.multibody.plant", "pydrake.multibody.parsing",
                 "design.multibody.model", "design.multibody.sweep", "design.study.verify")


class SerialExecutor(cf.Executor):
    """A ``concurrent.futures`` executor that runs each call at once, in this process."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # the caller sees it through fut.result()
            fut.set_exception(exc)
        return fut


def _probe_dask(address: str, timeout: float) -> None:
    """Fail fast when no Dask scheduler answers at ``address``: a TCP connection (refused at
    once; unanswered within ``timeout``), then Dask's handshake (a server that is not Dask)."""
    import asyncio
    import socket
    from urllib.parse import urlsplit

    u = urlsplit(address)
    if u.scheme in ("tcp", "tls") and u.hostname and u.port:
        try:
            socket.create_connection((u.hostname, u.port), timeout=timeout).close()
        except OSError as exc:
            raise InputError("--dask", address, "no Dask scheduler answers there "
                             f"({exc.strerror or type(exc).__name__})") from None
    try:
        asyncio.get_running_loop()
        return  # inside an event loop (a notebook): the Client's own timeout applies
    except RuntimeError:
        pass
    from distributed.comm import connect

    async def hello():
        comm = await connect(address, timeout=timeout)
        await comm.close()

    try:
        asyncio.run(hello())
    except Exception as exc:  # noqa: BLE001 (anything: the address is not a scheduler)
        what = ("timed out" if isinstance(exc, (TimeoutError, asyncio.TimeoutError)) else
                f"a server answers, not with Dask's handshake: {type(exc).__name__}")
        raise InputError("--dask", address, f"no Dask scheduler answers there ({what})") from None


def _connect_dask(address: str, timeout: float):
    try:
        import distributed
    except ImportError:
        raise InputError("--dask", address, "needs dask[distributed]: pip install "
                         "'isola-rig[dask]'") from None
    if not isinstance(address, str) or "://" not in address:
        raise InputError("--dask", address, "must be a scheduler address such as "
                         "tcp://host:8786")
    _probe_dask(address, timeout)
    try:
        return distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError("--dask", address, f"no Dask scheduler answers there ({exc})") from None


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as fh:  # Linux: the state follows the command name
            return fh.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except (OSError, IndexError):
        return True  # elsewhere: as far as we can tell


def _watch_parent(pid: int, every: float = 1.0) -> None:
    """Pool initializer: end this worker when the study's process ``pid`` is gone (killed
    with SIGKILL, it cannot shut its pool down), instead of waiting for work forever.

    Gone: no longer running, a zombie included (its parent, e.g. a test, may reap it only
    once the worker has closed the pipes it inherited). A worker started by the fork server
    is not the study's child, and the fork server lives as long as its workers do, so the
    worker's own parent says nothing."""
    import threading
    import time

    def watch():
        while True:
            time.sleep(every)
            if not _alive(pid):
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="isola-watch-parent").start()


def _abort_pool(ex: cf.ProcessPoolExecutor) -> None:
    """Stop a pool now (an interrupted study): drop queued chunks, end running ones."""
    procs = list((getattr(ex, "_processes", None) or {}).values())  # the pool's own children
    ex.shutdown(wait=False, cancel_futures=True)  # (forgets its processes: listed before)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(5)


@contextlib.contextmanager
def open_executor(workers: int | None = None, dask: str | None = None,
                  dask_timeout: float = 5.0,
                  preload: Sequence[str] = ()) -> Iterator[cf.Executor]:
    """An executor for a study's chunks (see the module docstring); closed on exit.

    Parameters
    ----------
    workers : int, optional
        Processes of the local pool (1: serial in this process; default: all cores). The
        pool starts its workers from a fork server (no threads or locks of this process are
        copied into them); each ends itself if this process dies.
    dask : str, optional
        Address of a running Dask scheduler (``tcp://host:port``); overrides ``workers``.
    dask_timeout : float
        Seconds to wait for the scheduler before giving up (a refused connection fails at
        once). Nothing has been computed or written when that fails.
    preload : module names the fork server imports once, before it forks the workers (a
        local pool only): each worker then starts with them imported instead of importing
        them itself (pydrake and the model code: about 1.5 s of each worker's start, measured
        on the Monte Carlo with ``--verify``). A module that fails to import is skipped there
        and imported by the worker as usual. The fork server is one per process: the preload
        of the first pool a process opens is the one it keeps.

    An exception inside the block (an interrupted study) stops a local pool at once: queued
    chunks are dropped and running ones ended (their results were not needed: a study's
    checkpoint holds what had come back).
    """
    if dask:
        client = _connect_dask(dask, dask_timeout)
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    check_workers(workers)
    n = workers or os.cpu_count() or 1
    if n == 1:
        yield SerialExecutor()
        return
    import multiprocessing

    ctx = multiprocessing.get_context("forkserver")
    if preload:
        ctx.set_forkserver_preload(list(preload))
    ex = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx,
                                initializer=_watch_parent, initargs=(os.getpid(),))
    try:
        yield ex
    except BaseException:
        _abort_pool(ex)
        raise
    ex.shutdown(wait=True)


def chunks(n: int, size: int) -> list[tuple[int, int]]:
    """(start, stop) of consecutive chunks covering range(n)."""
    size = max(1, int(size))
    return [(i, min(i + size, n)) for i in range(0, n, size)]


def missing_chunks(n: int, size: int, have) -> list[tuple[int, int]]:
    """(start, stop) of chunks of at most ``size`` covering the indices of range(n) not in
    ``have``, each a run of consecutive indices (a fresh study: :func:`chunks`)."""
    size = max(1, int(size))
    out: list[tuple[int, int]] = []
    i = 0
    while i < n:
        if i in have:
            i += 1
            continue
        j = i
        while j < n and j - i < size and j not in have:
            j += 1
        out.append((i, j))
        i = j
    return out


def map_chunks(fn: Callable[..., Sequence[Any]], items: Sequence[Any], *args: Any,
               executor: cf.Executor | None = None, chunk_size: int = 16,
               progress: Callable[[int, int], None] | None = None,
               done: dict[int, Any] | None = None,
               save: Callable[[int, list], list] | None = None) -> list[Any]:
    """``fn(items[a:b], *args)`` for consecutive chunks; the concatenated results in order.

    ``fn`` returns one result per item of its chunk. With no executor the chunks run
    serially here. ``progress(done, total)`` is called as chunks finish (any order).

    ``done`` maps item indices to results already known (a study's checkpoint): those items
    are not computed again. ``save(a, results)`` is called as each chunk comes back, before
    ``progress``; what it returns is used as the chunk's results (a checkpoint returns them
    as stored). Chunks are handled as they finish, also on a :class:`SerialExecutor`, so a
    study interrupted after any chunk keeps every chunk before it.
    """
    ex = executor if executor is not None else SerialExecutor()
    n = len(items)
    results: list[Any] = [None] * n
    have = dict(done or {})
    for i, r in have.items():
        results[i] = r
    count = len(have)
    pending: dict[cf.Future, tuple[int, int]] = {}

    def collect(futs) -> None:
        nonlocal count
        for fut in futs:
            a, b = pending.pop(fut)
            out = fut.result()
            if len(out) != b - a:
                raise RuntimeError(f"{fn.__name__} returned {len(out)} results for {b - a} items")
            out = list(out)
            if save is not None:
                out = list(save(a, out))
            results[a:b] = out
            count += b - a
            if progress is not None:
                progress(count, n)

    for a, b in missing_chunks(n, chunk_size, have):
        fut = ex.submit(fn, items[a:b], *args)
        pending[fut] = (a, b)
        if fut.done():  # a serial executor: keep it before running the next chunk
            collect([fut])
    while pending:
        finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
        collect(sorted(finished, key=lambda f: pending[f]))
    return results
