"""The ``mlg`` command: argument parsing, units at the edge and the command table, nothing else.

Subcommands live in one table, ``COMMANDS``.  Each ``cmd_*`` turns its parsed arguments into a
typed job (SI values; a dataclass of its driver's module in ``mlg_pin.app``) and calls that
driver, which loads the gear once, does the work and writes the outputs.  Adding a command is a
function and a registration line at the bottom of this module::

    def cmd_hello(args):
        '''Say hello to the gear (first docstring line = the one-line help).'''
        gear, p = load_gear(args)          # --urdf, --arg and, if registered, --set
        print(gear.description.path)

    register("hello", cmd_hello, SET, arg("--loud", action="store_true", help="..."))

Every command gets ``--urdf PATH`` (default: the bundled gear), ``--arg`` and ``--help``.  A
command returns an exit code (None = 0).  The error model: every error mlg-pin raises on purpose
is an ``MlgError`` (bad input, a failed solve, an output folder that cannot take the outputs, a
viewer that cannot start); it and continuation's ``ContinuationError`` end the program with exit
code 2 and one line on stderr, ``mlg: error: ...``, as argparse's usage errors do.  Any other
exception is a bug: its traceback is printed and the exit code is 1.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import traceback
from dataclasses import dataclass, field

if __name__ == "__main__":          # python -m mlg_pin.cli: Ctrl-C quiet during the imports below too
    from mlg_pin.interrupts import quiet_interrupts
    quiet_interrupts()

import continuation

from . import units
from .app.gear_source import GearSource, parse_overrides   # parse_overrides: public here too (tests, docs)
from .app.gear_source import load_gear as load_source
from .errors import CliError, MlgError, ParameterError, one_line
from .interrupts import stop_signals as _stop_signals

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


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog=PROG, description="Quasi-static bifurcation analysis of an aircraft main landing "
                               "gear's down-lock (Pinocchio model read from a URDF).",
        epilog="Run 'mlg COMMAND --help' for the options of a command.")
    # packaging: the installed distribution's version (mlg_pin.__version__, from its metadata)
    from . import __version__
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    sub.required = True
    for cmd in COMMANDS.values():
        sp = sub.add_parser(cmd.name, help=cmd.help, description=cmd.description,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.add_argument("--urdf", metavar="PATH", default=None,
                        help="gear URDF, or its xacro source (.xacro; default: the bundled gear, "
                             "mlg_pin.bundled_urdf())")
        sp.add_argument("--arg", metavar="NAME=VALUE", action="append", default=[], dest="xacro_arg",
                        help="xacro argument of the gear's source (repeatable): of a .xacro --urdf, or "
                             "without --urdf of the bundled gear's; a bare number in the unit the source "
                             "declares (mlg info lists them), or with a unit: --arg l4=328.4mm")
        for a in cmd.arguments:
            sp.add_argument(*a.flags, **a.kwargs)
        sp.set_defaults(_command=cmd)
    return parser


#: ``--set name=value`` (repeatable); pass to ``register`` for commands that take parameters
SET = arg("--set", metavar="NAME=VALUE", action="append", default=[],
          help="override a parameter (repeatable). A bare number is in the unit the file declares for it "
               f"(mlg info lists them: m, N, N/m, N*m, deg for the angles); or add a unit: {units.WRITTEN}. "
               "Example: --set k=6kN/m --set stop_angle=-8deg")


#: the largest |angle| (deg) an angle option accepts: beyond it the value is almost certainly a
#: typo (and inf or 1e300 would wrap around or overflow deep in the model)
MAX_ANGLE_DEG = 180.0


def angle_deg(text: str) -> float:
    """argparse type: a finite angle in degrees within +-MAX_ANGLE_DEG; a bare number is in deg,
    or with a unit (``0.5rad``), as every value of the command line (``units.parse_in_unit``)."""
    try:
        value, written = units.split_number(text)
        # degrees exactly as written (no round trip through rad), else converted
        v = value if written in ("", "deg") else math.degrees(units.parse_in_unit(text, "deg"))
    except units.UnitError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an angle (a number in deg, or with a unit: deg, rad)") from None
    if not (math.isfinite(v) and abs(v) <= MAX_ANGLE_DEG):
        raise argparse.ArgumentTypeError(f"'{text}' is not an angle in [-{MAX_ANGLE_DEG:g}, {MAX_ANGLE_DEG:g}] deg")
    return v


def count(lo: int, hi: int):
    """argparse type factory: an integer in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is not in [{lo}, {hi}]")
        return v
    return parse


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"'{text}' is not a finite positive number")
    return v


def actuator_force(text: str) -> float:
    """argparse type of ``mlg analyze --actuator``: a force with its unit, in N (report.actuator)."""
    from .report.actuator import parse_actuator_force
    try:
        return parse_actuator_force(text)
    except (ValueError, MlgError) as exc:       # its refusal, in argparse's one usage line
        raise argparse.ArgumentTypeError(one_line(exc)) from None


def xacro_args(args) -> dict[str, str] | None:
    """``--arg name=value ...`` -> {name: value} (the xacro reader checks names and values)."""
    out: dict[str, str] = {}
    for item in getattr(args, "xacro_arg", None) or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise CliError(f"--arg expects NAME=VALUE, got '{item}'")
        if name.strip() in out:
            raise CliError(f"--arg {name.strip()} is given twice")
        out[name.strip()] = value.strip()
    return out or None


def gear_source(args) -> GearSource:
    """The gear the command line names: ``--urdf``, ``--arg`` and (if the command has it) ``--set``."""
    return GearSource(args.urdf, xacro_args(args) or {}, tuple(getattr(args, "set", None) or ()))


def load_gear(args):
    """(gear, p) of the command line's ``--urdf``/``--arg``/``--set`` (``app.gear_source.load_gear``,
    the one loader of every driver); the values given, echoed in their units, are left in
    ``args.values_read``."""
    loaded = load_source(gear_source(args))
    args.values_read = loaded.values_read
    return loaded.gear, loaded.p


# ----------------------------------------------------------------------------- commands
def cmd_info(args):
    """Model summary: links, joints, loops, force elements, roles and parameters of the gear."""
    from .app.info import InfoJob, run
    run(InfoJob(gear_source(args)))


def cmd_view(args):
    """The viewer of equilibrium branches: bifurcation diagrams linked to the 3-D gear, on localhost.

    mlg view BRANCH [BRANCH ...] serves one page for branch files (the stem, or its .json/.npz,
    of `mlg trace --out` or `mlg analyze`'s DIR/branches/): the diagrams of theta_ov against each
    branch's parameter (stable solid, unstable dashed, folds and the stop marked) and of the fold
    loci, beside the meshcat 3-D view; hover or click a point to put the gear there, scrub with
    the slider or the arrow keys, play along a branch.  The branches are drawn on the gear of
    --urdf/--arg (default the bundled gear), never on a model file a branch file names; each file
    must belong to that gear (its recorded sha256 and xacro args, its parameter names, every point
    an equilibrium of it), else it is refused in one line.  With no BRANCH, the six unlock
    cases of the gear (--urdf, --arg, --set) are traced first.  The page is served on 127.0.0.1
    only, from this process (no server process); its address is printed; Ctrl-C stops it
    (--no-block: serve, print and exit; --save FILE: also write the page, which works offline).

    --sweep: the former live meshcat viewer instead: the gear assembled at --theta-ov (default
    the stop angle), then a kinematic sweep of theta_ov from the stop to --sweep-to, replayed
    until Ctrl-C; its meshcat server is killed on exit.
    """
    from .app.view import SweepJob, ViewJob, run
    sweep = None
    if args.sweep:
        theta = None if args.theta_ov is None else math.radians(args.theta_ov)
        sweep = SweepJob(theta, math.radians(args.sweep_to), args.frames, args.fps)
    run(ViewJob(gear_source(args), tuple(args.branches), args.port, args.save, not args.no_block, sweep))


def cmd_analyze(args):
    """Run the paper's whole bifurcation analysis (exact and paper model) and write DIR.

    Writes DIR/summary.json, DIR/report.md, figures (PNG), the branches (JSON + NPZ, reloadable
    with continuation.Branch.load) and DIR/viewer.html (the animated cycle, works offline).
    DIR (made if missing) is checked before any work, then the gear (the checks of `mlg check`:
    the first failure is refused in one line, nothing written); everything is staged and committed
    into DIR at the end as one unit: an interrupted run leaves the old outputs or the new ones,
    never a mix.  A second run writing to the same DIR is refused while one runs.  If the paper
    model cannot be built or analysed for this gear, the exact model runs alone and says why."""
    from .app.analyze import AnalyzeJob, run
    from .report.analyze import print_summary
    job = AnalyzeJob(args.out, urdf=args.urdf, xacro_args=xacro_args(args), with_paper_model=not args.no_paper_model,
                     viewer=not args.no_viewer, actuators=tuple(args.actuator or ()), progress=not args.quiet)
    with _stop_signals():               # SIGTERM/SIGHUP unwind too: workers ended, staging removed
        s = run(job)
    print_summary(s, args.out)


def cmd_trace(args):
    """Continue the equilibrium in any named parameter from a chosen state; write the branch.

    The start: the equilibrium at --theta-ov (deg) with --free solved so that the gear balances
    there (any parameter the balances are linear in: a force, a moment, a spring's stiffness or
    free length; default --param itself when it is one of them, else the retraction moment);
    then pseudo-arclength continuation in --param between --min and --max (values as for --set:
    SI or with a unit), both ways unless --one-way.  Without --min/--max the bounds are the start
    value +- 10 x max(|start|, |its value in the file|) (if both are ~0: +- 10 x the unit's
    typical size, 1e4 N*m, 1e3 N, 1e3 N/m, 0.1 m), clipped to the minimum the gear file declares
    (e.g. k >= 0); the bounds used are printed.  Every trace also stops where the strut angle
    theta1 leaves [-1 deg, --theta1-max] (default 80 deg: a window of the trace, not a limit of
    the model, past the up-lock at theta1_retracted where the retraction ends) or where
    |theta_ov| exceeds 175 deg (past it the links fold back).
    A parameter the equilibrium does not depend on at the start (e.g. stop_angle) is refused.
    Writes OUT.json + OUT.npz (continuation.Branch.load(OUT); SI units recorded) and prints the
    branch summary: angles in deg, forces in N, moments in N*m."""
    from .app.trace import TraceJob, run
    run(TraceJob(gear_source(args), args.param, math.radians(args.theta_ov), math.radians(args.theta1_max),
                 free=args.free, lower=args.min, upper=args.max, max_steps=args.max_steps,
                 one_way=args.one_way, model=args.model, out=args.out, lock=args.lock))


def _bounds(items, gear) -> dict[str, tuple[float, float]]:
    """``["name=LO:HI", ...]`` (values as for --set: SI or with a unit) -> {name: (lo, hi)} in SI;
    one line naming the problem (unknown name, unit, not finite, lo >= hi, given twice)."""
    out = {}
    for item in items or ():
        name, eq, text = item.partition("=")
        lo_t, colon, hi_t = text.partition(":")
        name = name.strip()
        if not (eq and colon and name and lo_t.strip() and hi_t.strip()):
            raise ParameterError(f"--bound expects NAME=LO:HI (e.g. k=2kN/m:8kN/m), got '{item}'")
        gear.param_index(name)                           # unknown name -> one clear line
        if name in out:
            raise ParameterError(f"--bound: '{name}' is bounded twice")
        si, unit = gear.description.parameters[name].si_unit, gear.description.parameters[name].unit
        try:             # one convention (units.parse_in_unit): a bare number in the file's unit
            lo, hi = units.parse_in_unit(lo_t, unit), units.parse_in_unit(hi_t, unit)
        except units.UnitError as exc:
            raise ParameterError(f"--bound {item}: {exc} (a bare number is in {unit}, the file's unit; or with "
                                 f"a unit: {units.WRITTEN})") from None
        if not lo < hi:
            raise ParameterError(f"--bound {item}: the low end must be below the high end (got {lo:g} and "
                                 f"{hi:g} {si})")
        out[name] = (lo, hi)
    return out


def cmd_optimize(args):
    """Optimize the lock spring (k, l_u, s_l) for the least critical unlock force at the same lock
    ability (theta_ov0 of the default design), paper Sec. V.C / Table 3.

    --vars chooses the design variables (any named parameters the balances depend on, not F_u or
    M_act; default k,l_u,s_l) and --bound NAME=LO:HI their bounds (as --set: SI or with a unit).
    Without --bound a variable gets the paper's bound (k, l_u, s_l) or else its file value +- 50 %,
    clipped to the minimum the file declares.  Writes DIR/optimization.json and its figures.  If
    DIR holds a `mlg analyze` report, the result is added to DIR/summary.json ("optimization") and
    to DIR/report.md.

    --objectives F_uc,k (F_uc and design variables, minimized as themselves): the Pareto front
    of those objectives at the same lock ability instead, by warm-started epsilon-constraint
    solves with exact gradients, compared with pymoo's NSGA-II; writes DIR/pareto.json,
    DIR/pareto.png and DIR/pareto.md (the chosen design: the knee)."""
    from .app.optimize import OptimizeJob, optimize_into, optimize_output
    from .design.evaluator import design_space
    from .model import Gear
    from .report.optimize import print_optimization
    od = optimize_output(args.out)          # checked before the work
    variables, bounds, gear, objectives = None, {}, None, None
    if args.vars is not None or args.bound or args.objectives is not None:  # (the default study: nothing to check)
        if args.vars is not None:
            variables = [v.strip() for v in args.vars.split(",")]
            if not all(variables):
                raise CliError(f"--vars expects NAME,NAME,... (e.g. k,l_u,s_l,s_u), got '{args.vars}'")
        gear = Gear.load(args.urdf, xacro_args=xacro_args(args))     # the bounds' units are the gear's
        bounds = _bounds(args.bound, gear)
        names = design_space(gear, variables, bounds)[0]        # every problem one line, before DIR is made
        if args.objectives is not None:
            from .design.spring_objectives import parse_objectives
            objectives = parse_objectives(args.objectives, names)
    job = OptimizeJob(args.out, urdf=args.urdf, xacro_args=xacro_args(args), variables=variables, bounds=bounds,
                      quick=args.quick, progress=not args.quiet, objectives=objectives)
    with _stop_signals():
        r, merged = optimize_into(job, model=gear, output=od)
    if objectives:
        from .report.pareto import print_pareto
        print_pareto(r)
        return
    print_optimization(r)
    if merged:
        print(f"added the optimization to {args.out}/summary.json and {args.out}/report.md")


def cmd_check(args):
    """Check a gear edit in seconds, before any long run: PASS/FAIL with the measured numbers.

    The link lengths as Pinocchio holds them; the loops' gaps in the file's zero pose; whether
    the closure equations are independent (a planar loop needs mlg:redundant_axis_of); the
    lock-knee axis against the over-centre convention; where the loops close (the stop angle
    inside); the straight side-stay; the up-lock angle reachable; the lock at F_u = M_act = 0
    (theta_ov0); the paper model (a WARN: the exact model runs without it).  Exit code 0 if all
    pass, else 2 with the first failure's cause."""
    from .app.check import CheckJob, run
    run(CheckJob(gear_source(args)))


# ----------------------------------------------------------------------------- main
def main(argv=None) -> int:
    """Run ``mlg argv``; the exit code.  A user's mistake (``MlgError``, or continuation's
    ``ContinuationError``) is one line ``mlg: error: ...`` and 2; anything else is a bug: its
    traceback, and 1."""
    try:
        return _main(argv)
    except KeyboardInterrupt:           # in the parsing and the imports before a command runs
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


def _main(argv) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args._command.func(args)
    except (MlgError, continuation.ContinuationError) as exc:
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception:                   # not raised on purpose: a bug, shown as one
        traceback.print_exc()
        print(f"{PROG}: internal error (a bug in mlg-pin, not in your input): please report the "
              f"traceback above", file=sys.stderr)
        return 1
    return 0 if rc is None else int(rc)


register("optimize", cmd_optimize,
         arg("--out", metavar="DIR", default="out", help="output directory (default %(default)s)"),
         arg("--quick", action="store_true", help="a reduced study (fewer starts, coarser scan, small GA)"),
         arg("--vars", metavar="NAME,...", default=None,
             help="design variables (default k,l_u,s_l: the paper's); e.g. k,l_u,s_l,s_u"),
         arg("--bound", metavar="NAME=LO:HI", action="append", default=[],
             help="bounds of a design variable (repeatable; SI or with a unit, e.g. k=2kN/m:8kN/m; default: "
                  "the paper's for k, l_u, s_l, else the file value +- 50 %%, clipped to its declared minimum)"),
         arg("--objectives", metavar="NAME,...", default=None,
             help="the Pareto front of these objectives instead (F_uc and design variables, e.g. F_uc,k): "
                  "pareto.json, pareto.png, pareto.md"),
         arg("--quiet", action="store_true", help="no progress bar"))
register("analyze", cmd_analyze,
         arg("--out", metavar="DIR", default="out", help="output directory (default %(default)s)"),
         arg("--no-paper-model", action="store_true", help="analyse the exact model only"),
         arg("--no-viewer", action="store_true", help="do not write viewer.html"),
         arg("--actuator", metavar="FORCE", action="append", default=[], type=actuator_force,
             help="an unlock actuator force with its unit (N or kN, repeatable), e.g. --actuator 4kN: the "
                  "report opens with what it does (region, snap, margin to the critical unlock force)"),
         arg("--quiet", action="store_true", help="no progress bar"))
register("trace", cmd_trace, SET,
         arg("--param", required=True, metavar="NAME", help="continuation parameter (e.g. M_act, F_u, k, s_l)"),
         arg("--theta-ov", metavar="DEG", type=angle_deg, default=40.0,
             help="over-centre angle of the start state (deg, default %(default)s)"),
         arg("--free", default=None, metavar="NAME",
             help="parameter solved at the start so that the gear balances there: a force, a moment, "
                  "a spring's stiffness or free length (default: --param if it is one of them, else "
                  "the retraction moment)"),
         arg("--min", metavar="VALUE", default=None,
             help="lower bound of --param (SI or with a unit; write --min=-20kN*m for a negative value; "
                  "default: start - 10 x max(|start|, |file value|), not below the declared "
                  "minimum)"),
         arg("--max", metavar="VALUE", default=None,
             help="upper bound of --param (SI or with a unit; default: start + 10 x max(|start|, "
                  "|file value|))"),
         arg("--theta1-max", metavar="DEG", type=angle_deg, default=80.0,
             help="stop where the strut angle theta1 exceeds this (deg, default %(default)s: past the "
                  "up-lock, theta1_retracted, where the retraction ends; the lower end is -1 deg)"),
         arg("--max-steps", metavar="N", type=count(1, 100000), default=600,
             help="steps per direction, 1..100000 (default %(default)s)"),
         arg("--one-way", action="store_true", help="continue only towards increasing --param"),
         arg("--model", choices=["exact", "paper"], default="exact", help="model (default %(default)s)"),
         arg("--lock", metavar="NAME", default=None,
             help="start at this locked state's end of the stroke (<mlg:locked_state name>; a gear with a "
                  "lock at each end has one assembly per theta_ov and end; default: from the zero pose)"),
         arg("--out", metavar="PATH", default=None, help="write the branch to PATH.json + PATH.npz"))
register("info", cmd_info, SET)
register("check", cmd_check, SET)
register("view", cmd_view, SET,
         arg("branches", nargs="*", metavar="BRANCH",
             help="branch files (stem, .json or .npz) of `mlg trace --out` or DIR/branches/; none: trace the "
                  "six unlock cases of the gear"),
         arg("--port", type=count(0, 65535), default=0,
             help="port on 127.0.0.1 (default %(default)s: a free one)"),
         arg("--save", metavar="FILE", default=None, help="also write the page to FILE (works offline)"),
         arg("--no-block", action="store_true", help="serve, print the address and exit (with --sweep: play once)"),
         arg("--sweep", action="store_true",
             help="the former kinematic sweep of theta_ov on meshcat's live viewer (the options below)"),
         arg("--theta-ov", metavar="DEG", type=angle_deg, default=None,
             help="--sweep: over-centre angle to assemble and show first (deg; default: the stop angle)"),
         arg("--sweep-to", metavar="DEG", type=angle_deg, default=40.0,
             help="--sweep: end of the theta_ov sweep, above over-centre (deg, default %(default)s)"),
         arg("--frames", metavar="N", type=count(2, 10000), default=61,
             help="--sweep: frames in the sweep, 2..10000 (default %(default)s)"),
         arg("--fps", type=positive, default=20.0, help="--sweep: frames per second, > 0 (default %(default)s)"))


def _cluster_options(args):
    """The study's cluster options (tolerance and map: one rule for both), checked by the driver."""
    from .app.tolerance import ClusterOptions
    return ClusterOptions(scheduler=args.scheduler, tls_ca_file=args.tls_ca_file, tls_cert=args.tls_cert,
                          tls_key=args.tls_key, workers=args.workers, large=args.large)


def cmd_tolerance(args):
    """Tolerance study: F_uc, its angle, theta_ov0 and the locked band over toleranced gears, on Dask.

    SPEC.toml names the toleranced parameters (any <mlg:parameter>, geometric ones included) with
    a law about the nominal value (normal with a sigma, a drawing tolerance +-t read as +-3 sigma,
    uniform within bounds; examples/tolerance_spec.toml) and the outputs.  --samples N points of a
    scrambled Sobol (or Latin hypercube) sequence seeded by --seed, plus Saltelli's design of the
    spec's sobol_samples for the Sobol indices (0 turns them off).  The number of gears and an
    estimated time are printed first; above 50,000 gears the study needs --large, above 1,000,000
    it is refused.  Runs on an embedded LocalCluster (one worker per core, --workers to choose; TLS
    with credentials made for the run: no other local process can use it) or on --scheduler
    tcp://HOST:8786 or tls://HOST:8786 (with --tls-ca-file/--tls-cert/--tls-key or Dask's TLS
    configuration).  Chunks are kept in DIR/.mlg-tolerance: the same command after an
    interruption resumes where it stopped.  Writes DIR/tolerance.json (every number),
    tolerance_histograms.png and tolerance_tornado.png."""
    from .app import tolerance
    job = tolerance.ToleranceJob(spec=args.spec, out=args.out, load_gear=lambda: load_gear(args),
                                 samples=args.samples, seed=args.seed, cluster=_cluster_options(args),
                                 chunk=args.chunk, progress=not args.quiet, label=str(args.urdf or "the bundled gear"))
    with _stop_signals():
        return tolerance.run(job)


#: the options of a study's cluster (tolerance and map: one rule for both)
STUDY_CLUSTER = (
    arg("--scheduler", metavar="ADDRESS", default=None,
        help="an existing Dask scheduler, tcp://HOST:PORT or tls://HOST:PORT (default: an embedded LocalCluster "
             "on 127.0.0.1, TLS with credentials made for the run)"),
    arg("--tls-ca-file", metavar="PEM", default=None, help="tls:// scheduler: the CA certificate that signed it"),
    arg("--tls-cert", metavar="PEM", default=None, help="tls:// scheduler: this client's certificate"),
    arg("--tls-key", metavar="PEM", default=None, help="tls:// scheduler: this client's private key"),
    arg("--workers", type=count(1, 1024), default=None, metavar="N",
        help="LocalCluster workers, 1..1024 (default: one per core)"),
    arg("--large", action="store_true", help="confirm a study of more than 50,000 gears (hours)"),
)


register("tolerance", cmd_tolerance,
         arg("--spec", required=True, metavar="SPEC.toml", help="the tolerances and outputs (TOML)"),
         arg("--samples", type=int, default=1024, metavar="N", help="Monte Carlo samples (default %(default)s)"),
         arg("--seed", type=count(0, 2**32 - 1), default=0, metavar="S", help="sampling seed (default %(default)s)"),
         arg("--out", metavar="DIR", default="out", help="output directory (default %(default)s)"),
         *STUDY_CLUSTER,
         arg("--chunk", type=int, default=None, metavar="N", help="samples per task (default 100)"),
         arg("--quiet", action="store_true", help="no progress bar"))


def cmd_map(args):
    """Map F_uc and theta_ov0 over a grid of two parameters (the optimization landscape), on Dask.

    --param NAME=LOW:HIGH:POINTS twice (values as for --set: SI or with a unit; at most 1000
    points per axis, LOW not below the file's minimum), the other parameters at the file's values
    (or --set).  The number of gears and an estimated time are printed first; above 50,000 gears
    the map needs --large.  Draws F_uc with theta_ov0's contours, the file's lock ability in red,
    and DIR/optimization.json's optimum if it has both parameters (hollow if it lies in another
    slice).  Chunks are kept in DIR/.mlg-map (an interrupted map resumes, and says so).  Cluster
    options as for `mlg tolerance`.  Writes DIR/map.json and DIR/map.png."""
    from .app import map as gridmap
    job = gridmap.MapJob(axes=tuple(args.param), out=args.out, load_gear=lambda: load_gear(args),
                         cluster=_cluster_options(args), progress=not args.quiet)
    with _stop_signals():
        return gridmap.run(job)


register("map", cmd_map, SET,
         arg("--param", action="append", default=[], metavar="NAME=LOW:HIGH:POINTS",
             help="an axis of the grid (twice), e.g. k=2kN/m:8kN/m:41"),
         arg("--out", metavar="DIR", default="out", help="output directory (default %(default)s)"),
         *STUDY_CLUSTER,
         arg("--quiet", action="store_true", help="no progress bar"))


if __name__ == "__main__":      # after every registration: `python -m mlg_pin.cli tolerance` works
    from mlg_pin.interrupts import finished, hand_over
    hand_over()
    sys.exit(finished(main()))
