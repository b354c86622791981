"""``mlg info``: the model in words: links, joints, loops, force elements, roles, parameters."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import GearError, one_line
from ..model.points import PLANAR_GAP_TOL


def _fmt_vec(v) -> str:
    return "(" + ", ".join(f"{x:+.4g}" for x in np.asarray(v, float)) + ")"


def _fmt_ref(ref, desc) -> str:
    if ref.parameter is None:
        return f"{ref.constant:g}"
    prm = desc.parameters[ref.parameter]
    unit = "" if prm.unit == "1" else f" {prm.unit}"          # "1": a pure number
    return f"{ref.parameter} (= {prm.display_value():g}{unit})"


def _loop_gaps(gear, p) -> list[tuple[str, list[float] | None]]:
    """(state, the 3-D gap (m) of each loop there, or None where it does not assemble) at the
    down-lock (the stop) and at the up-lock: a planar loop's gap is the component its equations
    drop, and for a geometry off its plane it grows with the strut angle."""
    roles = gear.roles
    states = []
    if roles.stop_angle.present:
        t = roles.stop_angle.value(p)
        states.append((f"theta_ov = {math.degrees(t):g} deg (the stop)", (t, None, None)))
    else:
        states.append(("theta_ov = 0 deg", (0.0, None, None)))
    if roles.retracted_angle.present:
        t = roles.retracted_angle.value(p)
        states.append((f"theta1 = {math.degrees(t):g} deg (the up-lock)", (None, t, "above")))
    out = []
    for label, (theta_ov, theta1, mode) in states:
        try:
            # unchecked assembly: show the gap of a gear that the planarity check refuses
            q = gear._assemble(theta_ov, theta1, mode, None, 1e-12, 50)
            out.append((label, [d for _, d, _ in gear.closure_gaps(q)]))
        except GearError:
            out.append((label, None))
    return out


def _locked_states(desc) -> list[str]:
    """The lines of the locked states the file declares (``<mlg:locked_state>``); none for a gear
    whose locked states are implicit (the main gear's down-lock and up-lock catch)."""
    declared = [s for s in desc.locked_states.values() if not s.implicit]
    if not declared:
        return []
    out = [f"\nlocked states ({len(declared)}; the analyses take one by name, default {declared[0].name}):"]
    for s in declared:
        if s.kind == "lock_links":
            where = f"lock links on stop {s.stop.name}, assembled near theta1 = {_fmt_ref(s.near, desc)}"
        else:
            where = f"up-lock catch at theta1 = {_fmt_ref(s.angle, desc)}"
        out.append(f"  {s.name}: {where}; unlocks toward {s.unlocks_toward}")
    return out


def model_summary(gear, p: np.ndarray) -> str:
    """The text of ``mlg info`` for a ``Gear`` at the parameters p (SI)."""
    desc = gear.description
    try:
        robot = ET.fromstring(desc.xml).get("name", "?")
    except ET.ParseError:
        robot = "?"
    args = " ".join(f"{k}:={v}" for k, v in sorted(desc.xacro_args.items()))
    source = f"{desc.path}" + (f" with {args}" if args else "") + (f" (sha256 {desc.sha256[:12]})" if desc.sha256 else "")
    out = [f"gear '{robot}' from {source}",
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
    gaps = _loop_gaps(gear, p)
    for i, cl in enumerate(gear.closures):
        kept = ("3 equations (x, y, z of the point closure)" if cl.basis is None else
                f"{cl.n_equations} equations (in-plane; the component along the "
                f"'{cl.redundant_axis_of}' axis is implied and dropped)")
        out.append(f"  {cl.name}: {cl.link1} <-> {cl.link2}, {kept}")
        at = ", ".join(f"{'(does not assemble)' if g is None else f'{g[i]:.2g} m'} at {state}" for state, g in gaps)
        line = f"    gap (3-D distance between its two points): {at}"
        if cl.basis is not None:
            line += f"; tolerance on this dropped component {PLANAR_GAP_TOL:.0e} m"
            if any(g is not None and not g[i] <= PLANAR_GAP_TOL for _, g in gaps):
                line += " -- EXCEEDED: the geometry is not planar, the analyses refuse this gear"
        out.append(line)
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
    if desc.uplock is not None:
        out.append(f"  up-lock on {desc.uplock.joint} at {_fmt_ref(desc.uplock.angle, desc)}")
    lf = desc.gravity_load_factor
    factor = "" if lf is None else f" times the load factor {_fmt_ref(lf, desc)}"
    out.append(f"  gravity {_fmt_vec(desc.gravity)} m/s^2{factor}")
    out += _locked_states(desc)
    roles = gear.roles
    out.append("\nroles (what the analyses use each parameter for):")
    for field in ("unlock_force", "retraction_moment", "stop_angle", "retracted_angle", "spring_stiffness",
                  "spring_free_length", "spring_lower_attachment", "spring_upper_attachment"):
        r = getattr(roles, field)
        shown = r.parameter if r.parameter else (f"{r.constant:g} (constant)" if r.constant is not None else "(none)")
        out.append(f"  {r.what:<46} {shown}")
    out.append(f"\nparameters ({len(gear.param_names)}; --set NAME=VALUE, a bare number in the unit shown "
               f"first, or with a unit):")
    w = max(len(n) for n in gear.param_names)
    for i, name in enumerate(gear.param_names):
        prm = desc.parameters[name]
        v = float(p[i])
        if prm.unit == "deg":
            shown = f"{math.degrees(v):g} deg ({v:.6g} rad)"
        elif prm.unit == "1":                     # a pure number (a load factor): no unit to show
            shown = f"{v:g}"
        else:
            shown = f"{v:g} {prm.si_unit}"
        changed = "  [set]" if v != prm.value else ""
        mn = "" if prm.minimum is None else (f"min {math.degrees(prm.minimum):g} deg" if prm.unit == "deg"
                                             else f"min {prm.minimum:g} {prm.si_unit}")
        out.append(f"  {name:<{w}}  {shown:<28}  {mn:<12}  {prm.description}{changed}")
    out += xacro_args_summary(desc)
    return "\n".join(out)


def xacro_args_summary(desc) -> list[str]:
    """The lines listing the xacro args of the gear's source (its own .xacro, or the bundled
    gear's for the bundled URDF): name, value (the default, or as set), unit, range."""
    from ..model.xacro_source import arg_declarations, read_source, source_of
    src = source_of(desc)
    if src is None:
        return ["\nxacro args: none (the gear has no xacro source; --arg needs --urdf SRC.xacro)"]
    path, set_args = src
    try:
        decls = arg_declarations(read_source(path), path)
    except GearError as exc:
        return [f"\nxacro args: {one_line(exc)}"]
    out = [f"\nxacro args of {path} ({len(decls)}; --arg NAME=VALUE, a bare number in the unit shown, "
           f"or with a unit):"]
    w = max((len(n) for n in decls), default=1)
    for d in decls.values():
        value = set_args.get(d.name, d.default)
        unit = "" if d.unit in (None, "1") else d.unit
        kind = {"bool": "true/false", "text": "text"}.get(d.kind, "" if d.unit else "(no unit declared)")
        rng = d.range_text()
        shown = f"{value} {unit}".strip() if d.kind == "number" else f"{value}"
        changed = "  [set]" if d.name in set_args else ""
        default = "" if d.name not in set_args else f"  (default {d.default})"
        out.append(f"  {d.name:<{w}}  {shown:<18}  {kind:<10}  {rng}{default}{changed}")
    return out
