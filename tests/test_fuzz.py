"""Fuzz: no input reaches a user of ``mlg`` (or of the API) as a traceback or a silent wrong answer.

Generated, from a fixed seed (so a failing case is reproducible by its id):

- command lines: every subcommand with bad and edge values for each option (NaN, infinities,
  huge and tiny numbers, wrong units, garbage, missing values, unknown names, bad output
  locations and model files);
- URDF perturbations of the bundled gear: one number of one element jittered (1 mm / 1e-3 rad),
  scaled, negated, made non-finite or garbage, an attribute or an element dropped, a reference
  renamed, the file truncated or re-encoded; each perturbed file is run through ``mlg info``
  and a short ``mlg trace``;
- API calls with non-finite, out-of-range or wrong-shape arguments.

The outcome of every case must be one of:

- exit code 2 (a ``GearError`` for the API) with exactly one line ``mlg: error: ...``;
- exit code 0 with finite numbers only, and every returned state satisfying the equations:
  the force balance residual, and each loop closed *in 3-D* (all three components, the ones a
  planar closure drops included), measured independently of Pinocchio by yourdfpy's forward
  kinematics of the file itself.

``MLG_FUZZ_SCALE=10 MLG_FUZZ_SEED=7 pytest tests/test_fuzz.py`` runs ten times as many cases, from another seed.
"""
from __future__ import annotations

import contextlib
import io
import math
import os
import re
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from mlg_pin import GearError, bundled_urdf
from mlg_pin import cli

SEED = int(os.environ.get("MLG_FUZZ_SEED", "20261217"))
SCALE = int(os.environ.get("MLG_FUZZ_SCALE", "1"))
N_CLI, N_URDF, N_API = 70 * SCALE, 36 * SCALE, 40 * SCALE

MLG_NS = "urn:mlg-pin"
ET.register_namespace("mlg", MLG_NS)
BUNDLED = bundled_urdf()
with open(BUNDLED, encoding="utf-8") as _f:
    BUNDLED_TEXT = _f.read()

from mlg_pin.model.points import PLANAR_GAP_TOL   # noqa: E402

# the 3-D closure an exit-0 answer must satisfy: a point closure (all three components solved)
# to 1e-6 m; a planar one (two solved, the third implied by the geometry) to its stated tolerance
CLOSURE_TOL_M = 1e-6
NONFINITE = re.compile(r"(?<![A-Za-z_])(nan|inf|infinity)(?![A-Za-z_])", re.IGNORECASE)

BAD_NUMBERS = ["nan", "NaN", "inf", "-inf", "1e309", "-1e309", "1e300", "-1e300", "1e-320", "",
               " ", "abc", "0x10", "1,5", "3 kN", "5deg", "--", "1e", "+-3", "١٢"]
EDGE_NUMBERS = ["0", "-0", "1", "-1", "0.5", "1e-9", "1e9", "-1e9", "42", "-179", "179", "360", "1e6"]
UNITS = ["kN", "N", "kN*m", "N*m", "deg", "rad", "m", "mm", "kN/m", "N/m", "kg", "s"]


# ----------------------------------------------------------------------------- running mlg
def run_mlg(argv: list[str]) -> tuple[int, str, str]:
    """``mlg argv`` in this process: (exit code, stdout, stderr).  Any exception escaping
    ``cli.main`` is a traceback a user would see: it fails the test as itself."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:               # argparse's usage errors
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    return rc, out.getvalue(), err.getvalue()


def assert_one_line_error(rc: int, out: str, err: str, argv) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2, f"{argv}: exit {rc}, stderr {err!r}"
    assert len(lines) == 1, f"{argv}: stderr is not one line: {err!r}"
    assert lines[0].startswith("mlg: error: "), f"{argv}: {lines[0]!r}"
    assert "Traceback" not in err, argv


def assert_finite_output(out: str, argv) -> None:
    bad = NONFINITE.search(out)
    assert bad is None, f"{argv}: exit 0 printed a non-finite number: ...{out[max(0, bad.start() - 80):bad.end() + 20]}..."


# ----------------------------------------------------------------------------- independent 3-D check
class Kinematics:
    """The file's own kinematics through yourdfpy (not Pinocchio, not mlg's reader): world
    positions of the two points of every ``<loop_joint>``."""

    def __init__(self, path: str):
        import yourdfpy
        self.robot = yourdfpy.URDF.load(path, load_meshes=False, build_collision_scene_graph=False)
        root = ET.parse(path).getroot()
        self.loops = []
        for lp in root.iter("loop_joint"):
            ends = []
            for tag in ("link1", "link2"):
                e = lp.find(tag)
                ends.append((e.get("link"), np.array([float(v) for v in e.get("xyz", "0 0 0").split()])))
            planar = any(k.endswith("redundant_axis_of") for k in lp.attrib)
            self.loops.append((lp.get("name"), ends, PLANAR_GAP_TOL if planar else CLOSURE_TOL_M))

    def closure_gaps(self, gear, q: np.ndarray) -> dict[str, tuple[float, float]]:
        """loop name -> (3-D distance of its two points (m), the tolerance it must meet (m))."""
        cfg = {n: float(q[gear.q_index(n)]) for n in self.robot.actuated_joint_names}
        self.robot.update_cfg(cfg)
        gaps = {}
        for name, ends, tol in self.loops:
            pts = []
            for link, xyz in ends:
                T = self.robot.get_transform(link)
                pts.append(T[:3, :3] @ xyz + T[:3, 3])
            gaps[name] = (float(np.linalg.norm(pts[0] - pts[1])), tol)
        return gaps


def assert_equilibrium(gear, kin: Kinematics, x: np.ndarray, p: np.ndarray, what) -> None:
    """x satisfies the gear's equations at p: balance rows small, every loop closed in 3-D."""
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(p)), f"{what}: non-finite state"
    r = gear.residual(x, p)
    loads = max(1.0, float(np.max(np.abs(p))))
    balance = float(np.linalg.norm(r[gear.force_rows]))
    assert balance <= 1e-6 * loads, f"{what}: force balance residual {balance:.3g} (loads ~{loads:.3g})"
    q = x[:gear.nq]
    for loop, (gap, tol) in kin.closure_gaps(gear, q).items():
        assert gap <= tol, f"{what}: loop {loop} open by {gap:.3g} m in 3-D (> {tol:g} m)"


def verify_branch(urdf: str | None, prefix: str, what) -> None:
    """A branch written by ``mlg trace``: every point is an equilibrium, closed in 3-D."""
    import continuation
    from mlg_pin import Gear, PaperModel
    br = continuation.Branch.load(prefix)
    assert len(br) >= 1
    gear = Gear.load(urdf)
    if br.x.shape[1] != gear.nx:            # a paper-model branch: its own equations
        model = PaperModel.load(urdf)
        for i in sorted({0, len(br) // 2, len(br) - 1}):
            r = model.residual(br.x[i], br.p[i])
            assert np.all(np.isfinite(r)) and np.linalg.norm(r) <= 1e-6 * max(1.0, np.abs(br.p[i]).max()), what
        return
    kin = Kinematics(urdf or BUNDLED)
    for i in sorted({0, len(br) // 3, 2 * len(br) // 3, len(br) - 1}):
        assert_equilibrium(gear, kin, br.x[i], br.p[i], f"{what} point {i}")


def check_outcome(argv, rc, out, err, verify=None) -> None:
    if rc == 0:
        assert "Traceback" not in err, f"{argv}: {err}"
        assert_finite_output(out, argv)
        if verify is not None:
            verify()
    else:
        assert_one_line_error(rc, out, err, argv)


# ----------------------------------------------------------------------------- command lines
PARAMS = ["k", "l_u", "s_u", "s_l", "u_u", "u_l", "F_u", "M_act", "stop_angle", "theta1_retracted"]


def _number(rng) -> str:
    r = rng.random()
    if r < 0.45:
        return str(rng.choice(BAD_NUMBERS))
    if r < 0.8:
        return str(rng.choice(EDGE_NUMBERS))
    return f"{rng.normal() * 10.0 ** int(rng.integers(-3, 5)):.4g}{rng.choice(UNITS + [''] * 6)}"


def _name(rng) -> str:
    return str(rng.choice(PARAMS + ["", "kk", "theta_ov", "K", "F_u ", "nan"]))


def _bad_out(rng, tmp) -> str:
    return str(rng.choice(["", "/proc/mlg-out", "/sys/mlg", os.path.join(tmp, "a_file"),
                           os.path.join(tmp, "a_file", "below"), "/dev/null/x"]))


def _bad_urdf(rng, tmp) -> str:
    return str(rng.choice(["/nonexistent.urdf", tmp, "/dev/null", os.path.join(tmp, "empty.urdf"),
                           os.path.join(tmp, "a_file"), os.path.join(tmp, "latin1.urdf")]))


def cli_cases(n: int, seed: int) -> list[list[str]]:
    """Command lines with at least one bad or edge value each (output paths as placeholders)."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        kind = rng.choice(["info", "trace", "trace", "trace", "view", "analyze", "optimize", "global"])
        argv: list[str] = []
        if kind == "info":
            argv = ["info"] + sum((["--set", f"{_name(rng)}={_number(rng)}"] for _ in range(rng.integers(1, 3))), [])
        elif kind == "trace":
            argv = ["trace", "--param", _name(rng) if rng.random() < 0.4 else str(rng.choice(["M_act", "F_u", "k", "s_l"]))]
            # bounded work: every trace takes a handful of steps
            argv += ["--max-steps", str(rng.choice(["3", "6", "0", "-1", "x", "1e3", "nan"])) if rng.random() < 0.3 else "5"]
            for opt in ("--theta-ov", "--min", "--max", "--free", "--set", "--model", "--one-way", "--out"):
                if rng.random() < 0.35:
                    if opt == "--theta-ov":
                        argv += [opt, str(rng.choice(BAD_NUMBERS + EDGE_NUMBERS))]
                    elif opt in ("--min", "--max"):
                        argv += [f"{opt}={_number(rng)}"]
                    elif opt == "--free":
                        argv += [opt, _name(rng)]
                    elif opt == "--set":
                        argv += [opt, f"{_name(rng)}={_number(rng)}"]
                    elif opt == "--model":
                        argv += [opt, str(rng.choice(["exact", "paper", "PAPER", ""]))]
                    elif opt == "--one-way":
                        argv += [opt]
                    else:
                        argv += [opt, "@BADOUT@" if rng.random() < 0.5 else "@OUT@"]
            if "--out" not in argv:
                argv += ["--out", "@OUT@"]
        elif kind == "view":
            # always one bad value: a valid one would start a server (the viewer's own tests do)
            opt = str(rng.choice(["--theta-ov", "--sweep-to", "--frames", "--fps", "--set"]))
            val = str(rng.choice(["nan", "inf", "-inf", "1e309", "abc", ""]))
            argv = ["view", "--no-block"] + ([opt, f"k={val}"] if opt == "--set" else [opt, val])
        elif kind in ("analyze", "optimize"):
            # must fail before any work: a bad output location or model file
            if rng.random() < 0.5:
                argv = [str(kind), "--quiet", "--out", "@BADOUT@"]
            else:
                argv = [str(kind), "--quiet", "--urdf", "@BADURDF@", "--out", "@OUT@"]
        else:
            pool = [[], ["nope"], ["--urdf"], ["info", "--urdf"], ["info", "--set"],
                    ["trace"], ["info", "--bogus"], ["trace", "--param"]]
            argv = list(pool[int(rng.integers(len(pool)))])
        cases.append(argv)
    return cases


@pytest.fixture
def places(tmp_path):
    (tmp_path / "a_file").write_text("not a folder\n")
    (tmp_path / "empty.urdf").write_text("")
    (tmp_path / "latin1.urdf").write_bytes(BUNDLED_TEXT.replace("lock spring stiffness", "Federsteifigkeit \xe4").encode("latin-1"))
    (tmp_path / "outdir").mkdir()
    return tmp_path


def _fill(argv, tmp, rng) -> tuple[list[str], str | None]:
    out_prefix = os.path.join(str(tmp), "outdir", "branch")
    filled = []
    for a in argv:
        if a == "@OUT@":
            a = out_prefix if filled and filled[0] == "trace" else os.path.join(str(tmp), "outdir")
        elif a == "@BADOUT@":
            a = _bad_out(rng, str(tmp))
        elif a == "@BADURDF@":
            a = _bad_urdf(rng, str(tmp))
        filled.append(a)
    return filled, out_prefix


CLI_CASES = cli_cases(N_CLI, SEED)


@pytest.mark.parametrize("i", range(len(CLI_CASES)), ids=[f"cli{i}" for i in range(len(CLI_CASES))])
def test_fuzz_command_line(i, places, monkeypatch):
    monkeypatch.chdir(places)             # a relative or empty --out must not land in the repository
    argv, prefix = _fill(CLI_CASES[i], places, np.random.default_rng(SEED + i))
    t0 = time.perf_counter()
    rc, out, err = run_mlg(argv)
    elapsed = time.perf_counter() - t0
    if argv and argv[0] in ("analyze", "optimize"):
        # every one of these has a bad location or model file: refused before any work
        assert rc == 2 and elapsed < 5.0, f"{argv}: exit {rc} after {elapsed:.1f} s"
    verify = None
    if argv and argv[0] == "trace" and rc == 0 and os.path.exists(prefix + ".json"):
        verify = lambda: verify_branch(None, prefix, argv)        # noqa: E731
    check_outcome(argv, rc, out, err, verify)


# ----------------------------------------------------------------------------- URDF perturbations
def _numeric_sites(root) -> list[tuple[ET.Element, str]]:
    """Every (element, attribute) of the file whose value is a number or a vector of numbers."""
    sites = []
    for el in root.iter():
        for att, val in el.attrib.items():
            try:
                [float(v) for v in val.split()]
            except ValueError:
                continue
            if val.split():
                sites.append((el, att))
    return sites


def _references(root) -> list[tuple[ET.Element, str]]:
    return [(el, att) for el in root.iter() for att in el.attrib
            if att in ("link", "joint", "knee", "lower_link", "upper_link", "toward", "from", "name",
                       "stiffness", "free_length", "force", "moment", "distance", "lower")
            or att.endswith("redundant_axis_of")]


def perturbed_urdf(rng) -> tuple[str, bytes]:
    """(what was done, file bytes): one perturbation of the bundled gear."""
    kind = str(rng.choice(["jitter", "jitter", "jitter", "scale", "negate", "nonfinite", "garbage",
                           "drop_attribute", "drop_element", "rename_reference", "truncate", "reencode"]))
    if kind == "truncate":
        n = int(rng.integers(0, len(BUNDLED_TEXT)))
        return f"truncate at {n}", BUNDLED_TEXT[:n].encode()
    if kind == "reencode":
        return "latin-1 character", BUNDLED_TEXT.replace("<robot", "<!-- \xe9 --><robot", 1).encode("latin-1")
    root = ET.fromstring(BUNDLED_TEXT)
    if kind in ("rename_reference",):
        el, att = _references(root)[int(rng.integers(len(_references(root))))]
        el.set(att, el.get(att) + "_x")
        what = f"{kind} {el.tag}@{att}"
    elif kind == "drop_element":
        parents = [(par, ch) for par in root.iter() for ch in par]
        par, ch = parents[int(rng.integers(len(parents)))]
        par.remove(ch)
        what = f"{kind} {ch.tag} {ch.get('name', '')}"
    else:
        sites = _numeric_sites(root)
        el, att = sites[int(rng.integers(len(sites)))]
        vals = np.array([float(v) for v in el.get(att).split()])
        if kind == "jitter":
            j = int(rng.integers(vals.size))
            vals[j] += float(rng.choice([-1.0, 1.0])) * 1e-3
            new = " ".join(repr(float(v)) for v in vals)
        elif kind == "scale":
            new = " ".join(repr(float(v)) for v in vals * float(rng.uniform(0.5, 2.0)))
        elif kind == "negate":
            new = " ".join(repr(float(v)) for v in -vals)
        elif kind == "nonfinite":
            bad = [repr(float(v)) for v in vals]
            bad[int(rng.integers(vals.size))] = str(rng.choice(["nan", "inf", "-inf", "1e400"]))
            new = " ".join(bad)
        elif kind == "garbage":
            new = str(rng.choice(["", "abc", "1 2 3 4", "1,2,3", "0x1"]))
        else:
            new = None
        if new is None:
            del el.attrib[att]
        else:
            el.set(att, new)
        what = f"{kind} {el.tag.split('}')[-1]} {el.get('name', '')}@{att.split('}')[-1]} -> {new!r}"
    return what, ET.tostring(root, encoding="utf-8", xml_declaration=True)


URDF_CASES = [perturbed_urdf(np.random.default_rng([SEED, i])) for i in range(N_URDF)]


@pytest.mark.parametrize("i", range(len(URDF_CASES)), ids=[f"urdf{i}" for i in range(len(URDF_CASES))])
def test_fuzz_perturbed_urdf(i, tmp_path):
    what, data = URDF_CASES[i]
    path = str(tmp_path / "perturbed.urdf")
    with open(path, "wb") as f:
        f.write(data)
    argv = ["info", "--urdf", path]
    rc, out, err = run_mlg(argv)
    check_outcome([what] + argv, rc, out, err)
    prefix = str(tmp_path / "branch")
    argv = ["trace", "--urdf", path, "--param", "M_act", "--theta-ov", "30", "--max-steps", "6", "--out", prefix]
    rc, out, err = run_mlg(argv)
    check_outcome([what] + argv, rc, out, err, lambda: verify_branch(path, prefix, [what] + argv))


# ----------------------------------------------------------------------------- the API
def api_cases(n: int, seed: int) -> list[tuple[str, object]]:
    rng = np.random.default_rng(seed)
    values = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e6, -1e6, 4.0, -4.0, 3.1, 0.0, 0.7, -0.9, 1e-300]
    calls = ["assemble_overcentre", "assemble_theta1", "static_state", "parameter_vector", "residual_short",
             "residual_nan", "unlock_case", "solve_equilibrium_iter", "critical_unlock_p", "stop_state"]
    return [(str(rng.choice(calls)), values[int(rng.integers(len(values)))]) for _ in range(n)]


API_CASES = api_cases(N_API, SEED + 1)


@pytest.fixture(scope="module")
def kin():
    return Kinematics(BUNDLED)


@pytest.mark.parametrize("i", range(len(API_CASES)), ids=[f"api{i}_{c}" for i, (c, _) in enumerate(API_CASES)])
def test_fuzz_api(i, gear, kin):
    from mlg_pin.analysis.unlock import critical_unlock, unlock_case
    from mlg_pin.model import statics
    call, v = API_CASES[i]
    p = gear.parameter_vector()
    what = f"{call}({v!r})"
    try:
        if call == "assemble_overcentre":
            q = gear.assemble(theta_ov=v)
            assert_equilibrium_closures(gear, kin, q, what)
        elif call == "assemble_theta1":
            q = gear.assemble(theta1=v)
            assert_equilibrium_closures(gear, kin, q, what)
        elif call == "static_state":
            x, p1 = gear.static_state(v, p, free="M_act")
            assert_equilibrium(gear, kin, x, p1, what)
        elif call == "parameter_vector":
            p1 = gear.parameter_vector(**{PARAMS[i % len(PARAMS)]: v})
            assert np.all(np.isfinite(p1)), what
        elif call == "residual_short":
            gear.residual(np.zeros(gear.nx), p[: i % len(p)])
            pytest.fail(f"{what}: a short parameter vector was accepted")
        elif call == "residual_nan":
            x = np.zeros(gear.nx)
            x[i % gear.nx] = v
            r = gear.residual(x, p)
            if not math.isfinite(v):
                pytest.fail(f"{what}: a non-finite state was accepted (residual {r[:3]}...)")
        elif call == "unlock_case":
            c = unlock_case(gear, v)
            assert math.isfinite(v) and 0 <= v < 1e5, f"{what}: returned {c.region!r}"
        elif call == "solve_equilibrium_iter":
            x0, p0 = gear.static_state(0.5, p, free="M_act")
            x = statics.solve_equilibrium(gear, x0, p0, max_iter=int(v) if math.isfinite(v) and abs(v) < 1e3 else v)
            assert_equilibrium(gear, kin, x, p0, what)
        elif call == "critical_unlock_p":
            p1 = p.copy()
            p1[gear.param_index("k")] = v
            cu = critical_unlock(gear, p1)
            assert math.isfinite(cu.critical_unlock_force), what
        elif call == "stop_state":
            p1 = p.copy()
            p1[gear.param_index("M_act")] = v
            st = statics.stop_state(gear, p1)
            # balanced with the stop's reaction: its residual, and the loops closed in 3-D
            assert st.residual_norm <= 1e-6 * max(1.0, abs(v)), f"{what}: residual {st.residual_norm}"
            assert_equilibrium_closures(gear, kin, st.x[: gear.nq], what)
    except GearError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg and len(msg) < 400, f"{what}: {msg!r}"


def assert_equilibrium_closures(gear, kin, q, what) -> None:
    assert np.all(np.isfinite(q)), f"{what}: non-finite configuration"
    for loop, (gap, tol) in kin.closure_gaps(gear, q).items():
        assert gap <= tol, f"{what}: loop {loop} open by {gap:.3g} m in 3-D (> {tol:g} m)"


# --- xacro args and --set values (units) ---
# Every value a user writes for a xacro arg (--arg) or a parameter (--set) is read by one
# convention: a finite decimal number (no '_', no nan/inf), in the unit the file declares for it
# unless it carries a unit of the same dimension; booleans true/false in any case; the declared
# range.  The oracle below is this test's own reading of that convention (its own unit table
# and the ranges the xacro declares); a value it reads must build the gear with exactly that
# value, a value it refuses must be one line `mlg: error:`; a refusal of a value it reads is
# allowed only as one line too (e.g. a gear that cannot be built), never a traceback.
N_XACRO, N_SET = 24 * SCALE, 24 * SCALE
_U = {"m": ("m", 1.0), "mm": ("m", 1e-3), "kg": ("kg", 1.0), "N/m": ("N/m", 1.0), "kN/m": ("N/m", 1e3),
      "N": ("N", 1.0), "kN": ("N", 1e3), "deg": ("rad", math.pi / 180), "rad": ("rad", 1.0)}
# arg -> (declared unit, low, high, strictly above); the parameter of the same name reads it
_ARGS = {"l4": ("m", None, None, 0.0), "l5": ("m", None, None, 0.0), "l_u": ("m", None, None, 0.0),
         "m4": ("kg", None, None, 0.0), "k": ("N/m", 0.0, None, None),
         "side_stay_plane_angle": ("deg", -180.0, 180.0, None), "stop_angle": ("deg", -180.0, 180.0, None),
         "beta24": ("deg", -180.0, 180.0, None), "H_on_OB": ("bool", None, None, None)}
# parameter -> its unit in the file (a bare --set number is in it)
_PARAMS = {"l4": "m", "l5": "m", "l_u": "m", "m4": "kg", "k": "N/m", "side_stay_plane_angle": "deg",
           "stop_angle": "deg", "F_u": "N", "delta_A_y": "m", "theta1_retracted": "deg"}
_VALUES = ["0.3184", "0.3284", "328.4mm", "0.3284 m", "3.1e-1", "0_3", "6_000", "1e308", "-1e308", "1e400",
           "nan", "inf", "-0.2", "0", "1", "-8", "-8deg", "-0.1rad", "5", "5deg", "90", "200", "181",
           "6kN/m", "6000", "5000N/m", "12", "12kg", "3kN", "1,5", "0x10", "", " ", "abc", "TRUE", "False",
           "fAlSe", "true", "yes", "0.5furlong", "١٢", "+-3", "1e", ".5", "5.", "31 cm", "3mm", "-3mm"]
_NUM = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*((?:[A-Za-z][^\s]*)?)\s*$", re.ASCII)


def _oracle(text: str, unit: str, low=None, high=None, above=None):
    """The SI value ``text`` means for a quantity declared in ``unit`` (None if it is not valid):
    this test's own reading, independent of mlg_pin.units."""
    m = _NUM.match(text)
    if m is None:
        return None
    v = float(m.group(1))
    if not math.isfinite(v):
        return None
    written = m.group(2)
    if written:
        if written not in _U or _U[written][0] != _U[unit][0]:
            return None
        in_unit = v * _U[written][1] / _U[unit][1]
    else:
        in_unit = v
    if (low is not None and in_unit < low) or (high is not None and in_unit > high) or \
            (above is not None and not in_unit > above):
        return None
    return in_unit * _U[unit][1]


def _value_cases(n: int, seed: int, names) -> list[tuple[str, str]]:
    rng = np.random.default_rng(seed)
    return [(str(rng.choice(names)), str(rng.choice(_VALUES))) for _ in range(n)]


XACRO_CASES = _value_cases(N_XACRO, SEED + 23, sorted(_ARGS))
SET_CASES = _value_cases(N_SET, SEED + 19, sorted(_PARAMS))


def _load(argv):
    ns = cli.build_parser().parse_args(argv)
    return cli.load_gear(ns)


def _accepted(argv, want):
    """(gear, p) if the API accepts argv's value, which the convention must accept too (want not
    None); None once the API has refused it and ``mlg`` has said so in one line."""
    try:
        gear, p = _load(argv)
    except GearError:
        rc, out, err = run_mlg(argv)
        assert_one_line_error(rc, out, err, argv)
        return None
    assert want is not None, f"{argv}: accepted a value the convention refuses"
    return gear, p


@pytest.mark.parametrize("i", range(len(XACRO_CASES)), ids=[f"xacro{i}_{n}" for i, (n, _) in enumerate(XACRO_CASES)])
def test_fuzz_xacro_arg_values(i):
    name, text = XACRO_CASES[i]
    argv = ["info", "--arg", f"{name}={text}"]
    unit, low, high, above = _ARGS[name]
    if unit == "bool":
        want = text.strip().lower() if text.strip().lower() in ("true", "false") else None
    else:
        want = _oracle(text, unit, low, high, above)
    loaded = _accepted(argv, want)
    if loaded is None:
        return
    gear, p = loaded
    if unit == "bool":
        assert gear.description.xacro_args[name] == want, argv      # what xacro got, and provenance
        assert gear.provenance()["xacro_args"][name] == want, argv
    elif name in gear.param_names:
        assert p[gear.param_index(name)] == pytest.approx(want, rel=1e-12, abs=1e-15), argv


@pytest.mark.parametrize("i", range(len(SET_CASES)), ids=[f"set{i}_{n}" for i, (n, _) in enumerate(SET_CASES)])
def test_fuzz_set_values(i):
    name, text = SET_CASES[i]
    argv = ["info", "--set", f"{name}={text}"]
    want = _oracle(text, _PARAMS[name])
    loaded = _accepted(argv, want)
    if loaded is None:
        return
    gear, p = loaded
    assert p[gear.param_index(name)] == pytest.approx(want, rel=1e-12, abs=1e-15), argv


# ----------------------------------------------------------------------------- report area: --actuator
def test_fuzz_analyze_actuator_values_are_refused_before_any_work(tmp_path):
    """``mlg analyze --actuator`` with generated bad values (numbers without a unit, bad numbers,
    wrong units, negatives, huge forces): exit 2, one line naming --actuator, nothing written."""
    rng = np.random.default_rng(SEED + 19)
    values = [str(v) for v in BAD_NUMBERS + EDGE_NUMBERS if v != "3 kN"]      # no unit: refused ("3 kN" is a force)
    # not a number, with a force unit ("1e-320", "١٢" are numbers: 1e-320 N and 12 kN are forces)
    bad = [v for v in BAD_NUMBERS if v not in ("3 kN", "1e-320", "١٢", "1e300", "-1e300")]
    values += [f"{rng.choice(bad)}{rng.choice(['kN', 'N'])}" for _ in range(8)]
    values += [f"{rng.choice(EDGE_NUMBERS[:5])}{u}" for u in UNITS if u not in ("kN", "N")]
    values += [f"-{abs(float(rng.uniform(0.1, 9))):.2f}kN", "2e3kN", "1e9N"]
    for v in values:
        out = tmp_path / "out"
        rc, _, err = run_mlg(["analyze", "--quiet", "--out", str(out), f"--actuator={v}"])
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert rc == 2 and len(lines) == 1 and "--actuator" in lines[0], (v, err)
        assert not out.exists(), v


# --- tolerance specs, map grids, scheduler addresses (studies) ---
# Checked where they are read (no cluster, no solve): each generated input is either refused with
# one line (SpecError / GearError / EngineError) or accepted as something a study can run: every
# law finite, its lowest sample above the minimum the file declares, a grid of finite, increasing
# values within the limits, an address Dask's tcp/tls comms take.
N_SPEC, N_GRID, N_ADDR = 60 * SCALE, 60 * SCALE, 60 * SCALE

_SPREADS = ["3%", "200%", "-1%", "0%", "1e308%", "nan%", "%", "0.5mm", "2 mm", "1m", "-1mm", "250N/m", "5deg",
            "1e-300mm", "inf", "abc", 0, -3, 1e308, 3, 0.001, True, [], ["1mm"], ["-1mm", "1mm"], ["1mm", "-1mm"],
            ["-0.5", "0.5"], ["-200%", "1%"], {"a": 1}]
_LAWS = ["normal", "tolerance", "uniform", "gauss", ""]
_SPEC_PARAMS = ["k", "l_u", "s_l", "m1", "m5", "l4", "delta_A_y", "side_stay_plane_angle", "F_u", "M_act", "kk", "stop_angle"]


def _toml_value(v) -> str:
    import json as _json
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "-inf"
    return _json.dumps(v) if isinstance(v, str) else repr(v)


def spec_cases(n: int, seed: int) -> list[str]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        lines = []
        plausible = rng.random() < 0.5            # half of the specs: laws a user could write
        if not plausible and rng.random() < 0.6:
            lines.append("[study]")
            if rng.random() < 0.5:
                lines.append(f"sampler = {_toml_value(str(rng.choice(['sobol', 'lhs', 'grid', ''])))}")
            if rng.random() < 0.5:
                lines.append(f"sobol_samples = {rng.choice(['0', '8', '7', '-1', '1000000000', '2.5', 'true', '256'])}")
            if rng.random() < 0.3:
                outputs = ['[]', '["critical_unlock_force"]', '"locked_band"', '["x"]']
                lines.append("outputs = " + str(rng.choice(outputs)))
        lines.append("[parameters]")
        for name in rng.choice(_SPEC_PARAMS[:8], size=int(rng.integers(1, 4)), replace=False) if plausible else \
                [str(rng.choice(_SPEC_PARAMS)) for _ in range(int(rng.integers(0, 4)))]:
            if plausible:
                law = str(rng.choice(_LAWS[:3]))
                val = str(rng.choice(["1%", "3%", "0.2mm", "0.5mm", "1e-4", "10%", "30%"]))
            else:
                law = str(rng.choice(_LAWS))
                val = _SPREADS[int(rng.integers(len(_SPREADS)))]
            lines.append(f"{name} = {{ {law or 'x'} = {_toml_value(val)} }}")
        text = "\n".join(lines) + "\n"
        r = rng.random() if not plausible else 1.0
        if r < 0.05:
            text = text[: int(rng.integers(1, len(text)))]             # truncated
        elif r < 0.08:
            text = "[parameters]\nk = { normal = " + "[" * 3000 + "]" * 3000 + " }\n"
        out.append(text)
    return out


SPEC_CASES = spec_cases(N_SPEC, SEED + 23)


@pytest.fixture(scope="module")
def study_gear():
    from mlg_pin import Gear
    return Gear.load()


@pytest.mark.parametrize("i", range(len(SPEC_CASES)), ids=[f"spec{i}" for i in range(len(SPEC_CASES))])
def test_fuzz_tolerance_spec(i, study_gear, tmp_path):
    from mlg_pin.studies.engine import MAX_GEARS
    from mlg_pin.studies.spec import U_CLIP, SpecError, load_spec
    path = tmp_path / "spec.toml"
    path.write_text(SPEC_CASES[i])
    try:
        spec = load_spec(str(path), study_gear)
    except SpecError as exc:
        assert "\n" not in str(exc) and str(exc).strip(), repr(exc)
        return
    params = study_gear.description.parameters
    assert spec.tolerances and 0 <= spec.sobol_samples <= MAX_GEARS
    for t in spec.tolerances:
        lo, hi = float(t.ppf(U_CLIP)), float(t.ppf(1 - U_CLIP))
        assert math.isfinite(lo) and math.isfinite(hi) and lo < hi and t.std > 0, (SPEC_CASES[i], t)
        if params[t.name].minimum is not None:
            assert lo > params[t.name].minimum, (SPEC_CASES[i], t)     # no negative mass is ever drawn


def grid_cases(n: int, seed: int) -> list[str]:
    rng = np.random.default_rng(seed)
    names = ["k", "l_u", "m1", "s_l", "F_u", "kk", "", "stop_angle"]
    ends = ["2000", "8000", "-8000", "2kN/m", "8kN/m", "0", "1e308", "-1e308", "nan", "inf", "0.3", "0.4", "3mm",
            "5deg", "", "abc", "1_0"]
    points = ["2", "3", "41", "1", "0", "-3", "1000", "1001", "1000000000000", "2.5", "", "x", "1_000", "٣"]
    out = []
    for _ in range(n):
        if rng.random() < 0.4:                    # a grid a user could write
            name, lo, hi, pts = [("k", "2kN/m", "8kN/m"), ("l_u", "0.3", "0.4"), ("m1", "1000", "1500"),
                                 ("s_l", "200mm", "250mm")][int(rng.integers(4))] + (str(int(rng.integers(2, 1001))),)
            out.append(f"{name}={lo}:{hi}:{pts}")
            continue
        parts = [str(rng.choice(ends)), str(rng.choice(ends)), str(rng.choice(points))]
        k = int(rng.integers(1, 5))                # sometimes too few or too many ':'
        out.append(f"{rng.choice(names)}={':'.join((parts + parts)[:k])}" if rng.random() > 0.05 else "k2000:8000:3")
    return out


GRID_CASES = grid_cases(N_GRID, SEED + 24)


@pytest.mark.parametrize("i", range(len(GRID_CASES)), ids=[f"grid{i}" for i in range(len(GRID_CASES))])
def test_fuzz_map_grid(i, study_gear):
    from mlg_pin.studies.gridmap import MAX_AXIS_POINTS, parse_axis
    try:
        name, values = parse_axis(GRID_CASES[i], study_gear)
    except GearError as exc:
        assert "\n" not in str(exc) and str(exc).strip(), repr(exc)
        return
    minimum = study_gear.description.parameters[name].minimum
    assert 2 <= values.size <= MAX_AXIS_POINTS and np.all(np.isfinite(values)) and np.all(np.diff(values) > 0)
    assert minimum is None or values[0] >= minimum, GRID_CASES[i]


def address_cases(n: int, seed: int) -> list[str]:
    rng = np.random.default_rng(seed)
    schemes = ["tcp://", "tls://", "TCP://", "ucx://", "ws://", "inproc://", "", "tcp:/", "://", "tcp://tcp://"]
    hosts = ["127.0.0.1", "localhost", "[::1]", "::1", "", "a b", "host.example", "127.0.0.1:1", "é", "*"]
    ports = ["8786", "1", "65535", "0", "65536", "-1", "notaport", "", "99999999999999999999", " 8786", "8786/x"]
    out = []
    for _ in range(n):
        if rng.random() < 0.3:                    # well formed
            out.append(f"{rng.choice(['tcp://', 'tls://', ''])}{rng.choice(hosts[:3])}:{int(rng.integers(1, 65536))}")
            continue
        host, port = str(rng.choice(hosts)), str(rng.choice(ports))
        out.append(f"{rng.choice(schemes)}{host}{':' + port if rng.random() < 0.9 else ''}")
    return out


ADDR_CASES = address_cases(N_ADDR, SEED + 25)


@pytest.mark.parametrize("i", range(len(ADDR_CASES)), ids=[f"addr{i}" for i in range(len(ADDR_CASES))])
def test_fuzz_scheduler_address(i):
    from distributed.comm.addressing import parse_address, parse_host_port
    from mlg_pin.app.executor import ClusterError, check_scheduler
    try:
        address = check_scheduler(ADDR_CASES[i])
    except ClusterError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("--scheduler"), repr(exc)
        return
    scheme, loc = parse_address(address)           # what Dask itself will make of it
    host, port = parse_host_port(loc)
    assert scheme in ("tcp", "tls") and host and 1 <= int(port) <= 65535, (ADDR_CASES[i], address)


# --- crafted branch files (viewer) ---
# A real branch of the bundled gear, saved with its provenance, then one mutation: a JSON field
# deleted, retyped or replaced (garbage, huge, deeply nested, another gear's hash, a model file
# that is a program or a device), an array made non-finite, reshaped, reordered or inflated; the
# pair's checksums recomputed (a consistent forgery) or not.  Outcome of `mlg view STEM`: refused
# in one line (exit 2), or drawn - and then every point is an equilibrium of the bundled gear,
# checked here from the residual.
N_BRANCH = 24 * SCALE


@pytest.fixture(scope="module")
def fuzz_branch(gear):
    from mlg_pin.analysis.unlock import unlock_case
    br = unlock_case(gear, 3500.0).branches["below"]
    br.metadata = {**br.metadata, **gear.provenance()}
    return br


def _mutate_branch(rng, br, stem):
    import hashlib
    import json as _json
    import zipfile
    from continuation.branch_io import _json_digest
    br.save(stem)
    meta = _json.loads(open(stem + ".json").read())
    arrays = dict(np.load(stem + ".npz"))
    kind = rng.integers(0, 10)
    if kind == 0:                                   # a JSON field deleted or retyped
        key = str(rng.choice(sorted(meta)))
        if rng.random() < 0.5:
            del meta[key]
        else:
            meta[key] = [None, 1e308, "x" * 1000, {"a": [[[[1]]]]}, -1, True][rng.integers(0, 6)]
    elif kind == 1:                                 # provenance pointing at code or devices
        meta["metadata"]["model_file"] = str(rng.choice(["/dev/zero", "evil.urdf.xacro", "../../x.xacro",
                                                         "/proc/self/mem", "", "mlg.urdf"]))
        if rng.random() < 0.5:
            meta["metadata"]["sha256"] = hashlib.sha256(rng.bytes(8)).hexdigest()
    elif kind == 2:
        meta["metadata"]["xacro_args"] = [{"l4": "0.3"}, {"H_on_OB": "FALSE"}, ["l4"], "l4=1"][rng.integers(0, 4)]
    elif kind == 3:                                 # parameter names reordered or renamed
        names = list(meta["param_names"])
        j, k = rng.choice(len(names), 2, replace=False)
        names[j], names[k] = names[k], names[j]
        meta["param_names"], meta["units"] = names, {}
        for sp in meta["special_points"]:
            sp["p"] = {names[i]: v for i, v in enumerate(sp["p"].values())}
    elif kind == 4:                                 # a non-finite number in an array
        a = str(rng.choice(["x", "p", "obs_0", "obs_1", "tangent", "arclength"]))
        arrays[a] = arrays[a].astype(float)
        arrays[a].flat[rng.integers(0, arrays[a].size)] = [np.nan, np.inf, -np.inf, 1e300][rng.integers(0, 4)]
    elif kind == 5:                                 # a point moved
        arrays["x"] = arrays["x"].copy()
        arrays["x"][rng.integers(0, len(arrays["x"])), rng.integers(0, arrays["x"].shape[1])] += \
            float(rng.choice([1e-3, 1.0, 100.0]))
    elif kind == 6:                                 # observables swapped
        arrays["obs_0"], arrays["obs_1"] = arrays["obs_1"], arrays["obs_0"]
    elif kind == 7:                                 # a column of parameters scaled
        arrays["p"] = arrays["p"].copy()
        arrays["p"][:, rng.integers(0, arrays["p"].shape[1])] *= float(rng.choice([0.5, 1.01, -1.0, 10.0]))
    elif kind == 8:                                 # format 2: no JSON checksum, no provenance
        meta["format"] = "continuation.Branch/2"
        for k in ("json_sha256", "units", "metadata"):
            meta.pop(k, None)
    else:                                           # deep nesting, or a bomb header
        if rng.random() < 0.5:
            meta["metadata"]["deep"] = _json.loads("[" * 200 + "]" * 200)
        else:
            arrays["x"] = np.zeros((1, arrays["x"].shape[1]))
    consistent = rng.random() < 0.8
    import io as _io
    buf = _io.BytesIO()
    if kind == 9 and "deep" not in meta.get("metadata", {}):
        with zipfile.ZipFile(buf, "w") as zf:
            for k, v in arrays.items():
                b = _io.BytesIO()
                if k == "x":
                    np.lib.format.write_array_header_1_0(b, {"descr": "<f8", "fortran_order": False,
                                                             "shape": (10**9, v.shape[1])})
                else:
                    np.lib.format.write_array(b, v)
                zf.writestr(k + ".npy", b.getvalue())
    else:
        np.savez(buf, **arrays)
    data = buf.getvalue()
    with open(stem + ".npz", "wb") as f:
        f.write(data)
    if consistent:
        meta["npz_sha256"] = hashlib.sha256(data).hexdigest()
        if str(meta.get("format", "")).endswith("/3"):
            meta["json_sha256"] = _json_digest(meta)
    with open(stem + ".json", "w") as f:
        f.write(_json.dumps(meta))
    return f"mutation {kind}, {'consistent' if consistent else 'checksums stale'}"


@pytest.mark.parametrize("i", range(N_BRANCH))
def test_fuzz_crafted_branch_file(i, gear, fuzz_branch, tmp_path, monkeypatch):
    from mlg_pin.viewer import branch_page
    rng = np.random.default_rng([SEED, 23, i])
    stem = str(tmp_path / "b")
    what = _mutate_branch(rng, fuzz_branch, stem)
    monkeypatch.chdir(tmp_path)
    try:
        _, views = branch_page.gear_for_branch_files([stem], gear=gear)
    except GearError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg and len(msg) < 600, f"{what}: {msg!r}"
        # the command says the same in one line, before building anything
        rc, out, err = run_mlg(["view", stem, "--no-block"])
        assert_one_line_error(rc, out, err, f"{what}: view")
    else:
        b = views[0].branch
        for k in range(len(b)):
            r = np.abs(gear.at(b.p[k]).residual(b.x[k], b.p[k])).max()
            assert r <= 1e-6, f"{what}: point {k} drawn with residual {r:g}"
    assert not os.path.exists(tmp_path / "MARKER")
