"""Samples as chunked tasks on ``dask.distributed``, written chunk by chunk, resumable.

``run_chunks(job, rows, state_dir)`` cuts ``rows`` (samples x parameters, SI) into chunks of
``chunk`` rows, runs ``evaluate.evaluate_chunk(job, rows)`` for each on a Dask cluster, and writes
each result as soon as it arrives (``chunk_00012.npz``, atomically) in ``state_dir`` beside a
manifest naming the study (its job, its rows' digest, the chunk size).  Run again with the same
study, it submits only the chunks not on disk: after Ctrl-C, a killed worker (Dask reruns its
task elsewhere) or a killed run, the same command finishes the study, and since a chunk's numbers
depend only on its rows, the result equals an uninterrupted run's, every sample counted once.

The cluster: by default an embedded ``LocalCluster`` of one single-threaded worker process per
core, on 127.0.0.1 (its dashboard too); ``scheduler="tcp://host:8786"`` uses an existing cluster
(``dask scheduler`` / ``dask worker tcp://host:8786``, docs/tolerance.md).
"""
from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import shutil

import numpy as np

from ..errors import GearError
from ..files import write_bytes, write_json
from .evaluate import COLUMNS, evaluate_chunk

MANIFEST = "manifest.json"
DEFAULT_CHUNK = 100


class EngineError(GearError):
    """The cluster could not be reached or started (one line: the address and why)."""


def _digest(rows: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(rows, dtype=float).tobytes()).hexdigest()


def _chunk_path(state_dir: str, i: int) -> str:
    return os.path.join(state_dir, f"chunk_{i:05d}.npz")


def _save_chunk(path: str, res: dict) -> None:
    buf = io.BytesIO()
    np.savez(buf, values=res["values"], failures=np.array(json.dumps(res["failures"])))
    write_bytes(path, buf.getvalue())


def _load_chunk(path: str, n: int) -> dict | None:
    """A chunk written by ``_save_chunk`` with ``n`` rows, or None if it is missing or unreadable
    (a torn write cannot happen, ``write_bytes`` is atomic; a foreign file is redone)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            values = np.array(z["values"], float)
            failures = [tuple(f) for f in json.loads(str(z["failures"]))]
    except (OSError, ValueError, KeyError):
        return None
    if values.shape != (n, len(COLUMNS)):
        return None
    return {"values": values, "failures": failures}


def prepare_state(state_dir: str, identity: dict) -> tuple[bool, str]:
    """Make ``state_dir`` hold this study's chunks: keep them if its manifest is this study's,
    else start it afresh.  Returns (resumed, what happened, in words)."""
    path = os.path.join(state_dir, MANIFEST)
    try:
        with open(path) as f:
            old = json.load(f)
    except (OSError, ValueError):
        old = None
    if old == identity:
        return True, "resuming"
    if os.path.isdir(state_dir):
        shutil.rmtree(state_dir)
    os.makedirs(state_dir, exist_ok=True)
    write_json(path, identity)
    return False, "another study's chunks were there: discarded" if old is not None else "new"


class Cluster:
    """A Dask client on an embedded LocalCluster (default) or an existing scheduler; a context
    manager that closes what it started, whatever ends the run."""

    def __init__(self, scheduler: str | None = None, n_workers: int | None = None):
        self.scheduler, self.n_workers = scheduler, n_workers
        self.cluster = self.client = None

    def __enter__(self) -> "Cluster":
        from dask.distributed import Client, LocalCluster
        try:
            if self.scheduler:
                self.client = Client(self.scheduler, timeout="5s")
            else:
                n = self.n_workers or os.cpu_count() or 1
                # one process per core, one thread each: the solves hold the GIL
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                            silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
        except (OSError, TimeoutError) as exc:
            self.__exit__(None, None, None)
            where = self.scheduler or "an embedded LocalCluster"
            raise EngineError(f"cannot reach the Dask scheduler at {where}: {' '.join(str(exc).split())}") from None
        return self

    @property
    def dashboard(self) -> str:
        try:
            return self.client.dashboard_link
        except Exception:      # no dashboard (bokeh missing): nothing to print
            return ""

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def __exit__(self, *exc) -> None:
        for obj in (self.client, self.cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:       # closing after an interrupt: best effort, never mask the cause
                    pass


def run_chunks(job: dict, rows: np.ndarray, state_dir: str, cluster: Cluster, chunk: int = DEFAULT_CHUNK,
               progress=None) -> dict:
    """Every row of ``rows`` evaluated (``evaluate_chunk``), the chunks on disk reused: returns
    ``{"values": (N, len(COLUMNS)), "failures": [(row, reason)], "chunks": n, "reused": n}``.
    ``progress(done, total)`` after each chunk."""
    from dask.distributed import as_completed

    rows = np.asarray(rows, float)
    n = rows.shape[0]
    bounds = [(i, min(i + chunk, n)) for i in range(0, n, chunk)]
    values = np.full((n, len(COLUMNS)), np.nan)
    failures: list[tuple[int, str]] = []
    todo, reused = [], 0
    for k, (a, b) in enumerate(bounds):
        got = _load_chunk(_chunk_path(state_dir, k), b - a)
        if got is None:
            todo.append(k)
            continue
        values[a:b] = got["values"]
        failures += [(a + i, why) for i, why in got["failures"]]
        reused += 1
    if progress is not None:
        progress(reused, len(bounds))
    if todo:
        client = cluster.client
        [job_f] = client.scatter([job], broadcast=True, hash=False)
        futures = {client.submit(evaluate_chunk, job_f, rows[bounds[k][0]:bounds[k][1]], pure=False,
                                 key=f"mlg-chunk-{job['id']}-{k}-{os.getpid()}"): k for k in todo}
        done = reused
        try:
            for fut in as_completed(futures):
                k = futures[fut]
                res = fut.result()
                _save_chunk(_chunk_path(state_dir, k), res)
                a, b = bounds[k]
                values[a:b] = res["values"]
                failures += [(a + i, why) for i, why in res["failures"]]
                done += 1
                if progress is not None:
                    progress(done, len(bounds))
        finally:
            for fut in futures:          # an interrupt: nothing left running on the cluster
                if not fut.done():
                    fut.cancel()
    failures.sort()
    return {"values": values, "failures": failures, "chunks": len(bounds), "reused": reused}


def state_identity(job: dict, rows: np.ndarray, chunk: int, extra: dict) -> dict:
    """What makes chunks on disk this study's: the job, the rows, the chunk size, the spec."""
    return dict(job=job["id"], rows=_digest(rows), n=int(rows.shape[0]), chunk=int(chunk), **extra)
