"""Ctrl-C as a terminal sends it (SIGINT to the whole process group) ends every command within
2 s, in every phase, with one line ("mlg: interrupted") and no traceback (the Dask workers'
included), no process left behind, and the previous outputs intact (issue 19 finding 8, issue 23
finding 8).

Each command is started in a session of its own (``start_new_session``: its pid is its process
group) and signalled with ``os.killpg`` once it is in the phase tested: its progress printed, its
first chunks on disk, or enough CPU used to be past the imports and into the work."""
from __future__ import annotations

import glob
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

MLG = os.path.join(os.path.dirname(sys.executable), "mlg")
BAR = re.compile(r"[\w ]+:\s+\d+%\|[^|]*\|[^\]\n]*\]")
LIMIT = 2.0                        # seconds from Ctrl-C to the end of the command
PREVIOUS = {"previous": "run", "value": 1.0}

SPEC = """
[study]
outputs = ["critical_unlock_force", "initial_overcentre_angle"]
sobol_samples = 8
[parameters]
k = { normal = "3%" }
s_l = { uniform = "0.3mm" }
l_u = { tolerance = "0.5mm" }
m1 = { tolerance = "2%" }
"""


def _cpu_seconds(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _group(pgid: int) -> list[str]:
    """The live (not zombie) processes of the process group."""
    out = subprocess.run(["ps", "-o", "pid=,stat=,args=", "-g", str(pgid)], capture_output=True, text=True).stdout
    return [ln for ln in out.splitlines() if ln.split() and not ln.split()[1].startswith("Z")]


class Run:
    """``mlg ARGV`` in its own session, stderr collected as it comes."""

    def __init__(self, argv, cwd):
        self.p = subprocess.Popen([MLG, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd,
                                  start_new_session=True)
        self.err = bytearray()
        self.out = bytearray()
        self.t0 = time.time()
        for stream, buf in ((self.p.stderr, self.err), (self.p.stdout, self.out)):
            threading.Thread(target=self._pump, args=(stream, buf), daemon=True).start()

    @staticmethod
    def _pump(stream, buf):
        for chunk in iter(lambda: stream.read1(4096), b""):
            buf.extend(chunk)

    def wait_for(self, ready, timeout=240.0):
        while time.time() - self.t0 < timeout:
            assert self.p.poll() is None, f"ended before the phase tested: {self.err.decode(errors='replace')[-2000:]}"
            if ready(self):
                return
            time.sleep(0.05)
        raise AssertionError(f"phase not reached in {timeout} s: {self.err.decode(errors='replace')[-2000:]}")

    def interrupt(self):
        """Ctrl-C to the group; (seconds to the end, stderr lines without the progress bar's)."""
        t = time.time()
        os.killpg(self.p.pid, signal.SIGINT)
        try:
            self.p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(self.p.pid, signal.SIGKILL)
            self.p.wait()
        took = time.time() - t
        time.sleep(0.3)                       # the pipes' last bytes
        # tqdm's bars ("optimize:  3%|...| 1/39 [00:04<02:53, ..., step]") may share a line with a message
        text = BAR.sub("", self.err.decode(errors="replace")).replace("\r", "\n")
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return took, lines


def check_interrupted(run: Run, server: bool = False):
    """Ended within LIMIT, exit 130 and the one line "mlg: interrupted" last (a server stopped by
    Ctrl-C, its documented way to stop, may also end quietly with 0), no traceback or error."""
    took, lines = run.interrupt()
    text = run.err.decode(errors="replace")
    assert took < LIMIT, f"took {took:.2f} s after Ctrl-C: {lines[-10:]}"
    assert "Traceback" not in text and "Error" not in text.replace("mlg: error", ""), lines[-15:]
    if server and run.p.returncode == 0:
        assert "mlg: interrupted" not in text
    else:
        assert run.p.returncode == 130, (run.p.returncode, lines[-10:])
        assert lines and lines[-1] == "mlg: interrupted" and text.count("mlg: interrupted") == 1, lines[-10:]
    t0 = time.time()
    while _group(run.p.pid) and time.time() - t0 < 1.0:
        time.sleep(0.05)
    assert _group(run.p.pid) == [], _group(run.p.pid)


def previous(folder, *names):
    os.makedirs(folder, exist_ok=True)
    for n in names:
        with open(os.path.join(folder, n), "w") as f:
            json.dump(PREVIOUS, f)


def intact(folder, *names):
    for n in names:
        with open(os.path.join(folder, n)) as f:
            assert json.load(f) == PREVIOUS, n
    assert not glob.glob(os.path.join(folder, ".mlg-partial-*")), os.listdir(folder)


def _stderr_has(text):
    return lambda r: text.encode() in r.err


def _seen_for(text: bytes, seconds: float):
    """``text`` printed (stdout or stderr) ``seconds`` ago: the work it announces is under way
    (it may run in worker processes: the command's own CPU time says nothing)."""
    seen = {}

    def ready(r):
        if "t" not in seen and (text in r.err or text in r.out):
            seen["t"] = time.time()
        return "t" in seen and time.time() - seen["t"] > seconds
    return ready


def _progress_for(seconds):
    """The progress bar shown for ``seconds``."""
    return _seen_for(b"%|", seconds)


def _cpu_past(seconds):
    return lambda r: _cpu_seconds(r.p.pid) > seconds


def _chunks(folder, n):
    return lambda r: len(glob.glob(os.path.join(folder, "chunk_*.npz"))) >= n


# ----------------------------------------------------------------------------- the studies
@pytest.mark.parametrize("phase", ["cluster starting", "chunks running", "after the last chunk"])
def test_tolerance(tmp_path, phase):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = str(tmp_path / "out")
    previous(out, "tolerance.json")
    # after the last chunk, the figures are drawn in the command's own process: a small study (8
    # samples + Saltelli's 48 rows, 7 chunks) on one worker gets there soonest; in the other two
    # phases the study is too large to end before the Ctrl-C, on two workers
    last = phase == "after the last chunk"
    samples = "8" if last else "400"
    run = Run(["tolerance", "--spec", str(spec), "--samples", samples, "--chunk", "8", "--workers", "1" if last else "2",
               "--out", out], tmp_path)
    state = os.path.join(out, ".mlg-tolerance")
    if phase == "cluster starting":
        run.wait_for(_stderr_has("gears to solve"))
        run.wait_for(lambda r: os.path.exists(os.path.join(state, "manifest.json")))
    elif phase == "chunks running":
        run.wait_for(_chunks(state, 2))
    else:                                    # the bar at 100 %: the tornado and the figures follow
        run.wait_for(_chunks(state, -(-(8 + 8 * 6) // 8)))
    check_interrupted(run)
    intact(out, "tolerance.json")
    # the gear count (Monte Carlo samples + Saltelli's 8 x (4 + 2) rows) and its time, printed first
    first = run.err.decode().splitlines()[0]
    assert first.startswith(f"mlg tolerance: {int(samples) + 8 * 6:,} gears to solve ({samples} samples + "
                            f"Saltelli's 8 x 6 rows), about "), first


def test_map(tmp_path):
    out = str(tmp_path / "out")
    previous(out, "map.json")
    # one Dask worker (the two-worker Ctrl-C in the chunks is test_tolerance's): the map's own path
    run = Run(["map", "--param", "k=3kN/m:8kN/m:30", "--param", "l_u=0.3:0.4:20", "--workers", "1",
               "--out", out], tmp_path)
    run.wait_for(_chunks(os.path.join(out, ".mlg-map"), 1))
    check_interrupted(run)
    intact(out, "map.json")


# ----------------------------------------------------------------------------- the other commands
def test_analyze(tmp_path):
    out = str(tmp_path / "out")
    previous(out, "summary.json")
    run = Run(["analyze", "--out", out], tmp_path)
    run.wait_for(_progress_for(2.0))
    check_interrupted(run)
    intact(out, "summary.json")


def test_optimize(tmp_path):
    out = str(tmp_path / "out")
    previous(out, "optimization.json")
    run = Run(["optimize", "--quick", "--out", out], tmp_path)
    run.wait_for(_progress_for(2.0))
    check_interrupted(run)
    intact(out, "optimization.json")


def test_trace(tmp_path):
    stem = str(tmp_path / "b")
    previous(str(tmp_path), "b.json")
    # bounds this far out make a trace of 42,000 points and 45 s; with +-1e7 N*m it took 4 s in
    # all after issue 21, and on a faster machine the Ctrl-C came after the branch was written
    run = Run(["trace", "--param", "M_act", "--max-steps", "100000", "--min=-1e9", "--max", "1e9", "--out", stem],
              tmp_path)
    run.wait_for(_cpu_past(3.5))             # the imports and the gear: 1.5 s of CPU
    check_interrupted(run)
    intact(str(tmp_path), "b.json")


@pytest.mark.parametrize("phase", ["tracing the cases", "serving"])
def test_view(tmp_path, phase):
    run = Run(["view", "--port", "0"], tmp_path)
    if phase == "serving":
        run.wait_for(lambda r: b"http://127.0.0.1:" in r.out or b"http://127.0.0.1:" in r.err, timeout=300)
    else:
        run.wait_for(_seen_for(b"tracing the", 1.5))
    check_interrupted(run, server=True)


@pytest.mark.parametrize("delay", [0.15, 0.5, 0.8, 1.1])
def test_while_the_command_line_imports(tmp_path, delay):
    """Ctrl-C in the first second, while Pinocchio, scipy and matplotlib load (before any
    command's own handling runs), is one line too: the console script installs its handler
    with nothing but the standard library loaded (mlg_pin.entry)."""
    run = Run(["analyze", "--out", str(tmp_path / "out")], cwd=str(tmp_path))
    time.sleep(delay)
    assert run.p.poll() is None
    check_interrupted(run)


@pytest.mark.parametrize("module", ["mlg_pin.entry", "mlg_pin.interrupts"])
def test_the_handler_of_the_first_second_needs_nothing_but_the_standard_library(module):
    """The quiet handler is installed before anything heavy loads: importing the console script
    (or the helpers ``python -m mlg_pin.cli`` installs first) pulls in neither numpy, Pinocchio,
    scipy, matplotlib nor continuation, nor the command line itself, nor importlib.metadata (a
    tenth of a second: ``mlg_pin.__version__`` is read on first use)."""
    code = (f"import sys, {module}; heavy = ('numpy', 'pinocchio', 'scipy', 'matplotlib', 'continuation'); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy "
            "or m in ('mlg_pin.cli', 'importlib.metadata')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout


# ----------------------------------------------------------------------------- the watchdog
SWALLOWING_STUDY = r"""
import os, sys, time
from mlg_pin.interrupts import hand_over
hand_over()                            # the command line's process: the watchdog may end it
from mlg_pin.app.interrupt import running_study
from mlg_pin.files import OutputDir
od = OutputDir(sys.argv[1], files=("tolerance.json",))
with running_study(od, "tolerance"):
    print("staged", od.staging.tmp, flush=True)
    t0 = time.time()
    while time.time() - t0 < 20:       # a study that swallows the Ctrl-C (as a Dask __del__ does)
        try:                           # and goes on writing its figures into the staging
            with open(od.path(f"fig_{int(time.time() * 1000)}.png"), "wb") as f:
                f.write(b"x" * 1000)
            time.sleep(0.01)
        except KeyboardInterrupt:
            pass
        except Exception:
            pass
"""


def _interrupt_a_swallowing_run(script, out, writes=False):
    """Start ``script`` (it prints "staged <its staging folder>" and goes on), Ctrl-C its group
    0.3 s later; (the process, seconds to its end, its stderr)."""
    p = subprocess.Popen([sys.executable, "-c", script, out], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, start_new_session=True)
    line = p.stdout.readline().decode()
    assert line.startswith("staged"), (line, p.stderr.read().decode()[-2000:])
    time.sleep(0.3)
    if writes:
        assert len(os.listdir(line.split()[1])) > 3             # it writes while it runs
    t = time.time()
    os.killpg(p.pid, signal.SIGINT)
    p.wait(timeout=30)
    return p, time.time() - t, p.stderr.read().decode()


def test_the_watchdog_ends_a_study_that_swallowed_the_interrupt_and_removes_its_staging(tmp_path):
    """The CI failure of issue 20's submission: a Ctrl-C swallowed after the last chunk let the
    study write its figures on; the watchdog ended the process (exit 130 within 2 s) but left
    ``.mlg-partial-*`` beside the intact tolerance.json.  The watchdog removes the staging too."""
    out = str(tmp_path / "out")
    previous(out, "tolerance.json")
    p, took, err = _interrupt_a_swallowing_run(SWALLOWING_STUDY, out, writes=True)
    assert p.returncode == 130 and err.strip().splitlines()[-1] == "mlg: interrupted", err[-2000:]
    assert 1.0 < took < LIMIT, took                     # it was the watchdog that ended it
    intact(out, "tolerance.json")


SWALLOWING_COMMAND = r"""
import os, sys, time
from mlg_pin.interrupts import finished, hand_over
hand_over()                            # as the console script does once the imports are done
from mlg_pin.files import OutputDir
with OutputDir(sys.argv[1], files=("summary.json",)) as od:
    print("staged", od.staging.tmp, flush=True)
    t0 = time.time()
    while time.time() - t0 < 20:       # a command whose KeyboardInterrupt lands where it is
        try:                           # swallowed (importlib's module-lock callback, in CI)
            with open(od.path(f"fig_{int(time.time() * 1000)}.png"), "wb") as f:
                f.write(b"x" * 1000)
            time.sleep(0.01)
        except KeyboardInterrupt:
            pass
    od.commit("analyze")
sys.exit(finished(0))
"""


def test_a_command_that_swallowed_the_interrupt_writes_nothing_and_ends_within_2_s(tmp_path):
    """The second CI failure of issue 20's submission: ``mlg analyze`` interrupted 1.1 s in,
    the KeyboardInterrupt landed in importlib's module-lock callback ("Exception ignored in:
    <function _get_module_lock.<locals>.cb>"), and the analysis ran on for 13.8 s.  Every command
    (not only the studies) now records the Ctrl-C, refuses to write after it, and its watchdog
    ends the process, staging removed, without the ignored exception's traceback."""
    out = str(tmp_path / "out")
    previous(out, "summary.json")
    p, took, err = _interrupt_a_swallowing_run(SWALLOWING_COMMAND, out)
    assert p.returncode == 130 and err.strip().splitlines() == ["mlg: interrupted"], err[-2000:]
    assert took < LIMIT, took
    intact(out, "summary.json")


SWALLOWED_THEN_RETURNED = r"""
import os, signal, sys, time
from mlg_pin.interrupts import finished, hand_over
hand_over()
try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(1)
except KeyboardInterrupt:              # swallowed: the command goes on and returns "success"
    pass
print("returned", flush=True)
sys.exit(finished(0))
"""


def test_a_command_that_returns_after_a_swallowed_interrupt_exits_130():
    r = subprocess.run([sys.executable, "-c", SWALLOWED_THEN_RETURNED], capture_output=True, text=True, timeout=60)
    assert r.stdout == "returned\n"
    assert r.returncode == 130 and r.stderr.strip().splitlines() == ["mlg: interrupted"], r.stderr


CTRL_C_IN_THE_TEARDOWN = r"""
import atexit, os, signal, sys, time
from mlg_pin.interrupts import finished, hand_over
hand_over()

def teardown():                        # an exit handler still running (a cluster's, say)
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(10)
atexit.register(teardown)
print("done", flush=True)              # the command's work, written
sys.exit(finished(3))
"""


def test_a_ctrl_c_after_the_command_returned_ends_the_teardown_with_its_exit_code():
    """The work is done and written: a Ctrl-C in the interpreter's teardown ends the process at
    once, quietly, with the command's own exit code (it printed a KeyboardInterrupt traceback
    from the exit handler and waited for it before)."""
    t = time.time()
    r = subprocess.run([sys.executable, "-c", CTRL_C_IN_THE_TEARDOWN], capture_output=True, text=True, timeout=60)
    assert time.time() - t < 8
    assert (r.returncode, r.stdout, r.stderr) == (3, "done\n", "")


def test_inside_the_python_api_an_interrupt_is_a_keyboard_interrupt_and_nothing_more(tmp_path):
    """No watchdog and no os._exit in someone else's process (a notebook calling the API): the
    KeyboardInterrupt goes up, and once the block is left the process writes again."""
    from mlg_pin import files, interrupts
    from mlg_pin.app.interrupt import running_study
    out = str(tmp_path / "out")
    with pytest.raises(KeyboardInterrupt):
        with running_study(files.OutputDir(out, files=("map.json",)), "map") as od:
            files.write_json(od.path("map.json"), {"a": 1})
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
    assert not interrupts.interrupted()
    time.sleep(interrupts.GRACE + 0.3)            # still here: no watchdog was armed
    assert not glob.glob(os.path.join(out, "*.json")) and not glob.glob(os.path.join(out, ".mlg-partial-*"))
    files.write_json(str(tmp_path / "later.json"), {"b": 2})
    assert json.load(open(tmp_path / "later.json")) == {"b": 2}
