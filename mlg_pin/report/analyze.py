"""``mlg analyze``: run the analyses on the exact and the paper model and write the outputs.

DIR is checked and locked before any work; everything is first written into a private staging
directory inside DIR, then committed into DIR as one unit (a journal, ``summary.json`` moved
last; ``mlg_pin.files``), so an interrupted run leaves the old outputs or the new ones, never a
mix; the worker processes die with the run (``mlg_pin.workers``).  ``summary`` turns one model's
``Analysis`` into the JSON summary (units in the key names).
"""
from __future__ import annotations

import functools
import json
import math
import os
import time

from .. import paper
from ..analysis.study import STEPS, Analysis, analyze
from . import figures
from ..files import OutputDir, Staging, json_text, write_json, write_text

def _unit_key(unit: str) -> str:
    """An SI unit as a JSON key suffix: 'N/m' -> 'N_per_m', 'N*m' -> 'Nm', '1' -> ''."""
    return {"N*m": "Nm", "1": ""}.get(unit, unit.replace("/", "_per_"))


def _si_unit(model, name: str) -> str:
    """The SI unit of one of the model's parameters ('' if the model does not say)."""
    desc = getattr(model, "description", None)
    par = None if desc is None else desc.parameters.get(name)
    return "" if par is None else par.si_unit


def gear_identity(model) -> dict:
    """Which gear was analysed: the URDF's robot name and file (``bundled`` for urdf/mlg.urdf)."""
    import re
    from ..model.exact import is_bundled
    desc = getattr(model, "description", None)
    path = "" if desc is None else str(desc.path)
    m = re.search(r"<robot\b[^>]*\bname\s*=\s*[\"']([^\"']*)[\"']", getattr(desc, "xml", "") or "")
    bundled = bool(path) and is_bundled(path)
    return dict(robot_name=m.group(1) if m else "", urdf_file=os.path.basename(path),
                urdf=("bundled urdf/mlg.urdf" if bundled else os.path.abspath(path)) if path else "", bundled=bundled,
                # provenance: the model file's bytes and, for a .xacro source, the args it was expanded with
                sha256=getattr(desc, "sha256", "") or "", xacro_args=dict(getattr(desc, "xacro_args", {}) or {}))


def _hold_dict(h, model) -> dict:
    """A hold-force curve (``HoldCurve.as_dict``) with the units said: the swept parameter's unit
    and the fit's slope unit (N per that unit)."""
    d = h.as_dict()
    u = _si_unit(model, h.parameter)
    d["parameter_unit"] = u                      # of ``values``
    d["limit_points"] = [dict(lp, value_unit=u) for lp in d["limit_points"]]
    lf = d.get("linear_fit")
    if lf is not None:
        d["linear_fit"] = dict(slope=lf["slope"], slope_unit=f"N per {u}" if u else "N per SI unit",
                               intercept_N=lf["intercept"], r_squared=lf["r_squared"])
    return d


def sensitivity_json(sensitivity: dict, model) -> dict:
    """d F_uc / d parameter (N per the parameter's SI unit), keyed '<name>_N_per_<unit>' (the
    unit the URDF declares: 'k_N_per_N_per_m', 'l_u_N_per_m'); parameters it does not depend on
    are left out."""
    def key(name):
        u = _si_unit(model, name)
        return f"{name}_N" if u == "1" else f"{name}_N_per_{_unit_key(u) if u else 'SI_unit'}"
    return {key(k): v for k, v in sensitivity.items() if v != 0.0}


def down_locked(model, stop) -> dict:
    """The down-locked state (``statics.stop_state`` at M_act = 0, F_u = 0) in the summary's layout:
    the state named with its loads, and the residual said in units."""
    import numpy as np
    roles = model.roles
    p = model.parameter_vector(**{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})
    F = model.residual(stop.x, p) + stop.stop_reaction * model.stop_column(stop.x)
    return dict(
        name="down-locked: resting on the stops at M_act = 0, F_u = 0",
        overcentre_angle_deg=math.degrees(model.overcentre_angle(stop.x)),
        theta1_deg=math.degrees(model.retraction_angle(stop.x)),
        retraction_moment_Nm=roles.retraction_moment.value(p), unlock_force_N=roles.unlock_force.value(p),
        stop_reaction_Nm=stop.stop_reaction,
        # |F(x; p) + r * stop column|: one 2-norm over rows of different units (generalized forces
        # in N*m or N, closures in m or rad), hence also the two groups apart
        residual_norm_mixed_SI=stop.residual_norm,
        force_residual_norm_Nm_or_N=float(np.linalg.norm(F[model.force_rows])),
        closure_residual_norm_m_or_rad=float(np.linalg.norm(F[model.geometry_rows])))


def summary(a: Analysis, model) -> dict:
    """The JSON summary of one model's analysis (units in the key names, or a ``*_unit`` key next to
    the number); ``model`` the model that was analysed."""
    cu = a.cusps["above"]
    out = dict(
        model=a.name,
        gear=gear_identity(model),
        structural_angle_deg=math.degrees(a.structural_angle),
        overcentre_angle_at_theta1_zero_deg=math.degrees(a.overcentre_at_theta1_zero),
        initial_overcentre_angle_deg=math.degrees(a.initial_overcentre_angle),
        initial_lock_stiffness_Nm_per_rad=a.lock_stiffness,
        critical_unlock_force_N=cu.critical_unlock_force,
        critical_unlock_angle_deg=math.degrees(cu.critical_unlock_angle),
        critical_unlock_moment_Nm=cu.retraction_moment,
        critical_unlock_operating_angle_deg=None if a.operating_angle is None else math.degrees(a.operating_angle),
        # d F_uc / d parameter, in N per the parameter's SI unit (named in the key)
        critical_unlock_force_sensitivity=sensitivity_json(cu.sensitivity, model),
        below_cusp_unlock_force_N=a.cusps["below"].critical_unlock_force if "below" in a.cusps else None,
        locked_region_N=dict(lower=a.edges["below"], upper=a.edges["above"]),
        region_boundaries_N=a.boundaries,
        cases=[c.as_dict() for c in a.cases],
        cycle={k: v.as_dict() for k, v in a.cycle.positions.items()},
        cycle_fold_up=_fold_position(a.cycle.fold_up, "FP_u"),
        # where the extension's snap at FP_u lands: on the stops, still at FP_u's moment (not the
        # down-locked state at M_act = 0 below, nor cycle.D1_on_stops)
        cycle_stop=dict(a.cycle.stop.as_dict(), name="on the stops after the extension snap at FP_u"),
        table2=[dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l, critical_unlock_force_N=c.critical_unlock_force,
                     critical_unlock_angle_deg=math.degrees(c.critical_unlock_angle)) for (k, l_u, s_l), c in a.table2],
        hold_force=[_hold_dict(h, model) for h in a.hold_curves],
        timings_s=a.timings,
    )
    if a.stop is not None:
        out["down_locked"] = down_locked(model, a.stop)
    if a.geometry is not None:
        out["geometry_study"] = geometry_json(a.geometry, model)
    return out


def geometry_json(study: dict, model) -> dict:
    """The deflection study: per geometric parameter, its SI unit, what it is, and each point."""
    out = {}
    for name, pts in study.items():
        unit = _si_unit(model, name)
        out[name] = dict(unit=unit, description=model.description.parameters[name].description,
                         points=[pt.as_dict(unit) for pt in pts])
    return out


def geometry_markdown(s: dict) -> list[str]:
    """The deflection study's table: each parameter's values against the file's gear."""
    study = s.get("geometry_study")
    if not study:
        return []
    L = ["## The lock against the geometry (deflection study)", "",
         "Beyond the paper, after Knowles et al. (Nonlinear Dynamics 2013): the lock re-solved on the gear "
         "with the airframe point A deflected along each axis (its fold axis kept on the line O-A) and with "
         "the side-stay plane turned about OA (`mlg_pin.analysis.geometry_study`; each row a converged solve "
         "at that geometry). Band: the unlock force at the locked band's edges theta_ov = -theta_s / +theta_s.",
         "", "| parameter | value | F_uc kN | cusp angle deg | theta_ov0 deg | band kN (below / above) | "
         "theta_s deg |", "|---|---|---|---|---|---|---|"]
    for name, block in study.items():
        unit = block["unit"]
        for pt in block["points"]:
            v = pt[f"value_{unit}"]
            shown = f"{math.degrees(v):+.2f} deg" if unit == "rad" else f"{v * 1e3:+.2f} mm" if unit == "m" else f"{v:g} {unit}"
            if pt.get("failure"):          # no lock or no cusp at this geometry: why, not numbers
                L.append(f"| {name} | {shown} | — | — | — | — | — ({pt['failure']}) |")
                continue
            L.append(f"| {name} | {shown} | {pt['critical_unlock_force_N'] / 1e3:.4f} | "
                     f"{pt['critical_unlock_angle_deg']:.2f} | {pt['initial_overcentre_angle_deg']:.3f} | "
                     f"{pt['locked_band_below_N'] / 1e3:.4f} / {pt['locked_band_above_N'] / 1e3:.4f} | "
                     f"{pt['structural_angle_deg']:.3f} |")
    return L + [""]


def _fold_position(f, name: str) -> dict:
    """A fold of the cycle in the layout of its positions (``cycle.Position.as_dict``)."""
    return dict(name=name, theta1_deg=math.degrees(f.theta1), overcentre_angle_deg=math.degrees(f.theta_ov),
                retraction_moment_Nm=f.retraction_moment, unlock_force_N=f.unlock_force)


def save_branches(st: Staging, a: Analysis, prefix: str, model=None) -> list[str]:
    """Every traced branch as continuation's JSON + NPZ pair (``continuation.Branch.load``), with
    the model's provenance (file, sha256, xacro args) in its metadata."""
    from ..units import branch_units
    names = []
    origin = {} if model is None else {**model.provenance(), "made_by": "mlg analyze"}

    def save(br, name):
        if br is None:
            return
        br.metadata = {**br.metadata, **origin}
        if model is not None:                    # units: every number of the file labelled (as mlg trace's)
            br.units = branch_units(model, br)
        br.save(st.path(os.path.join("branches", f"{prefix}{name}")))
        names.append(f"branches/{prefix}{name}")

    save(a.cycle.above_branch, "cycle_above_Fu6kN")
    save(a.cycle.below_branch, "cycle_below_Fu0")
    save(a.cycle.extension_branch, "cycle_above_Fu0_extension")
    for c in a.cases:
        for piece, br in c.branches.items():
            save(br, f"case_{c.unlock_force / 1e3:g}kN_{piece}")
    for side, br in a.loci.items():
        save(br, f"fold_locus_{side}")
    for h in a.hold_curves:
        save(h.branch, f"hold_force_vs_{h.parameter}")
    return names


def write_figures(st: Staging, a: Analysis, prefix: str, label: str, model=None) -> dict:
    figs = {}

    def go(name, fn, *args):
        path = st.path(f"{prefix}{name}.png")
        fn(*args, path, label)
        figs[name] = os.path.basename(path)

    go("cycle", figures.cycle_figure, a.cycle)
    figs["cases"] = os.path.basename(st.path(f"{prefix}cases.png"))
    figures.cases_figure(a.cases, st.path(f"{prefix}cases.png"), label, theta_s=a.structural_angle)
    go("fold_loci", figures.fold_loci_figure, a.loci, {k: v for k, v in a.cusps.items()}, a.edges)
    go("regions", figures.region_map_figure, a.boundaries, a.cases)
    go("table2", figures.table2_figure, a.table2_curves)
    go("hold_force", figures.hold_force_figure, a.hold_curves)
    if a.geometry is not None and model is not None:
        go("geometry", figures.geometry_figure, a.geometry,
           {n: _si_unit(model, n) for n in a.geometry})
    return figs


def _cusp_cell(t):
    if t is None:
        return "—"
    return f"{t['critical_unlock_force_N'] / 1e3:.3f} / {t['critical_unlock_angle_deg']:.1f}"


def _fmt(v, nd=2):
    return "—" if v is None else f"{v:.{nd}f}"


def _region(r: str | None) -> str:
    return "—" if not r else r.replace("_", ", ")


def _slope_unit(h: dict) -> str:
    lf = h.get("linear_fit") or {}
    return lf.get("slope_unit") or "N per SI unit of the parameter"


#: the markers ``merge_optimization`` replaces the optimization block between
OPTIMIZATION_BEGIN, OPTIMIZATION_END = "<!-- BEGIN optimization -->", "<!-- END optimization -->"


def _answers(s: dict, sp: dict | None) -> list[str]:
    """The report's opening: the answers, in units."""
    F, b = s["critical_unlock_force_N"], s["region_boundaries_N"]
    op = s.get("critical_unlock_operating_angle_deg")
    L = ["## Answers (exact model)", ""]
    item = (f"- **Critical unlock force F_uc = {F / 1e3:.3f} kN**, at **theta_ov = "
            f"{s['critical_unlock_angle_deg']:.2f} deg**: the cusp of the fold locus above over-centre (M_act = "
            f"{s['critical_unlock_moment_Nm'] / 1e3:.3f} kN·m). With F_u above it the retraction unlocks without a "
            f"snap; from {b['above_edge'] / 1e3:.3f} kN up to it it snaps at a fold on the way.")
    if op is not None:
        item += f" At M_act = 0 this force holds the lock links at theta_ov = {op:.2f} deg."
    if sp is not None:
        item += (f" Paper model: {sp['critical_unlock_force_N'] / 1e3:.3f} kN at "
                 f"{sp['critical_unlock_angle_deg']:.2f} deg.")
    L.append(item)
    item = (f"- **Lock ability theta_ov0 = {s['initial_overcentre_angle_deg']:.2f} deg**: where the lock spring alone "
            f"holds the lock links (F_u = 0, M_act = 0, stops removed); lock stiffness "
            f"{s['initial_lock_stiffness_Nm_per_rad']:.1f} N·m/rad.")
    if sp is not None:
        item += f" Paper model: {sp['initial_overcentre_angle_deg']:.2f} deg."
    L.append(item)
    d = s.get("down_locked")
    if d:
        L.append(f"- **Down-locked on the stops** (M_act = {d.get('retraction_moment_Nm', 0.0) / 1e3:g} kN·m, "
                 f"F_u = {d.get('unlock_force_N', 0.0) / 1e3:g} kN): theta1 = {d['theta1_deg']:.3f} deg, theta_ov = "
                 f"{d['overcentre_angle_deg']:.2f} deg, stop reaction **{d['stop_reaction_Nm']:.1f} N·m**.")
    L += ["- **The six unlock cases** (F_u held, M_act raised from 0 until the gear is retracted):", "",
          "| F_u (kN) | region, exact model | paper model | paper |", "|---|---|---|---|"]
    for i, c in enumerate(s["cases"]):
        f = c["unlock_force_N"]
        pm = None if sp is None else sp["cases"][i]["region"]
        L.append(f"| {f / 1e3:g} | **{_region(c['region'])}** | {_region(pm)} | {_region(paper.CASE_REGIONS.get(f))} |")
    L += ["", ("Regions over F_u (exact model): below, unlocked < "
               f"{b['below_cusp'] / 1e3:.3f} kN < below, incomplete < {b['below_edge'] / 1e3:.3f} kN < locked < "
               f"{b['above_edge'] / 1e3:.3f} kN < above, incomplete < {b['above_cusp'] / 1e3:.3f} kN < above, "
               "unlocked."), ""]
    # merge_optimization (``mlg optimize`` into this folder) replaces this block in place
    L += [OPTIMIZATION_BEGIN, "- **Optimized lock spring**: not run (`mlg optimize --out` this folder adds it here).",
          OPTIMIZATION_END, ""]
    return L


def glossary(s: dict) -> list[str]:
    """The report's terms, one line each, with the paper's definitions (Yin et al. 2017, Secs. II-IV)."""
    ts = s.get("structural_angle_deg")
    band = "" if ts is None else f" (|theta_ov| < theta_s = {ts:.2f} deg here)"
    return ["## Terms", "",
            "- **F_u**: the unlock actuator's force (N, shown in kN), pushing between the upper side-stay and the "
            "lower lock link; it drives the lock links up, past over-centre, to unlock the gear.",
            "- **F_uc**: the critical unlock force, the least F_u with which the retraction unlocks without a snap "
            "(the cusp where the two folds above over-centre merge): the unlock actuator's sizing.",
            "- **M_act**: the retraction actuator's moment (N·m, shown in kN·m) about the strut's hinge axis OX; "
            "positive retracts the gear.",
            "- **theta_ov**: the over-centre angle between the two lock links (deg); 0 with the links in line, "
            "< 0 below over-centre (towards the stops: locked side), > 0 above (unlocked side).",
            "- **theta1**: the main strut's retraction angle about OX (deg); 0 deployed, positive retracting, "
            + (f"{s['cycle']['U4']['theta1_deg']:.0f} deg" if "U4" in s.get("cycle", {}) else "its angle")
            + " at the up-lock (retracted).",
            "- **theta_s**: theta_ov where the side-stay is straight; **theta_ov0**: where the spring alone holds "
            "the links (F_u = 0, M_act = 0, no stops): the lock ability.",
            "- **FP** (fold point): where an equilibrium branch turns back and a stable state meets an unstable one; "
            "a load moving past it makes the lock links snap. FP_u^1 / FP_u^2: the two folds above over-centre "
            "(a rising M_act snaps at FP_u^1, a falling one at FP_u^2; FP_u of the cycle at F_u = 0); FP_d below.",
            "- **D1-D4, U1-U4**: the cycle's positions (paper Fig. 6), lock links below (D) or above (U) "
            "over-centre; D2 is where the extension's snap from FP_u would land without the stops.",
            "- **above over-centre, completely unlocked** (short: above, unlocked; `above_unlocked`): F_u >= F_uc; "
            "the gear retracts smoothly, links folding up.",
            "- **above over-centre, incompletely unlocked** (above, incomplete; `above_incomplete`): the links are "
            "above over-centre, but the retraction moves the gear little until M_act passes FP_u^1, where the links "
            "snap up; then it retracts.",
            "- **completely locked** (locked; `locked`): F_u leaves the lock links in the band where the side-stay is "
            f"near straight{band}; the moment needed to retract grows without bound: the gear never retracts.",
            "- **below over-centre, incompletely unlocked** (below, incomplete; `below_incomplete`): as the above one "
            "but the links fold downwards after a snap: not possible in the real gear, the stops prevent it.",
            "- **below over-centre, completely unlocked** (below, unlocked; `below_unlocked`): the links fold "
            "downwards without a snap: not possible in the real gear either (the stops).", ""]


def _differences(s: dict, sp: dict | None) -> list[str]:
    """Where the paper's numbers differ from ours, with the reasons docs/paper-comparison.md found
    for the bundled gear (for another gear only the numbers: the reasons were not checked there)."""
    bundled = (s.get("gear") or {}).get("bundled", False)
    P = s["paper"]

    def pm(key):
        return "" if sp is None else f" (paper model {sp[key]:.2f} deg)"

    def add(fact: str, reason: str) -> None:
        """One difference: the numbers always, the reason only where it was checked (bundled)."""
        L.append(fact + (" " + reason if bundled else ""))
    L = ["## Where the paper differs, and why", "",
         "Explained and tested in `docs/paper-comparison.md` (mlg-pin's source tree)"
         + ("." if bundled else "; its explanations are for the bundled gear, not checked for this one."), ""]
    ang, pang = s["critical_unlock_angle_deg"], P["critical_unlock_angle_deg"]
    item = (f"- **Critical unlock angle: {pang:g} deg in the paper, {ang:.2f} deg here**"
            f"{pm('critical_unlock_angle_deg')}.")
    if bundled:
        op = s.get("critical_unlock_operating_angle_deg")
        item += (f" In {'both models' if sp is not None else 'the exact model'} the cusp is a smooth maximum of "
                 "F_u(theta_ov) on the fold locus near 64 deg. The paper's value is close to theta_ov at theta1 = 0 "
                 "in the paper's own formulation"
                 + ("" if sp is None else f" ({sp['overcentre_angle_at_theta1_zero_deg']:.2f} deg)")
                 + ", where its unsigned eta (eq. 3) has a corner; but the force balance keeps M_act smooth there and "
                 "the cusp does not sit on it. The other reading, theta_ov at M_act = 0 under the critical force, is "
                 + (f"{op:.2f} deg: closer, still off." if op is not None else "not found."))
    L.append(item)
    if len(s["hold_force"]) == 3:
        h = s["hold_force"][2]
        n_lp, fit = len(h["limit_points"]), h.get("linear_fit")
        if n_lp != 2:
            item = (f"- **F_u holding theta_ov = 0 against {h['parameter']}: {n_lp or 'no'} limit "
                    f"point{'' if n_lp == 1 else 's'} here, two in the paper (Fig. 11).**")
            if fit:
                item += f" A linear fit has R^2 = {fit['r_squared']:.3f}."
            add(item, "The curve rises monotonically over the paper's range; neither reference point for s_l "
                      "(P or the lock knee) produces the limit points, in either model: left open.")
    th0, pth0 = s["initial_overcentre_angle_deg"], P["initial_overcentre_angle_deg"]
    add(f"- **Lock ability theta_ov0: {pth0:g} deg in the paper, {th0:.2f} deg here**"
        f"{pm('initial_overcentre_angle_deg')}.",
        "Here s_l is measured from P, the only reading of the spring's attachment that locks near -45 deg "
        "at all; no reading reaches -45 +/- 3 deg (`docs/calibration.md`).")
    F, pF = s["critical_unlock_force_N"], P["critical_unlock_force_N"]
    add(f"- **Critical unlock force: {pF / 1e3:.3f} kN in the paper, {F / 1e3:.3f} kN here** "
        f"({100 * (F / pF - 1):+.1f} %, ours / paper - 1).",
        "This is the calibrated reading of the unlock actuator's attachment points; the appendix's literal "
        "reading gives 4.745 kN (`docs/calibration.md`).")
    for i, c in enumerate(s["cases"]):
        f, pr = c["unlock_force_N"], paper.CASE_REGIONS.get(c["unlock_force_N"])
        cp = None if sp is None else sp["cases"][i]["region"]
        for who, region, lr in (("exact model", c["region"], s["locked_region_N"]),
                                ("paper model", cp, None if sp is None else sp["locked_region_N"])):
            if region is not None and pr is not None and region != pr:
                item = (f"- **At F_u = {f / 1e3:g} kN the {who} is {_region(region)}, the paper "
                        f"{_region(pr)}**: the {who}'s locked band is "
                        f"{lr['lower'] / 1e3:.3f}-{lr['upper'] / 1e3:.3f} kN.")
                if bundled and who == "paper model":
                    item += " The paper model's projection of Table 1's Euler angles moves its region edges."
                L.append(item)
    t2 = [t["critical_unlock_angle_deg"] for t in s["table2"]]
    if t2:
        L.append(f"- **Table 2: the cusp angle moves with the spring here** ({t2[0]:.1f} to {t2[-1]:.1f} deg); the "
                 f"paper says it stays at {pang:g} deg. The critical force rises with the case in both.")
    item = (f"- **Structural angle** (theta_ov with the side-stay straight): {P['structural_angle_deg']:g} deg in the "
            f"paper, {s['structural_angle_deg']:.2f} deg here{pm('structural_angle_deg')}")
    item += (": the paper's value is that of its own projection of the frame (the paper model's)."
             if bundled and sp is not None else ".")
    L.append(item)
    return L + [""]


#: what each position of the cycle is (paper Figs. 5-6), for the report's table
CYCLE_WHAT = {
    "D1": "the lock without stops: F_u = 0, M_act = 0 (theta_ov0)",
    "U1": "unlocked: F_u raised at M_act = 0",
    "U2": "retracting: theta1 at 1/3 of the up-lock's",
    "U3": "retracting: theta1 at 2/3 of the up-lock's",
    "U4": "retracted, at the up-lock",
    "U4_released": "F_u released to 0 at the up-lock",
    "FP_u": "extension (M_act falling): the fold where the lock links snap down",
    "stop": "where that snap ends in the real gear: on the stops, still at FP_u's M_act",
    "D1_on_stops": "down-locked on the stops, M_act back to 0",
    "D2": "where the snap from FP_u would land without the stops: same M_act, below over-centre",
    "D3": "below over-centre (no stops): theta1 at 1/2 of the up-lock's",
    "D4": "below over-centre (no stops), at the up-lock",
}


def cycle_markdown(s: dict) -> list[str]:
    """The retraction cycle's positions in the order the gear meets them, FP_u and the stop state of
    the extension's snap among them, and how FP_u and D2 relate (two ends of one snap)."""
    cyc, fu, stp = dict(s["cycle"]), s["cycle_fold_up"], s["cycle_stop"]
    rows = [(k, cyc.pop(k)) for k in ("D1", "U1", "U2", "U3", "U4", "U4_released") if k in cyc]
    rows += [("FP_u", dict(fu, name="FP_u")), ("stop", dict(stp, name="stop"))]
    rows += [(k, cyc.pop(k)) for k in ("D1_on_stops", "D2", "D3", "D4") if k in cyc] + list(cyc.items())
    L = ["## Retraction cycle positions (exact model)", "",
         "In the order of the cycle (paper Figs. 4-6): unlock, retraction, release, extension. One sign convention "
         "throughout: theta_ov > 0 above over-centre, < 0 below.", "",
         "| position | what it is | theta1 deg | theta_ov deg | M_act kN·m | F_u kN | stop reaction N·m |",
         "|---|---|---|---|---|---|---|"]
    for k, v in rows:
        L.append(f"| {v['name']} | {CYCLE_WHAT.get(k, '')} | {v['theta1_deg']:.3f} | {v['overcentre_angle_deg']:.2f} | "
                 f"{v['retraction_moment_Nm'] / 1e3:.3f} | {v['unlock_force_N'] / 1e3:.3f} | "
                 f"{_fmt(v.get('stop_reaction_Nm'), 1)} |")
    d2 = s["cycle"].get("D2")
    snap = (f"Extension: the lock links snap at FP_u (M_act = {fu['retraction_moment_Nm'] / 1e3:.3f} kN·m, "
            f"theta_ov = {fu['overcentre_angle_deg']:.2f} deg, above over-centre), where the stable branch the gear "
            "follows ends.")
    if d2 is not None:
        snap += (f" FP_u and D2 (theta_ov = {d2['overcentre_angle_deg']:.2f} deg, below over-centre) are the two ends "
                 f"of that one snap, at the same M_act = {d2['retraction_moment_Nm'] / 1e3:.3f} kN·m and in the same "
                 "angle convention: the fold it starts from, and the stable state on the below branch where it would "
                 "land without the stops (the paper's Fig. 5). The real gear meets the stops first:")
    else:
        snap += " The real gear lands on the stops:"
    L += ["", snap + f" it ends on them at theta_ov = {stp['overcentre_angle_deg']:.2f} deg. That stop state is still "
          f"at FP_u's moment: M_act = {stp['retraction_moment_Nm'] / 1e3:.3f} kN·m, "
          f"F_u = {stp['unlock_force_N'] / 1e3:.3f} kN, "
          f"theta1 = {stp['theta1_deg']:.3f} deg, theta_ov = {stp['overcentre_angle_deg']:.2f} deg, stop reaction "
          f"{_fmt(stp.get('stop_reaction_Nm'), 1)} N·m; the down-locked state of the answers (M_act = 0) is "
          "another state, with its own reaction."]
    return L


def report_markdown(s: dict, sp: dict | None, figs: dict, figs_paper: dict | None, extra: str = "") -> str:
    """report.md: the answers first (in units), then where the paper differs and why, then every
    observable against the paper, the figures and the cycle."""
    rows = [
        ("theta_ov with the side-stay straight (locked-region edge), deg", math.degrees(paper.STRUCTURAL_ANGLE),
         "structural_angle_deg", 2),
        ("initial over-centre angle theta_ov0 (F_u = 0, M_act = 0, no stops), deg",
         math.degrees(paper.INITIAL_OVERCENTRE_ANGLE), "initial_overcentre_angle_deg", 2),
        ("critical unlock force, kN", paper.CRITICAL_UNLOCK_FORCE / 1e3, "critical_unlock_force_N", 3),
        ("critical unlock angle, deg", math.degrees(paper.CRITICAL_UNLOCK_ANGLE), "critical_unlock_angle_deg", 2),
    ]
    gear = s.get("gear") or {}
    name = gear.get("robot_name") or gear.get("urdf_file") or "the gear"
    src = ("the bundled `urdf/mlg.urdf`" if gear.get("bundled") else f"`{gear['urdf']}`") if gear.get("urdf") else ""
    args = " ".join(f"{k}:={v}" for k, v in sorted((gear.get("xacro_args") or {}).items()))
    file_label = " ".join(x for x in (gear.get("urdf_file", ""), f"with {args}" if args else "") if x)
    lines = [f"# mlg-pin analysis report: {name}" + (f" ({file_label})" if file_label else ""), "",
             f"The paper's bifurcation analysis of the down-lock (Yin et al., J. Aircraft 2017, Secs. III-V) on "
             f"`{name}`{f' from {src}' if src else ''}, with the exact rigid-body model (URDF + Pinocchio)"
             + (" and the paper's own formulation (`mlg_pin.paper_model`)" if sp is not None else "")
             + ". Produced by `mlg analyze`. Signs: theta_ov > 0 above "
             "over-centre; a change in percent is new / old - 1 (negative: less).", ""]
    if s.get(SKIPPED):
        lines += [f"**The paper model was not run** on this gear, so every number below is the exact model's; "
                  f"the paper's formulation of it fails: {s[SKIPPED].rstrip('.')}.", ""]
    from .actuator import markdown as actuator_markdown
    lines += actuator_markdown(s.get("actuators") or [])       # the engineer's question first, if asked
    lines += _answers(s, sp)
    lines += glossary(s)
    lines += _differences(s, sp)
    lines += ["## Paper vs ours: every observable", "",
              "| observable | paper | exact model | paper model |", "|---|---|---|---|"]
    for label, pv, key, nd in rows:
        ex = s[key] / 1e3 if key.endswith("_N") else s[key]
        pm = None if sp is None else (sp[key] / 1e3 if key.endswith("_N") else sp[key])
        lines.append(f"| {label} | {pv:g} | {_fmt(ex, nd)} | {_fmt(pm, nd)} |")
    for i, c in enumerate(s["cases"]):
        F = c["unlock_force_N"]
        pmc = None if sp is None else sp["cases"][i]["region"]
        lines.append(f"| region at F_u = {F / 1e3:g} kN | {paper.CASE_REGIONS[F]} | {c['region']} | {pmc or '—'} |")
    for i, t in enumerate(s["table2"]):
        pm = None if sp is None else sp["table2"][i]
        lines.append(f"| Table 2 case {i + 1} (k = {t['k_N_per_m'] / 1e3:g} kN/m, l_u = {t['free_length_m']:g} m, "
                     f"s_l = {t['s_l_m']:g} m): critical force kN / angle deg | increases with case; angle {math.degrees(paper.CRITICAL_UNLOCK_ANGLE):g} | "
                     f"{t['critical_unlock_force_N'] / 1e3:.3f} / {t['critical_unlock_angle_deg']:.1f} | "
                     f"{_cusp_cell(pm)} |")
    for i, h in enumerate(s["hold_force"]):
        pm = None if sp is None else sp["hold_force"][i]

        def desc(hh):
            if hh["limit_points"]:
                return f"{len(hh['limit_points'])} limit points"
            return (f"no limit point; linear fit slope {hh['linear_fit']['slope']:.4g} {_slope_unit(hh)}, "
                    f"R^2 = {hh['linear_fit']['r_squared']:.5f}")
        lines.append(f"| F_u holding theta_ov = 0 at M_act = 0 vs {h['parameter']} | "
                     f"{'linear' if h['parameter'] != 's_l' else 'two limit points'} | {desc(h)} | "
                     f"{'—' if pm is None else desc(pm)} |")
    lines += [""] + geometry_markdown(s)
    lines += ["## Figures (exact model)", ""]
    for name_, f in figs.items():
        lines.append(f"![{name_}]({f})")
    if figs_paper:
        lines += ["", "## Figures (paper model)", ""]
        for name_, f in figs_paper.items():
            lines.append(f"![{name_}]({f})")
    lines += [""] + cycle_markdown(s)
    if extra:
        lines += ["", extra]
    return "\n".join(lines) + "\n"


def _model_job(name: str, urdf: str | None, staging: str, viewer: bool, tick=None,
               xacro_args: dict[str, str] | None = None, actuators: tuple = ()) -> dict:
    """Analyse one model and write its branches, figures (and the viewer page) into ``staging``.
    Runs in a worker process (``mlg_pin.workers``): it builds its own model and returns plain
    data (the summary); ``tick(step)`` reports progress to the parent.  The paper model's
    GearError (its build or its analysis) returns ``{SKIPPED: the one-line reason}`` instead."""
    from ..errors import GearError
    from ..model import Gear, PaperModel

    tick = tick or (lambda step: None)
    try:
        model = (Gear if name == "exact" else PaperModel).load(urdf, xacro_args=xacro_args)
        a = analyze(model, name, progress=tick)
    except GearError as exc:
        if name == "exact":
            raise
        # the paper's formulation can lack what the exact model has (e.g. a lock, l_u = 0.55 m):
        # the exact model's run goes on (an error here would end it, ``run_jobs``), said as skipped
        tick("done")
        return {SKIPPED: " ".join(str(exc).split())}
    st = Staging.attach(staging)
    prefix, label = ("", "exact model") if name == "exact" else ("paper_model_", "paper model")
    s = summary(a, model)
    if actuators and name == "exact":
        # ``--actuator``: each force's unlock case traced on this model (an added key: the rest of
        # the summary is the same with or without it)
        from .actuator import answers_for
        s["actuators"] = answers_for(model, a, actuators)
    s["branches"] = save_branches(st, a, prefix, model)
    s["figures"] = write_figures(st, a, prefix, label, model)
    if viewer and name == "exact":
        from ..viewer.branch_page import write_analysis_viewer
        write_analysis_viewer(st.path("viewer.html"), model, a)
        s["viewer"] = "viewer.html"
    tick("done")
    return s


#: the key of a paper-model job's result that says why it was not run (the one-line reason)
SKIPPED = "paper_model_skipped"

#: what ``mlg analyze`` writes in DIR as a folder / as files of a fixed name (checked before the work)
ANALYZE_DIRS = ("branches",)
ANALYZE_FILES = ("summary.json", "report.md", "viewer.html")


def _previous_files(out: str) -> list[str]:
    """The files an earlier ``mlg analyze`` (one that kept no record of them) wrote in ``out``,
    from its summary.json: they are replaced or deleted by the commit, not left as a mix."""
    try:
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
    except (OSError, ValueError):
        return []
    files = ["summary.json", "report.md"]
    for part in (s, s.get("paper_model") or {}):
        if not isinstance(part, dict):
            continue
        files += [f for f in (part.get("figures") or {}).values() if isinstance(f, str)]
        files += [f"{b}{ext}" for b in part.get("branches") or [] if isinstance(b, str) for ext in (".json", ".npz")]
        if isinstance(part.get("viewer"), str):
            files.append(part["viewer"])
    return files


def run_analyze(out: str, urdf: str | None = None, progress: bool = True, with_paper_model: bool = True,
                viewer: bool = True, xacro_args: dict[str, str] | None = None, actuators=()) -> dict:
    """The README's main job.  Returns the summary written to ``out/summary.json``.

    ``out`` is checked first (``OutputDir``: a bad location is one line before any work), then
    locked for the run, and the gear checked (``mlg check``'s checks: the first failure is a
    ``CheckFailed`` line, nothing written).  A paper model that cannot be built or analysed is
    skipped: ``paper_model`` null, ``paper_model_skipped`` the reason.  The exact and the paper model are analysed in two worker processes
    (this machine has two cores; ``mlg_pin.workers``: they die with this process and end at once
    on an interrupt); each writes into the same staging folder, committed into ``out`` at the end
    as one unit (``mlg_pin.files``).  ``actuators``: unlock actuator forces (N) whose effect opens
    the report (``report.actuator``; the summary's ``actuators``)."""
    from ..model import Gear
    from ..workers import run_jobs
    from ..app.check import preflight

    from .actuator import checked_forces
    t0 = time.perf_counter()
    actuators = checked_forces(actuators)          # before any work, the output folder included
    od = OutputDir(out, dirs=ANALYZE_DIRS, files=ANALYZE_FILES)
    bar = None
    with od:                            # locked: a second writer is refused here, before any work
        gear = Gear.load(urdf, xacro_args=xacro_args)    # a bad URDF fails here, in one line, before any work
        # ``mlg check`` (a fraction of a second): a broken edit is its one line now, not a failure
        # minutes into a worker; a paper model that cannot be built is not started
        paper_skipped = preflight(gear, gear.parameter_vector(), urdf, xacro_args)
        names = ["exact"] + (["paper"] if with_paper_model and paper_skipped is None else [])
        st = od.staging
        try:
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=(len(STEPS) + 1) * len(names), desc="mlg analyze", unit="step", leave=True)

            def on_tick(name, step):
                if bar is not None:
                    bar.set_postfix_str(f"{name} model: {step}")
                    bar.update(1)
            job = functools.partial(_model_job, xacro_args=xacro_args, actuators=actuators)
            results = run_jobs({n: (job, (n, urdf, st.tmp, viewer)) for n in names}, on_tick,
                               close_fds=[od.lock_fd] if od.lock_fd >= 0 else [])
        finally:
            if bar is not None:
                bar.close()
        s = results["exact"]
        sp = results.get("paper")
        if sp is not None and SKIPPED in sp:        # its build passed the check, its analysis failed
            paper_skipped, sp = sp[SKIPPED], None
        s["paper"] = paper.summary_block()
        if sp is not None:
            s["paper_model"] = sp
        elif with_paper_model:                     # asked for, not run: null, and why
            s["paper_model"], s[SKIPPED] = None, paper_skipped
        extra = ""
        if viewer:
            extra = ("Equilibrium branches linked to the 3-D gear, and the animated retraction/extension cycle: "
                     "open `viewer.html` in a browser (works offline).")
        s["wall_time_s"] = time.perf_counter() - t0
        write_text(st.path("report.md"), report_markdown(s, sp, s["figures"], None if sp is None else sp["figures"], extra))
        write_json(st.path("summary.json"), s)
        od.commit("analyze", previous=_previous_files(od.out))
    return s


def optimization_markdown(r: dict) -> str:
    """The optimization's block of report.md (``merge_optimization`` puts it between the markers
    that ``report_markdown`` leaves in the answers): the answer first, in units, with the bounds
    that stop the optimum, then the table."""
    from .optimize import bounds_text, change_text

    def row(name, d):
        if not d or d.get("critical_unlock_force_N") is None:
            return f"| {name} | — | — | — | — | — |"
        return (f"| {name} | {d['k_N_per_m'] / 1e3:.3f} | {d['free_length_m']:.4f} | {d['s_l_m']:.4f} | "
                f"{d['initial_overcentre_angle_deg']:.2f} | {d['critical_unlock_force_N'] / 1e3:.3f} |")
    o, dflt = r["optimum"], r["default"]
    of_default = f"the default {dflt['critical_unlock_force_N'] / 1e3:.3f} kN"
    lines = [f"- **Optimized lock spring** (`mlg optimize`): **F_uc = {o['critical_unlock_force_N'] / 1e3:.3f} kN**, "
             f"{change_text(r['reduction_percent'], of_default)}, at the same lock "
             f"ability theta_ov0 = {r['target_initial_overcentre_angle_deg']:.2f} deg (+/- "
             f"{r['constraint_tolerance_deg']} deg): k = {o['k_N_per_m'] / 1e3:.3f} kN/m, l_u = "
             f"{o['free_length_m']:.4f} m, s_l = {o['s_l_m']:.4f} m. "
             + (bounds_text(r) + " " if "bounds" in r else "")
             + f"The paper: {change_text(r['paper']['reduction_percent'], 'its default')} on its model. "
             "Details: `docs/optimization.md`.", "",
             "| design | k (kN/m) | l_u (m) | s_l (m) | theta_ov0 (deg) | F_uc (kN) |", "|---|---|---|---|---|---|",
             row("default", dflt), row("optimum (SLSQP, exact gradients)", o),
             row("GA baseline (differential evolution)", r["baseline_ga"]),
             row("paper Table 3 default", r["paper"]["default"]), row("paper Table 3 optimum", r["paper"]["optimum"]),
             "", f"Model evaluations: {r['model_evaluations']} (SLSQP, all starts) vs "
             f"{r['baseline_ga']['model_evaluations']} (GA); brute-force scan best "
             + (f"{r['scan_best_critical_unlock_force_N'] / 1e3:.3f} kN." if r.get("scan_best_critical_unlock_force_N")
                is not None else "— (no feasible node)."), "",
             # links, not images: the block sits in the report's opening answers
             "Figures: [optimization.png](optimization.png) (the designs, F_uc on the constraint surface), "
             "[optimization_tradeoff.png](optimization_tradeoff.png) (lock angle vs unlock force, with the bounds)."]
    return "\n".join(lines)


def merge_optimization(out: str, r: dict, output: OutputDir | None = None) -> bool:
    """Add an optimization result to an existing analyze report in ``out``; False if there is none.

    ``output``: the run's ``OutputDir`` of ``out`` (locked, staging): the rewritten summary.json
    and report.md are staged there and committed with the run's other files; without it the
    folder is locked and the two files committed here."""
    if output is None:
        with OutputDir(out, files=("summary.json", "report.md")) as od:
            merged = merge_optimization(out, r, od)
            if merged:
                od.commit()
        return merged
    sp, rp = os.path.join(output.out, "summary.json"), os.path.join(output.out, "report.md")
    if not (os.path.exists(sp) and os.path.exists(rp)):
        return False
    with open(sp) as f:
        s = json.load(f)
    s["optimization"] = {k: r[k] for k in ("default", "optimum", "reduction_percent", "model_evaluations",
                                           "wall_time_s", "baseline_ga", "scan_best_critical_unlock_force_N")
                         if k in r}
    text = open(rp).read()
    begin, end = "<!-- BEGIN optimization -->", "<!-- END optimization -->"
    block = f"{begin}\n{optimization_markdown(r)}\n{end}"
    if begin in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    write_text(output.path("summary.json"), json_text(s))
    write_text(output.path("report.md"), text)
    return True


def print_summary(s: dict, out: str) -> None:
    """``mlg analyze``'s few lines: the answers, each number with its unit and the state it is of."""
    d = s.get("down_locked")
    print(f"mlg analyze: wrote {out}/summary.json, report.md, figures and branches ({s['wall_time_s']:.1f} s)")
    for act in s.get("actuators") or []:
        print(f"  actuator F_u = {act['unlock_force_N'] / 1e3:g} kN: "
              + (f"not traced ({act['failure']})" if act.get("failure") else act["verdict"]))
    if d:
        res = (f"residual {d['force_residual_norm_Nm_or_N']:.1e} N*m or N (force balances), "
               f"{d['closure_residual_norm_m_or_rad']:.1e} m or rad (closures)" if "force_residual_norm_Nm_or_N" in d
               else f"residual {d.get('residual_norm_mixed_SI', float('nan')):.1e} (mixed SI)")
        print(f"  down-locked (on the stops) at M_act = {d.get('retraction_moment_Nm', 0.0):g} N*m, F_u = "
              f"{d.get('unlock_force_N', 0.0):g} N: theta1 = {d['theta1_deg']:.6f} deg, theta_ov = "
              f"{d['overcentre_angle_deg']:.3f} deg, stop reaction {d['stop_reaction_Nm']:.1f} N*m, {res}")
    print(f"  lock ability theta_ov0 (F_u = 0, M_act = 0, no stops): {s['initial_overcentre_angle_deg']:.2f} deg "
          f"(paper {math.degrees(paper.INITIAL_OVERCENTRE_ANGLE):.1f} deg)")
    print(f"  critical unlock force {s['critical_unlock_force_N'] / 1e3:.3f} kN at theta_ov = "
          f"{s['critical_unlock_angle_deg']:.2f} deg (paper {paper.CRITICAL_UNLOCK_FORCE / 1e3:.3f} kN, "
          f"{math.degrees(paper.CRITICAL_UNLOCK_ANGLE):.1f} deg)")
    if s.get(SKIPPED):
        print(f"  paper model: not run ({s[SKIPPED]})")
    if s.get("paper_model"):
        pm = s["paper_model"]
        print(f"  paper model: critical unlock force {pm['critical_unlock_force_N'] / 1e3:.3f} kN at "
              f"{pm['critical_unlock_angle_deg']:.2f} deg, theta_ov0 {pm['initial_overcentre_angle_deg']:.2f} deg")
    print("  regions: " + ", ".join(f"{c['unlock_force_N'] / 1e3:g} kN {c['region']}" for c in s["cases"]))
    if "optimization" in s:
        from .optimize import change_text
        o = s["optimization"]
        print(f"  optimized spring: {o['optimum']['critical_unlock_force_N'] / 1e3:.3f} kN "
              f"({change_text(o['reduction_percent'])})")
