"""The paper's whole bifurcation analysis (Secs. III-V) on one model, as one result object.

``analyze(model)`` runs, in order: the structural angle and the lock (theta_ov0), the retraction
cycle (Figs. 4-6), the six unlock-force cases (Fig. 7), the fold loci with the cusps and the region
map (Figs. 8-9), the Table 2 springs (Fig. 10) and the hold-force curves (Fig. 11).  It works on
any model with the common interface (``mlg_pin.Gear``, ``mlg_pin.paper_model.PaperModel``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .branches import DEG, overcentre_at_theta1, structural_angle
from .cycle import Cycle, initial_equilibrium, retraction_cycle, stop_state
from .spring_study import hold_force_curve, table2_cases
from .unlock import (PAPER_CASES_N, critical_unlock, fold_locus, fold_locus_near_cusp, locked_region_edges,
                     operating_angle, unlock_case, unlock_curve)

#: The paper's numbers (Yin et al. 2017), beside which every result is reported.
PAPER = dict(
    structural_angle_deg=20.0,
    initial_overcentre_angle_deg=-45.0,
    critical_unlock_force_N=4227.0,
    critical_unlock_angle_deg=33.6,
    regions={6000.0: "above_unlocked", 5000.0: "above_unlocked", 3500.0: "above_incomplete",
             2500.0: "locked", 1500.0: "below_incomplete", 0.0: "below_unlocked"},
    table2_critical_unlock_angle="unchanged (33.6 deg) for the three cases",
    hold_force="linear in k (up) and l_u (down); in s_l rises, falls, rises (two limit points)",
    optimum=dict(k_N_per_m=4820.0, free_length_m=0.25, s_l_m=0.102, initial_overcentre_angle_deg=-45.2,
                 critical_unlock_force_N=2664.0, reduction_percent=37.0),
)


@dataclass
class Analysis:
    name: str
    structural_angle: float
    overcentre_at_theta1_zero: float
    lock_x: np.ndarray
    lock_p: np.ndarray
    initial_overcentre_angle: float
    lock_stiffness: float
    stop: dict | None
    cycle: Cycle
    cases: list
    loci: dict
    cusps: dict
    edges: dict
    boundaries: dict
    table2: list
    table2_curves: list
    hold_curves: list
    operating_angle: float | None = None
    timings: dict = field(default_factory=dict)


def analyze(model, name: str = "exact", progress=None) -> Analysis:
    """Every analysis of the paper on ``model``; ``progress(step_name)`` is called between steps."""
    import time

    tick = progress or (lambda s: None)
    times = {}
    t0 = time.perf_counter()

    def lap(key):
        nonlocal t0
        t = time.perf_counter()
        times[key] = t - t0
        t0 = t

    p = model.parameter_vector(F_u=0.0, M_act=0.0)
    tick("structural angle and lock")
    theta_s = structural_angle(model)
    theta_ov_down = overcentre_at_theta1(model, 0.0, (theta_s + 1e-6, 60 * DEG))
    lock = initial_equilibrium(model, p, theta_s)
    stop = None
    if "stop_angle" in model.param_names:
        st = stop_state(model, p, p[model.param_index("stop_angle")])
        stop = dict(theta_ov=model.overcentre_angle(st["x"]), theta1=model.retraction_angle(st["x"]),
                    stop_reaction=st["stop_reaction"], residual_norm=st.get("residual_norm", float("nan")))
    lap("lock")

    tick("retraction cycle")
    cycle = retraction_cycle(model, 6000.0, p)
    lap("cycle")

    tick("six unlock forces")
    cases = [unlock_case(model, F, p, theta_s, lock=lock) for F in PAPER_CASES_N]
    lap("cases")

    tick("fold loci and cusps")
    loci = {}
    for side, F in (("above", 3500.0), ("below", 1500.0)):
        case = next(c for c in cases if c.unlock_force == F)
        lps = case.branches[side].points("LP")
        if lps:
            loci[side] = fold_locus(model, lps[0])
    cusps = {}
    for side in ("above", "below"):
        guess = None
        if side in loci:
            cps = loci[side].points("CP")
            if cps:
                guess = (cps[0].x, np.array([cps[0].p[n] for n in model.param_names]))
        try:
            cusps[side] = critical_unlock(model, p, guess=guess, theta_s=theta_s, side=side)
        except Exception:
            if side == "above":
                raise
    edges = locked_region_edges(model, p, theta_s)
    cu = cusps["above"]
    op = operating_angle(model, p, cu.critical_unlock_force, theta_s, cu.critical_unlock_angle)
    boundaries = dict(above_cusp=cusps["above"].critical_unlock_force, above_edge=edges["above"],
                      below_edge=edges["below"],
                      below_cusp=cusps["below"].critical_unlock_force if "below" in cusps else 0.0)
    lap("loci")

    tick("Table 2 springs")
    t2 = table2_cases(model, p)
    t2_curves = []
    for (k, l_u, s_l), cu in t2:
        ub = unlock_curve(model, model.parameter_vector(base=p, k=k, l_u=l_u, s_l=s_l))
        loc = fold_locus_near_cusp(model, cu)
        t2_curves.append((f"k={k / 1e3:g} kN/m, l_u={l_u:g} m, s_l={s_l:g} m", ub, loc, cu))
    lap("table2")

    tick("hold-force curves")
    hold = [hold_force_curve(model, n, p) for n in ("k", "l_u", "s_l")]
    lap("hold")

    return Analysis(name, theta_s, theta_ov_down, lock[0], lock[1],
                    model.overcentre_angle(lock[0]), model.reduced_stiffness(*lock), stop, cycle, cases,
                    loci, cusps, edges, boundaries, t2, t2_curves, hold, op, times)


def summary(a: Analysis) -> dict:
    """The JSON summary of one model's analysis (units in the key names)."""
    cu = a.cusps["above"]
    out = dict(
        model=a.name,
        structural_angle_deg=math.degrees(a.structural_angle),
        overcentre_angle_at_theta1_zero_deg=math.degrees(a.overcentre_at_theta1_zero),
        initial_overcentre_angle_deg=math.degrees(a.initial_overcentre_angle),
        initial_lock_stiffness_Nm_per_rad=a.lock_stiffness,
        critical_unlock_force_N=cu.critical_unlock_force,
        critical_unlock_angle_deg=math.degrees(cu.critical_unlock_angle),
        critical_unlock_moment_Nm=cu.retraction_moment,
        critical_unlock_operating_angle_deg=None if a.operating_angle is None else math.degrees(a.operating_angle),
        critical_unlock_force_sensitivity_N_per_unit={k: v for k, v in cu.sensitivity.items() if v != 0.0},
        below_cusp_unlock_force_N=a.cusps["below"].critical_unlock_force if "below" in a.cusps else None,
        locked_region_N=dict(lower=a.edges["below"], upper=a.edges["above"]),
        region_boundaries_N=a.boundaries,
        cases=[c.as_dict() for c in a.cases],
        cycle={k: v.as_dict() for k, v in a.cycle.positions.items()},
        cycle_fold_up=a.cycle.fold_up.as_dict(),
        cycle_stop=a.cycle.stop.as_dict(),
        table2=[dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l, critical_unlock_force_N=c.critical_unlock_force,
                     critical_unlock_angle_deg=math.degrees(c.critical_unlock_angle)) for (k, l_u, s_l), c in a.table2],
        hold_force=[h.as_dict() for h in a.hold_curves],
        timings_s=a.timings,
    )
    if a.stop is not None:
        out["down_locked"] = dict(overcentre_angle_deg=math.degrees(a.stop["theta_ov"]),
                                  theta1_deg=math.degrees(a.stop["theta1"]),
                                  stop_reaction_Nm=a.stop["stop_reaction"], residual_norm=a.stop["residual_norm"])
    return out
