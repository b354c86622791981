"""Samples as chunked tasks on an executor, written chunk by chunk, resumable.

``run_chunks(job, rows, state_dir, executor)`` cuts ``rows`` (samples x parameters, SI) into
chunks of ``chunk`` rows, runs ``evaluate.evaluate_chunk(job, rows)`` for each through
``executor.map`` (the driver's: ``app.executor``'s Dask cluster or local processes; studies never
start one themselves), and writes each result as soon as it arrives (``chunk_00012.npz``,
atomically) in ``state_dir`` beside a manifest naming the study (its job, its rows' digest, the
chunk size).  Run again with the same study, it submits only the chunks not on disk: after Ctrl-C,
a killed worker (Dask reruns its task elsewhere) or a killed run, the same command finishes the
study, and since a chunk's numbers depend only on its rows, the result equals an uninterrupted
run's, every sample counted once.  The chunks hold SI arrays, never the JSON layout of
``tolerance.json``/``map.json``: a change of that layout leaves them readable.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import shutil

import numpy as np

from ..errors import GearError
from ..files import write_bytes, write_json
from .evaluate import COLUMNS, evaluate_chunk

MANIFEST = "manifest.json"
DEFAULT_CHUNK = 100
#: a manifest larger than this is not ours (bytes); a chunk file larger than its rows need, neither
MAX_MANIFEST_BYTES = 1 << 20

#: the study's size limits (docs/tolerance.md): beyond MAX_GEARS a study is refused; beyond
#: CONFIRM_GEARS it runs only with --large (it takes hours)
MAX_GEARS = 1_000_000
CONFIRM_GEARS = 50_000
#: the wall time of one gear on one worker (s), measured on the bundled gear (docs/tolerance.md):
#: a tolerance sample (warm, from the nominal's prediction) and a map point (from its neighbour)
SECONDS_PER_GEAR = {"tolerance": 0.05, "map": 0.09}


class EngineError(GearError):
    """A study that cannot run: beyond its size limits, or no gear of it solved (one line)."""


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
    (a torn write cannot happen, ``write_bytes`` is atomic; a foreign file is redone, and one larger
    than its rows and their failure reasons can need is not even opened)."""
    try:
        if os.path.getsize(path) > 64 * 1024 + n * (len(COLUMNS) * 8 + 4096):
            return None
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
        with open(path, "rb") as f:
            text = f.read(MAX_MANIFEST_BYTES + 1)
        old = json.loads(text) if len(text) <= MAX_MANIFEST_BYTES else {"not": "ours"}
    except (OSError, ValueError, RecursionError):
        old = None
    if old == identity:
        return True, "resuming"
    if os.path.isdir(state_dir):
        shutil.rmtree(state_dir)
    os.makedirs(state_dir, exist_ok=True)
    write_json(path, identity)
    return False, "another study's chunks were there: discarded" if old is not None else "new"


def estimate(gears: int, workers: int, kind: str) -> str:
    """The expected wall time of ``gears`` on ``workers``, in words (SECONDS_PER_GEAR)."""
    s = gears * SECONDS_PER_GEAR[kind] / max(1, workers)
    if s < 90:
        return f"about {max(1, round(s))} s"
    if s < 5400:
        return f"about {round(s / 60)} min"
    return f"about {s / 3600:.1f} h"


def check_size(gears: int, large: bool, what: str) -> None:
    """Refuse a study beyond MAX_GEARS, or beyond CONFIRM_GEARS without --large (before any work)."""
    if gears > MAX_GEARS:
        raise EngineError(f"{what}: {gears:,} gears is more than the limit of {MAX_GEARS:,} (docs/tolerance.md)")
    if gears > CONFIRM_GEARS and not large:
        raise EngineError(f"{what}: {gears:,} gears ({estimate(gears, os.cpu_count() or 1, what.split()[0])} on "
                          f"{os.cpu_count() or 1} cores); add --large to run a study above {CONFIRM_GEARS:,} gears")


def run_chunks(job: dict, rows: np.ndarray, state_dir: str, executor, chunk: int = DEFAULT_CHUNK,
               progress=None) -> dict:
    """Every row of ``rows`` evaluated (``evaluate_chunk``, through ``executor.map``), the chunks on
    disk reused: returns ``{"values": (N, len(COLUMNS)), "failures": [(row, reason)], "chunks": n,
    "reused": n}``.  ``progress(done, total)`` after each chunk."""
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
    done = [reused]

    def arrived(k, res):
        _save_chunk(_chunk_path(state_dir, k), res)
        a, b = bounds[k]
        values[a:b] = res["values"]
        failures.extend((a + i, why) for i, why in res["failures"])
        done[0] += 1
        if progress is not None:
            progress(done[0], len(bounds))
    if todo:
        executor.map(evaluate_chunk, {k: (rows[bounds[k][0]:bounds[k][1]],) for k in todo}, shared=(job,),
                     on_done=arrived, name=f"chunk-{job['id']}")
    failures.sort()
    return {"values": values, "failures": failures, "chunks": len(bounds), "reused": reused}


def state_identity(job: dict, rows: np.ndarray, chunk: int, extra: dict) -> dict:
    """What makes chunks on disk this study's: the job, the rows, the chunk size, the spec."""
    return dict(job=job["id"], rows=_digest(rows), n=int(rows.shape[0]), chunk=int(chunk), **extra)
