"""Tolerance studies on Dask (``mlg tolerance``): the spec, the design, the statistics against
independent numbers (first order, a known Sobol answer), a real 2-worker LocalCluster, a run
killed half-way and resumed, and an external scheduler and worker started here."""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from mlg_pin import Gear
from mlg_pin.app.executor import DaskCluster
from mlg_pin.studies.spec import SpecError, Tolerance, load_spec
from mlg_pin.studies.tolerance import describe, design, run_tolerance, sobol_indices, unit_design

MLG = os.path.join(os.path.dirname(sys.executable), "mlg")
DASK = os.path.join(os.path.dirname(sys.executable), "dask")


@pytest.fixture(scope="module")
def gear():
    return Gear.load()


def write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


SPEC = """
[study]
sampler = "sobol"
outputs = ["critical_unlock_force", "initial_overcentre_angle", "locked_band"]
sobol_samples = 8

[parameters]
k = { normal = "3%" }
l_u = { tolerance = "0.5mm" }
s_l = { uniform = "0.3mm" }
"""


def _stop(*procs):
    """End the external scheduler/worker process groups a test started (SIGTERM, then SIGKILL)."""
    for p in procs:
        if p is not None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        if p is not None:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


# ----------------------------------------------------------------------------- the spec

@pytest.mark.parametrize("body, says", [
    ("[parameters]\nkk = { normal = 1 }", "no parameter 'kk'"),
    ("[parameters]\nk = { normal = '3mm' }", "not N/m"),
    ("[parameters]\nk = { normal = -3 }", "must be > 0"),
    ("[parameters]\nk = { gauss = 3 }", "write one of"),
    ("[parameters]\nF_u = { normal = 3 }", "solved for"),
    ("[study]\nsamplr = 'sobol'\n[parameters]\nk = { normal = 3 }", "unknown key"),
    ("[study]\nsobol_samples = 3\n[parameters]\nk = { normal = 3 }", "sobol_samples"),
    ("[parameters]\nl_u = { uniform = ['1mm', '-1mm'] }", "empty"),
    ("[parameters\n", "not a TOML file"),
    ("[parameters]\ndelta_A_x = { normal = '1%' }", "percentage of a nominal value of 0"),
])


def test_a_spec_mistake_is_one_line_naming_the_entry(gear, tmp_path, body, says):
    with pytest.raises(SpecError) as e:
        load_spec(write(tmp_path, body), gear)
    assert says in str(e.value) and "\n" not in str(e.value) and "spec.toml" in str(e.value)


def test_a_drawing_tolerance_is_three_sigma_and_percentages_are_of_the_nominal(gear, tmp_path):
    spec = load_spec(write(tmp_path, SPEC), gear)
    k, l_u, s_l = spec.tolerances
    assert k.sigma == pytest.approx(0.03 * 6000.0) and k.kind == "normal"
    assert l_u.sigma == pytest.approx(0.0005 / 3) and l_u.nominal == pytest.approx(0.34)
    assert (s_l.low, s_l.high) == pytest.approx((-0.0003, 0.0003)) and s_l.std == pytest.approx(0.0006 / math.sqrt(12))


# ----------------------------------------------------------------------------- the design
def test_the_design_is_seeded_and_in_saltellis_layout(gear, tmp_path):
    spec = load_spec(write(tmp_path, SPEC), gear)
    X1, mc = design(spec, 16, seed=5)
    X2, _ = design(spec, 16, seed=5)
    X3, _ = design(spec, 16, seed=6)
    assert np.array_equal(X1, X2) and not np.array_equal(X1, X3)
    d = 3                                  # 16 Monte Carlo rows, then Saltelli's 8 (d + 2)
    assert X1.shape == (16 + 8 * (d + 2), d) and np.array_equal(mc, np.arange(16))
    blocks = X1[16:].reshape(8, d + 2, d)
    A, B = blocks[:, 0], blocks[:, -1]
    for i in range(d):                   # AB_i: A with column i from B
        expect = A.copy()
        expect[:, i] = B[:, i]
        assert np.array_equal(blocks[:, 1 + i], expect)
    U = unit_design(2, 1024, "lhs", 1, False)     # Latin hypercube: one point per stratum per axis
    assert all(np.array_equal(np.sort(np.floor(U[:, j] * 1024)), np.arange(1024)) for j in range(2))


def test_sobol_indices_of_a_case_with_a_known_answer(tmp_path):
    """Y = X1 + 2 X2 + 0 X3 with independent standard normals: S1 = (0.2, 0.8, 0), ST the same."""
    class S:
        tolerances = [Tolerance(n, "normal", 0.0, sigma=1.0) for n in ("x1", "x2", "x3")]
        names = ["x1", "x2", "x3"]
        sampler, sobol_samples = "sobol", 4096
    X, mc = design(S, 1024, seed=2)
    Y = X[:, 0] + 2 * X[:, 1]
    si = sobol_indices(S, {"y": Y[1024:]}, seed=2)["y"]
    assert si["x1"]["S1"] == pytest.approx(0.2, abs=0.03) and si["x2"]["S1"] == pytest.approx(0.8, abs=0.03)
    assert si["x1"]["ST"] == pytest.approx(0.2, abs=0.03) and si["x2"]["ST"] == pytest.approx(0.8, abs=0.03)
    assert abs(si["x3"]["S1"]) < 0.02 and si["x3"]["ST"] < 0.01
    # the bootstrap confidence intervals are the seed's, seed 0 (the default) included
    for seed in (0, 2):
        a, b = (sobol_indices(S, {"y": Y[1024:]}, seed=seed)["y"] for _ in range(2))
        assert a == b, seed
    # the Monte Carlo rows are a plain sample of the laws
    st = describe(Y[mc])
    assert st["mean_ci"][0] < 0.0 < st["mean_ci"][1] and st["std_ci"][0] < math.sqrt(5) < st["std_ci"][1]


def test_percentile_intervals_are_distribution_free_order_statistics():
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(200):             # a 95 % interval of the median of U(0, 1) covers 0.5 ~95 % of the time
        ci = describe(rng.uniform(size=101))["percentiles"]["P50"]["ci"]
        hits += ci[0] <= 0.5 <= ci[1]
    assert 180 <= hits <= 200


# ----------------------------------------------------------------------------- on a LocalCluster
def test_monte_carlo_on_two_workers_agrees_with_first_order_on_a_small_linear_case(gear, tmp_path):
    """Tight tolerances (the response is linear over them): the MC mean and standard deviation of
    F_uc and theta_ov0 agree with the nominal gear's exact sensitivities; every gear solved."""
    spec = load_spec(write(tmp_path, """
[study]
outputs = ["critical_unlock_force", "initial_overcentre_angle"]
sobol_samples = 0
[parameters]
k = { normal = "0.5%" }
s_l = { normal = "0.1mm" }
"""), gear)
    out, values = run_tolerance(gear, spec, 128, seed=1, state_dir=str(tmp_path / "state"),
                                executor=DaskCluster(None, 2), chunk=32)
    assert out["cluster"]["workers"] == 2 and out["failures"]["count"] == 0
    for k in ("critical_unlock_force", "initial_overcentre_angle"):
        mc, fo = out["statistics"][k], out["first_order"][k]
        assert mc["n"] == 128
        assert fo["mean"] == pytest.approx(mc["mean"], abs=0.1 * fo["std"])   # QMC: the mean is very close
        assert fo["std"] == pytest.approx(mc["std"], rel=0.05)
        assert out["first_order_vs_monte_carlo"][k]["disagree"] == []
    # each gear is its own solve: one sample re-solved here on the API agrees
    from mlg_pin.analysis.unlock import critical_unlock
    row = out["gears"]["values_SI"][7]
    p = gear.parameter_vector(k=row[0], s_l=row[1])
    assert critical_unlock(gear, p).critical_unlock_force == pytest.approx(
        out["gears"]["results_SI"]["critical_unlock_force"][7], rel=1e-8)
    # tolerance.json: the one convention of the JSON outputs (a number's key ends with its unit,
    # angles in degrees): the same numbers, read back against the SI results and the API's solve
    from mlg_pin.report.studies import tolerance_json
    doc = tolerance_json(out)
    assert doc["gears"]["parameter_keys"] == ["k_N_per_m", "s_l_m"] and "units" not in doc
    assert doc["gears"]["values"][7] == row
    assert doc["gears"]["results"]["critical_unlock_force_N"][7] == pytest.approx(
        critical_unlock(gear, p).critical_unlock_force, rel=1e-8)
    theta = np.array(out["gears"]["results_SI"]["initial_overcentre_angle"])[out["gears"]["monte_carlo_rows"]]
    st = doc["statistics"]["initial_overcentre_angle_deg"]
    assert st["n"] == 128 and st["mean"] == pytest.approx(math.degrees(float(np.mean(theta))), rel=1e-12)
    assert st["std"] == pytest.approx(math.degrees(float(np.std(theta, ddof=1))), rel=1e-12)
    fo = doc["first_order"]
    assert fo["initial_overcentre_angle_deg"]["gradient"]["s_l_deg_per_m"] == pytest.approx(
        math.degrees(out["first_order"]["initial_overcentre_angle"]["gradient"]["s_l"]), rel=1e-12)
    assert fo["critical_unlock_force_N"]["gradient"]["k_N_per_N_per_m"] == \
        out["first_order"]["critical_unlock_force"]["gradient"]["k"]
    assert doc["spec"]["tolerances"][0]["sigma_N_per_m"] == pytest.approx(0.005 * 6000.0)


def _cli(args, **kw):
    return subprocess.run([MLG, "tolerance", *args], capture_output=True, text=True, timeout=300, **kw)


def _alive_children(pid):
    out = subprocess.run(["ps", "-ww", "-eo", "pid,ppid,args"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines()[1:] if line.split()[1] == str(pid)]


@pytest.fixture(scope="module")
def reference(shared_once):
    """(args, tolerance.json) of one uninterrupted run on the default LocalCluster: what every
    interrupted, resumed or externally scheduled run of the same study must give.  One run for
    the whole suite, whichever worker gets the tests that read it (they only read it)."""
    def build(d):
        args = ["--spec", write(d, SPEC), "--samples", "64", "--seed", "4", "--chunk", "8", "--quiet"]
        ref = _cli(args + ["--out", str(d / "ref")])
        assert ref.returncode == 0, ref.stderr
        return [args, json.loads((d / "ref" / "tolerance.json").read_text())]
    return tuple(shared_once("tolerance_reference", build))


def _start_until(args, out, chunks: int):
    """`mlg tolerance ARGS --out OUT` started in the background, returned once ``chunks`` chunk
    files are on disk (or it ended, or 120 s passed): (the process, its chunk folder)."""
    proc = subprocess.Popen([MLG, "tolerance", *args, "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    state = out / ".mlg-tolerance"
    t0 = time.time()
    while time.time() - t0 < 120 and proc.poll() is None and len(list(state.glob("chunk_*.npz"))) < chunks:
        time.sleep(0.2)
    return proc, state


# A killed run, Ctrl-C and a killed worker: each ends with the uninterrupted run's numbers.  Two
# tests, so that the two xdist workers share them: the killed run and its resume; Ctrl-C, then a
# resume of that run in which one Dask worker is killed (the resume is a whole run of the study:
# it carries the killed worker's check too, one `mlg tolerance` process fewer).  The runs that are
# killed or interrupted have one Dask worker (--workers 1: one worker process fewer to start; the
# chunks do not depend on the workers, as the reference's two and the external scheduler's one
# show); the run whose worker is killed has two, one to be killed and one to rerun its chunk.
ONE_WORKER = ["--workers", "1"]


def test_a_run_killed_half_way_resumes_with_nothing_lost_or_duplicated(tmp_path, reference):
    args, b = reference
    out = tmp_path / "killed"
    proc, state = _start_until(args + ONE_WORKER, out, chunks=3)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)                 # a killed run: no cleanup of its own
    proc.wait()
    done = len(list(state.glob("chunk_*.npz")))
    total = -(-(64 + 8 * 5) // 8)                     # Monte Carlo rows + Saltelli's 8 (d + 2), in chunks of 8
    assert 3 <= done < total and not (out / "tolerance.json").exists()
    t0 = time.time()                                  # its workers die with it
    while _alive_children(proc.pid) and time.time() - t0 < 15:
        time.sleep(0.1)
    assert _alive_children(proc.pid) == []
    again = _cli(args + ONE_WORKER + ["--out", str(out)])
    assert again.returncode == 0, again.stderr
    a = json.loads((out / "tolerance.json").read_text())
    assert a["chunks"]["reused"] == done and a["chunks"]["total"] == total
    assert a["gears"] == b["gears"]                   # every sample once, the same numbers
    assert a["statistics"] == b["statistics"] and a["answer"] == b["answer"]


def test_ctrl_c_ends_the_run_at_once_and_its_resume_has_a_killed_workers_chunk_rerun_elsewhere(tmp_path, reference):
    """Ctrl-C: exit 130, its workers gone, no tolerance.json.  The next run reuses its chunks; one
    of its two Dask workers killed mid-run, the chunk it held is rerun on the other: the same
    numbers as the uninterrupted run."""
    args, b = reference
    out = tmp_path / "interrupted"
    proc, state = _start_until(args + ONE_WORKER, out, chunks=2)
    os.kill(proc.pid, signal.SIGINT)
    t0 = time.time()
    assert proc.wait(timeout=30) == 130 and time.time() - t0 < 2.0     # issue 19 finding 8: within 2 s
    assert "mlg: interrupted" in proc.stderr.read() and _alive_children(proc.pid) == []
    assert not (out / "tolerance.json").exists()
    done = len(list(state.glob("chunk_*.npz")))
    assert done >= 2
    # the resume, on two workers, until two chunks of its own are on disk: then one worker killed
    again, state = _start_until(args, out, chunks=done + 2)
    workers = [int(line.split()[0]) for line in _alive_children(again.pid) if "spawn_main" in line]
    assert workers and again.poll() is None, (_alive_children(again.pid), again.poll(), list(state.glob("*")))
    os.kill(workers[0], signal.SIGKILL)
    assert again.wait(timeout=240) == 0, again.stderr.read()
    d = json.loads((out / "tolerance.json").read_text())
    assert d["gears"] == b["gears"] and d["chunks"]["reused"] == done


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_external_scheduler_and_worker_give_the_same_study(tmp_path, reference):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    worker = None
    try:
        worker = subprocess.Popen([DASK, "worker", addr, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                   "--host", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)
        args, b = reference
        ext = _cli(args + ["--out", str(tmp_path / "ext"), "--scheduler", addr])
        assert ext.returncode == 0, ext.stderr
        a = json.loads((tmp_path / "ext" / "tolerance.json").read_text())
        assert a["cluster"]["scheduler"] == addr and a["cluster"]["workers"] == 1
        assert a["gears"] == b["gears"]                 # one worker elsewhere, the LocalCluster's numbers
    finally:
        _stop(worker, sched)
    assert sched.poll() is not None and worker.poll() is not None


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    spec = write(tmp_path, SPEC)
    r = _cli(["--spec", spec, "--samples", "8", "--out", str(tmp_path / "o"), "--scheduler",
              f"tcp://127.0.0.1:{_free_port()}", "--quiet"])
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("mlg: error:") and "scheduler" in lines[0]


def test_the_map_is_the_gears_solved_on_the_api_with_failures_kept(gear, tmp_path):
    """`mlg map` on a 5 x 4 grid: a point equals the API's cusp and lock of that gear; a corner where
    the spring does not lock is kept with its reason, not dropped or filled in."""
    out = tmp_path / "m"
    r = subprocess.run([MLG, "map", "--param", "k=2kN/m:8kN/m:5", "--param", "l_u=0.25:0.5:4", "--out", str(out),
                        "--workers", "2", "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "map.json").read_text())
    assert (out / "map.png").stat().st_size > 10_000
    F = np.array(m["critical_unlock_force_N"], dtype=float)
    assert F.shape == (5, 4)
    from mlg_pin.analysis.branches import lock, structural_angle
    from mlg_pin.analysis.unlock import critical_unlock
    i, j = 3, 1                                  # k = 6.5 kN/m, l_u = 1/3 m
    p = gear.parameter_vector(k=m["axes"]["k_N_per_m"][i], l_u=m["axes"]["l_u_m"][j])
    assert critical_unlock(gear, p).critical_unlock_force == pytest.approx(F[i, j], rel=1e-8)
    x, _ = lock(gear, p, structural_angle(gear))
    assert math.degrees(gear.overcentre_angle(x)) == pytest.approx(m["initial_overcentre_angle_deg"][i][j],
                                                                  abs=math.degrees(1e-9))
    # soft and long: no lock there; the map says why, at that point
    assert np.isnan(F[0, 3]) and any("does not lock" in f["reason"] and f["at"]["k_N_per_m"] == 2000.0 for f in m["failures"])
    assert m["lock_ability_of_the_file_deg"] == pytest.approx(-49.5437, abs=math.degrees(1e-5))


# ----------------------------------------------------------------------------- an authenticated cluster
_FOREIGN = """
import sys
from distributed import Client
for address, how in zip(sys.argv[1::2], sys.argv[2::2]):
    kw = {}
    if how == "own-credentials":         # TLS, but with credentials of its own making
        from distributed.security import Security
        kw["security"] = Security.temporary()
    try:
        c = Client(address, timeout="3s", **kw)
        print(address, how, "RAN ON", c.run(lambda: __import__("os").getpid()), flush=True)
    except BaseException as exc:
        print(address, how, "REFUSED", type(exc).__name__, flush=True)
"""


def test_the_embedded_cluster_refuses_a_foreign_local_client(tmp_path):
    """Issue 23 finding 3: another local process connects to the embedded scheduler's port and
    tries to run code on its workers: without this run's credentials (none, a guessed tcp://, or
    TLS credentials of its own) it is refused; the run's own client works.  One foreign process
    tries the three ways in turn (each a client of its own)."""
    with DaskCluster(None, 1) as cl:
        addr = cl.address
        assert addr.startswith("tls://127.0.0.1:")
        assert cl.client.run(os.getpid)                 # the run itself reaches its workers
        tries = ((addr, "none"), (addr.replace("tls://", "tcp://"), "none"), (addr, "own-credentials"))
        r = subprocess.run([sys.executable, "-c", _FOREIGN, *(x for t in tries for x in t)], capture_output=True,
                           text=True, timeout=120)
        lines = r.stdout.splitlines()
        assert len(lines) == len(tries), (r.stdout, r.stderr[-500:])
        for (address, how), line in zip(tries, lines):
            assert line.startswith(f"{address} {how} ") and "RAN ON" not in line and "REFUSED" in line, \
                (address, how, line, r.stderr[-500:])


@pytest.fixture(scope="module")
def tls_files(tmp_path_factory):
    """A CA, certificate and key for a TLS scheduler and its clients (the test's own)."""
    from distributed.security import Security
    sec = Security.temporary()
    d = tmp_path_factory.mktemp("tls")
    files = {}
    for name, pem in (("ca", sec.tls_ca_file), ("cert", sec.tls_scheduler_cert), ("key", sec.tls_scheduler_key)):
        (d / f"{name}.pem").write_text(pem)
        files[name] = str(d / f"{name}.pem")
    return files


def test_a_tls_scheduler_given_its_files_gives_the_same_study(tmp_path, reference, tls_files):
    """`--scheduler tls://...` with --tls-ca-file/--tls-cert/--tls-key on a real TLS scheduler and
    worker started here: the LocalCluster's numbers; without the files, one line before any work."""
    port = _free_port()
    addr = f"tls://127.0.0.1:{port}"
    tls = ["--tls-ca-file", tls_files["ca"], "--tls-cert", tls_files["cert"], "--tls-key", tls_files["key"]]
    sched = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                              "--protocol", "tls", *tls], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    worker = None
    try:
        worker = subprocess.Popen([DASK, "worker", addr, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                   "--host", "127.0.0.1", *tls], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)
        args, b = reference
        bare = _cli(args + ["--out", str(tmp_path / "bare"), "--scheduler", addr])
        lines = [ln for ln in bare.stderr.splitlines() if ln.strip()]
        assert bare.returncode == 2 and len(lines) == 1 and "--tls-ca-file" in lines[0], bare.stderr
        t0 = time.time()
        while time.time() - t0 < 60:                    # the worker has joined when the study can run
            ext = _cli(args + ["--out", str(tmp_path / "ext"), "--scheduler", addr, *tls])
            if ext.returncode == 0 or "no worker" not in ext.stderr:
                break
        assert ext.returncode == 0, ext.stderr
        a = json.loads((tmp_path / "ext" / "tolerance.json").read_text())
        assert a["cluster"]["scheduler"] == addr and a["cluster"]["workers"] == 1
        assert a["gears"] == b["gears"]
    finally:
        _stop(worker, sched)


def test_a_server_that_is_not_a_dask_scheduler_is_one_line_within_10_s(tmp_path):
    """Issue 23 finding 5: a web server on the port (it never answers Dask's handshake) hung the
    run for minutes."""
    import http.server
    import threading
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    try:
        t0 = time.time()
        r = subprocess.run([MLG, "tolerance", "--spec", write(tmp_path, SPEC), "--samples", "8", "--quiet",
                            "--out", str(tmp_path / "o"), "--scheduler", f"tcp://127.0.0.1:{srv.server_port}"],
                           capture_output=True, text=True, timeout=60)
        took = time.time() - t0
    finally:
        srv.shutdown()
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("mlg: error:"), r.stderr
    assert "scheduler" in lines[0] and took < 10, (took, lines)
    assert not (tmp_path / "o" / "tolerance.json").exists()
