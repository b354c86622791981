"""``mlg check``: a gear edit checked in seconds, before any long run.

Each check measures one thing the analyses rely on and reports PASS/FAIL (WARN for the paper
model, INFO for the geometry) with the number it measured, in labelled units.  They run in an
order where a broken precondition is named before what it breaks: a file that does not close in
its zero pose, or a planar loop written without its redundant axis, would otherwise surface
later as a singular Newton step or as "the spring does not lock this gear".  The first failure's
cause is raised as one ``CheckFailed`` line: by ``run`` (the driver of ``mlg check``: it loads the
gear, a file that does not load being the first check's FAIL, and prints the checks through
``report.check.format_checks``) and by ``preflight`` (``mlg analyze`` before its long run).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import GearError, one_line
from ..report.check import format_checks
from .gear_source import GearSource, load_gear

#: the largest 3-D loop gap (m) accepted in the file's zero pose: the URDF is written assembled,
#: and a file with 7-digit vectors (the former bundled one) leaves ~2e-5 m of round-off
ZERO_POSE_TOL = 1e-4
#: the relative singular value below which the closure Jacobian counts as rank deficient
RANK_TOL = 1e-8
#: the theta_ov step (rad) of the lock-knee convention test: either side of the straight links
CONVENTION_STEP = math.radians(1.0)


class CheckFailed(GearError):
    """A check of ``mlg check`` failed; the message is the first failure's cause."""


@dataclass
class Check:
    name: str
    status: str          # PASS | FAIL | WARN | INFO | SKIP
    value: str           # the measured number(s), with units
    cause: str = ""      # one line: why it failed (FAIL / WARN / SKIP)
    details: list = None  # further lines (INFO)


def _deg(x: float) -> str:
    return f"{math.degrees(x):.2f} deg"


def _body_link(gear, joint: int) -> str:
    """The (first) link carried by a Pinocchio joint."""
    import pinocchio as pin
    for f in gear.model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == joint:
            return f.name
    return gear.model.names[joint]


def link_lengths(gear) -> list[tuple[str, float]]:
    """(label, length m) between the joint frames of each link, as Pinocchio holds them: each
    tree joint's placement in its parent joint's frame (the parent's link), and each loop end's
    distance from its link's joint.  Read from the built model, not the file: what the analyses use."""
    m = gear.model
    out = []
    for jid in range(2, m.njoints):
        parent = m.parents[jid]
        d = float(np.linalg.norm(m.jointPlacements[jid].translation))
        if parent != 0 and d > 0.0:
            out.append((f"{_body_link(gear, parent)}: {m.names[parent]} -> {m.names[jid]}", d))
    for cl in gear.closures:
        for end in (cl.end1, cl.end2):
            if end.joint != 0:
                out.append((f"{_body_link(gear, end.joint)}: {m.names[end.joint]} -> loop {cl.name}",
                            float(np.linalg.norm(end.body.translation))))
    return out


def hard_points(gear) -> list[tuple[str, np.ndarray]]:
    """(label, world position m) of every joint origin and loop end in the file's zero pose."""
    import pinocchio as pin
    m = gear.model
    pin.forwardKinematics(m, gear.data, np.zeros(gear.nq))
    out = [(m.names[j], gear.data.oMi[j].translation.copy()) for j in range(1, m.njoints)]
    for cl in gear.closures:
        out.append((f"loop {cl.name} ({cl.link1})", gear.position(cl.end1)))
        out.append((f"loop {cl.name} ({cl.link2})", gear.position(cl.end2)))
    return out


def _geometry(gear, p, ctx):
    lines = [f"{k} = {v:.4f} m" for k, v in link_lengths(gear)]
    lines += ["{} at ({:+.4f}, {:+.4f}, {:+.4f}) m (q = 0)".format(k, *v) for k, v in hard_points(gear)]
    return Check("hard points and lengths (Pinocchio joint placements)", "INFO", "", details=lines)


def _zero_pose(gear, p, ctx):
    """The URDF is written assembled, so q = 0 should close every loop.  A source whose edit
    moves a link without moving the loop point (e.g. the xacro's l3: it writes the side-stay
    straight along A -> B) is not assembled at q = 0 but may still close elsewhere: a WARN if
    the loops close at theta_ov = 0 (the start of every analysis), else the loop that cannot."""
    from ..errors import AssemblyError
    name = "loops close in the file's zero pose (q = 0)"
    gaps = gear.closure_gaps(np.zeros(gear.nq))
    text = "gaps " + ", ".join(f"{cl.name} {d:.2e} m" for cl, d, _ in gaps)
    worst = max(gaps, key=lambda g: g[1])
    if worst[1] <= ZERO_POSE_TOL:
        return Check(name, "PASS", text)
    try:
        gear.assemble(theta_ov=0.0)           # closes from the zero pose, or says why not
    except AssemblyError as exc:
        return Check(name, "FAIL", text,
                     f"loop '{worst[0].name}' cannot close: its gap is {worst[1]:.4g} m in the file's zero pose "
                     f"and the loops do not close at theta_ov = 0 ({one_line(exc)})")
    # a gear at parameters set (gear.at(p)) keeps the file's zero pose with its links' lengths
    # changed: its gaps there are the edit's, not the file's
    whose = ("the parameters set leave the file's zero pose open" if gear.description is not
             getattr(gear, "root_description", gear.description) else "the file is not written assembled")
    return Check(name, "WARN", text,
                 f"{whose} (loop '{worst[0].name}' gap {worst[1]:.4g} m > "
                 f"{ZERO_POSE_TOL:g} m); the loops close at theta_ov = 0")


def _planar(gear, p, ctx):
    """A planar loop written as a full point closure has one redundant equation: the closure
    Jacobian (nc x nq) loses a rank there, and every assembly's Newton system is singular (or not
    square: nc + 1 != nq)."""
    _, Jc, _ = gear.closure_equations(np.zeros(gear.nq))
    s = np.linalg.svd(Jc, compute_uv=False)
    rank = int(np.sum(s > RANK_TOL * s[0])) if s.size else 0
    value = f"rank {rank} of {gear.nc} closure equations, {gear.nq} joints (1 degree of freedom needs {gear.nq - 1})"
    if rank < gear.nc or gear.nc != gear.nq - 1:
        cause = _redundant_cause(gear, rank)
        return Check("closure equations independent (one degree of freedom)", "FAIL", value, cause)
    return Check("closure equations independent (one degree of freedom)", "PASS", value)


def _redundant_cause(gear, rank):
    # the loop whose removal of one row restores the rank is the planar one lacking its attribute
    knee = gear.description.overcentre.knee
    for cl in gear.closures:
        if cl.basis is None:
            link = cl.link1 if cl.link1 != "strut" else cl.link2
            if link == gear.description.overcentre.upper_link or len(gear.closures) == 1:
                return f"loop '{cl.name}' is planar: add mlg:redundant_axis_of=\"{knee}\" to its <loop_joint>"
    free = [cl.name for cl in gear.closures if cl.basis is None]
    return (f"the closure equations have rank {rank} of {gear.nc}: a planar loop among "
            f"{', '.join(free) or 'the loops'} needs mlg:redundant_axis_of")


def _convention(gear, p, ctx):
    """theta_ov's sign means "which side the spring pulls to" (docs/model.md, "Sign of
    theta_ov"): a lock spring in tension must lengthen with theta_ov through the straight links,
    so that its tension pulls theta_ov down (below over-centre); one in compression (the nose
    gear's) must shorten.  A lock-knee axis negated in the file turns that round, and would end,
    after the whole search, in "the spring does not lock"."""
    spring = gear.description.roles.lock_spring
    if spring is None:
        return Check("lock-knee axis vs the over-centre convention", "SKIP", "-", "the gear has no lock spring")
    lengths = []
    for t in (-CONVENTION_STEP, CONVENTION_STEP):
        q = gear.assemble(theta_ov=t)
        a, b = gear.element_points(q, p)[spring.name]
        lengths.append(float(np.linalg.norm(a - b)))
    slope = (lengths[1] - lengths[0]) / (2 * math.degrees(CONVENTION_STEP))
    value = f"d(spring length)/d theta_ov = {slope * 1e3:+.3f} mm/deg at theta_ov = 0"
    stretch = 0.5 * (lengths[0] + lengths[1]) - spring.free_length.resolve(dict(zip(gear.param_names, p)))
    if stretch < 0.0:
        value += " (the spring in compression: shortening, it pushes theta_ov down)"
    if not slope * stretch > 0.0:
        return Check("lock-knee axis vs the over-centre convention", "FAIL", value,
                     f"the lock-knee axis is flipped against the over-centre convention: the lock spring "
                     f"'{spring.name}' pulls theta_ov up ({value}); negate the '{gear.description.overcentre.knee}' "
                     f"axis xyz")
    return Check("lock-knee axis vs the over-centre convention", "PASS", value)


def _closing(gear, p, ctx):
    from ..analysis import branches
    lo, hi = branches.closing_range(gear)
    ctx["range"] = (lo, hi)
    value = f"theta_ov from {_deg(lo)} to {_deg(hi)}"
    stop = gear.roles.stop_angle.value(p) if gear.roles.stop_angle.present else None
    if stop is not None:
        value += f"; stop angle {_deg(stop)}"
        if not lo + branches.END_MARGIN < stop < hi - branches.END_MARGIN:
            return Check("loops close over the analysed range", "FAIL", value,
                         f"the loops close only for theta_ov from {_deg(lo)} to {_deg(hi)}: the stop angle "
                         f"{_deg(stop)} lies outside")
    return Check("loops close over the analysed range", "PASS", value)


def _structural(gear, p, ctx):
    from ..analysis import branches
    from ..errors import NoEquilibriumError
    try:
        ts = branches.structural_angle(gear)
    except NoEquilibriumError as exc:
        # where the lock links are straight: the strut's angle there says how far from down-locked
        # (the side-stay straight) they hold the gear
        where = ""
        try:
            q = gear.assemble(theta_ov=0.0)
            where = f"; with the lock links straight (theta_ov = 0) the strut is at theta1 = {_deg(gear.retraction_angle(q))}"
        except GearError:
            pass
        return Check("the side-stay straightens (structural angle)", "FAIL", "-",
                     f"the lock links cannot let the side-stay straighten ({exc}){where}")
    ctx["theta_s"] = ts
    lo, hi = ctx.get("range", (-math.inf, math.inf))
    value = f"theta_s = {_deg(ts)}"
    if not ts < hi - branches.END_MARGIN:
        return Check("the side-stay straightens (structural angle)", "FAIL", value,
                     f"the side-stay straightens at theta_ov = {_deg(ts)}, past where the loops stop closing "
                     f"({_deg(hi)})")
    return Check("the side-stay straightens (structural angle)", "PASS", value)


def _retracted(gear, p, ctx):
    from ..analysis import branches
    if "theta_s" not in ctx:
        return Check("the up-lock angle is reachable", "SKIP", "-", "needs the structural angle")
    if not gear.roles.retracted_angle.present:
        return Check("the up-lock angle is reachable", "SKIP", "-", "the gear has no <mlg:uplock>")
    t1 = branches.retracted_angle(gear, p)
    try:
        t = branches.overcentre_at_theta1(gear, t1)
    except GearError as exc:
        return Check("the up-lock angle is reachable", "FAIL", f"theta1_retracted = {_deg(t1)}",
                     f"the up-lock angle theta1_retracted = {_deg(t1)} is not reachable: {exc}")
    return Check("the up-lock angle is reachable", "PASS", f"theta1_retracted = {_deg(t1)} at theta_ov = {_deg(t)}")


def _lock(gear, p, ctx):
    from ..analysis import branches
    from ..errors import NoEquilibriumError
    if "theta_s" not in ctx:
        return Check("the spring locks (F_u = 0, M_act = 0)", "SKIP", "-", "needs the structural angle")
    p0 = _unloaded(gear, p)
    try:
        x, _ = branches.lock(gear, p0, ctx["theta_s"])
    except NoEquilibriumError as exc:
        return Check("the spring locks (F_u = 0, M_act = 0)", "FAIL", "-", str(exc))
    return Check("the spring locks (F_u = 0, M_act = 0)", "PASS", f"theta_ov0 = {_deg(gear.overcentre_angle(x))}")


def _locked_state(gear, p, ctx, state):
    """A locked state the file declares (``<mlg:locked_state>``): the lock links assemble on its
    stop from the strut angle ``near`` and press on it (stop reaction >= 0) with F_u = 0, M_act =
    0, so that the analyses of that state start from a lock that holds."""
    from ..errors import AssemblyError
    from ..model import statics
    name = _locked_name(state)
    p0 = _unloaded(gear, p)
    values = dict(zip(gear.param_names, p0))
    near, stop = state.near.resolve(values), state.stop.lower.resolve(values)
    try:
        q = gear.assemble(theta1=near, mode="below")
    except AssemblyError as exc:
        return Check(name, "FAIL", "-", f"the lock links of '{state.name}' do not assemble below over-centre near "
                                        f"theta1 = {_deg(near)} ({one_line(exc)})")
    st = statics.stop_state(gear, p0, stop, seed=q)
    value = (f"theta1 = {_deg(gear.retraction_angle(st.x))}, theta_ov = {_deg(stop)} on {state.stop.name}, "
             f"stop reaction {st.stop_reaction:.4g} N*m")
    if not st.stop_reaction >= 0.0:
        return Check(name, "FAIL", value, f"the lock links of '{state.name}' do not press on their stop "
                                          f"{state.stop.name} at F_u = 0, M_act = 0 (stop reaction "
                                          f"{st.stop_reaction:.4g} N*m < 0): the state does not hold")
    return Check(name, "PASS", value)


def _locked_name(state) -> str:
    return f"locked state {state.name} holds on its stop (F_u = 0, M_act = 0)"


def _unloaded(gear, p):
    """p with the unlock force and the retraction moment set to 0."""
    p0 = np.array(p, float)
    for role in (gear.roles.unlock_force, gear.roles.retraction_moment):
        if role.present and role.index is not None:
            p0[role.index] = 0.0
    return p0


#: the cause's tail of the paper-model WARN, left off where the caller says it in its own words
_PAPER_TAIL = " (the exact model still runs)"


def _paper(gear, p, ctx):
    from ..model import PaperModel
    if gear.description.paper_frame_euler is None:
        return Check("the paper model can be built", "SKIP", "-",
                     f"the gear has no <mlg:paper_frame>: the paper's formulation needs one{_PAPER_TAIL}")
    try:
        PaperModel.load(ctx["path"], xacro_args=ctx["xacro_args"]).at(ctx["p"])
    except GearError as exc:
        return Check("the paper model can be built", "WARN", "-",
                     f"{one_line(exc)}{_PAPER_TAIL}")
    return Check("the paper model can be built", "PASS", "built")


#: the checks, in order: each one's preconditions come before it
CHECKS = (_geometry, _zero_pose, _planar, _convention, _closing, _structural, _retracted, _lock, _paper)
_NAMES = {_geometry: "hard points and lengths", _zero_pose: "loops close in the file's zero pose (q = 0)",
          _planar: "closure equations independent (one degree of freedom)",
          _convention: "lock-knee axis vs the over-centre convention", _closing: "loops close over the analysed range",
          _structural: "the side-stay straightens (structural angle)", _retracted: "the up-lock angle is reachable",
          _lock: "the spring locks (F_u = 0, M_act = 0)", _paper: "the paper model can be built"}


def _plan(gear) -> list[tuple]:
    """(check, name) in order: ``CHECKS``, with one check per locked state of the lock links that
    the file declares after the spring's lock (a gear whose locked states are implicit, the main
    gear, has none: its stop is the lock the other checks test)."""
    plan = [(fn, _NAMES[fn]) for fn in CHECKS]
    declared = [s for s in gear.description.locked_states.values() if not s.implicit and s.kind == "lock_links"]
    at = CHECKS.index(_lock) + 1
    plan[at:at] = [(functools.partial(_locked_state, state=s), _locked_name(s)) for s in declared]
    return plan


def run_checks(gear, p, path=None, xacro_args=None) -> list[Check]:
    """Every check of ``mlg check`` on a loaded gear at the parameters p (SI).  A check whose
    preconditions failed is SKIP; a GearError inside a check is its FAIL, with that line."""
    # the paper model is built from the file the gear was built from (a --set routed to the xacro
    # source is an arg of it there), falling back on what the caller names
    root = getattr(gear, "root_description", None)
    if root is not None and root.source_path:
        path, xacro_args = root.source_path, dict(root.xacro_args) or None
    ctx = {"path": path, "xacro_args": xacro_args, "p": p}
    # the gear at p's geometry: a geometric --set (l4, a deflection) is checked as the gear it
    # builds, the same gear and the same checks as the xacro arg of the same quantity
    try:
        gear = gear.at(p)
    except GearError as exc:
        return [Check("the gear builds at the parameters set", "FAIL", "-", one_line(exc))]
    out = []
    failed = False
    for fn, name in _plan(gear):
        if failed and fn not in (_geometry, _paper):
            out.append(Check(name, "SKIP", "-", "an earlier check failed"))
            continue
        try:
            c = fn(gear, p, ctx)
        except GearError as exc:
            c = Check(name, "FAIL", "-", one_line(exc))
        except (ArithmeticError, np.linalg.LinAlgError) as exc:   # a singular solve or an overflow, not named
            c = Check(name, "FAIL", "-",
                      f"numerical failure ({type(exc).__name__}: {one_line(exc)})")
        out.append(c)
        failed = failed or c.status == "FAIL"
    return out


def preflight(gear, p, path=None, xacro_args=None) -> str | None:
    """``mlg check``'s checks without the printout, for a command about to start a long run
    (``mlg analyze``): raise CheckFailed with the first failure's cause (the check named), and
    return why the paper model cannot be built (its WARN, or its SKIP for a gear without
    <mlg:paper_frame>), or None if it can."""
    checks = run_checks(gear, p, path, xacro_args)
    first = next((c for c in checks if c.status == "FAIL"), None)
    if first is not None:
        raise CheckFailed(f"the gear fails mlg check ({first.name}): {first.cause}")
    paper = next((c for c in checks if c.name == _NAMES[_paper] and c.status in ("WARN", "SKIP")), None)
    return None if paper is None else paper.cause.removesuffix(_PAPER_TAIL)


@dataclass(frozen=True)
class CheckJob:
    source: GearSource


def run(job: CheckJob) -> list[Check]:
    """Every check of the job's gear, printed; raise CheckFailed with the first failure's cause."""
    try:
        loaded = load_gear(job.source)
    except GearError as exc:
        print(format_checks([Check("the gear loads", "FAIL", "-", one_line(exc))]), flush=True)
        raise CheckFailed(one_line(exc)) from None
    if loaded.values_read:                         # the values as read, in their units, first
        print(loaded.values_read, flush=True)
    checks = run_checks(loaded.gear, loaded.p, job.source.urdf, job.source.xacro_args or None)
    print(format_checks(checks), flush=True)
    first = next((c for c in checks if c.status == "FAIL"), None)
    if first is not None:
        raise CheckFailed(first.cause)
    return checks
