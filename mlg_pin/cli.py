"""The ``mlg`` command.

Subcommands live in one table, ``COMMANDS``.  Adding one is a function and a registration
line at the bottom of this module::

    def cmd_hello(args):
        '''Say hello to the gear (first docstring line = the one-line help).'''
        gear, p = load_gear(args)          # --urdf and, if registered, --set
        print(gear.description.path)

    register("hello", cmd_hello, SET, arg("--loud", action="store_true", help="..."))

Every command gets ``--urdf PATH`` (default: the bundled gear) and ``--help``.  A command
returns an exit code (None = 0).  Bad input (``GearError``, ``ValueError``, argument errors)
and a viewer that cannot start (``ViewerError``) end the program with exit code 2 and one
line on stderr, ``mlg: error: ...``; no traceback.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import re
import signal
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from .errors import GearError

PROG = "mlg"


# ----------------------------------------------------------------------------- the table
@dataclass
class Command:
    name: str
    func: object                     # func(args) -> int | None
    arguments: tuple = ()
    help: str = ""
    description: str = ""


@dataclass(frozen=True)
class Arg:
    flags: tuple
    kwargs: dict = field(default_factory=dict)


def arg(*flags, **kwargs) -> Arg:
    """An argparse argument for ``register`` (same signature as ``add_argument``)."""
    return Arg(flags, kwargs)


COMMANDS: dict[str, Command] = {}


def register(name: str, func, *arguments: Arg, help: str | None = None) -> Command:
    """Add subcommand ``name`` running ``func(args)``; help defaults to the docstring."""
    if name in COMMANDS:
        raise ValueError(f"subcommand '{name}' is registered twice")
    doc = (func.__doc__ or "").strip()
    first = doc.splitlines()[0] if doc else ""
    cmd = Command(name, func, arguments, help if help is not None else first, doc)
    COMMANDS[name] = cmd
    return cmd


# ----------------------------------------------------------------------------- parsing
class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line (and exit code 2)."""

    def error(self, message):
        sub = self.prog[len(PROG):].strip()
        hint = f"see '{PROG} {sub} --help'" if sub else f"see '{PROG} --help'"
        self.exit(2, f"{PROG}: error: {message} ({hint})\n")


class CliError(Exception):
    """A problem with the command line itself, reported as one line."""


def _bundled() -> str:
    from .gear import bundled_urdf
    return bundled_urdf()


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog=PROG, description="Quasi-static bifurcation analysis of an aircraft main landing "
                               "gear's down-lock (Pinocchio model read from a URDF).",
        epilog="Run 'mlg COMMAND --help' for the options of a command.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    sub.required = True
    for cmd in COMMANDS.values():
        sp = sub.add_parser(cmd.name, help=cmd.help, description=cmd.description,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.add_argument("--urdf", metavar="PATH", default=None,
                        help="gear URDF (default: the bundled gear, mlg_pin.bundled_urdf())")
        for a in cmd.arguments:
            sp.add_argument(*a.flags, **a.kwargs)
        sp.set_defaults(_command=cmd)
    return parser


#: ``--set name=value`` (repeatable); pass to ``register`` for commands that take parameters
SET = arg("--set", metavar="NAME=VALUE", action="append", default=[],
          help="override a parameter (repeatable). Plain numbers are SI (m, N, N/m, N*m, rad); "
               "or add a unit: deg (angles), kN, kN*m, kN/m, N, N*m, N/m, m, mm, rad. "
               "Example: --set k=6kN/m --set stop_angle=-8deg")

# unit suffix -> (factor to SI, SI unit it belongs to)
_SUFFIXES = {
    "deg": (math.pi / 180.0, "rad"), "rad": (1.0, "rad"),
    "kN": (1e3, "N"), "N": (1.0, "N"),
    "kN*m": (1e3, "N*m"), "kNm": (1e3, "N*m"), "kN.m": (1e3, "N*m"), "N*m": (1.0, "N*m"),
    "Nm": (1.0, "N*m"), "N.m": (1.0, "N*m"),
    "kN/m": (1e3, "N/m"), "N/m": (1.0, "N/m"),
    "m": (1.0, "m"), "mm": (1e-3, "m"),
}


_NUMBER = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S*)\s*$")


def _split_number(text: str) -> tuple[float, str]:
    """'6kN/m' -> (6.0, 'kN/m'); plain finite decimal numbers only (no nan/inf)."""
    m = _NUMBER.match(text)
    if m is None:
        raise CliError(f"'{text.strip()}' is not a number")
    return float(m.group(1)), m.group(2)


def parse_overrides(items, gear) -> dict[str, float]:
    """``["name=value", ...]`` -> ``{name: SI value}`` for ``gear.parameter_vector(**d)``.

    A value is a plain SI number, or a number with a unit suffix (``deg``, ``kN``, ``kN*m``,
    ``kN/m``, ... see ``SET``) that must fit the parameter's unit.  Raises ``GearError`` /
    ``ValueError`` with one line naming the problem.
    """
    from .errors import ParameterError
    out: dict[str, float] = {}
    units = "deg, rad, kN, N, kN*m, N*m, kN/m, N/m, m, mm"
    for item in items or ():
        if "=" not in item:
            raise ParameterError(f"--set expects NAME=VALUE, got '{item}'")
        name, _, text = item.partition("=")
        name = name.strip()
        if not name:
            raise ParameterError(f"--set '{item}': missing parameter name")
        gear.param_index(name)                           # unknown name -> one clear line
        if name in out:
            raise ParameterError(f"parameter '{name}' is set twice")
        if not text.strip():
            raise ParameterError(f"--set {name}=: missing value")
        try:
            value, unit = _split_number(text)
        except CliError as exc:
            raise ParameterError(f"--set {name}={text}: {exc} (SI, or with a unit: {units})") from None
        si = gear.description.parameters[name].si_unit
        if unit:
            if unit not in _SUFFIXES:
                raise ParameterError(f"--set {name}={text}: unknown unit '{unit}' (known: {units})")
            factor, unit_si = _SUFFIXES[unit]
            if unit_si != si:
                raise ParameterError(f"--set {name}={text}: '{name}' is in {si}, not {unit_si}")
            value *= factor
        elif si == "rad" and abs(value) > 2 * math.pi:
            raise ParameterError(f"--set {name}={text}: plain numbers are SI (rad); "
                                 f"write {text.strip()}deg for degrees")
        out[name] = value
    return out


def load_gear(args):
    """(gear, p) from ``--urdf`` and ``--set`` (if the command has it)."""
    from .gear import Gear
    gear = Gear.load(args.urdf)
    p = gear.parameter_vector(**parse_overrides(getattr(args, "set", None), gear))
    return gear, p


# ----------------------------------------------------------------------------- commands
def _fmt_vec(v) -> str:
    return "(" + ", ".join(f"{x:+.4g}" for x in np.asarray(v, float)) + ")"


def _fmt_ref(ref, desc) -> str:
    if ref.parameter is None:
        return f"{ref.constant:g}"
    prm = desc.parameters[ref.parameter]
    return f"{ref.parameter} (= {prm.display_value():g} {prm.unit})"


def cmd_info(args):
    """Model summary: links, joints, loops, force elements and parameters of the gear."""
    gear, p = load_gear(args)
    desc = gear.description
    try:
        robot = ET.fromstring(desc.xml).get("name", "?")
    except ET.ParseError:
        robot = "?"
    out = [f"gear '{robot}' from {desc.path}",
           f"  Pinocchio model: nq = {gear.nq}, closure equations = {gear.nc}, state size = {gear.nx}"]
    masses = [li.mass for li in desc.links.values()]
    out.append(f"\nlinks ({len(desc.links)}, total mass {sum(masses):.3f} kg):")
    w = max(len(n) for n in desc.links)
    for li in desc.links.values():
        parent = desc.parent_joint_of.get(li.name, "(root)")
        out.append(f"  {li.name:<{w}}  mass {li.mass:10.3f} kg   CG {_fmt_vec(li.com)} m   parent joint {parent}")
    out.append(f"\njoints ({len(desc.joints)}):")
    w = max(len(n) for n in desc.joints)
    for j in desc.joints.values():
        out.append(f"  {j.name:<{w}}  {j.type:<9} axis {_fmt_vec(j.axis)}   {j.parent} -> {j.child}")
    out.append(f"\nloops ({len(gear.closures)}):")
    for cl in gear.closures:
        n = cl["rows"].stop - cl["rows"].start
        kept = ("3 equations (x, y, z of the point closure)" if cl["basis"] is None else
                f"{n} equations (in-plane; the component along the "
                f"'{gear.joint_names[cl['basis_joint'] - 1]}' axis is implied and dropped)")
        out.append(f"  {cl['name']}: {cl['link1']} <-> {cl['link2']}, {kept}")
    out.append("\nforce elements:")
    for e in desc.springs:
        out.append(f"  spring {e.name}: stiffness {_fmt_ref(e.stiffness, desc)}, free length "
                   f"{_fmt_ref(e.free_length, desc)}")
        out += [f"    end on {a.link}: from {a.from_name} toward {a.toward_name}, distance "
                f"{_fmt_ref(a.distance, desc)}" for a in e.ends]
    for e in desc.actuators:
        out.append(f"  actuator {e.name} ({e.action}): force {_fmt_ref(e.force, desc)}")
        out += [f"    end on {a.link}: from {a.from_name} toward {a.toward_name}, distance "
                f"{_fmt_ref(a.distance, desc)}" for a in e.ends]
    for jm in desc.joint_moments:
        out.append(f"  joint moment {jm.name} on {jm.joint}: {_fmt_ref(jm.moment, desc)}")
    for st in desc.stops:
        out.append(f"  stop {st.name}: {st.coordinate} >= {_fmt_ref(st.lower, desc)}")
    out.append(f"  gravity {_fmt_vec(desc.gravity)} m/s^2")
    out.append(f"\nparameters ({len(gear.param_names)}):")
    w = max(len(n) for n in gear.param_names)
    for i, name in enumerate(gear.param_names):
        prm = desc.parameters[name]
        v = float(p[i])
        if prm.unit == "deg":
            shown = f"{math.degrees(v):g} deg ({v:.6g} rad)"
        else:
            shown = f"{v:g} {prm.si_unit}"
        changed = "  [set]" if v != prm.value else ""
        mn = "" if prm.minimum is None else f"  min {prm.minimum / (math.pi / 180 if prm.unit == 'deg' else 1):g}"
        out.append(f"  {name:<{w}}  {shown:<28}{mn}  {prm.description}{changed}")
    print("\n".join(out))


@contextlib.contextmanager
def _stop_signals():
    """Ctrl-C works even if SIGINT was inherited as ignored (``cmd &``), and SIGTERM/SIGHUP
    unwind the stack (so ``finally`` blocks kill servers) instead of killing us on the spot."""
    def terminate(signum, frame):
        raise SystemExit(128 + signum)
    wanted = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: terminate}
    if hasattr(signal, "SIGHUP"):
        wanted[signal.SIGHUP] = terminate
    old = {}
    try:
        for sig, handler in wanted.items():
            old[sig] = signal.signal(sig, handler)
    except ValueError:                      # not the main thread: leave the handlers alone
        pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def cmd_view(args):
    """Live 3-D viewer on localhost: the assembled gear, then a sweep of theta_ov.

    Starts meshcat's server on 127.0.0.1 and prints its address; shows the gear assembled at
    --theta-ov (default: the lock-link stop angle) and animates theta_ov from the stop (below
    over-centre) to --sweep-to (above).  Blocks, replaying the sweep, until Ctrl-C unless
    --no-block.  The server is killed on exit.
    """
    from .viewer import LiveViewer, ViewerFrame, theta_sweep_frames, _stop_angle
    gear, p = load_gear(args)
    stop = _stop_angle(gear, p)
    theta = stop if args.theta_ov is None else math.radians(args.theta_ov)
    sweep_to = math.radians(args.sweep_to)
    if sweep_to <= stop:
        raise ValueError(f"--sweep-to {args.sweep_to:g} deg must be above the stop angle "
                         f"{math.degrees(stop):g} deg")
    if not args.fps > 0:
        raise ValueError(f"--fps must be positive, got {args.fps:g}")
    q = gear.assemble(theta_ov=theta)
    frames = theta_sweep_frames(gear, p, start=stop, stop=sweep_to, n=args.frames)
    iF, iM = gear.param_index("F_u"), gear.param_index("M_act")
    start = ViewerFrame(q, float(p[iF]), float(p[iM]), "assembled")
    with _stop_signals(), LiveViewer(gear, p, quiet=True) as lv:
        print(f"meshcat viewer: {lv.url}  (server PID {lv.pid})", flush=True)
        lv.frame_scene([start.q] + [f.q for f in frames])
        lv.show(q, frame=start)
        print(f"assembled at theta_ov = {math.degrees(gear.overcentre_angle(q)):.2f} deg, "
              f"theta1 = {math.degrees(gear.retraction_angle(q)):.3f} deg", flush=True)
        if args.no_block:
            lv.play(frames, fps=args.fps)
            lv.show(q, frame=start)
            return 0
        print("sweeping theta_ov; Ctrl-C to stop", flush=True)
        try:
            while True:
                lv.play(frames, fps=args.fps)
                time.sleep(1.0)
                lv.play(frames[::-1], fps=args.fps)
                lv.show(q, frame=start)
                time.sleep(1.0)
        except KeyboardInterrupt:
            print("", flush=True)
    return 0


# ----------------------------------------------------------------------------- main
def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .viewer import ViewerError
    try:
        rc = args._command.func(args)
    except (GearError, ValueError, CliError, ViewerError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    return 0 if rc is None else int(rc)


def cmd_analyze(args):
    """Run the paper's whole bifurcation analysis (exact and paper model) and write DIR.

    Writes DIR/summary.json, DIR/report.md, figures (PNG), the branches (JSON + NPZ, reloadable
    with continuation.Branch.load) and DIR/viewer.html (the animated cycle, works offline).
    Everything is staged and moved into DIR at the end: an interrupted run leaves no
    half-written file."""
    from .report import print_summary, run_analyze
    s = run_analyze(args.out, urdf=args.urdf, progress=not args.quiet,
                    with_paper_model=not args.no_paper_model, viewer=not args.no_viewer)
    print_summary(s, args.out)


def _si(gear, name, text):
    """A value for parameter ``name`` written like --set (SI, or with a unit suffix)."""
    return parse_overrides([f"{name}={text}"], gear)[name]


def cmd_trace(args):
    """Continue the equilibrium in any named parameter from a chosen state; write the branch.

    The start: the equilibrium at --theta-ov (deg) with --free (M_act, F_u, k or l_u; default
    --param itself when it is one of them, else M_act) solved so that the gear balances there; then pseudo-arclength continuation in --param between
    --min and --max (values as for --set: SI or with a unit), both ways unless --one-way.
    Writes OUT.json + OUT.npz (continuation.Branch.load(OUT)) and prints the branch summary."""
    import continuation as cont

    from .branches import join, settings
    from .problems import equilibrium_problem

    gear, p = load_gear(args)
    model = gear
    if args.model == "paper":
        from .paper_model import PaperModel
        model = PaperModel.load(args.urdf)
        p = model.parameter_vector(**parse_overrides(args.set, gear))
    name = args.param
    gear.param_index(name)
    free = args.free or (name if name in ("M_act", "F_u", "k", "l_u") else "M_act")
    x0, p0 = model.static_state(math.radians(args.theta_ov), p, free=free)
    lo = _si(gear, name, args.min) if args.min is not None else -math.inf
    hi = _si(gear, name, args.max) if args.max is not None else math.inf
    if not lo < hi:
        raise CliError(f"--min must be below --max (got {lo:g} and {hi:g} in SI)")
    start = p0[model.param_index(name)]
    if not lo <= start <= hi:
        raise CliError(f"the start state has {name} = {start:.6g} (SI), outside [--min, --max]")
    prob = equilibrium_problem(model, x0, p0)
    kw = dict(bounds={name: (lo, hi)}, max_steps=args.max_steps,
              observable_bounds={"theta_ov": (-175 * math.pi / 180, 175 * math.pi / 180),
                                 "theta1": (-math.pi / 180, 80 * math.pi / 180)})
    fwd = cont.continuation(prob, name, settings(direction=1, **kw))
    br = fwd if args.one_way else join(cont.continuation(prob, name, settings(direction=-1, **kw)), fwd)
    if args.out:
        br.save(args.out)
    print(br)
    if args.out:
        print(f"wrote {args.out}.json and {args.out}.npz")


def cmd_optimize(args):
    """Optimize the lock spring (k, l_u, s_l) for the least critical unlock force at the same lock
    ability (theta_ov0 of the default design), paper Sec. V.C / Table 3.

    Writes DIR/optimization.json and its figures.  If DIR holds a `mlg analyze` report, the result
    is added to DIR/summary.json ("optimization") and to DIR/report.md."""
    from .optimization import print_optimization, run_optimize
    from .report import merge_optimization
    r = run_optimize(args.out, urdf=args.urdf, progress=not args.quiet, quick=args.quick)
    print_optimization(r)
    if merge_optimization(args.out, r):
        print(f"added the optimization to {args.out}/summary.json and {args.out}/report.md")


register("optimize", cmd_optimize,
         arg("--out", metavar="DIR", default="out", help="output directory (default %(default)s)"),
         arg("--quick", action="store_true", help="a reduced study (fewer starts, coarser scan, small GA)"),
         arg("--quiet", action="store_true", help="no progress bar"))
register("analyze", cmd_analyze,
         arg("--out", metavar="DIR", default="out", help="output directory (default %(default)s)"),
         arg("--no-paper-model", action="store_true", help="analyse the exact model only"),
         arg("--no-viewer", action="store_true", help="do not write viewer.html"),
         arg("--quiet", action="store_true", help="no progress bar"))
register("trace", cmd_trace, SET,
         arg("--param", required=True, metavar="NAME", help="continuation parameter (e.g. M_act, F_u, k, s_l)"),
         arg("--theta-ov", metavar="DEG", type=float, default=40.0,
             help="over-centre angle of the start state (deg, default %(default)s)"),
         arg("--free", default=None, choices=["M_act", "F_u", "k", "l_u"],
             help="parameter solved at the start so that the gear balances there "
                  "(default: --param if it is one of these, else M_act)"),
         arg("--min", metavar="VALUE", default=None, help="lower bound of --param (SI or with a unit; write --min=-20kN*m for a negative value)"),
         arg("--max", metavar="VALUE", default=None, help="upper bound of --param (SI or with a unit)"),
         arg("--max-steps", type=int, default=600, help="steps per direction (default %(default)s)"),
         arg("--one-way", action="store_true", help="continue only towards increasing --param"),
         arg("--model", choices=["exact", "paper"], default="exact", help="model (default %(default)s)"),
         arg("--out", metavar="PATH", default=None, help="write the branch to PATH.json + PATH.npz"))
register("info", cmd_info, SET)
register("view", cmd_view, SET,
         arg("--theta-ov", metavar="DEG", type=float, default=None,
             help="over-centre angle to assemble and show first (deg; default: the stop angle)"),
         arg("--sweep-to", metavar="DEG", type=float, default=40.0,
             help="end of the theta_ov sweep, above over-centre (deg, default %(default)s)"),
         arg("--frames", metavar="N", type=int, default=61, help="frames in the sweep (default %(default)s)"),
         arg("--fps", type=float, default=20.0, help="frames per second (default %(default)s)"),
         arg("--no-block", action="store_true", help="play the sweep once and exit"))


if __name__ == "__main__":
    sys.exit(main())
