"""The test suite as `make test` runs it: wall time, where the time goes per file, the two workers.

    .venv/bin/python benchmarks/suite.py                                   # this checkout, doc refreshed
    PYTHONPATH=/work/before .venv/bin/python benchmarks/suite.py \\
        --label before --save /tmp/suite_before.json --no-doc             # another checkout's suite
    .venv/bin/python benchmarks/suite.py --baseline /tmp/suite_before.json   # the table with ratios

Runs ``python -m pytest -q -n N --dist MODE -p no:cacheprovider`` in the checkout that
``mlg_pin`` is imported from (PYTHONPATH picks it), with N and MODE read from that checkout's
Makefile (``-n``, 2 if it names none; ``--dist``, ``loadfile`` if it names none), exactly the command of ``make test`` minus installing
the dependencies.  This file is also loaded into every pytest worker as a plugin (``-p suite``):
per test phase (setup, call, teardown) it records the wall time, the worker's CPU time and the CPU
time of the child processes it reaped (the ``mlg`` subprocesses and Dask workers of the CLI and
interrupt tests), so the per-file figures count fixture setup and are CPU seconds, which a shared
machine inflates far less than wall seconds.

Reports the wall time of the whole run, each worker's busy time (the sum of its tests' wall) and
span (its first to last test), the files by CPU and wall, and the slowest tests.  Writes the
"suite" key of benchmarks/results.json and the "suite" section of docs/benchmarks.md.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections import defaultdict

HERE = os.path.dirname(os.path.abspath(__file__))
TIMING_DIR_ENV = "MLG_SUITE_TIMING_DIR"


# ---- the plugin half: runs inside each pytest worker ------------------------------------------

def _clock() -> tuple[float, float, float]:
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter(), time.process_time(), children.ru_utime + children.ru_stime


class _Recorder:
    def __init__(self, directory: str):
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        self.path = os.path.join(directory, f"{worker}.jsonl")
        self.worker = worker

    def write(self, record: dict) -> None:
        record["worker"] = self.worker
        with open(self.path, "a") as f:
            f.write(json.dumps(record) + "\n")


_RECORDER = None          # this worker's, once pytest_configure has run


def pytest_configure(config):
    global _RECORDER
    directory = os.environ.get(TIMING_DIR_ENV)
    if directory and os.environ.get("PYTEST_XDIST_WORKER"):   # the workers record; the controller only collects
        _RECORDER = _Recorder(directory)


def pytest_sessionstart(session):
    rec = _RECORDER
    if rec:
        rec.write({"event": "start", "t": time.time()})


def pytest_sessionfinish(session):
    rec = _RECORDER
    if rec:
        rec.write({"event": "finish", "t": time.time()})


def pytest_runtest_logreport(report):
    rec = _RECORDER
    if rec and report.outcome != "passed":
        rec.write({"event": "outcome", "nodeid": report.nodeid, "phase": report.when, "outcome": report.outcome})


def _phase(item, name):
    rec = _RECORDER
    if rec is None:
        yield
        return
    wall0, cpu0, child0 = _clock()
    yield
    wall1, cpu1, child1 = _clock()
    rec.write({"event": "phase", "nodeid": item.nodeid, "phase": name, "t": time.time(),
               "wall": wall1 - wall0, "cpu": cpu1 - cpu0, "children_cpu": child1 - child0})


try:
    import pytest
except ImportError:          # imported by the script half without pytest installed: no hooks needed
    pytest = None

if pytest is not None:
    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_setup(item):
        yield from _phase(item, "setup")

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_call(item):
        yield from _phase(item, "call")

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_teardown(item):
        yield from _phase(item, "teardown")


# ---- the script half ----------------------------------------------------------------------------

def checkout_root() -> str:
    import mlg_pin
    return os.path.dirname(os.path.dirname(os.path.abspath(mlg_pin.__file__)))


def _makefile(root: str) -> str:
    try:
        return open(os.path.join(root, "Makefile")).read()
    except OSError:
        return ""


def dist_mode(root: str) -> str:
    """The --dist mode of the checkout's `make test` (feature detection: BASE uses loadfile)."""
    m = re.search(r"--dist[ =](\w+)", _makefile(root))
    return m.group(1) if m else "loadfile"


def worker_count(root: str) -> str:
    """The -n of the checkout's `make test` (feature detection: BASE runs 2)."""
    m = re.search(r"\s-n[ =]?(\w+)", _makefile(root))
    return m.group(1) if m else "2"


def run_suite(root: str, workers: str, dist: str, extra: list[str]) -> dict:
    with tempfile.TemporaryDirectory(prefix="mlg-suite-") as directory:
        env = dict(os.environ)
        env[TIMING_DIR_ENV] = directory
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, HERE, env.get("PYTHONPATH")) if p)
        cmd = [sys.executable, "-m", "pytest", "-q", "-n", workers, "--dist", dist,
               "-p", "no:cacheprovider", "-p", "suite", *extra]
        print("$ " + " ".join(cmd), f"(in {root})", flush=True)
        wall0, load0 = time.perf_counter(), os.getloadavg()[1]
        proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)
        wall, load1 = time.perf_counter() - wall0, os.getloadavg()[1]
        records = []
        for name in sorted(os.listdir(directory)):
            with open(os.path.join(directory, name)) as f:
                records.extend(json.loads(line) for line in f if line.strip())
    tail = [line for line in proc.stdout.strip().splitlines() if line.strip()][-1:] or [""]
    return dict(wall_s=wall, returncode=proc.returncode, summary=tail[0], records=records, load=[load0, load1],
                stdout_tail=proc.stdout.strip().splitlines()[-40:], stderr_tail=proc.stderr.strip().splitlines()[-20:])


def summarize(run: dict) -> dict:
    files = defaultdict(lambda: dict(wall_s=0.0, cpu_s=0.0, setup_s=0.0, tests=set(), worker=set()))
    tests = defaultdict(lambda: dict(wall_s=0.0, cpu_s=0.0))
    workers = defaultdict(lambda: dict(busy_s=0.0, start=None, finish=None, first=None, last=None))
    not_passed = []
    for r in run["records"]:
        w = workers[r["worker"]]
        if r["event"] == "outcome":
            not_passed.append(f"{r['nodeid']} ({r['phase']}: {r['outcome']})")
        elif r["event"] == "start":
            w["start"] = r["t"]
        elif r["event"] == "finish":
            w["finish"] = r["t"]
        else:
            cpu = r["cpu"] + r["children_cpu"]
            f = files[r["nodeid"].split("::", 1)[0]]
            f["wall_s"] += r["wall"]
            f["cpu_s"] += cpu
            f["setup_s"] += r["wall"] if r["phase"] == "setup" else 0.0
            f["tests"].add(r["nodeid"])
            f["worker"].add(r["worker"])
            tests[r["nodeid"]]["wall_s"] += r["wall"]
            tests[r["nodeid"]]["cpu_s"] += cpu
            w["busy_s"] += r["wall"]
            begin = r["t"] - r["wall"]
            w["first"] = begin if w["first"] is None else min(w["first"], begin)
            w["last"] = r["t"] if w["last"] is None else max(w["last"], r["t"])
    by_file = {name: dict(wall_s=round(f["wall_s"], 2), cpu_s=round(f["cpu_s"], 2), setup_s=round(f["setup_s"], 2),
                          tests=len(f["tests"]), workers=sorted(f["worker"])) for name, f in files.items()}
    by_worker = {name: dict(busy_s=round(w["busy_s"], 1),
                            span_s=round((w["last"] or 0) - (w["first"] or 0), 1))
                 for name, w in sorted(workers.items())}
    slow = sorted(tests.items(), key=lambda kv: -kv[1]["wall_s"])[:15]
    m = re.findall(r"(\d+) (passed|failed|skipped|error|errors|xfailed|xpassed)", run["summary"])
    counts = {kind: int(n) for n, kind in m}
    return dict(wall_s=round(run["wall_s"], 1), returncode=run["returncode"], counts=counts, load=run["load"],
                tests=len(tests), cpu_s=round(sum(f["cpu_s"] for f in files.values()), 1),
                workers=by_worker, files=by_file, not_passed=not_passed,
                slowest_tests=[dict(nodeid=k, wall_s=round(v["wall_s"], 2), cpu_s=round(v["cpu_s"], 2)) for k, v in slow])


def table(now: dict, before: dict | None, top: int = 15) -> str:
    def cell(d, key):
        return "-" if d is None else f"{d[key]}"
    lines = ["| | " + (f"{before['label']} | " if before else "") + f"{now['label']} |",
             "|---|" + ("---|" if before else "") + "---|"]
    rows = [("suite wall (s)", "wall_s"), ("tests run", "tests"), ("CPU, tests + their subprocesses (s)", "cpu_s")]
    for label, key in rows:
        lines.append(f"| {label} | " + (f"{cell(before, key)} | " if before else "") + f"{now[key]} |")
    for w in sorted(set(now["workers"]) | set(before["workers"] if before else ())):
        def busy(d):
            x = (d or {}).get("workers", {}).get(w)
            return "-" if x is None else f"{x['busy_s']} busy / {x['span_s']} span"
        lines.append(f"| worker {w} (s) | " + (f"{busy(before)} | " if before else "") + f"{busy(now)} |")
    lines += ["", f"The {top} files with the most CPU ({now['label']}; wall includes fixture setup, "
              "CPU includes the processes the tests start):", "",
              "| file | tests | CPU (s) | wall (s) | of which setup (s) | worker |" + (f" {before['label']} CPU (s) |" if before else ""),
              "|---|---|---|---|---|---|" + ("---|" if before else "")]
    for name, f in sorted(now["files"].items(), key=lambda kv: -kv[1]["cpu_s"])[:top]:
        b = (before or {}).get("files", {}).get(name)
        lines.append(f"| {name} | {f['tests']} | {f['cpu_s']} | {f['wall_s']} | {f['setup_s']} | {','.join(f['workers'])} |"
                     + (f" {b['cpu_s'] if b else '-'} |" if before else ""))
    lines += ["", f"The slowest tests ({now['label']}, wall s / CPU s):", ""]
    lines += [f"- `{t['nodeid']}`: {t['wall_s']} / {t['cpu_s']}" for t in now["slowest_tests"][:10]]
    return "\n".join(lines)


def where_the_time_goes(d: dict) -> str:
    """The run in three sentences: the balance of the workers, the biggest files, the longest test."""
    busy = [w["busy_s"] for w in d["workers"].values()] or [0.0]
    files = sorted(d["files"].items(), key=lambda kv: -kv[1]["cpu_s"])
    top = ", ".join(f"`{name.rsplit('/', 1)[-1]}` {f['cpu_s']:.0f} s" for name, f in files[:4])
    share = sum(f["cpu_s"] for _, f in files[:4]) / max(d["cpu_s"], 1e-9)
    slow = d["slowest_tests"][0] if d["slowest_tests"] else None
    return (f"{d['label']}: the workers were busy {' and '.join(f'{b:.0f}' for b in busy)} s of a {d['wall_s']:.0f} s run "
            f"(the rest: starting the workers and collecting, then the one left running alone); "
            f"{d['cpu_s']:.0f} CPU s in all, {share:.0%} of it in {top}"
            + (f"; the longest test, `{slow['nodeid']}`, {slow['wall_s']:.0f} s." if slow else "."))


HOW = """How the suite is spread over the workers (tests/conftest.py, `--dist loadgroup`): each test
goes to whichever worker is free, the files that start real `mlg` processes, Dask clusters and
browsers first (their tests are the longest: handed out last, one of them would run alone at the
end), and the files whose module fixtures are most of their cost (an optimization, an installed
wheel, Chromium) each stay on one worker so that the fixture is built once.  Expensive results that
tests only read (the uninterrupted reference run of the kill/resume tolerance tests, the bundled
trace of test_cli_analysis, one `mlg analyze --no-paper-model` read by test_outputs and
test_cli_analysis) are computed once per run for all workers (`shared_once`).  `make test` keeps
two workers: a third (-n 3, the "after" run below) filled no idle time worth having: on the four
process-heavy files (test_tolerance, test_interrupt, test_outputs, test_cli_analysis) measured
one after the other at load average 2-4, -n 3 took 133 s, -n 2 123 s (BASE, -n 2: 166 s); the
viewer tests' waits are mostly Chromium's own CPU (software WebGL: a page load 5-6 s, a
screenshot 2-4 s), not idle cores.
Under `--dist loadfile` (BASE) the longest file bounded a worker: test_tolerance.py
alone (one 100 s kill/resume test among them) ran on one worker while the other finished its
files and idled."""


def main(argv=None):
    sys.path.insert(0, HERE)
    from _report import ROOT, machine_info, machine_line, update_doc_section, update_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", default="now")
    ap.add_argument("--save", help="write the figures to this JSON")
    ap.add_argument("--baseline", help="a JSON saved with --save from the checkout before the change")
    ap.add_argument("--dist", help="override the --dist mode read from the checkout's Makefile")
    ap.add_argument("-n", dest="workers", help="override the worker count (-n) read from the checkout's Makefile")
    ap.add_argument("--no-doc", action="store_true", help="do not refresh docs/benchmarks.md")
    ap.add_argument("pytest_args", nargs="*", help="extra pytest arguments (e.g. a subset of files)")
    ap.add_argument("--from-saved", help="no run: the table of a JSON saved with --save (e.g. with --baseline)")
    a = ap.parse_args(argv)

    if a.from_saved:
        with open(a.from_saved) as f:
            now = json.load(f)
        returncode = now["returncode"]
    else:
        root = checkout_root()
        dist, workers = a.dist or dist_mode(root), a.workers or worker_count(root)
        run = run_suite(root, workers, dist, a.pytest_args)
        now = summarize(run)
        now.update(label=a.label, dist=dist, workers_n=workers, checkout=root, machine=machine_info())
        returncode = run["returncode"]
        print(run["summary"])
        if returncode != 0:
            print("\n".join(run["stdout_tail"] + run["stderr_tail"]), file=sys.stderr)
    before = None
    if a.baseline:
        with open(a.baseline) as f:
            before = json.load(f)
    text = ("## The test suite (`benchmarks/suite.py`)\n\n" + HOW + "\n\n"
            f"`pytest -q -n {now.get('workers_n', 2)} --dist {now['dist']}` ("
            + ("the command of `make test`" if str(now.get('workers_n', 2)) == worker_count(ROOT)
               else f"`make test` runs -n {worker_count(ROOT)}") + f"), {now['tests']} tests "
            f"({', '.join(f'{n} {k}' for k, n in now['counts'].items())}); "
            f"{machine_line(now['machine'])}"
            + "".join(f" {d['label']}: 5-minute load average {d['load'][0]:.1f} at the start, {d['load'][1]:.1f} at the end"
                      f"{' (a shared machine: wall times inflated, CPU less so)' if d['load'][1] > 2.5 else ''}."
                      for d in (before, now) if d and d.get("load"))
            + (f" Before: the checkout at `{before['label']}` (`-n {before.get('workers_n', 2)} --dist {before['dist']}`), measured "
               f"{before['machine']['date']}." if before else "") + "\n\n"
            + "".join(f"- {where_the_time_goes(d)}\n" for d in (before, now) if d)
            + "".join(f"- not passed ({d['label']}): " + "; ".join(f"`{t}`" for t in d["not_passed"]) + "\n"
                      for d in (before, now) if d and d.get("not_passed"))
            + "\n" + table(now, before))
    print(text)
    if a.save:
        with open(a.save, "w") as f:
            json.dump(now, f, indent=2, sort_keys=True)
    if not a.no_doc:
        update_json(os.path.join(ROOT, "benchmarks", "results.json"), "suite", dict(now=now, before=before))
        update_doc_section("suite", text)
    return 0 if returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
