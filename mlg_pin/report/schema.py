"""The layout of the JSON outputs (summary.json, optimization.json), in one place.

The key/unit convention is ``mlg_pin.units``' (a number's key ends with its unit, angles in
degrees, everything else SI); here are the pieces more than one renderer writes or reads: the
gear's identity, the unit of a parameter, the sensitivity keys, the design-variable keys and
units of an optimization result, a design's row (optimization.json, pareto.json), and the optimization section that ``mlg optimize`` merges into
summary.json.  Renderers build their dicts from typed results with these; readers of a saved
file (report.md's optimization block, the docs' tables) read it with the same names.
"""
from __future__ import annotations

import math
import os
import re

from .. import paper, units
from ..design.evaluator import SPRING_KEYS, DesignEvaluation, DesignEvaluator

#: the key of summary.json that says why the paper model was not run (its one-line reason)
PAPER_MODEL_SKIPPED = "paper_model_skipped"

#: the keys of an optimization result that ``mlg optimize`` merges into summary.json's "optimization"
OPTIMIZATION_SECTION = ("default", "optimum", "reduction_percent", "model_evaluations", "wall_time_s",
                        "baseline_ga", "scan_best_critical_unlock_force_N")

#: the paper's Table 3 in the JSON layout of optimization.json
PAPER_TABLE3 = dict(default=paper.table3_row(paper.TABLE3_DEFAULT), optimum=paper.table3_row(paper.TABLE3_OPTIMUM),
                    reduction_percent=paper.TABLE3_CHANGE_PERCENT)

_MM, _KN, _KNM = (units.UNITS[u][0] for u in ("mm", "kN", "kN*m"))
#: the design variables by position (the lock spring's roles: stiffness, free length, lower
#: attachment): SI unit, its suffix in JSON keys, the unit a value is shown in (factor from SI),
#: and the step a bound's effect is quoted per (its size in SI)
VARIABLE_UNITS = (("N/m", "N_per_m", units.DISPLAY["N/m"], ("kN/m", units.UNITS["kN/m"][0])),
                  ("m", "m", units.DISPLAY["m"], ("mm", _MM)),
                  ("m", "m", units.DISPLAY["m"], ("mm", _MM)))
#: a variable within this fraction of its bound span sits on the bound (as ``design.optimization.kkt``)
ACTIVE_TOL = 1e-6
#: as VARIABLE_UNITS, by SI unit, for any design variable (``--vars``)
UNIT_INFO = {"N/m": VARIABLE_UNITS[0], "m": VARIABLE_UNITS[1],
             "rad": ("rad", "rad", units.DISPLAY["rad"], ("deg", units.DEG)),
             "N": ("N", "N", units.DISPLAY["N"], ("kN", _KN)),
             "N*m": ("N*m", "N_m", units.DISPLAY["N*m"], ("kN*m", _KNM))}


def per_unit_key(si: str) -> str:
    """An SI unit as the key suffix of a quantity per that unit: 'N/m' -> 'N_per_m', 'N*m' -> 'Nm',
    '1' -> ''.  (Unlike ``units.key_suffix`` 'rad' stays 'rad': a derivative per radian is not an
    angle written in degrees.)"""
    return {"N*m": "Nm", "1": ""}.get(si, si.replace("/", "_per_"))


def si_unit(model, name: str) -> str:
    """The SI unit of one of the model's parameters ('' if the model does not say)."""
    desc = getattr(model, "description", None)
    par = None if desc is None else desc.parameters.get(name)
    return "" if par is None else par.si_unit


def gear_identity(model) -> dict:
    """Which gear was analysed: the URDF's robot name and file (``bundled`` for urdf/mlg.urdf)."""
    from ..model.exact import is_bundled
    desc = getattr(model, "description", None)
    path = "" if desc is None else str(desc.path)
    m = re.search(r"<robot\b[^>]*\bname\s*=\s*[\"']([^\"']*)[\"']", getattr(desc, "xml", "") or "")
    bundled = bool(path) and is_bundled(path)
    return dict(robot_name=m.group(1) if m else "", urdf_file=os.path.basename(path),
                urdf=("bundled urdf/mlg.urdf" if bundled else os.path.abspath(path)) if path else "", bundled=bundled,
                # provenance: the model file's bytes and, for a .xacro source, the args it was expanded with
                sha256=getattr(desc, "sha256", "") or "", xacro_args=dict(getattr(desc, "xacro_args", {}) or {}))


def sensitivity_json(sensitivity: dict, model) -> dict:
    """d F_uc / d parameter (N per the parameter's SI unit), keyed '<name>_N_per_<unit>' (the
    unit the URDF declares: 'k_N_per_N_per_m', 'l_u_N_per_m'); parameters it does not depend on
    are left out."""
    def key(name):
        u = si_unit(model, name)
        return f"{name}_N" if u == "1" else f"{name}_N_per_{per_unit_key(u) if u else 'SI_unit'}"
    return {key(k): v for k, v in sensitivity.items() if v != 0.0}


def optimization_section(result: dict) -> dict:
    """summary.json's "optimization": the part of an optimization result an analyze report carries."""
    return {k: result[k] for k in OPTIMIZATION_SECTION if k in result}


def design_variables(result: dict) -> list[tuple]:
    """(name, key in the rows and bounds, unit info as VARIABLE_UNITS) of each design variable of a
    result; a result without ``variable_keys`` has the paper's three."""
    keys = result.get("variable_keys") or SPRING_KEYS
    var_units = result.get("variable_units")
    out = []
    for i, name in enumerate(result["variables"]):
        info = VARIABLE_UNITS[i] if var_units is None else UNIT_INFO.get(
            var_units[i], (var_units[i], var_units[i], (var_units[i], 1.0), (var_units[i], 1.0)))
        out.append((name, keys[i], info))
    return out


def active_bounds(result: dict, tol: float = ACTIVE_TOL) -> list[dict]:
    """The optimum's design variables that sit on a bound (within ``tol`` of the bound span), read
    off the design and the bounds themselves: variable, index, side, value and bound (SI), and
    ``gain_N_per_SI``, the first-order change of F_uc* per SI unit the bound is moved outward (the
    KKT reduced gradient; None if the result has none)."""
    out = []
    opt, rg = result["optimum"], (result.get("kkt") or {}).get("reduced_gradient") or {}
    for i, (name, key, info) in enumerate(design_variables(result)):
        lo, hi = result["bounds"][key]
        v = opt[key]
        z = (v - lo) / (hi - lo)
        for side, on, bound, outward in (("lower", z <= tol, lo, -1.0), ("upper", z >= 1.0 - tol, hi, 1.0)):
            if on:
                g = rg.get(f"{name}_N_per_{info[1]}") if isinstance(rg, dict) else None
                out.append(dict(variable=name, index=i, side=side, value=v, bound=bound, units=info,
                                gain_N_per_SI=None if g is None else g * outward))
    return out


def kkt_json(kk: dict, variables, suffixes=None) -> dict:
    """``design.optimization.kkt``'s result in the layout of optimization.json: units in the keys
    (``suffixes``: each variable's SI unit as a key suffix; default the paper's three's)."""
    sfx = [u[1] for u in VARIABLE_UNITS] if suffixes is None else list(suffixes)
    return dict(multiplier_N_per_rad=kk["multiplier"], relative_residual=kk["relative_residual"],
                active_lower=list(kk["active_lower"]), active_upper=list(kk["active_upper"]),
                bound_signs_ok=kk["bound_signs_ok"],
                # per unit of the scaled variable (0 at its lower bound, 1 at its upper)
                reduced_gradient_N_per_bound_span=dict(zip(variables, kk["reduced_gradient"])),
                # d F_uc* / d bound in physical units: what moving an active bound buys
                reduced_gradient={f"{n}_N_per_{u}": kk["reduced_gradient_per_unit"][n] for n, u in zip(variables, sfx)})


def degrees(angle: float | None) -> float | None:
    """An angle (rad) as the JSON outputs write it (deg); None stays None."""
    return None if angle is None else units.json_number(angle, "rad")


def design_row(e: DesignEvaluation, ev: DesignEvaluator | None = None) -> dict:
    """A design's row: the lock spring's (k, l_u, s_l) always (the file's value where not a
    variable), then any other design variable (NAME_UNIT keys), theta_ov0, F_uc and its angle."""
    if ev is None:
        k, l_u, s_l = map(float, e.design)
        d = dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l)
    else:
        p = ev.params(e.design)
        d = dict(zip(SPRING_KEYS, (float(p[r.index]) for r in ev.model.roles.spring)))
        d.update((key, float(v)) for key, v in zip(ev.keys, e.design) if key not in SPRING_KEYS)
    return dict(**d, initial_overcentre_angle_deg=math.degrees(e.initial_overcentre_angle),
                critical_unlock_force_N=float(e.critical_unlock_force),
                critical_unlock_angle_deg=math.degrees(e.critical_unlock_angle))
