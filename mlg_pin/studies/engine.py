"""Samples as chunked tasks on ``dask.distributed``, written chunk by chunk, resumable.

``run_chunks(job, rows, state_dir)`` cuts ``rows`` (samples x parameters, SI) into chunks of
``chunk`` rows, runs ``evaluate.evaluate_chunk(job, rows)`` for each on a Dask cluster, and writes
each result as soon as it arrives (``chunk_00012.npz``, atomically) in ``state_dir`` beside a
manifest naming the study (its job, its rows' digest, the chunk size).  Run again with the same
study, it submits only the chunks not on disk: after Ctrl-C, a killed worker (Dask reruns its
task elsewhere) or a killed run, the same command finishes the study, and since a chunk's numbers
depend only on its rows, the result equals an uninterrupted run's, every sample counted once.

The cluster: by default an embedded ``LocalCluster`` of one single-threaded worker process per
core, on 127.0.0.1 (its dashboard too), speaking TLS with credentials made for this run
(``Security.temporary()``): another local user's process that connects to its port, with or
without TLS, is refused, so it cannot run code as whoever runs the study.  ``scheduler=
"tcp://host:8786"`` or ``"tls://host:8786"`` (with ``security``: the TLS files, or Dask's
configuration) uses an existing cluster (docs/tolerance.md); the address is checked before any
work and the scheduler is asked who it is within ``CONNECT_TIMEOUT`` (a web server on that port
is one line, not a hang).
"""
from __future__ import annotations

import asyncio
import hashlib
import io
import json
import logging
import os
import re
import shutil
import signal

import numpy as np

from ..errors import GearError
from ..files import write_bytes, write_json
from .evaluate import COLUMNS, evaluate_chunk

MANIFEST = "manifest.json"
DEFAULT_CHUNK = 100
#: the schemes of a scheduler address that work (ucx, ws, inproc... are refused in one line)
SCHEMES = ("tcp", "tls")
#: seconds to connect to an external scheduler and hear it answer as one
CONNECT_TIMEOUT = 3.0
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


def check_scheduler(address) -> str:
    """A scheduler address as Dask takes it, checked before any work: ``tcp://HOST:PORT`` or
    ``tls://HOST:PORT`` (HOST a name, an IPv4 or a bracketed IPv6 address; a bare HOST:PORT is
    tcp).  Anything else (an empty address, another scheme, no port, a port that is not 1-65535)
    is one ``EngineError`` line."""
    text = "" if address is None else str(address).strip()
    if not text:
        raise EngineError("--scheduler '': give the address of a Dask scheduler, e.g. tcp://127.0.0.1:8786 "
                          "(or leave --scheduler out for the embedded LocalCluster)")
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme.lower() not in SCHEMES:
        raise EngineError(f"--scheduler {text}: the scheme '{scheme}://' is not supported (use tcp:// or tls://)")
    m = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):([0-9]+)", rest)
    if m is None:
        raise EngineError(f"--scheduler {text}: write {scheme.lower()}://HOST:PORT, e.g. {scheme.lower()}://127.0.0.1:8786")
    port = int(m.group(2))
    if not 1 <= port <= 65535:
        raise EngineError(f"--scheduler {text}: port {m.group(2)} is not in 1-65535")
    return f"{scheme.lower()}://{m.group(1)}:{port}"


def _tls_file(path: str, what: str) -> str:
    """A readable regular file of at most 1 MB (a certificate or a key), checked up front."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise EngineError(f"{what} '{path}': {exc.strerror}") from None
    import stat
    if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_MANIFEST_BYTES:
        raise EngineError(f"{what} '{path}': not a certificate or key file (a regular file of at most 1 MB)")
    if not os.access(path, os.R_OK):
        raise EngineError(f"{what} '{path}': not readable")
    return path


def scheduler_security(address: str, tls_ca_file=None, tls_cert=None, tls_key=None):
    """The ``distributed.security.Security`` for a checked ``address``: None for tcp://; for
    tls:// the three files given (the CA that signed the scheduler's certificate, this client's
    certificate and key), else the TLS settings of Dask's configuration (``distributed.comm.tls``:
    ``ca-file``, ``client.cert``, ``client.key``).  A missing piece is one line."""
    from distributed.security import Security
    given = {"--tls-ca-file": tls_ca_file, "--tls-cert": tls_cert, "--tls-key": tls_key}
    if address.startswith("tcp://"):
        named = [k for k, v in given.items() if v]
        if named:
            raise EngineError(f"--scheduler {address}: {', '.join(named)} given but the address is tcp:// "
                              f"(a TLS scheduler's address starts with tls://)")
        return None
    if any(given.values()):
        missing = [k for k, v in given.items() if not v]
        if missing:
            raise EngineError(f"--scheduler {address}: TLS needs --tls-ca-file, --tls-cert and --tls-key "
                              f"(missing {', '.join(missing)})")
        return Security(tls_ca_file=_tls_file(tls_ca_file, "--tls-ca-file"),
                        tls_client_cert=_tls_file(tls_cert, "--tls-cert"),
                        tls_client_key=_tls_file(tls_key, "--tls-key"), require_encryption=True)
    sec = Security()                 # Dask's configuration (distributed.comm.tls.*)
    if not (sec.tls_ca_file and sec.tls_client_cert):
        raise EngineError(f"--scheduler {address}: a tls:// scheduler needs --tls-ca-file, --tls-cert and "
                          f"--tls-key, or distributed.comm.tls (ca-file, client.cert, client.key) in the "
                          f"Dask configuration")
    return sec


async def _identify(address: str, security, timeout: float) -> dict:
    from distributed.comm import connect
    conn_args = security.get_connection_args("client") if security is not None else {}
    comm = await connect(address, timeout=timeout, **conn_args)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def probe_scheduler(address: str, security=None, timeout: float = CONNECT_TIMEOUT) -> None:
    """Make sure a Dask scheduler answers at ``address`` within ``timeout`` s: a closed port, a
    TLS mismatch or a server that is not a Dask scheduler (a web server never answers Dask's
    handshake: without this deadline the client waits for minutes) is one ``EngineError``."""
    import socket
    host, _, port = address.partition("://")[2].rpartition(":")
    try:                          # a plain TCP connect first: a closed port is said at once, as such
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        why = exc.strerror or " ".join(str(exc).split()) or type(exc).__name__
        raise EngineError(f"cannot reach the Dask scheduler at {address}: {why}") from None

    async def run():
        return await asyncio.wait_for(_identify(address, security, timeout), timeout)
    try:
        reply = asyncio.run(run())
    except (asyncio.TimeoutError, TimeoutError):
        raise EngineError(f"cannot reach the Dask scheduler at {address}: no Dask scheduler answered within "
                          f"{timeout:g} s (is it a Dask scheduler, and tcp:// or tls:// as it listens?)") from None
    except Exception as exc:      # OSError, CommClosedError, ssl errors, a foreign reply that cannot be read
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise EngineError(f"cannot reach the Dask scheduler at {address}: {why}") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise EngineError(f"cannot reach the Dask scheduler at {address}: the server there is not a Dask scheduler")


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


def _start_local_cluster(**kw):
    """A LocalCluster whose worker processes never see Ctrl-C, started so that this process still
    does.  A terminal's Ctrl-C goes to the whole process group; workers that handled it printed
    4-5 tracebacks before the run's own "interrupted".  So the cluster is built in a thread with
    SIGINT blocked: its event-loop thread and the worker processes spawned from it inherit that
    mask (a signal mask survives fork and exec), while the main thread, which waits here, is
    interrupted at once (the run then kills the half-started workers: ``_kill_children``)."""
    import threading
    from dask.distributed import LocalCluster
    box = {}

    def build():
        try:
            box["cluster"] = LocalCluster(**kw)
        except BaseException as exc:            # noqa: BLE001 - handed to the main thread
            box["error"] = exc
    if not (_main_thread() and hasattr(signal, "pthread_sigmask")):
        return LocalCluster(**kw)
    before = _children()
    _tracker_quiet()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        t = threading.Thread(target=build, name="mlg-start-cluster", daemon=True)
        t.start()                               # it inherits the blocked SIGINT
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
    try:
        while t.is_alive():
            t.join(0.05)
    except BaseException:                       # Ctrl-C while the workers start
        _kill_children(before)
        raise
    if "error" in box:
        raise box["error"]
    return box["cluster"]


def _tracker_quiet() -> None:
    """Start multiprocessing's resource tracker (the process that unlinks the nannies' queue
    semaphores when this process ends) with its stderr on /dev/null: after an interrupted run ends
    at once (``os._exit``) it would print "leaked semaphore objects" warnings for what it cleans."""
    try:
        from multiprocessing import resource_tracker
        if getattr(resource_tracker._resource_tracker, "_pid", None) is not None:
            return
        saved = os.dup(2)
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 2)
            os.close(null)
            resource_tracker.ensure_running()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
    except Exception:          # another platform: the warning is cosmetic
        pass


def _children() -> dict:
    try:
        import psutil
        return {k.pid: k for k in psutil.Process().children(recursive=True)}
    except Exception:           # psutil is Dask's dependency; without it the workers die with us
        return {}


def kill_children() -> None:
    """SIGKILL every process this one started (a study ending on Ctrl-C: its cluster's workers)."""
    _kill_children({})


def _kill_children(before: dict) -> None:
    """SIGKILL the processes started since ``before`` (after an interrupt: the cluster's workers),
    not multiprocessing's resource tracker (it unlinks their semaphores once we are gone)."""
    try:
        from multiprocessing import resource_tracker
        tracker = resource_tracker._resource_tracker._pid
    except Exception:
        tracker = None
    for pid, k in _children().items():
        if pid not in before and pid != tracker:
            try:
                k.kill()
            except Exception:
                pass


class Cluster:
    """A Dask client on an embedded LocalCluster (default; TLS with this run's credentials) or an
    existing scheduler (``security``: from ``scheduler_security``); a context manager that closes
    what it started, whatever ends the run, at once after an interrupt."""

    def __init__(self, scheduler: str | None = None, n_workers: int | None = None, security=None):
        self.scheduler, self.n_workers, self.security = scheduler, n_workers, security
        self.cluster = self.client = None

    def __enter__(self) -> "Cluster":
        from dask.distributed import Client
        try:
            if self.scheduler:
                probe_scheduler(self.scheduler, self.security)
                self.client = Client(self.scheduler, timeout=f"{CONNECT_TIMEOUT:g}s", security=self.security)
            else:
                from distributed.security import Security
                n = self.n_workers or os.cpu_count() or 1
                self.security = Security.temporary()     # this run's CA, certificate and key, in memory
                # one process per core, one thread each: the solves hold the GIL
                self.cluster = _start_local_cluster(n_workers=n, threads_per_worker=1, processes=True,
                                                    host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                                    protocol="tls://", security=self.security,
                                                    silence_logs=logging.ERROR)
                self.client = Client(self.cluster, security=self.security)
        except (OSError, TimeoutError) as exc:
            self.__exit__(None, None, None)
            where = self.scheduler or "an embedded LocalCluster"
            raise EngineError(f"cannot reach the Dask scheduler at {where}: {' '.join(str(exc).split())}") from None
        except BaseException:
            self.__exit__(*__import__("sys").exc_info())
            raise
        return self

    @property
    def address(self) -> str:
        return self.cluster.scheduler_address if self.cluster is not None else self.scheduler

    @property
    def dashboard(self) -> str:
        try:
            return self.client.dashboard_link
        except Exception:      # no dashboard (bokeh missing): nothing to print
            return ""

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def _kill_local_workers(self) -> None:
        """After an interrupt: SIGKILL the embedded cluster's worker processes (a graceful close
        waits for their running solves: seconds); the nannies then close at once."""
        for w in list(getattr(self.cluster, "workers", {}).values()):
            pid = getattr(getattr(w, "process", None), "pid", None)
            if pid:
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass

    def __exit__(self, et=None, ev=None, tb=None) -> None:
        interrupted = et is not None and issubclass(et, (KeyboardInterrupt, SystemExit))
        try:
            if interrupted:
                _quiet_dask()
            if interrupted and self.cluster is not None:
                self._kill_local_workers()
            for obj in (self.client, self.cluster):
                if obj is not None:
                    try:
                        obj.close(timeout=1) if interrupted else obj.close()
                    except Exception:   # closing after an error: best effort, never mask the cause
                        pass
        except (KeyboardInterrupt, SystemExit):  # Ctrl-C while closing: end at once all the same
            _quiet_dask()
            self._kill_local_workers()
            for obj in (self.client, self.cluster):
                if obj is not None:
                    try:
                        obj.close(timeout=1)
                    except BaseException:       # noqa: BLE001 - we are leaving on the interrupt
                        pass
            raise


def _quiet_dask() -> None:
    """After an interrupt the cluster is torn down on purpose: the scheduler's "lost data", the
    comms' errors and the event loop's unretrieved exceptions are noise, not news."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _main_thread() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()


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
            # an interrupt: nothing left running on the cluster, in one call (one per future
            # took a second and more)
            pending = [fut for fut in futures if not fut.done()]
            if pending:
                try:
                    client.cancel(pending)
                except Exception:        # the cluster is going away: nothing to cancel on
                    pass
    failures.sort()
    return {"values": values, "failures": failures, "chunks": len(bounds), "reused": reused}


def state_identity(job: dict, rows: np.ndarray, chunk: int, extra: dict) -> dict:
    """What makes chunks on disk this study's: the job, the rows, the chunk size, the spec."""
    return dict(job=job["id"], rows=_digest(rows), n=int(rows.shape[0]), chunk=int(chunk), **extra)
