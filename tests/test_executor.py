"""One executor, two kinds (issue 20 item 1): forked local processes and a Dask cluster run the
same ``map`` with the same answers; the local one keeps its guarantees (at most N at once, the
first error raised here and the other workers ended at once)."""
from __future__ import annotations

import os
import time

import numpy as np
import pytest

from mlg_pin.app.executor import DaskCluster, LocalProcesses
from mlg_pin.errors import GearError


def _span(key, seconds):
    t0 = time.monotonic()
    time.sleep(seconds)
    return key, os.getpid(), t0, time.monotonic()


def test_local_processes_run_each_task_once_at_most_n_at_once():
    done = []
    with LocalProcesses(workers=2) as ex:
        res = ex.map(_span, {k: (k, 0.4) for k in "abcd"}, on_done=lambda k, r: done.append(k))
    assert sorted(res) == sorted(done) == list("abcd")
    assert all(res[k][0] == k for k in res)                        # each task got its own arguments
    assert len({r[1] for r in res.values()}) == 4 and os.getpid() not in {r[1] for r in res.values()}
    # at most two at once: at any task's start, at most one other task was running
    spans = [(r[2], r[3]) for r in res.values()]
    for s, _ in spans:
        assert sum(1 for a, b in spans if a <= s < b) <= 2


def _fail_or_sleep(key):
    if key == "bad":
        time.sleep(0.3)
        raise GearError("no stable lock in task bad")
    time.sleep(30)


def test_a_failing_task_is_raised_here_and_ends_the_others_at_once():
    t = time.monotonic()
    with pytest.raises(GearError, match="no stable lock in task bad") as info:
        with LocalProcesses(workers=3) as ex:
            ex.map(_fail_or_sleep, {k: (k,) for k in ("bad", "a", "b")})
    assert time.monotonic() - t < 5                               # the sleepers were ended, not awaited
    assert "_fail_or_sleep" in str(info.value.__cause__)           # the worker's traceback comes along


def test_the_same_chunks_on_local_processes_and_on_dask_give_the_same_numbers(tmp_path):
    from mlg_pin import Gear
    from mlg_pin.studies.engine import run_chunks
    from mlg_pin.studies.evaluate import make_job
    gear = Gear.load()
    job = make_job(gear, ["k", "s_l"], ["critical_unlock_force", "initial_overcentre_angle"])
    rows = np.array([[6000.0, 0.225], [6100.0, 0.2252], [5900.0, 0.2249], [6050.0, 0.2251]])
    with LocalProcesses(workers=2) as ex:
        local = run_chunks(job, rows, str(tmp_path / "local"), ex, chunk=2)
    with DaskCluster(None, 1) as ex:
        dask = run_chunks(job, rows, str(tmp_path / "dask"), ex, chunk=2)
    assert np.isfinite(local["values"][:, 0]).all() and local["failures"] == dask["failures"] == []
    assert np.array_equal(local["values"], dask["values"], equal_nan=True)
    # and they are the gears' own numbers: one row re-solved on the API
    from mlg_pin.analysis.unlock import critical_unlock
    p = gear.parameter_vector(k=6100.0, s_l=0.2252)
    assert critical_unlock(gear, p).critical_unlock_force == pytest.approx(local["values"][1, 0], rel=1e-8)
