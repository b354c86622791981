"""Output folders of ``mlg analyze`` / ``mlg optimize`` / ``mlg trace --out``: checked before the
work, one writer at a time, committed as one unit, and interruption by real signals to real
processes (``mlg_pin.files``, ``mlg_pin.app.executor``).

Facts checked are on disk and in the process table (/proc): which processes still run, which
files exist with which content and mode, how long a signalled run takes to end.
"""
import json
import os
import signal
import stat
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import pytest

from mlg_pin import cli, files
from mlg_pin.errors import GearError

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self") or not hasattr(signal, "SIGKILL"),
                                reason="needs Linux /proc and POSIX signals")

MLG = [sys.executable, "-m", "mlg_pin.cli"]
QUICK = ["--no-viewer", "--quiet"]              # both models: two workers
# the on-disk contract of mlg_pin.files (hidden names inside --out)
STAGING, OWNER, JOURNAL, MANIFEST = ".mlg-partial-", ".mlg-owner", ".mlg-commit.json", ".mlg-files-analyze.json"


# ----------------------------------------------------------------------------- processes
def _stat(pid):
    """(ppid, state, start time) of ``pid`` from /proc, None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[1]), fields[0], fields[19]


def _descendants(pid):
    """{pid: start time} of every live descendant of ``pid``."""
    table = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            st = _stat(int(name))
            if st is not None:
                table[int(name)] = st
    out, todo = {}, [pid]
    while todo:
        parent = todo.pop()
        for q, (ppid, state, start) in table.items():
            if ppid == parent and q not in out and state not in "ZX":
                out[q] = start
                todo.append(q)
    return out


def _running(procs):
    """Those of ``{pid: start}`` that still run (same pid and start time, not a zombie)."""
    left = []
    for pid, start in procs.items():
        st = _stat(pid)
        if st is not None and st[2] == start and st[1] not in "ZX":
            left.append(pid)
    return left


def _start(out, *extra, cmd="analyze"):
    """The run in a session of its own; its stderr goes to a file (a pipe that lingering workers
    hold open would block the reader)."""
    err = tempfile.TemporaryFile("w+")
    p = subprocess.Popen(MLG + [cmd, "--out", str(out), *extra], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    p.err = err
    return p


def _stderr(p):
    p.err.seek(0)
    return p.err.read()


def _wait_for_workers(p, n, timeout=60.0):
    """The run's descendants once it has ``n`` of them and they have been working a moment."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert p.poll() is None, _stderr(p)
        kids = _descendants(p.pid)
        if len(kids) >= n:
            time.sleep(0.5)
            return _descendants(p.pid) | kids
        time.sleep(0.05)
    raise AssertionError(f"no {n} workers after {timeout} s")


def _end(p, kids):
    """Test clean-up: end the run and every process it started (its own process group, and the
    workers by pid, checked by start time), whatever the test found."""
    for pid in _running(kids):
        os.kill(pid, signal.SIGKILL)
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait(10)
    p.err.close()


def _tree(d):
    """{relative path: (size, mtime)} of every file under ``d``."""
    out = {}
    for root, _, names in os.walk(d):
        for f in names:
            q = os.path.join(root, f)
            try:
                st = os.stat(q)
            except FileNotFoundError:
                continue
            out[os.path.relpath(q, d)] = (st.st_size, st.st_mtime_ns)
    return out


def _wait_gone(kids, seconds):
    end = time.monotonic() + seconds
    while _running(kids) and time.monotonic() < end:
        time.sleep(0.02)
    return _running(kids)


# ----------------------------------------------------------------------------- interruption
def test_sigkill_of_analyze_takes_its_workers_along_and_nothing_is_written_after(tmp_path):
    out = tmp_path / "out"
    p = _start(out, *QUICK)
    kids = {}
    try:
        kids = _wait_for_workers(p, 2)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(5)
        assert _wait_gone(kids, 2.0) == [], "workers outlived the killed run"
        before = _tree(out)
        time.sleep(1.0)
        assert _tree(out) == before                     # nobody writes into the dead staging
    finally:
        _end(p, kids)
    # the killed run's staging folder is the next run's to remove (its owner is dead)
    stale = [n for n in os.listdir(out) if n.startswith(STAGING)]
    assert stale
    with files.OutputDir(str(out)):
        assert not set(stale) & set(os.listdir(out))


@pytest.mark.parametrize("sig,rc", [(signal.SIGINT, 130), (signal.SIGTERM, 128 + signal.SIGTERM)])
def test_a_signal_ends_analyze_within_2_s_leaving_nothing(tmp_path, sig, rc):
    """Ctrl-C or SIGTERM: the workers are ended at once, the staging removed, and the folders the
    run created (missing parents, made like mkdir -p) removed again."""
    out = tmp_path / "new" / "deeper" / "out"
    p = _start(out, *QUICK)
    kids = {}
    try:
        kids = _wait_for_workers(p, 2)
        assert out.is_dir()
        if sig == signal.SIGINT:
            # meanwhile a second writer of the same folder is refused at once, in one line
            t = time.monotonic()
            r = subprocess.run(MLG + ["optimize", "--quick", "--quiet", "--out", str(out)], capture_output=True,
                               text=True, timeout=15)
            lines = r.stderr.strip().splitlines()
            assert r.returncode == 2 and len(lines) == 1 and "another mlg run" in lines[0], r.stderr
            assert f"pid {p.pid}" in lines[0] and time.monotonic() - t < 10
            assert p.poll() is None
        t0 = time.monotonic()
        os.kill(p.pid, sig)
        code = p.wait(10)
        took = time.monotonic() - t0
        stderr = _stderr(p)
        assert took < 2.0, f"{took:.1f} s to end"
        assert code == rc, stderr
        assert "Traceback" not in stderr
        assert _wait_gone(kids, 1.0) == []
        assert not (tmp_path / "new").exists()
    finally:
        _end(p, kids)


def test_an_interrupted_run_keeps_the_old_outputs(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"old": true}')
    (out / "cycle.png").write_bytes(b"old png")
    before = _tree(out)
    p = _start(out, "--no-paper-model", *QUICK)
    kids = {}
    try:
        kids = _wait_for_workers(p, 1)
        os.kill(p.pid, signal.SIGTERM)
        p.wait(10)
        assert _wait_gone(kids, 1.0) == []
    finally:
        _end(p, kids)
    visible = {k: v for k, v in _tree(out).items() if not any(q.startswith(".mlg-") for q in k.split(os.sep))}
    assert visible == before


# ----------------------------------------------------------------------------- commit as one unit
COMMIT_SCRIPT = textwrap.dedent("""
    import os, sys, time
    from mlg_pin import files
    out, when = sys.argv[1], sys.argv[2]
    with files.OutputDir(out) as od:
        for i in range(30):
            files.write_text(od.path(f"fig{i}.png"), "new")
        files.write_text(od.path("branches/b.json"), "new")
        files.write_text(od.path("summary.json"), "new")
        if when == "staged":
            print("staged", flush=True)
            time.sleep(60)
        real = os.replace
        def slow(a, b):
            real(a, b)
            print("moved", flush=True)
            time.sleep(0.05)
        os.replace = slow
        od.commit("analyze")
    print("committed", flush=True)
""")


def _old_set(out):
    """A previous analyze commit: 40 figures, two branch files and summary.json, all "old"."""
    out.mkdir()
    (out / "branches").mkdir()
    old = [f"fig{i}.png" for i in range(40)] + ["branches/b.json", "branches/gone.json", "summary.json"]
    for rel in old:
        (out / rel).write_text("old")
    (out / MANIFEST).write_text(json.dumps({"files": old}))
    return old


def _visible(out):
    """What a reader sees: the files, without the hidden bookkeeping (lock, journal, staging)."""
    return {k: open(os.path.join(out, k)).read() for k in _tree(out)
            if not any(part.startswith(".mlg-") for part in k.split(os.sep))}


NEW_SET = {**{f"fig{i}.png": "new" for i in range(30)}, "branches/b.json": "new", "summary.json": "new"}


@pytest.mark.parametrize("when", ["staged", "moving"])
def test_a_kill_leaves_the_old_set_or_the_new_one_never_a_mix(tmp_path, when):
    """SIGKILL before the commit point leaves the old set; during the moves, the journal makes the
    next reader finish them: the new set exactly (figures 30-39 and gone.json of the old run
    deleted, summary.json new)."""
    out = tmp_path / "out"
    old = {rel: "old" for rel in _old_set(out)}
    p = subprocess.Popen([sys.executable, "-c", COMMIT_SCRIPT, str(out), when], stdout=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        wanted = "staged" if when == "staged" else "moved"
        seen = 0
        for line in p.stdout:
            seen += line.strip() == wanted
            if seen >= (1 if when == "staged" else 5):
                break
        os.kill(p.pid, signal.SIGKILL)
        p.wait(5)
    finally:
        if p.poll() is None:
            p.kill()
        p.communicate()
    if when == "staged":
        assert _visible(out) == old
        assert files.settle(str(out))
        assert _visible(out) == old
    else:
        mixed = _visible(out)
        assert mixed != old and mixed != NEW_SET          # the kill did land mid-way
        assert os.path.exists(out / JOURNAL)
        assert files.settle(str(out))                     # a reader rolls the commit forward
        assert _visible(out) == NEW_SET
        assert not os.path.exists(out / JOURNAL)
    with files.OutputDir(str(out)):                       # the next run: no staging folder left
        pass
    assert not [n for n in os.listdir(out) if n.startswith(STAGING)]


def test_sigint_during_the_moves_is_held_until_the_commit_is_complete(tmp_path):
    out = tmp_path / "out"
    _old_set(out)
    p = subprocess.Popen([sys.executable, "-c", COMMIT_SCRIPT, str(out), "moving"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        seen = 0
        for line in p.stdout:
            seen += line.strip() == "moved"
            if seen >= 3:
                break
        os.kill(p.pid, signal.SIGINT)
        rest, err = p.communicate(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode != 0 and "KeyboardInterrupt" in err          # delivered after the moves
    assert "committed" not in rest
    assert _visible(out) == NEW_SET
    assert not os.path.exists(out / JOURNAL)


def test_analyze_removes_stale_staging_and_the_old_run_s_files_and_writes_readable_files(analyze_over_an_old_run):
    # the folder as a killed run, an older mlg-pin and `mlg optimize` left it, then one real
    # `mlg analyze` (tests/conftest.py: the run is shared with test_cli_analysis, which reads it)
    rc, _, stderr, out = analyze_over_an_old_run
    out = Path(out)
    assert rc == 0, stderr
    names = os.listdir(out)
    assert not [n for n in names if n.startswith(STAGING)]
    assert "old_figure.png" not in names and "optimization.json" in names
    s = json.load(open(out / "summary.json"))
    listed = {f"{b}{e}" for b in s["branches"] for e in (".json", ".npz")}
    on_disk = {f"branches/{n}" for n in os.listdir(out / "branches")}
    assert on_disk == listed and "branches/gone.json" not in on_disk
    for rel in _tree(out):
        mode = stat.S_IMODE(os.stat(out / rel).st_mode)
        assert mode == 0o644, f"{rel} is {oct(mode)}"


# ----------------------------------------------------------------------------- output locations
def _main(capsys, *argv):
    t = time.monotonic()
    rc = cli.main(list(argv))
    err = capsys.readouterr().err
    return rc, [ln for ln in err.splitlines() if ln.strip()], time.monotonic() - t


@pytest.fixture
def no_work(monkeypatch):
    """Any start of the analysis/optimization/trace work fails the test: errors come before it."""
    def work(*a, **k):
        raise AssertionError("the work started before the output location was checked")
    from mlg_pin.analysis import trace
    from mlg_pin.app import optimize
    from mlg_pin.model import Gear
    monkeypatch.setattr(optimize, "_study", work)
    monkeypatch.setattr(trace, "trace", work)
    monkeypatch.setattr(Gear, "load", classmethod(work))


def _bad_locations(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    return {"file": (str(f), "is a file, not a folder"),
            "under a file": (str(f / "sub"), "which is a file"),
            "/proc": ("/proc/mlg-test-out", "system folder"),
            "/sys": ("/sys/mlg-test-out", "system folder"),
            "empty": ("", "empty path")}


@pytest.mark.parametrize("cmd", ["analyze", "optimize"])
@pytest.mark.parametrize("case", ["file", "under a file", "/proc", "/sys", "empty"])
def test_a_bad_out_is_one_line_before_any_work(tmp_path, capsys, no_work, cmd, case):
    path, needle = _bad_locations(tmp_path)[case]
    before = sorted(os.listdir(tmp_path))
    rc, lines, _ = _main(capsys, cmd, "--out", path)
    assert rc == 2 and len(lines) == 1 and needle in lines[0], lines
    assert lines[0].startswith("mlg: error: --out") and (path or "''") in lines[0]
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.parametrize("case", ["file", "under a file", "/proc", "empty", "folder", "stem is a folder"])
def test_a_bad_trace_out_is_one_line_before_any_work(tmp_path, capsys, no_work, case):
    (tmp_path / "d").mkdir()
    (tmp_path / "b.json").mkdir()
    paths = {k: v for k, v in _bad_locations(tmp_path).items()}
    paths["folder"] = (str(tmp_path / "d") + os.sep, "a folder")
    paths["stem is a folder"] = (str(tmp_path / "b"), "is a folder")
    paths["file"] = (str(tmp_path / "a_file" / "b"), "which is a file")
    path, needle = paths[case]
    rc, lines, _ = _main(capsys, "trace", "--param", "M_act", "--out", path)
    assert rc == 2 and len(lines) == 1 and needle in lines[0], lines


def test_names_the_outputs_need_are_checked_before_any_work(tmp_path, capsys, no_work):
    out = tmp_path / "out"
    out.mkdir()
    (out / "branches").write_text("not a folder")
    rc, lines, _ = _main(capsys, "analyze", "--out", str(out))
    assert rc == 2 and len(lines) == 1 and "branches is a file" in lines[0], lines
    (out / "branches").unlink()
    (out / "optimization.json").mkdir()
    rc, lines, _ = _main(capsys, "optimize", "--out", str(out))
    assert rc == 2 and len(lines) == 1 and "optimization.json is a folder" in lines[0], lines


def test_an_unwritable_folder_is_one_line_before_any_work(tmp_path, capsys, no_work, monkeypatch):
    out = tmp_path / "ro"
    out.mkdir()
    if os.geteuid() != 0:
        out.chmod(0o555)
    else:                           # root writes anywhere: the kernel's refusal, stood in for
        real = files.tempfile.mkstemp

        def mkstemp(*a, dir=None, **k):
            if dir is not None and os.path.abspath(dir) == str(out):
                raise PermissionError(13, "Permission denied")
            return real(*a, dir=dir, **k)
        monkeypatch.setattr(files.tempfile, "mkstemp", mkstemp)
    try:
        for argv in (["analyze", "--out", str(out / "new")], ["optimize", "--out", str(out)],
                     ["trace", "--param", "M_act", "--out", str(out / "b")]):
            rc, lines, _ = _main(capsys, *argv)
            assert rc == 2 and len(lines) == 1 and "cannot write in" in lines[0] and "Permission denied" in lines[0]
    finally:
        out.chmod(0o755)
    assert os.listdir(out) == []


def test_a_failed_analyze_removes_the_folders_it_created(tmp_path, capsys, monkeypatch):
    from mlg_pin.app import analyze as driver

    def fail(*a, **k):
        assert os.path.isdir(tmp_path / "a" / "b" / "out")      # made (mkdir -p) for the run
        raise GearError("the worker failed")
    monkeypatch.setattr(driver, "run_jobs", fail)
    rc, lines, _ = _main(capsys, "analyze", "--quiet", "--out", str(tmp_path / "a" / "b" / "out"))
    assert rc == 2 and lines == ["mlg: error: the worker failed"]
    assert os.listdir(tmp_path) == []


def test_a_held_folder_refuses_analyze_and_optimize(tmp_path, capsys, no_work):
    out = tmp_path / "out"
    with files.OutputDir(str(out)):
        for cmd in ("analyze", "optimize"):
            rc, lines, _ = _main(capsys, cmd, "--out", str(out))
            assert rc == 2 and len(lines) == 1, lines
            assert f"another mlg run (pid {os.getpid()}) is writing to this folder" in lines[0]
    with files.OutputDir(str(out)):                      # released: the next run gets it
        pass


def test_trace_out_makes_missing_folders_and_readable_files(tmp_path):
    stem = tmp_path / "new" / "sub" / "b.json"            # a given suffix is the stem's
    r = subprocess.run(MLG + ["trace", "--param", "M_act", "--set", "F_u=3.5kN", "--min=-20kN*m", "--max",
                              "30kN*m", "--out", str(stem)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(stem.parent)) == ["b.json", "b.npz"]
    for name in ("b.json", "b.npz"):
        assert stat.S_IMODE(os.stat(stem.parent / name).st_mode) == 0o644


# ----------------------------------------------------------------------------- workers
def _sleeper(tick):
    tick(os.getpid())
    time.sleep(60)


def _failer(tick):
    time.sleep(0.3)
    raise GearError("no stable lock in job a")


def test_a_failing_job_raises_its_error_and_ends_the_other_workers_at_once():
    from mlg_pin.app import executor as workers
    pids = []
    t = time.monotonic()
    with pytest.raises(GearError, match="no stable lock in job a") as info:
        workers.run_jobs({"a": (_failer, ()), "b": (_sleeper, ())}, on_tick=lambda name, pid: pids.append(pid))
    assert time.monotonic() - t < 5
    assert "_failer" in str(info.value.__cause__)             # the worker's traceback comes along
    assert len(pids) == 1
    assert _stat(pids[0]) is None or _stat(pids[0])[1] in "ZX"      # the sleeper was ended, not awaited
