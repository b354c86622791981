"""Writing outputs: atomic files, output folders committed as one unit, one JSON policy.

Atomic file: a temporary file in the target's directory, flushed to disk, then ``os.replace``
(atomic on one file system), so a crash or an interrupt never leaves a half-written output.

Output folder (``OutputDir``, used by ``mlg analyze`` and ``mlg optimize``).  The layout users see
is unchanged (``out/summary.json``, ``report.md``, ``*.png``, ``branches/``, ``viewer.html``,
``optimization.json``); a few hidden files do the bookkeeping:

* Checked before any work (``check_output_dir``): not empty, not a file nor under one, not in
  ``/proc``, ``/sys`` or ``/dev``, the folder (or, if it is still missing, its nearest existing
  parent) takes a probe file, and names the run writes are not taken by the wrong kind (a file
  called ``branches``).  Missing parents are then created like ``mkdir -p``; a run that fails
  removes the folders it created, if it left them empty.
* One writer at a time: ``out/.mlg-lock`` is ``flock``-ed for the whole run, merge included; a
  second run on the same folder is refused with one line instead of losing an update.
* Staging: everything is written into ``out/.mlg-partial-XXXX/`` first, which records its owner
  (pid and start time in ``.mlg-owner``).  A staging folder whose owner is dead (a killed run) is
  removed by the next run.
* Commit by journal: when the staging is complete, ``out/.mlg-commit.json`` is written atomically:
  the files to move (``summary.json`` last) and the files of this producer's previous run that
  the new run does not make (recorded in ``out/.mlg-files-PRODUCER.json``), to delete.  Then the
  moves and deletes are done and the journal removed.  Writing the journal is the commit point:
  a run killed before it leaves the old set untouched; a run killed after it is rolled forward by
  the next run or reader (``OutputDir`` on entry, ``settle``): every move and delete is
  idempotent.  So a folder is seen with the old set or the new one; the moves themselves run with
  SIGINT/SIGTERM/SIGHUP deferred, and only a SIGKILL or a crash in those milliseconds leaves the
  journal for the next run to finish.

JSON: strict (no NaN or Infinity, which are not JSON): numpy scalars and arrays become Python
numbers and lists, a non-finite number becomes ``null``.  Every JSON file mlg-pin writes goes
through ``write_json``.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading

import numpy as np
from continuation.branch_io import fsync_folder

from . import interrupts
from .errors import OutputError


def _temp(path: str, suffix: str, prefix: str = ".tmp-") -> str:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=prefix, suffix=suffix)
    os.close(fd)
    return tmp


def _commit(tmp: str, path: str) -> None:
    interrupts.check()              # after a Ctrl-C, even one something swallowed, nothing is written
    os.chmod(tmp, 0o644)            # mkstemp makes the file private; outputs are for reading
    os.replace(tmp, path)


def write_bytes(path: str, data: bytes, _prefix: str = ".tmp-") -> None:
    """Write ``data`` to ``path`` atomically."""
    tmp = _temp(path, os.path.basename(path), _prefix)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        _commit(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def save_figure(fig, path: str, **savefig_kw) -> None:
    """``fig.savefig`` to ``path`` atomically (PNG)."""
    tmp = _temp(path, ".png")
    try:
        fig.savefig(tmp, format="png", **savefig_kw)
        _commit(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def json_value(obj):
    """The JSON form of a result: dict keys as strings, numpy to Python, non-finite to None."""
    if isinstance(obj, dict):
        return {str(k): json_value(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [json_value(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def json_text(data) -> str:
    return json.dumps(json_value(data), indent=2, allow_nan=False) + "\n"


def write_json(path: str, data) -> None:
    """Write ``data`` as strict JSON (see the module docstring), atomically."""
    write_text(path, json_text(data))


# ----------------------------------------------------------------------------- output folders
LOCK = ".mlg-lock"                  # flock-ed by the one run writing the folder
JOURNAL = ".mlg-commit.json"        # a decided commit, rolled forward by whoever finds it
STAGING_PREFIX = ".mlg-partial-"    # a run's staging folder inside out
OWNER = ".mlg-owner"                # in a staging folder: {"pid", "start"} of its run
MANIFEST = ".mlg-files-{}.json"     # the files a producer's last commit made (to delete stale ones)
_TMP = ".mlg-tmp-"                  # atomic-write temporaries of the bookkeeping files
#: pseudo file systems: writing there is never an output (root may even succeed); /dev/shm is
#: a plain scratch tmpfs
_SYSTEM = ("/proc", "/sys", "/dev")
_SCRATCH = ("/dev/shm",)
#: what outputs are written with: readable by everyone, like any report (mkstemp makes 0600)
FILE_MODE = 0o644


def _probe(d: str, what: str, given: str) -> None:
    """Create and remove a file in ``d``: the only sure test of writability (root, ro mounts, ACLs)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=d, prefix=".mlg-probe-")
        try:
            os.write(fd, b"x")
        finally:
            os.close(fd)
            os.unlink(tmp)
    except OSError as exc:
        raise OutputError(f"{what} {given}: cannot write in {d} ({exc.strerror or exc})") from None


def _existing_parent(p: str, what: str, given: str, target: str | None = None) -> str:
    """The nearest existing folder at or above ``p``; refuses a file (or a broken link) on the way.
    ``target``: the path the user named, if ``p`` is its folder (for the wording)."""
    target = p if target is None else target
    cur = p
    while not os.path.exists(cur):
        if os.path.lexists(cur):
            raise OutputError(f"{what} {given}: {cur} is a broken symbolic link")
        parent = os.path.dirname(cur)
        if parent == cur:
            break
        cur = parent
    if not os.path.isdir(cur):
        where = "is a file, not a folder" if cur == target else f"is under {cur}, which is a file, not a folder"
        raise OutputError(f"{what} {given}: {where}")
    return cur


def _refuse_system(p: str, what: str, given: str) -> None:
    real = os.path.realpath(p)
    if any(real == d or real.startswith(d + os.sep) for d in _SCRATCH):
        return
    for root in _SYSTEM:
        if real == root or real.startswith(root + os.sep):
            raise OutputError(f"{what} {given}: {root} is a system folder, not a place for outputs")


def check_output_dir(path, what: str = "--out", dirs=(), files=()) -> str:
    """Check that folder ``path`` can take outputs, without creating anything; returns its
    absolute path.  ``dirs``/``files``: names the run writes in it as a folder / as a file, which
    must not exist as the other kind.  Raises ``OutputError`` (one line naming the path)."""
    given = "''" if path is None or str(path) == "" else str(path)
    if path is None or not str(path).strip():
        raise OutputError(f"{what} {given}: empty path; name an output folder")
    p = os.path.abspath(os.fspath(path))
    _refuse_system(p, what, given)
    base = _existing_parent(p, what, given)
    _probe(base, what, given)
    if base == p:
        for name in dirs:
            q = os.path.join(p, name)
            if os.path.lexists(q) and not os.path.isdir(q):
                raise OutputError(f"{what} {given}: {q} is a file, but the outputs need a folder of that name")
        for name in files:
            q = os.path.join(p, name)
            if os.path.isdir(q):
                raise OutputError(f"{what} {given}: {q} is a folder, but the outputs need a file of that name")
    return p


def check_output_stem(stem, suffixes=(".json", ".npz"), what: str = "--out") -> str:
    """Check an output stem that becomes ``stem + suffix`` files (``mlg trace --out PATH``) before
    the work; returns the stem without a given suffix (``b.json`` -> ``b``).  Creates nothing."""
    given = "''" if stem is None or str(stem) == "" else str(stem)
    text = "" if stem is None else os.fspath(stem)
    if not text.strip():
        raise OutputError(f"{what} {given}: empty path; name the output files' stem")
    for ext in suffixes:
        if text.endswith(ext):
            text = text[: -len(ext)]
            break
    names = ", ".join(f"PATH{e}" for e in suffixes)
    if text.endswith(os.sep) or os.path.isdir(text) or not os.path.basename(text):
        raise OutputError(f"{what} {given}: a folder; give a file stem PATH (writes {names})")
    p = os.path.abspath(text)
    _refuse_system(p, what, given)
    _probe(_existing_parent(os.path.dirname(p), what, given, target=p), what, given)
    for ext in suffixes:
        if os.path.isdir(p + ext):
            raise OutputError(f"{what} {given}: {p + ext} is a folder")
    return text


def save_branch(branch, stem: str) -> tuple[str, str]:
    """``branch.save(stem)`` into a folder made if missing, with readable files (see FILE_MODE)."""
    d = os.path.dirname(os.path.abspath(stem))
    os.makedirs(d, exist_ok=True)
    paths = branch.save(stem)
    for q in paths:
        os.chmod(q, FILE_MODE)
    return paths


def _proc_start(pid: int):
    """(state, start time) of a process from /proc, or None where there is no /proc entry."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return fields[0], fields[19]            # stat fields 3 (state) and 22 (starttime)


def _alive(pid, start) -> bool:
    """Whether process ``pid`` (started at ``start``, /proc clock ticks) still runs."""
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    st = _proc_start(pid)
    if st is None:
        return not os.path.isdir("/proc/self")       # no /proc here: trust kill(0)
    state, t = st
    return state not in ("Z", "X") and (start is None or t == start)


def _owner_info() -> dict:
    st = _proc_start(os.getpid())
    return dict(pid=os.getpid(), start=None if st is None else st[1])


class Staging:
    """A private folder inside ``out`` that a run writes into; ``OutputDir.commit`` moves its files."""

    def __init__(self, out: str):
        self.out = os.path.abspath(out)
        os.makedirs(self.out, exist_ok=True)
        self.tmp = tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.out)
        self.abandoned = False
        write_json(os.path.join(self.tmp, OWNER), _owner_info())

    @classmethod
    def attach(cls, tmp: str) -> "Staging":
        """The same staging directory, seen from a worker process (no commit there)."""
        st = cls.__new__(cls)
        st.tmp, st.out, st.abandoned = tmp, os.path.dirname(tmp), False
        return st

    def path(self, rel: str) -> str:
        interrupts.check()                  # after a Ctrl-C nothing more is made
        if self.abandoned:                  # removed by an interrupt's watchdog: make nothing again
            raise OutputError(f"{self.tmp}: the run was interrupted; its staging is gone")
        p = os.path.join(self.tmp, rel)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        return p

    def files(self) -> list[str]:
        """The staged outputs (relative paths, sorted), without the bookkeeping and temporaries."""
        out = []
        for root, _, names in os.walk(self.tmp):
            for f in names:
                rel = os.path.relpath(os.path.join(root, f), self.tmp)
                if rel == OWNER or f.startswith((".tmp-", ".tmp_", _TMP)):
                    continue
                out.append(rel.replace(os.sep, "/"))
        return sorted(out)

    def close(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def abandon(self):
        """``close`` from another thread while the run may still be writing (an interrupt's
        watchdog, just before it exits): no new folder is made in it, and what a write in flight
        put back is removed once more."""
        self.abandoned = True
        for _ in range(3):
            shutil.rmtree(self.tmp, ignore_errors=True)
            if not os.path.exists(self.tmp):
                break


def _safe_rel(rel) -> bool:
    """A journal/manifest entry names a file inside the folder (they are read back from disk)."""
    if not isinstance(rel, str) or not rel or os.path.isabs(rel) or "\\" in rel:
        return False
    parts = rel.split("/")
    return all(q not in ("", ".", "..") for q in parts)


def _read_manifest(out: str, producer: str):
    try:
        with open(os.path.join(out, MANIFEST.format(producer))) as f:
            files = json.load(f)["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return [r for r in files if _safe_rel(r)] if isinstance(files, list) else None


def _apply(out: str, j: dict) -> None:
    """Carry out a commit journal; every step may be done twice (the roll-forward after a kill)."""
    st = os.path.join(out, j["staging"])
    for rel in j["moves"]:
        src, dst = os.path.join(st, rel), os.path.join(out, rel)
        if os.path.lexists(src):
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            os.chmod(src, FILE_MODE)
            os.replace(src, dst)
    for rel in j["removes"]:
        with contextlib.suppress(FileNotFoundError, IsADirectoryError, NotADirectoryError):
            os.unlink(os.path.join(out, rel))
    # folders the deletes emptied (branches/ of a run that now traces none), deepest first
    for d in sorted({os.path.dirname(r) for r in j["removes"]} - {""}, key=len, reverse=True):
        with contextlib.suppress(OSError):
            os.rmdir(os.path.join(out, d))
    if j.get("producer"):
        write_bytes(os.path.join(out, MANIFEST.format(j["producer"])),
                    json_text(dict(files=j["owned"])).encode(), _prefix=_TMP)
    fsync_folder(out)
    os.unlink(os.path.join(out, JOURNAL))
    shutil.rmtree(st, ignore_errors=True)


def _recover(out: str) -> bool:
    """Roll a pending commit journal forward (caller holds the lock); True if there was one."""
    jp = os.path.join(out, JOURNAL)
    if not os.path.exists(jp):
        return False
    try:
        with open(jp) as f:
            j = json.load(f)
        ok = (isinstance(j, dict) and isinstance(j.get("staging"), str)
              and j["staging"].startswith(STAGING_PREFIX) and "/" not in j["staging"]
              and all(_safe_rel(r) for k in ("moves", "removes", "owned") for r in j.get(k, [])))
    except (OSError, ValueError):
        ok = False
    if not ok:
        raise OutputError(f"{jp}: unreadable commit journal of an interrupted run; remove it to go on")
    j.setdefault("removes", [])
    j.setdefault("owned", [])
    _apply(out, j)
    return True


def _remove_stale(out: str, keep: str | None = None) -> list[str]:
    """Delete the staging folders of dead runs (and stray bookkeeping temporaries)."""
    gone = []
    try:
        names = os.listdir(out)
    except OSError:
        return gone
    for name in names:
        p = os.path.join(out, name)
        if name.startswith(STAGING_PREFIX) and os.path.isdir(p) and p != keep:
            try:
                with open(os.path.join(p, OWNER)) as f:
                    info = json.load(f)
                alive = _alive(info.get("pid"), info.get("start"))
            except (OSError, ValueError, AttributeError):
                alive = False                # no owner record: a run of an older mlg-pin, or torn
            if not alive:
                shutil.rmtree(p, ignore_errors=True)
                gone.append(name)
        elif name.startswith((_TMP, ".mlg-probe-")):
            with contextlib.suppress(OSError):
                os.unlink(p)
    return gone


@contextlib.contextmanager
def _signals_deferred():
    """Hold SIGINT/SIGTERM/SIGHUP for the few milliseconds of the moves, then deliver them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got, old = [], {}
    sigs = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    for s in sigs:
        old[s] = signal.signal(s, lambda n, f: got.append(n))
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for n in got:
            h = old[n]
            if callable(h):
                h(n, None)
            elif h == signal.SIG_DFL:
                os.kill(os.getpid(), n)


def _lock(out: str, what: str, given: str) -> int:
    path = os.path.join(out, LOCK)
    try:
        import fcntl
    except ImportError:                   # no flock (Windows): no guard against a second writer
        return -1
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, FILE_MODE)
    except OSError as exc:
        raise OutputError(f"{what} {given}: cannot open {path} ({exc.strerror or exc})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        try:
            holder = os.pread(fd, 32, 0).decode().strip()
        except (OSError, UnicodeDecodeError):
            holder = ""
        os.close(fd)
        who = f" (pid {holder})" if holder.isdigit() else ""
        raise OutputError(f"{what} {given}: another mlg run{who} is writing to this folder; wait for it "
                          f"to finish or choose another {what}") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


class OutputDir:
    """An output folder for one run: checked on construction (before any work), then, as a
    context manager, created if missing, locked, recovered, with a fresh ``staging``; ``commit``
    moves the staged files in as one unit (module docstring).  Leaving the ``with`` without a
    commit discards the staging; leaving it by an error also removes the folders it created, if
    they are empty."""

    def __init__(self, path, what: str = "--out", dirs=(), files=()):
        self.given, self.what = path, what
        self.out = check_output_dir(path, what, dirs, files)
        self.staging: Staging | None = None
        self.lock_fd = -1
        self._created: list[str] = []

    def __enter__(self) -> "OutputDir":
        cur, missing = self.out, []
        while not os.path.isdir(cur):
            missing.append(cur)
            cur = os.path.dirname(cur)
        try:
            for d in reversed(missing):
                try:
                    os.mkdir(d)
                    self._created.append(d)
                except FileExistsError:          # made meanwhile by someone else: not ours to remove
                    if not os.path.isdir(d):
                        raise
            self.lock_fd = _lock(self.out, self.what, self.given)
            with _signals_deferred():
                _recover(self.out)
            _remove_stale(self.out)
            self.staging = Staging(self.out)
            interrupts.add_cleanup(self.abandon)     # a Ctrl-C's watchdog removes it before it exits
        except OSError as exc:
            self._release(failed=True)
            raise OutputError(f"{self.what} {self.given}: {exc.strerror or exc}") from None
        except BaseException:
            self._release(failed=True)
            raise
        return self

    def __exit__(self, et, ev, tb):
        self._release(failed=et is not None)
        return False

    def path(self, rel: str) -> str:
        """Where to write output ``rel`` (a path relative to the folder) during the run."""
        return self.staging.path(rel)

    def commit(self, producer: str | None = None, shared=(), previous=()) -> list[str]:
        """Move every staged file into the folder, ``summary.json`` last, as one unit.

        ``producer`` (``"analyze"``, ``"optimize"``): its files of the last commit that this one
        does not make are deleted (``previous``: those files when no record exists, e.g. a folder
        of an older mlg-pin).  ``shared``: staged files that belong to another producer's set
        (optimize's merge into summary.json) - moved, not recorded.  Returns the moved files."""
        interrupts.check()                   # a Ctrl-C something swallowed: no commit
        files = self.staging.files()
        owned = [f for f in files if f not in set(shared)]
        removes = []
        if producer:
            old = _read_manifest(self.out, producer)
            old = [r for r in previous if _safe_rel(r)] if old is None else old
            removes = sorted(set(old) - set(files))
        for rel in files:                    # a destination the wrong kind: refuse before the commit point
            dst = os.path.join(self.out, rel)
            if os.path.isdir(dst) and not os.path.islink(dst):
                raise OutputError(f"{self.what} {self.given}: {dst} is a folder, but the outputs need a file there")
            _existing_parent(os.path.dirname(dst), self.what, self.given)
        moves = [f for f in files if f != "summary.json"] + (["summary.json"] if "summary.json" in files else [])
        journal = dict(staging=os.path.basename(self.staging.tmp), producer=producer, moves=moves,
                       removes=removes, owned=owned)
        with _signals_deferred():
            write_bytes(os.path.join(self.out, JOURNAL), json_text(journal).encode(), _prefix=_TMP)
            _apply(self.out, journal)
        return moves

    def abandon(self) -> None:
        """Remove the staging, from any thread, leaving the rest to the process's exit (an
        interrupted study's watchdog, ``app.interrupt``)."""
        st = self.staging
        if st is not None:
            st.abandon()

    def _release(self, failed: bool) -> None:
        interrupts.remove_cleanup(self.abandon)
        if self.staging is not None:
            self.staging.close()
            self.staging = None
        if failed and self._created:
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(self.out, LOCK))
            for d in reversed(self._created):        # innermost first; stops at one not empty
                try:
                    os.rmdir(d)
                except OSError:
                    break
        self._created = []
        if self.lock_fd >= 0:
            os.close(self.lock_fd)
            self.lock_fd = -1


def settle(out: str, timeout: float = 10.0) -> bool:
    """For a reader of an output folder: finish a commit that a killed run left half done (waits
    up to ``timeout`` s for a running writer).  True if the folder is now consistent."""
    import time
    try:
        import fcntl
    except ImportError:
        return not os.path.exists(os.path.join(out, JOURNAL))
    if not os.path.exists(os.path.join(out, JOURNAL)):
        return True
    try:
        fd = os.open(os.path.join(out, LOCK), os.O_RDWR | os.O_CREAT, FILE_MODE)
    except OSError:
        return False
    try:
        end = time.monotonic() + timeout
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if time.monotonic() > end:
                    return False
                time.sleep(0.05)
        _recover(out)
        return True
    finally:
        os.close(fd)
