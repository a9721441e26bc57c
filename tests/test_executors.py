"""design.study.executors: serial, process-pool and Dask executors give the same results."""

from __future__ import annotations

import concurrent.futures as cf

import numpy as np
import pytest

from design.errors import InputError
from design.study.executors import SerialExecutor, chunks, map_chunks, open_executor


def test_chunks_cover_the_range_in_order():
    assert chunks(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert chunks(0, 4) == []
    assert chunks(3, 10) == [(0, 3)]


def test_serial_executor_is_a_concurrent_futures_executor():
    ex = SerialExecutor()
    assert isinstance(ex, cf.Executor)
    assert ex.submit(pow, 2, 10).result() == 1024
    fut = ex.submit(int, "not a number")
    with pytest.raises(ValueError):
        fut.result()


def test_map_chunks_keeps_the_order_on_a_process_pool():
    # np.sqrt is a picklable module-level callable returning one value per item
    items = list(np.linspace(0.0, 9.0, 37))
    serial = map_chunks(np.sqrt, items, chunk_size=5)
    with open_executor(workers=2) as ex:
        assert isinstance(ex, cf.ProcessPoolExecutor)
        pooled = map_chunks(np.sqrt, items, executor=ex, chunk_size=5)
    assert serial == pooled  # bitwise: the same function on the same floats
    assert np.allclose(np.square(serial), items, rtol=1e-15, atol=1e-15)


def test_workers_start_with_the_preloaded_modules(tmp_path):
    # The fork server is one per process, so the check runs in a fresh interpreter. A
    # module that cannot be imported is skipped by the fork server, not an error.
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "probe.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from design.study.executors import open_executor\n"
        "from shared import imported\n"
        "names = ['design.study.montecarlo', 'xml.dom.minidom']\n"
        "if __name__ == '__main__':\n"
        "    with open_executor(workers=2, preload=names[:1] + ['no_such_module_x']) as ex:\n"
        "        print(ex.submit(imported, names).result())\n")
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    # preloaded: there before the task came; not preloaded (and not used by the pool): absent
    assert r.stdout.strip() == "[True, False]"


def test_map_chunks_reports_progress():
    seen = []
    map_chunks(np.sqrt, list(range(10)), chunk_size=3, progress=lambda d, t: seen.append((d, t)))
    assert seen[-1] == (10, 10) and len(seen) == 4


def test_one_worker_is_serial_and_bad_workers_are_refused():
    with open_executor(workers=1) as ex:
        assert isinstance(ex, SerialExecutor)
    with pytest.raises(InputError, match="--workers"):
        with open_executor(workers=0):
            pass


def test_a_bad_dask_address_is_one_clear_error():
    with pytest.raises(InputError, match="--dask"):
        with open_executor(dask="not-an-address"):
            pass
    # nothing listens on port 1: the connection is refused within the timeout
    with pytest.raises(InputError, match="no Dask scheduler"):
        with open_executor(dask="tcp://127.0.0.1:1", dask_timeout=2):
            pass
