"""``mlg analyze``'s summary: one model's ``analysis.study.Analysis`` as summary.json's layout
(units in the key names, ``report.schema``), and the few lines the command prints from it.

The driver (``mlg_pin.app.analyze``) runs the analyses and owns the output folder; report.md is
``report.markdown``, the branch files ``report.branches``, the figures ``report.figures``.
"""
from __future__ import annotations

import math

import numpy as np

from .. import paper
from ..analysis.locks import LockAbility, LockAnswers, LockedStop
from ..analysis.study import Analysis
from .schema import PAPER_MODEL_SKIPPED, gear_identity, sensitivity_json, si_unit
from .text import KN, change_text

__all__ = ["gear_identity", "sensitivity_json", "hold_json", "down_locked", "summary", "geometry_json",
           "fold_position", "print_summary", "locked_states_json", "lock_answers_json", "locked_state_line"]


def hold_json(h, model) -> dict:
    """A hold-force curve (``HoldCurve.as_dict``) with the units said: the swept parameter's unit
    and the fit's slope unit (N per that unit)."""
    d = h.as_dict()
    u = si_unit(model, h.parameter)
    d["parameter_unit"] = u                      # of ``values``
    d["limit_points"] = [dict(lp, value_unit=u) for lp in d["limit_points"]]
    lf = d.get("linear_fit")
    if lf is not None:
        d["linear_fit"] = dict(slope=lf["slope"], slope_unit=f"N per {u}" if u else "N per SI unit",
                               intercept_N=lf["intercept"], r_squared=lf["r_squared"])
    return d


def down_locked(model, stop) -> dict:
    """The down-locked state (``statics.stop_state`` at M_act = 0, F_u = 0) in the summary's layout:
    the state named with its loads, and the residual said in units."""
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
        cycle_fold_up=fold_position(a.cycle.fold_up, "FP_u"),
        # where the extension's snap at FP_u lands: on the stops, still at FP_u's moment (not the
        # down-locked state at M_act = 0 below, nor cycle.D1_on_stops)
        cycle_stop=dict(a.cycle.stop.as_dict(), name="on the stops after the extension snap at FP_u"),
        table2=[dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l, critical_unlock_force_N=c.critical_unlock_force,
                     critical_unlock_angle_deg=math.degrees(c.critical_unlock_angle)) for (k, l_u, s_l), c in a.table2],
        hold_force=[hold_json(h, model) for h in a.hold_curves],
        timings_s=a.timings,
    )
    if a.stop is not None:
        out["down_locked"] = down_locked(model, a.stop)
        # the locked states: the default one's answers are the ones above (no new computation)
        mine = LockAnswers(model.description.locked_state(), True,
                           LockedStop("down_lock", a.stop, model.retraction_angle(a.stop.x)),
                           LockAbility("down_lock", a.initial_overcentre_angle, a.lock_stiffness, None, a.lock_x),
                           cu, None, {}, {}, a.cusps.get("below"), a.structural_angle, a.edges)
        out["locked_state"] = mine.locked_state.name
        out["locked_states"] = locked_states_json(model, [mine])
    if a.geometry is not None:
        out["geometry_study"] = geometry_json(a.geometry, model)
    return out


def locked_states_json(model, answers: list[LockAnswers]) -> dict:
    """summary.json's ``locked_states``: every locked state of the gear in file order, each lock-link
    one with its answers (``lock_answers_json``: those in ``answers``), the up-lock catch with its
    strut angle."""
    given = {a.locked_state.name: a for a in answers}
    out = {}
    for name, st in model.description.locked_states.items():
        if st.kind == "catch":
            out[name] = dict(kind="catch", default=False, implicit=st.implicit, unlocks_toward=st.unlocks_toward,
                             retracted_angle_deg=math.degrees(st.angle.resolve(model.description.parameter_values())),
                             note="the up-lock catch holds the strut: no lock links, so no critical unlock force")
        elif name in given:
            out[name] = lock_answers_json(model, given[name])
    return out


def lock_answers_json(model, ans: LockAnswers) -> dict:
    """One locked state of the lock links (``analysis.locks.LockAnswers``) in summary.json's layout:
    what it is, resting on its stop at F_u = 0 and M_act = 0, its lock ability, its critical unlock
    force (the cusp, with d F_uc / d parameter) and, for a lock left by the extension, its holding
    margin over the load factor; ``not_found``: what could not be found, and why."""
    st = ans.locked_state
    values = model.description.parameter_values()
    d = dict(kind="lock_links", default=ans.default, implicit=st.implicit, stop=st.stop.name,
             unlocks_toward=st.unlocks_toward, near_theta1_deg=math.degrees(st.near.resolve(values)))
    if ans.stop is not None:
        x = ans.stop.stop.x
        d["locked"] = dict(name=f"{st.name}: resting on the stop at M_act = 0, F_u = 0",
                           theta1_deg=math.degrees(ans.stop.theta1),
                           overcentre_angle_deg=math.degrees(model.overcentre_angle(x)),
                           stop_reaction_Nm=ans.stop.stop.stop_reaction, in_contact=ans.stop.stop.in_contact)
    if ans.ability is not None:
        d["lock_ability"] = dict(initial_overcentre_angle_deg=math.degrees(ans.ability.initial_overcentre_angle),
                                 initial_lock_stiffness_Nm_per_rad=ans.ability.lock_stiffness)
    if ans.cusp is not None:
        cu = ans.cusp
        d["critical_unlock"] = dict(force_N=cu.critical_unlock_force,
                                    angle_deg=math.degrees(cu.critical_unlock_angle),
                                    retraction_moment_Nm=cu.retraction_moment,
                                    force_sensitivity=sensitivity_json(cu.sensitivity, model))
    if ans.structural_angle is not None:
        d["structural_angle_deg"] = math.degrees(ans.structural_angle)
    if ans.edges is not None:
        # the regions over F_u, as the main gear's region_boundaries_N (a cusp not found: absent)
        b = dict(above_edge=ans.edges["above"], below_edge=ans.edges["below"])
        if ans.cusp is not None:
            b["above_cusp"] = ans.cusp.critical_unlock_force
        if ans.below_cusp is not None:
            b["below_cusp"] = ans.below_cusp.critical_unlock_force
        d["locked_region_N"] = dict(lower=ans.edges["below"], upper=ans.edges["above"])
        d["region_boundaries_N"] = b
    rel = {k: r.value for k, r in ans.releases.items()}
    if rel:
        # the one load that, raised from zero alone, empties the stop (None: it never does)
        d["stop_emptied_by"] = dict(unlock_force_N=rel.get("unlock_force"),
                                    retraction_moment_Nm=rel.get("retraction_moment"),
                                    note="each load alone, the other at 0, n at its value")
    if ans.margin is not None:
        m = ans.margin
        d["holding_margin"] = dict(load_factor=m.load_factor, load_factor_unit="1 (gravity times it)",
                                   limit=m.limit, load_factor_max=m.n_max, load_factor_max_unit="1",
                                   stop_reaction_at_zero_load_factor_Nm=m.reaction_unloaded,
                                   stop_reaction_per_unit_load_factor_Nm=m.reaction_per_g)
    if ans.failures:
        d["not_found"] = dict(ans.failures)
    return d


def locked_state_line(name: str, d: dict) -> str:
    """One locked state of summary.json's ``locked_states`` in one line, each number with its unit."""
    if d["kind"] == "catch":
        return f"{name}: the up-lock catch at theta1 = {d['retracted_angle_deg']:.2f} deg"
    parts = []
    lk, la, cu, hm = (d.get(k) for k in ("locked", "lock_ability", "critical_unlock", "holding_margin"))
    if lk:
        parts.append(f"on the stop at theta1 = {lk['theta1_deg']:.3f} deg, stop reaction "
                     f"{lk['stop_reaction_Nm']:.1f} N*m")
    if la:
        parts.append(f"theta_ov0 {la['initial_overcentre_angle_deg']:.2f} deg")
    if cu:
        parts.append(f"critical unlock force {cu['force_N'] * KN:.3f} kN at theta_ov = {cu['angle_deg']:.2f} deg")
    em = d.get("stop_emptied_by") or {}
    if em.get("unlock_force_N") is not None:
        parts.append(f"F_u {em['unlock_force_N'] * KN:.3f} kN alone empties the stop")
    if em.get("retraction_moment_Nm") is not None:
        parts.append(f"M_act {em['retraction_moment_Nm'] / 1e3:.3f} kN*m alone empties it")
    if hm:
        parts.append(f"holding margin n = {hm['load_factor']:.3f}" if hm["load_factor"] is not None
                     else f"holds beyond n = {hm['load_factor_max']:g}")
    parts += [f"{part.replace('_', ' ')} not found" for part in d.get("not_found") or {}]
    return f"{name}: " + "; ".join(parts)


def geometry_json(study: dict, model) -> dict:
    """The deflection study: per geometric parameter, its SI unit, what it is, and each point."""
    out = {}
    for name, pts in study.items():
        unit = si_unit(model, name)
        out[name] = dict(unit=unit, description=model.description.parameters[name].description,
                         points=[pt.as_dict(unit) for pt in pts])
    return out


def fold_position(f, name: str) -> dict:
    """A fold of the cycle in the layout of its positions (``cycle.Position.as_dict``)."""
    return dict(name=name, theta1_deg=math.degrees(f.theta1), overcentre_angle_deg=math.degrees(f.theta_ov),
                retraction_moment_Nm=f.retraction_moment, unlock_force_N=f.unlock_force)


def print_summary(s: dict, out: str) -> None:
    """``mlg analyze``'s few lines: the answers, each number with its unit and the state it is of."""
    if "critical_unlock_force_N" not in s:          # a gear with several locked states
        print(f"mlg analyze: wrote {out}/summary.json and report.md ({s['wall_time_s']:.1f} s)")
        for name, d in s["locked_states"].items():
            print("  " + locked_state_line(name, d))
        return
    d = s.get("down_locked")
    print(f"mlg analyze: wrote {out}/summary.json, report.md, figures and branches ({s['wall_time_s']:.1f} s)")
    for act in s.get("actuators") or []:
        print(f"  actuator F_u = {act['unlock_force_N'] * KN:g} kN: "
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
    print(f"  critical unlock force {s['critical_unlock_force_N'] * KN:.3f} kN at theta_ov = "
          f"{s['critical_unlock_angle_deg']:.2f} deg (paper {paper.CRITICAL_UNLOCK_FORCE * KN:.3f} kN, "
          f"{math.degrees(paper.CRITICAL_UNLOCK_ANGLE):.1f} deg)")
    if s.get(PAPER_MODEL_SKIPPED):
        print(f"  paper model: not run ({s[PAPER_MODEL_SKIPPED]})")
    if s.get("paper_model"):
        pm = s["paper_model"]
        print(f"  paper model: critical unlock force {pm['critical_unlock_force_N'] * KN:.3f} kN at "
              f"{pm['critical_unlock_angle_deg']:.2f} deg, theta_ov0 {pm['initial_overcentre_angle_deg']:.2f} deg")
    print("  regions: " + ", ".join(f"{c['unlock_force_N'] * KN:g} kN {c['region']}" for c in s["cases"]))
    if "optimization" in s:
        o = s["optimization"]
        print(f"  optimized spring: {o['optimum']['critical_unlock_force_N'] * KN:.3f} kN "
              f"({change_text(o['reduction_percent'])})")