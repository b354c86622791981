"""The ``mlg`` command: help, ``mlg info`` on the bundled gear and on an edited copy, --set
parsing, one-line errors with non-zero exit codes, and ``mlg view --no-block``."""
import math
import os
import re
import selectors
import signal
import subprocess
import sys
import time

import pytest

from mlg_pin import Gear, ParameterError, bundled_urdf, cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_SCRIPT = os.path.join(os.path.dirname(sys.executable), "mlg")
MLG = [_SCRIPT] if os.path.exists(_SCRIPT) else [sys.executable, "-m", "mlg_pin.cli"]


def run(*args, timeout=60):
    return subprocess.run(MLG + list(args), capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def one_line_error(r):
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("mlg: error: ")
    return lines[0]


@pytest.fixture
def urdf_text():
    with open(bundled_urdf(), encoding="utf-8") as f:
        return f.read()


def _set_link_mass(xml, link, mass):
    pat = re.compile(r'(<link name="%s">.*?<mass value=")([^"]+)(")' % link, re.S)
    new, n = pat.subn(lambda m: m.group(1) + repr(mass) + m.group(3), xml, count=1)
    assert n == 1
    return new


def _set_parameter(xml, name, value):
    pat = re.compile(r'(<mlg:parameter name="%s" value=")([^"]+)(")' % name)
    new, n = pat.subn(lambda m: m.group(1) + str(value) + m.group(3), xml, count=1)
    assert n == 1
    return new


def test_help_lists_every_command():
    r = run("--help")
    assert r.returncode == 0
    for name in cli.COMMANDS:
        assert re.search(rf"^\s+{name}\s", r.stdout, re.M), name
    assert {"info", "view"} <= set(cli.COMMANDS)
    r = run("info", "--help")
    assert r.returncode == 0 and "--urdf" in r.stdout and "--set" in r.stdout
    r = run("view", "--help")
    assert r.returncode == 0 and "--no-block" in r.stdout and "--theta-ov" in r.stdout


def test_info_on_the_bundled_gear(gear):
    r = run("info")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    desc = gear.description
    for link in desc.links.values():
        assert re.search(rf"^\s+{link.name}\s+mass\s+{link.mass:.3f} kg", out, re.M), link.name
    for j in desc.joints.values():
        assert re.search(rf"^\s+{j.name}\s+{j.type}\s+axis", out, re.M), j.name
    assert re.search(r"^\s+B: side_stay_lower <-> strut, 3 equations", out, re.M)
    assert re.search(r"^\s+H: lock_link_upper <-> strut, 2 equations .*lock_knee", out, re.M)
    assert "spring lock_spring: stiffness k (= 6000 N/m)" in out
    assert "actuator unlock_actuator (push): force F_u" in out
    assert "joint moment retraction_actuator on strut_hinge: M_act" in out
    stop = desc.parameters["stop_angle"]
    assert re.search(rf"^\s+stop_angle\s+{stop.display_value():g} deg \({stop.value:.6g} rad\)", out, re.M)
    assert re.search(r"^\s+k\s+6000 N/m", out, re.M)
    assert "[set]" not in out


def test_info_follows_an_edited_copy_of_the_urdf(tmp_path, urdf_text):
    # the strut's <mass> alone disagrees with its mass parameter m1 (<mlg:mass>): refused, naming it
    alone = tmp_path / "mass_only.urdf"
    alone.write_text(_set_link_mass(urdf_text, "strut", 1400.5))
    r = run("info", "--urdf", str(alone))
    assert r.returncode == 2 and "m1 = 1300.278 kg" in r.stderr and "1400.5 kg" in r.stderr
    edited = _set_parameter(_set_parameter(_set_link_mass(urdf_text, "strut", 1400.5), "m1", 1400.5), "k", 7500)
    path = tmp_path / "edited.urdf"
    path.write_text(edited)
    r = run("info", "--urdf", str(path))
    assert r.returncode == 0, r.stderr
    assert str(path) in r.stdout
    assert re.search(r"^\s+strut\s+mass\s+1400.500 kg", r.stdout, re.M)
    assert re.search(r"^\s+k\s+7500 N/m", r.stdout, re.M)
    assert "stiffness k (= 7500 N/m)" in r.stdout
    base = run("info").stdout
    assert not re.search(r"^\s+strut\s+mass\s+1400.500 kg", base, re.M)


def test_info_with_overrides_in_units():
    r = run("info", "--set", "k=7.5kN/m", "--set", "stop_angle=-8deg", "--set", "M_act=2kN*m")
    assert r.returncode == 0, r.stderr
    assert re.search(r"^\s+k\s+7500 N/m .*\[set\]$", r.stdout, re.M)
    assert re.search(r"^\s+stop_angle\s+-8 deg .*\[set\]$", r.stdout, re.M)
    assert re.search(r"^\s+M_act\s+2000 N\*m .*\[set\]$", r.stdout, re.M)


def test_parse_overrides_units(gear):
    d = cli.parse_overrides(["k=6kN/m", "l_u=0.3", "stop_angle=-8deg", "F_u=1.5kN", "M_act=-2e3",
                             "s_u=150mm", "u_u=0.1 m"], gear)
    assert d == pytest.approx(dict(k=6000.0, l_u=0.3, stop_angle=math.radians(-8), F_u=1500.0,
                                   M_act=-2000.0, s_u=0.15, u_u=0.1))
    assert cli.parse_overrides([], gear) == {} and cli.parse_overrides(None, gear) == {}
    for bad, msg in [("kk=1", "unknown parameter 'kk' (the gear has: k, l_u"),
                     ("k=abc", "'abc' is not a number"), ("k6000", "expects NAME=VALUE"),
                     ("k=", "missing value"), ("k=inf", "not a number"), ("k=nan", "not a number"),
                     ("k=3deg", "'k' is in N/m, not rad"), ("k=3furlongs", "unknown unit 'furlongs'"),
                     ("k=1_000", "'1_000' is not a number")]:
        with pytest.raises(ParameterError, match=re.escape(msg)):
            cli.parse_overrides([bad], gear)
    with pytest.raises(ParameterError, match="set twice"):
        cli.parse_overrides(["k=1", "k=2"], gear)
    # a bare number is in the file's unit: stop_angle is written in degrees (it was refused as
    # "plain numbers are SI (rad)"; one convention now, issue 19 finding 5)
    assert cli.parse_overrides(["stop_angle=-10"], gear)["stop_angle"] == pytest.approx(math.radians(-10))


@pytest.mark.parametrize("case", ["malformed", "missing", "unknown_parameter", "not_a_number",
                                  "below_minimum", "bad_option", "no_command"])
def test_bad_input_gives_one_line_and_a_non_zero_exit(case, tmp_path, urdf_text):
    if case == "malformed":
        bad = tmp_path / "broken.urdf"
        bad.write_text(urdf_text.replace("</robot>", ""))
        line = one_line_error(run("info", "--urdf", str(bad)))
        assert "broken.urdf: malformed XML" in line
    elif case == "missing":
        line = one_line_error(run("info", "--urdf", str(tmp_path / "nope.urdf")))
        assert "cannot read URDF" in line and "nope.urdf" in line
    elif case == "unknown_parameter":
        line = one_line_error(run("info", "--set", "kk=3"))
        assert line.startswith("mlg: error: unknown parameter 'kk' (the gear has: k, l_u,")
    elif case == "not_a_number":
        line = one_line_error(run("info", "--set", "k=six"))
        assert "k=six" in line and "'six' is not a number" in line
    elif case == "below_minimum":
        line = one_line_error(run("info", "--set", "k=-5"))
        assert "'k'" in line and "minimum" in line
    elif case == "bad_option":
        line = one_line_error(run("info", "--frobnicate"))
        assert "--frobnicate" in line
    else:
        line = one_line_error(run())
        assert "COMMAND" in line


def test_view_no_block_serves_on_localhost_and_stops_the_server():
    r = run("view", "--sweep", "--no-block", "--frames", "5", "--fps", "50", "--sweep-to", "20", timeout=90)
    assert r.returncode == 0, r.stderr
    m = re.search(r"meshcat viewer: (http://127\.0\.0\.1:\d+/\S*)\s+\(server PID (\d+)\)", r.stdout)
    assert m, r.stdout
    assert "assembled at theta_ov = -10.00 deg" in r.stdout
    with pytest.raises(ProcessLookupError):
        os.kill(int(m.group(2)), 0)


def test_view_rejects_bad_input_before_starting_a_server():
    line = one_line_error(run("view", "--sweep", "--no-block", "--sweep-to", "-30"))
    assert "--sweep-to -30 deg must be above the stop angle" in line
    line = one_line_error(run("view", "--no-block", "--set", "stop_angle=x"))
    assert "stop_angle=x" in line


def test_a_new_subcommand_is_a_function_and_one_registration_line(capsys):
    def cmd_probe(args):
        """Print the number of links."""
        gear, p = cli.load_gear(args)
        print(len(gear.description.links), p[gear.param_index("k")])

    try:
        cli.register("probe", cmd_probe, cli.SET)
        assert cli.main(["probe", "--set", "k=1kN/m"]) == 0
        n = len(Gear.load().description.links)
        assert capsys.readouterr().out.split() == [str(n), "1000.0"]
        assert cli.main(["probe", "--set", "k=x"]) == 2
        assert capsys.readouterr().err.startswith("mlg: error: --set k=x")
        with pytest.raises(ValueError, match="registered twice"):
            cli.register("probe", cmd_probe)
    finally:
        cli.COMMANDS.pop("probe", None)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_blocking_view_stopped_by_a_signal_kills_its_server(sig):
    proc = subprocess.Popen(MLG + ["view", "--sweep", "--frames", "5", "--fps", "50"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        deadline, out, pid = time.monotonic() + 60, "", None
        # the first line comes after the imports and the gear (seconds on a loaded machine)
        while pid is None and time.monotonic() < deadline and proc.poll() is None:
            if sel.select(timeout=5):
                out += proc.stdout.readline()
            m = re.search(r"\(server PID (\d+)\)", out)
            pid = int(m.group(1)) if m else None
        assert pid, out
        os.kill(pid, 0)                                 # the server runs while mlg blocks
        time.sleep(0.5)
        proc.send_signal(sig)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == (0 if sig == signal.SIGINT else 128 + sig)
    assert "Traceback" not in proc.stderr.read()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


@pytest.mark.parametrize("argv", [["tolerance", "--help"], ["map", "--help"], ["--help"], ["--version"],
                                  ["trace", "--param", "nope"], ["info", "--nope"]])
def test_python_m_mlg_pin_cli_and_the_mlg_script_are_the_same_program(argv):
    # every command is registered before either runs (`python -m mlg_pin.cli tolerance` once said
    # "invalid choice"), and both say the same, on the same stream, with the same exit code
    if not os.path.exists(_SCRIPT):
        pytest.skip("the mlg console script is not installed beside this python")
    script = subprocess.run([_SCRIPT, *argv], capture_output=True, text=True, timeout=120, cwd=ROOT)
    module = subprocess.run([sys.executable, "-m", "mlg_pin.cli", *argv], capture_output=True, text=True,
                            timeout=120, cwd=ROOT)
    assert (module.returncode, module.stdout, module.stderr) == (script.returncode, script.stdout, script.stderr)
    assert script.returncode == (2 if argv[0] in ("trace", "info") else 0), script.stderr
    if argv[0] == "tolerance":
        assert "--spec SPEC.toml" in script.stdout and "invalid choice" not in script.stderr
