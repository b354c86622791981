import contextlib
import fcntl
import json
import os
import signal
import subprocess
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

# The Ctrl-C tests (test_interrupt, test_outputs) send SIGINT as a terminal sends it to a
# foreground command.  A suite started from a background shell (`make test &`, a CI runner
# without job control) inherits SIGINT ignored, as POSIX asks for asynchronous commands; its
# children would inherit that too and rightly keep it (mlg_pin.interrupts leaves an ignored
# SIGINT alone, as a nohup-ed run should), and every such test would wait 30 s for nothing.
# The suite and its children get a foreground command's SIGINT instead (xdist workers import
# this file too).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# How the xdist workers share the suite (`make test`: -n 2 --dist loadgroup).  Every test is
# scheduled on its own, to whichever worker is free, except the files named here, whose
# module-scoped fixtures are a large part of their cost (benchmarks/suite.py, setup time per
# file): each runs on one worker so that its fixtures are built once: the soft gear's analysis
# (test_analyze_checked), the optimizations (test_optimization, test_optimize_region), the wheel
# built and installed (test_install), the figures and sweeps drawn (test_figures_readable,
# test_scan, test_paper_comparison), the pages and Chromium (test_viewer*).
KEEP_TOGETHER = ("test_analyze_checked.py", "test_optimization.py", "test_optimize_region.py", "test_install.py",
                 "test_figures_readable.py", "test_scan.py", "test_paper_comparison.py", "test_viewer.py",
                 "test_viewer_browser.py", "test_viewer_hover.py")

# Files whose tests start real `mlg` processes, Dask clusters and browsers: the longest tests of
# the suite.  They are handed out first (after the groups above: xdist's loadgroup hands out the
# groups first, the largest first, then the single tests in this order), so that at the end the
# workers are left with short tests and finish together instead of one worker running a 30 s
# test while the others idle.
START_FIRST = ("test_tolerance.py", "test_interrupt.py", "test_outputs.py", "test_cli_analysis.py",
               "test_studies_checks.py", "test_cli_basic.py", "test_valid_designs.py", "test_paper_speed.py",
               "test_exact_speed.py")


@pytest.hookimpl(tryfirst=True)      # before xdist's own hook reads the groups off the marks
def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(START_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))     # stable: file order kept otherwise
    for item in items:
        if item.path.name in KEEP_TOGETHER:
            item.add_marker(pytest.mark.xdist_group(item.path.name))


@pytest.fixture(scope="session")
def gear():
    from mlg_pin import Gear
    return Gear.load()


@pytest.fixture(scope="session")
def shared_once(tmp_path_factory, worker_id):
    """``shared_once(name, build)``: the JSON-able value ``build(folder)`` returns, computed once
    per test run however many workers ask for it (the first one computes it under a file lock
    while the others wait, then all read it back), with ``folder`` a directory the value may
    refer to, shared by the workers.  Without xdist it is simply ``build`` in a session folder.
    For expensive fixtures whose value only gets READ by the tests (an uninterrupted reference
    run of a study, say), so that spreading their tests over both workers does not pay twice."""
    if worker_id == "master":
        root = tmp_path_factory.mktemp("shared")
    else:                                # the workers' base temp folders share a parent of this run's own
        root = tmp_path_factory.getbasetemp().parent / "shared"
        root.mkdir(exist_ok=True)

    def get(name, build):
        folder, value = root / name, root / f"{name}.json"
        with open(root / f"{name}.lock", "w") as lock, _locked(lock):
            if not value.exists():
                folder.mkdir(exist_ok=True)
                result = build(folder)
                value.write_text(json.dumps(result))
            return json.loads(value.read_text())
    return get


@pytest.fixture(scope="session")
def analyze_over_an_old_run(shared_once):
    """(returncode, stdout, stderr, out folder) of one real ``mlg analyze --no-paper-model
    --no-viewer --quiet`` (the exact model alone) into a folder that a killed run, an older
    mlg-pin and ``mlg optimize`` left files in.  One run for the suite, read by the test of what
    analyze clears and keeps there (test_outputs) and by the test of what it writes
    (test_cli_analysis): the same command, so that it is not paid twice (10-12 s of CPU)."""
    def build(d):
        out = d / "out"
        (out / "branches").mkdir(parents=True)
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        killed = out / ".mlg-partial-killed"                 # a killed run's (its pid is dead)
        (killed / "branches").mkdir(parents=True)
        (killed / ".mlg-owner").write_text(json.dumps({"pid": dead.pid, "start": None}))
        (killed / "branches" / "x.npz").write_bytes(b"x" * 1000)
        older = out / ".mlg-partial-older"                   # an older mlg-pin's (no owner record)
        older.mkdir()
        (older / "cases.png").write_bytes(b"x" * 1000)
        # a previous run of an older mlg-pin (no record of its files but its summary.json)
        for rel in ("branches/gone.json", "branches/gone.npz", "old_figure.png"):
            (out / rel).write_text("old")
        (out / "summary.json").write_text(json.dumps({"branches": ["branches/gone"],
                                                      "figures": {"x": "old_figure.png"}}))
        (out / "optimization.json").write_text("{}")         # optimize's: not analyze's to delete
        r = subprocess.run([sys.executable, "-m", "mlg_pin.cli", "analyze", "--out", str(out), "--no-paper-model",
                            "--no-viewer", "--quiet"], capture_output=True, text=True, timeout=300)
        return [r.returncode, r.stdout, r.stderr, str(out)]
    return tuple(shared_once("analyze_over_an_old_run", build))


@contextlib.contextmanager
def _locked(f):
    fcntl.flock(f, fcntl.LOCK_EX)
    try:
        yield
    finally:
        fcntl.flock(f, fcntl.LOCK_UN)
