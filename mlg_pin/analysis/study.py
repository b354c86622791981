"""The paper's whole bifurcation analysis (Secs. III-V) on one model, as one result object.

``analyze(model)`` runs, in order: the structural angle and the lock (theta_ov0), the retraction
cycle (Figs. 4-6), the six unlock-force cases (Fig. 7), the fold loci with the cusps and the region
map (Figs. 8-9), the Table 2 springs (Fig. 10) and the hold-force curves (Fig. 11).  It works on
any model of the protocol (``mlg_pin.model.protocol.Model``); the report lives in
``mlg_pin.report``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import paper
from ..errors import AssemblyError, GearError
from ..model import statics
from .branches import closing_range, lock as find_lock, overcentre_at_theta1, structural_angle
from .cycle import Cycle, retraction_cycle
from .geometry_study import default_study, geometry_study
from .spring_study import hold_force_curve, table2_cases
from .cusp import critical_unlock
from .unlock import (fold_locus, fold_locus_near_cusp, locked_region_edges, operating_angle, unlock_case,
                     unlock_curve)


@dataclass
class Analysis:
    name: str
    structural_angle: float
    overcentre_at_theta1_zero: float        # NaN where the strut never reaches theta1 = 0 above over-centre
    lock_x: np.ndarray
    lock_p: np.ndarray
    initial_overcentre_angle: float
    lock_stiffness: float
    stop: statics.StopState | None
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
    # the deflection study (``geometry_study``): parameter -> points; None for a model without
    # geometric parameters, or one written for a single geometry (the paper's)
    geometry: dict | None = None


STEPS = ("structural angle and lock", "retraction cycle", "six unlock forces", "fold loci and cusps",
         "Table 2 springs", "hold-force curves", "deflection study")


# ----------------------------------------------------------------------------- the steps
# Each step is a function of the model, the zero-load parameters (``loads_off``) and the results of
# the steps it needs, so that ``mlg analyze`` can run the independent ones in parallel processes
# (``app.analyze``) and ``analyze`` runs them in order here: the same calls either way, the same
# numbers.

@dataclass
class Lock:
    """The first step: the structural angle (rad), theta_ov at theta1 = 0 (NaN where the strut
    never reaches it above over-centre), the lock (x, p) and the down-locked state on the stops."""
    structural_angle: float
    overcentre_at_theta1_zero: float
    lock: tuple
    stop: statics.StopState | None


@dataclass
class Loci:
    """The fold loci, the cusps, the locked region's edges, the region boundaries and the
    operating angle at the critical unlock force."""
    loci: dict
    cusps: dict
    edges: dict
    boundaries: dict
    operating_angle: float | None


def loads_off(model) -> np.ndarray:
    """The model's parameters at zero unlock force and retraction moment: every step starts there."""
    roles = model.roles
    return model.parameter_vector(**{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})


def lock_step(model, p: np.ndarray) -> Lock:
    theta_s = structural_angle(model)
    try:
        theta_ov_down = overcentre_at_theta1(model, 0.0, (theta_s + 1e-6, closing_range(model)[1]))
    except AssemblyError:
        # a gear whose side-stay straightens with the strut past theta1 = 0 never reaches it
        theta_ov_down = math.nan
    lock = find_lock(model, p, theta_s)
    stop = statics.stop_state(model, p) if model.roles.stop_angle.present else None
    return Lock(theta_s, theta_ov_down, lock, stop)


def cycle_step(model, p: np.ndarray) -> Cycle:
    return retraction_cycle(model, paper.CYCLE_UNLOCK_FORCE, p)


def cases_step(model, p: np.ndarray, lk: Lock) -> list:
    return [unlock_case(model, F, p, lk.structural_angle, lock=lk.lock) for F in paper.CASE_FORCES]


def loci_step(model, p: np.ndarray, lk: Lock, cases: list) -> Loci:
    theta_s = lk.structural_angle
    loci = {}
    for side, F in paper.FOLD_LOCUS_CASES.items():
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
        except (GearError, np.linalg.LinAlgError):
            if side == "above":
                raise                # the below cusp is optional: the paper's Fig. 8 shows it only
    edges = locked_region_edges(model, p, theta_s)
    cu = cusps["above"]
    op = operating_angle(model, p, cu.critical_unlock_force, theta_s, cu.critical_unlock_angle)
    boundaries = dict(above_cusp=cusps["above"].critical_unlock_force, above_edge=edges["above"],
                      below_edge=edges["below"],
                      below_cusp=cusps["below"].critical_unlock_force if "below" in cusps else 0.0)
    return Loci(loci, cusps, edges, boundaries, op)


def table2_step(model, p: np.ndarray) -> tuple[list, list]:
    """The Table 2 springs' cusps and, per spring, (label, unlock curve, fold locus, cusp)."""
    t2 = table2_cases(model, p)
    names = [r.name for r in model.roles.spring]
    t2_curves = []
    for spring, cu in t2:
        ub = unlock_curve(model, model.parameter_vector(base=p, **dict(zip(names, spring))))
        loc = fold_locus_near_cusp(model, cu)
        k, l_u, s_l = spring
        t2_curves.append((f"k={k / 1e3:g} kN/m, l_u={l_u:g} m, s_l={s_l:g} m", ub, loc, cu))
    return t2, t2_curves


def hold_step(model, p: np.ndarray) -> list:
    return [hold_force_curve(model, r.name, p) for r in model.roles.spring]


def geometry_step(model, p: np.ndarray) -> dict | None:
    if default_study(model) and getattr(model, "varies_geometry", True):
        return geometry_study(model, p=p)
    return None


#: the steps in ``analyze``'s order (``STEPS`` names them for progress): {step: the steps whose
#: results it takes}; ``run_step`` runs one
STEP_NEEDS = {"lock": (), "cycle": (), "cases": ("lock",), "loci": ("lock", "cases"), "table2": (), "hold": (),
              "geometry": ()}
_STEP_FUNCTIONS = dict(lock=lock_step, cycle=cycle_step, cases=cases_step, loci=loci_step, table2=table2_step,
                       hold=hold_step, geometry=geometry_step)


def run_step(model, step: str, *needs):
    """One step of the analysis of ``model`` (``STEP_NEEDS``), given the results of the steps it needs."""
    return _STEP_FUNCTIONS[step](model, loads_off(model), *needs)


def assemble(model, name: str, results: dict, timings: dict) -> Analysis:
    """The ``Analysis`` of the steps' results ({step: result}); ``timings``: {step: wall s}."""
    lk, lc = results["lock"], results["loci"]
    t2, t2_curves = results["table2"]
    lx, lp = lk.lock
    return Analysis(name, lk.structural_angle, lk.overcentre_at_theta1_zero, lx, lp, model.overcentre_angle(lx),
                    model.reduced_stiffness(lx, lp), lk.stop, results["cycle"], results["cases"], lc.loci, lc.cusps,
                    lc.edges, lc.boundaries, t2, t2_curves, results["hold"], lc.operating_angle, timings,
                    results["geometry"])


def analyze(model, name: str = "exact", progress=None) -> Analysis:
    """Every analysis of the paper on ``model``; ``progress(step_name)`` is called between steps."""
    tick = progress or (lambda s: None)
    results, times = {}, {}
    for (step, needs), label in zip(STEP_NEEDS.items(), STEPS):
        tick(label)
        t0 = time.perf_counter()
        results[step] = run_step(model, step, *[results[n] for n in needs])
        times[step] = time.perf_counter() - t0
    return assemble(model, name, results, times)
