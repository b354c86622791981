"""The one way mlg-pin runs work in parallel: forked local processes, or a Dask cluster.

Both executors are context managers with the same method::

    with LocalProcesses(workers=2) as ex:          # or DaskCluster(scheduler, workers, security)
        results = ex.map(fn, {key: args, ...}, shared=(job,), on_done=save)

``map`` runs ``fn(*shared, *args)`` for every ``key: args``, calls ``on_done(key, result)`` here as
each ends (in the order they end) and returns ``{key: result}``; the first error of a task is
raised here and nothing is left running.  ``info()`` says where the work ran (for a study's JSON).
``run_jobs`` is the analyze command's form: each job its own function, with progress ticks.

**Local processes** (``fork``: the model built in the parent's imports is shared copy-on-write)
talk to the parent through a pipe each: progress ticks, then the result or the error.  No
``multiprocessing.Manager`` (an extra server process that outlived a killed run) and no
``ProcessPoolExecutor`` (whose shutdown waits for the running jobs: an interrupt took 30 s).  A
worker asks the kernel to SIGKILL it when its parent dies (``prctl(PR_SET_PDEATHSIG)``, Linux) and
watches its parent's pid as a fallback; it ignores SIGINT (the parent, which gets Ctrl-C too, ends
it) and dies on SIGTERM.  On any exit of the parent's wait (an error of one task,
KeyboardInterrupt, SystemExit from a SIGTERM handler) the remaining workers are terminated, then
killed if they linger.

**Dask** (``dask_cluster``): by default an embedded ``LocalCluster`` of one single-threaded worker
process per core on 127.0.0.1 (its dashboard too), speaking TLS with credentials made for this run
(``Security.temporary()``): another local user's process that connects to its port, with or
without TLS, is refused, so it cannot run code as whoever runs the study.  ``scheduler=
"tcp://host:8786"`` or ``"tls://host:8786"`` (``security``: the TLS files, or Dask's
configuration) uses an existing cluster (docs/tolerance.md); the address is checked before any
work and the scheduler is asked who it is within ``CONNECT_TIMEOUT`` (a web server on that port is
one line, not a hang).  The cluster's Ctrl-C handling is in ``app.interrupt``.
"""
from __future__ import annotations

import asyncio
import logging
import os
import re
import signal
import sys
import threading
import time
import traceback

from ..errors import MlgError, one_line

PR_SET_PDEATHSIG = 1
#: the schemes of a scheduler address that work (ucx, ws, inproc... are refused in one line)
SCHEMES = ("tcp", "tls")
#: seconds to connect to an external scheduler and hear it answer as one
CONNECT_TIMEOUT = 3.0
#: a certificate or key file larger than this is not one (bytes)
MAX_TLS_FILE_BYTES = 1 << 20


class ClusterError(MlgError):
    """The cluster could not be reached or started, or its address or TLS files are wrong (one
    line: the address and why).  Defined here, not in ``errors``: only the executor raises it."""


class RemoteTraceback(Exception):
    """The traceback of an error in a worker, attached as the ``__cause__`` of the re-raised error."""

    def __str__(self):
        return self.args[0] if self.args else ""


# ----------------------------------------------------------------------------- local processes
def _die_with_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:              # the parent died before the prctl took effect
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, name="mlg-parent-watch", daemon=True).start()


def _worker(conn, parent: int, close_fds, call) -> None:
    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    for fd in close_fds:                    # e.g. the output lock: only the parent may hold it
        try:
            os.close(fd)
        except OSError:
            pass
    try:
        msg = ("result", call(lambda step: conn.send(("tick", step))))
    except BaseException as exc:            # noqa: BLE001 - everything goes back to the parent
        msg = ("error", exc, traceback.format_exc())
    try:
        conn.send(msg)
    except Exception:                       # an unpicklable result or error
        conn.send(("error", RuntimeError(f"{msg[0]} of the worker could not be sent back: {msg[1]!r}"),
                   msg[2] if len(msg) > 2 else ""))
    conn.close()


def _run_forked(calls: dict, limit: int | None, on_tick=None, on_done=None, close_fds=(), after=None) -> dict:
    """``call(tick)`` for each ``name: call`` in a forked process, at most ``limit`` at once (None:
    all at once), in the order given; ``tick(step)`` there is ``on_tick(name, step)`` here,
    ``on_done(name, result)`` is called as each ends.  ``after``: {name: names of the calls it
    needs}: such a call starts once those have ended, as ``call(tick, *their results)`` (the
    results are inherited by the fork, not sent).  Returns ``{name: result}``; the first error is
    raised here (its traceback as the cause) and ends the others."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("fork")
    after = {name: tuple(after.get(name, ())) for name in calls} if after else {name: () for name in calls}
    unknown = sorted({d for deps in after.values() for d in deps} - set(calls))
    if unknown:
        raise ValueError(f"_run_forked: the calls need {', '.join(unknown)}, which are not among them")
    waiting = list(calls.items())
    limit = len(waiting) if limit is None else max(1, int(limit))
    procs, pending, results = {}, {}, {}

    def ready():
        return [i for i, (name, _) in enumerate(waiting) if all(d in results for d in after[name])]

    def start(name, call):
        deps = [results[d] for d in after[name]]
        if deps:
            call = (lambda tick, call=call: call(tick, *deps))
        r, w = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_worker, args=(w, os.getpid(), tuple(close_fds), call),
                        name=f"mlg-{name}", daemon=True)
        procs[name] = (p, r)
        p.start()
        w.close()                           # only the worker writes: its death is EOF here
        pending[r] = name

    try:
        while waiting or pending:
            while len(pending) < limit and ready():
                start(*waiting.pop(ready()[0]))
            if not pending:                 # nothing runs and nothing can start: a circle in ``after``
                raise ValueError(f"_run_forked: {', '.join(n for n, _ in waiting)} wait for each other")
            for r in wait(list(pending)):
                name = pending[r]
                try:
                    msg = r.recv()
                except EOFError:
                    p = procs[name][0]
                    p.join(1.0)
                    raise RuntimeError(f"the {name} worker ended without a result "
                                       f"(exit code {p.exitcode})") from None
                except Exception as exc:    # an error whose class cannot be rebuilt here
                    raise RuntimeError(f"the {name} worker's message could not be read: {exc!r}") from None
                if msg[0] == "tick":
                    if on_tick is not None:
                        on_tick(name, msg[1])
                elif msg[0] == "result":
                    results[name] = msg[1]
                    del pending[r]
                    procs[name][0].join()
                    if on_done is not None:
                        on_done(name, msg[1])
                else:
                    raise msg[1] from RemoteTraceback(msg[2])
        return results
    finally:
        for p, _ in procs.values():
            if p.pid is not None and p.exitcode is None:
                p.terminate()
        for p, r in procs.values():
            if p.pid is not None:
                p.join(1.0)
                if p.exitcode is None:
                    p.kill()
                    p.join(1.0)
            r.close()


def run_jobs(jobs: dict, on_tick=None, close_fds=(), workers: int | None = None) -> dict:
    """Run ``fn(*args, tick=...)`` for each ``name: (fn, args)`` of ``jobs`` in its own forked
    process, at most ``workers`` at once (None: all at once), in the order given; ``tick(step)``
    there calls ``on_tick(name, step)`` here.  A job ``name: (fn, args, needs)`` waits for the jobs
    named in ``needs`` and runs as ``fn(*args, *their results, tick=...)``.  Returns ``{name:
    result}``; the first error of a job is raised here (its traceback as the cause) and ends the
    others."""
    calls = {name: (lambda tick, *deps, fn=job[0], args=job[1]: fn(*args, *deps, tick=tick))
             for name, job in jobs.items()}
    after = {name: tuple(job[2]) for name, job in jobs.items() if len(job) > 2}
    return _run_forked(calls, workers, on_tick=on_tick, close_fds=close_fds, after=after)


class LocalProcesses:
    """Forked worker processes on this machine, at most ``workers`` at once (default: one per
    core), one per task; nothing to start or close (the module docstring)."""

    def __init__(self, workers: int | None = None, close_fds=()):
        self.n_workers = workers or os.cpu_count() or 1
        self.close_fds = tuple(close_fds)

    def __enter__(self) -> "LocalProcesses":
        return self

    def __exit__(self, *exc) -> None:
        pass                                # every task's process ends inside ``map``

    @property
    def workers(self) -> int:
        return self.n_workers

    def info(self) -> dict:
        return dict(scheduler="local processes (fork)", workers=self.n_workers, dashboard="")

    def map(self, fn, items: dict, shared=(), on_done=None, name: str = "task") -> dict:
        """``fn(*shared, *args)`` for every ``key: args`` of ``items`` (the module docstring);
        the processes are named ``mlg-NAME-KEY``."""
        calls = {f"{name}-{key}": (lambda tick, args=args: fn(*shared, *args)) for key, args in items.items()}
        keys = dict(zip(calls, items))
        done = None if on_done is None else (lambda n, res: on_done(keys[n], res))
        results = _run_forked(calls, self.n_workers, on_done=done, close_fds=self.close_fds)
        return {keys[n]: res for n, res in results.items()}


# ----------------------------------------------------------------------------- a Dask scheduler's address
def check_scheduler(address) -> str:
    """A scheduler address as Dask takes it, checked before any work: ``tcp://HOST:PORT`` or
    ``tls://HOST:PORT`` (HOST a name, an IPv4 or a bracketed IPv6 address; a bare HOST:PORT is
    tcp).  Anything else (an empty address, another scheme, no port, a port that is not 1-65535)
    is one ``ClusterError`` line."""
    text = "" if address is None else str(address).strip()
    if not text:
        raise ClusterError("--scheduler '': give the address of a Dask scheduler, e.g. tcp://127.0.0.1:8786 "
                           "(or leave --scheduler out for the embedded LocalCluster)")
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme.lower() not in SCHEMES:
        raise ClusterError(f"--scheduler {text}: the scheme '{scheme}://' is not supported (use tcp:// or tls://)")
    m = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):([0-9]+)", rest)
    if m is None:
        raise ClusterError(f"--scheduler {text}: write {scheme.lower()}://HOST:PORT, e.g. {scheme.lower()}://127.0.0.1:8786")
    port = int(m.group(2))
    if not 1 <= port <= 65535:
        raise ClusterError(f"--scheduler {text}: port {m.group(2)} is not in 1-65535")
    return f"{scheme.lower()}://{m.group(1)}:{port}"


def _tls_file(path: str, what: str) -> str:
    """A readable regular file of at most 1 MB (a certificate or a key), checked up front."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ClusterError(f"{what} '{path}': {exc.strerror}") from None
    import stat
    if not stat.S_ISREG(st.st_mode) or st.st_size > MAX_TLS_FILE_BYTES:
        raise ClusterError(f"{what} '{path}': not a certificate or key file (a regular file of at most 1 MB)")
    if not os.access(path, os.R_OK):
        raise ClusterError(f"{what} '{path}': not readable")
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
            raise ClusterError(f"--scheduler {address}: {', '.join(named)} given but the address is tcp:// "
                               f"(a TLS scheduler's address starts with tls://)")
        return None
    if any(given.values()):
        missing = [k for k, v in given.items() if not v]
        if missing:
            raise ClusterError(f"--scheduler {address}: TLS needs --tls-ca-file, --tls-cert and --tls-key "
                               f"(missing {', '.join(missing)})")
        return Security(tls_ca_file=_tls_file(tls_ca_file, "--tls-ca-file"),
                        tls_client_cert=_tls_file(tls_cert, "--tls-cert"),
                        tls_client_key=_tls_file(tls_key, "--tls-key"), require_encryption=True)
    sec = Security()                 # Dask's configuration (distributed.comm.tls.*)
    if not (sec.tls_ca_file and sec.tls_client_cert):
        raise ClusterError(f"--scheduler {address}: a tls:// scheduler needs --tls-ca-file, --tls-cert and "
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
    handshake: without this deadline the client waits for minutes) is one ``ClusterError``."""
    import socket
    host, _, port = address.partition("://")[2].rpartition(":")
    try:                          # a plain TCP connect first: a closed port is said at once, as such
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        why = exc.strerror or one_line(exc)
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: {why}") from None

    async def run():
        return await asyncio.wait_for(_identify(address, security, timeout), timeout)
    try:
        reply = asyncio.run(run())
    except (asyncio.TimeoutError, TimeoutError):
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: no Dask scheduler answered within "
                           f"{timeout:g} s (is it a Dask scheduler, and tcp:// or tls:// as it listens?)") from None
    except Exception as exc:      # OSError, CommClosedError, ssl errors, a foreign reply that cannot be read
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: {one_line(exc)}") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: the server there is not a Dask scheduler")


def check_cluster(scheduler=None, tls_ca_file=None, tls_cert=None, tls_key=None):
    """(scheduler address, security) of a study's cluster options, checked before any work (a
    scheduler answers there, within seconds); (None, None) for the embedded LocalCluster (TLS with
    credentials made for the run)."""
    tls = (tls_ca_file, tls_cert, tls_key)
    if scheduler is None:
        if any(tls):
            raise ClusterError("--tls-ca-file, --tls-cert and --tls-key are for --scheduler tls://... (the embedded "
                               "cluster makes its own credentials)")
        return None, None
    address = check_scheduler(scheduler)
    security = scheduler_security(address, *tls)
    probe_scheduler(address, security)
    return address, security


# ----------------------------------------------------------------------------- the embedded LocalCluster
def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _start_local_cluster(**kw):
    """A LocalCluster whose worker processes never see Ctrl-C, started so that this process still
    does.  A terminal's Ctrl-C goes to the whole process group; workers that handled it printed
    4-5 tracebacks before the run's own "interrupted".  So the cluster is built in a thread with
    SIGINT blocked: its event-loop thread and the worker processes spawned from it inherit that
    mask (a signal mask survives fork and exec), while the main thread, which waits here, is
    interrupted at once (the run then kills the half-started workers: ``_kill_children``)."""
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


def _quiet_dask() -> None:
    """After an interrupt the cluster is torn down on purpose: the scheduler's "lost data", the
    comms' errors and the event loop's unretrieved exceptions are noise, not news."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


class DaskCluster:
    """A Dask client on an embedded LocalCluster (default; TLS with this run's credentials) or an
    existing scheduler (``security``: from ``scheduler_security``); a context manager that closes
    what it started, whatever ends the run, at once after an interrupt."""

    def __init__(self, scheduler: str | None = None, n_workers: int | None = None, security=None):
        self.scheduler, self.n_workers, self.security = scheduler, n_workers, security
        self.cluster = self.client = None

    def __enter__(self) -> "DaskCluster":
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
            raise ClusterError(f"cannot reach the Dask scheduler at {where}: {one_line(exc)}") from None
        except BaseException:
            self.__exit__(*sys.exc_info())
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

    def info(self) -> dict:
        return dict(scheduler=self.scheduler or "embedded LocalCluster (TLS)", workers=self.workers,
                    dashboard=self.dashboard)

    def map(self, fn, items: dict, shared=(), on_done=None, name: str = "task") -> dict:
        """``fn(*shared, *args)`` for every ``key: args`` of ``items`` (the module docstring): the
        ``shared`` arguments are sent to every worker once; the tasks' keys are
        ``mlg-NAME-KEY-PID`` (unique on a scheduler other runs share)."""
        from dask.distributed import as_completed
        client = self.client
        shared_f = client.scatter(list(shared), broadcast=True, hash=False) if shared else []
        futures = {client.submit(fn, *shared_f, *args, pure=False, key=f"mlg-{name}-{key}-{os.getpid()}"): key
                   for key, args in items.items()}
        results = {}
        try:
            for fut in as_completed(futures):
                key = futures[fut]
                results[key] = fut.result()
                if on_done is not None:
                    on_done(key, results[key])
        finally:
            # an error or an interrupt: nothing left running on the cluster, in one call (one per
            # future took a second and more)
            pending = [fut for fut in futures if not fut.done()]
            if pending:
                try:
                    client.cancel(pending)
                except Exception:        # the cluster is going away: nothing to cancel on
                    pass
        return results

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
