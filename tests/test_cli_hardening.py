"""``mlg`` hardening: the live viewer's server listens on 127.0.0.1 only; bad angles, counts and
rates are refused at parse time; a numerical blow-up is one line that names its cause (one no check
foresaw is a bug, shown with its traceback); ``mlg
trace`` labels every number with its unit, has a settable strut-angle limit, refuses a parameter
the equilibrium does not depend on, and chooses finite bounds from the model."""
import json
import math
import os
import re
import subprocess
import sys
import urllib.request

import numpy as np
import pytest

from continuation import Branch
from mlg_pin import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MLG = [sys.executable, "-m", "mlg_pin.cli"]


def run_main(argv, capsys):
    """``mlg argv`` in this process: (exit code, stdout, stderr).  argparse errors exit."""
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def one_error_line(rc, err):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("mlg: error: "), err
    return lines[0]


# ----------------------------------------------------------------------------- 1. the viewer's ports
def _listening(pid):
    """(address, port) of every listening TCP socket of process ``pid``, read from /proc: the
    socket inodes among its open files, matched in /proc/net/tcp and tcp6 (state 0A = LISTEN)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            m = re.match(r"socket:\[(\d+)\]", os.readlink(f"/proc/{pid}/fd/{fd}"))
        except OSError:
            continue
        if m:
            inodes.add(m.group(1))
    out = []
    for table, v6 in (("tcp", False), ("tcp6", True)):
        with open(f"/proc/net/{table}") as f:
            next(f)
            for row in f:
                cols = row.split()
                local, state, inode = cols[1], cols[3], cols[9]
                if state != "0A" or inode not in inodes:
                    continue
                hexaddr, hexport = local.split(":")
                raw = bytes.fromhex(hexaddr)
                if v6:    # four little-endian 32-bit words
                    raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                    import ipaddress
                    addr = str(ipaddress.IPv6Address(raw))
                else:
                    addr = ".".join(str(b) for b in raw[::-1])
                out.append((addr, int(hexport, 16)))
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_live_viewer_listens_on_127_0_0_1_only(gear):
    from mlg_pin.viewer import LiveViewer
    with LiveViewer(gear, quiet=True) as lv:
        socks = _listening(lv.pid)
        port = int(re.match(r"http://127\.0\.0\.1:(\d+)/", lv.url).group(1))
        assert port in {pt for _, pt in socks}, socks          # the web port is this process's
        assert len(socks) >= 2, socks                          # web server and ZeroMQ
        assert all(addr == "127.0.0.1" for addr, _ in socks), socks   # no 0.0.0.0, no ::
        with urllib.request.urlopen(lv.url, timeout=10) as r:   # and it still serves the viewer
            assert r.status == 200 and b"<html" in r.read().lower()
    with pytest.raises(ProcessLookupError):
        os.kill(lv.pid, 0)


# ----------------------------------------------------------------------------- 2. parse-time refusals
@pytest.mark.parametrize("argv,option", [
    (["trace", "--param", "M_act", "--theta-ov", "inf"], "--theta-ov"),
    (["trace", "--param", "M_act", "--theta-ov", "nan"], "--theta-ov"),
    (["trace", "--param", "M_act", "--theta-ov", "1e5"], "--theta-ov"),      # would wrap to 153 deg
    (["trace", "--param", "M_act", "--max-steps", "0"], "--max-steps"),
    (["trace", "--param", "M_act", "--max-steps", "-3"], "--max-steps"),
    (["trace", "--param", "M_act", "--theta1-max", "nan"], "--theta1-max"),
    (["view", "--no-block", "--sweep-to", "inf"], "--sweep-to"),
    (["view", "--no-block", "--theta-ov", "nan"], "--theta-ov"),
    (["view", "--no-block", "--frames", "0"], "--frames"),
    (["view", "--no-block", "--frames", "-2"], "--frames"),
    (["view", "--no-block", "--fps", "0"], "--fps"),
    (["view", "--no-block", "--fps", "-5"], "--fps"),
    (["view", "--no-block", "--fps", "inf"], "--fps"),
])
def test_bad_angles_counts_and_rates_are_refused_when_parsed(argv, option, capsys, monkeypatch):
    # parse time = before anything is loaded: loading the gear would be a failure here
    import mlg_pin.model
    monkeypatch.setattr(mlg_pin.model.Gear, "load", classmethod(lambda *a, **k: pytest.fail("loaded")))
    line = one_error_line(*run_main(argv, capsys)[::2])
    assert f"argument {option}" in line


@pytest.mark.parametrize("argv,needle", [
    (["info", "--set", "k=nan"], "k=nan"),
    (["info", "--set", "k=1e400"], "floating-point range"),
    (["trace", "--param", "M_act", "--set", "k=inf"], "k=inf"),
])
def test_non_finite_parameter_values_are_one_line(argv, needle, capsys):
    line = one_error_line(*run_main(argv, capsys)[::2])
    assert needle in line


@pytest.mark.parametrize("setting,name", [("F_u=1e30", "F_u = 1e+30 N"), ("k=1e300", "k = 1e+300 N/m")])
def test_a_numerical_blow_up_is_one_line_naming_the_input(setting, name, gear):
    # a subprocess: numpy's RuntimeWarnings would be extra stderr lines
    r = subprocess.run(MLG + ["trace", "--param", "M_act", "--set", setting], capture_output=True,
                       text=True, timeout=120, cwd=ROOT)
    line = one_error_line(r.returncode, r.stderr)
    assert "double precision" in line and name in line, line
    assert "linearly" not in line
    # the cause is the size: the same gear at a sane value of that input traces
    ok = subprocess.run(MLG + ["trace", "--param", "M_act", "--set", setting.split("=")[0] + "=3500",
                               "--max-steps", "3"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert ok.returncode == 0 and ok.stderr == "", ok.stderr


def test_an_unforeseen_arithmetic_error_is_a_bug_shown_with_its_traceback(capsys):
    # no check foresaw it, so it is not a user's mistake: the traceback and exit code 1, never a
    # one-line "error" that would hide the bug (tests/test_error_model.py: the error model)
    def cmd_boom(args):
        """Overflow."""
        return int(math.inf)

    try:
        cli.register("boom", cmd_boom)
        rc, _, err = run_main(["boom"], capsys)
        assert rc == 1, err
        assert "Traceback" in err and "OverflowError" in err
        assert "mlg: error:" not in err
    finally:
        cli.COMMANDS.pop("boom", None)


# ----------------------------------------------------------------------------- 3. units and theta1
_VALUE = re.compile(r"\b(\w+) = (-?[\d.]+(?:e[+-]?\d+)?)(?: (deg|N\*m|N/m|N|m)\b)?")


def test_trace_prints_every_number_with_its_unit_and_the_file_records_si(tmp_path, capsys):
    stem = str(tmp_path / "b")
    rc, out, err = run_main(["trace", "--param", "M_act", "--set", "F_u=3.5kN", "--min=-20kN*m",
                             "--max", "30kN*m", "--out", stem], capsys)
    assert rc == 0, err
    found = _VALUE.findall(out)
    assert found and all(unit for _, _, unit in found), [f for f in found if not f[2]]
    br = Branch.load(stem)
    lps = br.points("LP")
    assert len(lps) == 2
    # the printed folds are the file's, in N*m and degrees
    printed = [ln for ln in out.splitlines() if " LP at " in ln]
    assert len(printed) == 2
    for ln, sp in zip(printed, lps):
        vals = {k: (float(v), u) for k, v, u in _VALUE.findall(ln)}
        assert vals["M_act"][1] == "N*m" and vals["M_act"][0] == pytest.approx(sp.p["M_act"], rel=1e-5)
        for obs in ("theta_ov", "theta1"):
            assert vals[obs][1] == "deg"
            assert vals[obs][0] == pytest.approx(math.degrees(sp.observables[obs]), rel=1e-5, abs=1e-5)
    if hasattr(br, "units"):                       # the branch file carries SI units
        meta = json.load(open(stem + ".json"))
        assert meta["units"]["M_act"] == "N*m" and meta["units"]["theta1"] == "rad"
        assert meta["units"]["F_u"] == "N" and meta["units"]["k"] == "N/m"


def test_the_strut_angle_limit_is_documented_and_settable(tmp_path, capsys):
    rc, out, _ = run_main(["trace", "--help"], capsys)
    assert rc == 0 and "--theta1-max" in out and "80" in out
    stem = str(tmp_path / "b")
    rc, out, err = run_main(["trace", "--param", "M_act", "--set", "F_u=3.5kN", "--min=-20kN*m",
                             "--max", "30kN*m", "--theta1-max", "30", "--out", stem], capsys)
    assert rc == 0, err
    theta1 = np.degrees(Branch.load(stem).observables["theta1"])
    assert theta1.max() == pytest.approx(30.0, abs=1e-6)           # stopped at 30 deg, not 80
    assert "theta1 = 30 deg (--theta1-max)" in out


# ----------------------------------------------------------------------------- 4. a parameter that does not enter
def test_a_parameter_the_equilibrium_does_not_depend_on_is_refused(gear, capsys):
    import time
    # the equations: at the start state dF/dstop_angle is identically zero, dF/dM_act is not
    x0, p0 = gear.static_state(math.radians(40.0), gear.parameter_vector())
    _, _, Jp = gear.residual_and_jacobian(x0, p0)
    assert not np.any(Jp[:, gear.param_index("stop_angle")])
    assert np.any(Jp[:, gear.param_index("M_act")])
    t0 = time.monotonic()
    line = one_error_line(*run_main(["trace", "--param", "stop_angle"], capsys)[::2])
    assert "'stop_angle' does not enter the equilibrium" in line
    assert time.monotonic() - t0 < 5.0                               # refused, not traced
    # an attachment of the unlock actuator enters only when it pushes
    line = one_error_line(*run_main(["trace", "--param", "u_u"], capsys)[::2])
    assert "'u_u' does not enter" in line
    rc, out, err = run_main(["trace", "--param", "u_u", "--set", "F_u=3.5kN", "--max-steps", "3"], capsys)
    assert rc == 0, err


# ----------------------------------------------------------------------------- 5. default bounds
def test_without_bounds_the_trace_stays_within_bounds_chosen_from_the_model(tmp_path, gear, capsys):
    stem = str(tmp_path / "f")
    rc, out, err = run_main(["trace", "--param", "F_u", "--out", stem], capsys)
    assert rc == 0, err
    _, p0 = gear.static_state(math.radians(40.0), gear.parameter_vector(), free="F_u")
    start = p0[gear.param_index("F_u")]
    half = 10 * max(abs(start), abs(gear.description.parameters["F_u"].value))   # the stated rule
    f = Branch.load(stem).param_values("F_u")
    assert np.all(np.isfinite(f))
    assert f.min() >= start - half - 1e-6 and f.max() <= start + half + 1e-6
    assert f.max() == pytest.approx(start + half) and f.min() == pytest.approx(start - half)
    assert f"F_u in [{start - half:.6g} N, {start + half:.6g} N] (default" in out   # printed, with units
    # a declared minimum bounds it too: k >= 0 in the file, and at 40 deg the gear balances only
    # with a negative stiffness, so the default trace is refused instead of starting there
    _, pk = gear.static_state(math.radians(40.0), gear.parameter_vector(), free="k")
    assert pk[gear.param_index("k")] < 0
    line = one_error_line(*run_main(["trace", "--param", "k"], capsys)[::2])
    assert "k = " in line and "N/m" in line and "declared minimum" in line
