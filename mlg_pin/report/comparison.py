"""The paper vs the paper model vs the exact model, and what the differences come from.

    .venv/bin/python -m mlg_pin.report.comparison out/summary.json

refreshes the generated tables of ``docs/paper-comparison.md`` (between its BEGIN/END markers)
from a ``mlg analyze`` summary, and adds one more model to isolate the paper's projection: the
paper's formulation (eqs. 1-14) with its local frame T'_g-l replaced by the exact frame of the
side-stay plane (y along OA, x normal to OAB).  What that model shares with the paper model is
the formulation; what it shares with the exact model is the geometry.
"""
from __future__ import annotations

import json
import math
import os
import re
import sys

import numpy as np

from .. import paper
from ..model import bundled_urdf
from ..model.description import load_description, parse_description
from ..files import write_text
from .text import KN, KN_PER_M

DOC = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "docs",
                   "paper-comparison.md")


def exact_frame_euler(urdf: str | None = None) -> np.ndarray:
    """X-Y'-Z'' Euler angles (rad, the paper's eq. 1) of the true side-stay plane frame at theta1 = 0:
    y along OA, x along A x B (the normal of OAB), z = x x y (downward)."""
    d = load_description(urdf or bundled_urdf())
    A = d.point_zero(d.joints["side_stay_fold"].parent, d.joints["side_stay_fold"].xyz)
    lb = next(lp for lp in d.loops if lp.name == "B")
    B = d.point_zero(lb.link2, lb.placement2[0])
    y = A / np.linalg.norm(A)
    x = np.cross(A, B)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T = np.vstack([x, y, z])            # rows: local axes in the global frame, as eq. 1's T'
    return np.array([math.atan2(-T[1, 2], T[2, 2]), math.asin(T[0, 2]), math.atan2(-T[0, 1], T[0, 0])])


def paper_formulation_exact_frame(urdf: str | None = None):
    """The paper's formulation with the exact side-stay frame instead of Table 1's Euler angles."""
    from ..model import PaperModel

    path = urdf or bundled_urdf()
    xml = open(path).read()
    eul = np.degrees(exact_frame_euler(path))
    new = '<mlg:paper_frame euler="%.9f %.9f %.9f" unit="deg"/>' % tuple(eul)
    xml2, n = re.subn(r"<mlg:paper_frame[^>]*/>", new, xml)
    if n != 1:
        raise ValueError("the URDF has no single <mlg:paper_frame> element")
    return PaperModel(parse_description(xml2, path + " (exact frame)")), eul


def projection_column(urdf: str | None = None) -> dict:
    """Observables of the paper formulation with the exact frame (``mlg_pin.analysis.sweep``)."""
    from ..analysis import sweep as scan

    model, eul = paper_formulation_exact_frame(urdf)
    o = scan.observables(model)
    return dict(euler_deg=eul.tolist(), structural_angle_deg=math.degrees(o["structural_angle"]),
                overcentre_angle_at_theta1_zero_deg=math.degrees(o["theta1_zero_above"]),
                initial_overcentre_angle_deg=math.degrees(o["theta_ov0"]),
                critical_unlock_force_N=float(o["critical_unlock_force"]),
                critical_unlock_angle_deg=math.degrees(o["critical_unlock_angle"]),
                operating_angle_at_critical_force_deg=math.degrees(o["operating_angle_at_critical_force"]),
                regions={str(int(k)): v for k, v in o["regions"].items()},
                locked_region_N=dict(lower=float(o["edge_force_below"]), upper=float(o["edge_force_above"])))


def tables(s: dict, proj: dict) -> str:
    sp = s["paper_model"]
    rows = [
        ("theta_ov with the side-stay straight (deg)", math.degrees(paper.STRUCTURAL_ANGLE), "structural_angle_deg", 1.0),
        ("theta_ov at theta1 = 0, above (deg)", None, "overcentre_angle_at_theta1_zero_deg", 1.0),
        ("initial over-centre angle theta_ov0 (deg)", math.degrees(paper.INITIAL_OVERCENTRE_ANGLE),
         "initial_overcentre_angle_deg", 1.0),
        ("critical unlock force (kN)", paper.CRITICAL_UNLOCK_FORCE * KN, "critical_unlock_force_N", KN),
        ("critical unlock angle: theta_ov at the cusp (deg)", math.degrees(paper.CRITICAL_UNLOCK_ANGLE),
         "critical_unlock_angle_deg", 1.0),
    ]
    out = ["| observable | paper | paper model | paper formulation, exact frame | exact model | "
           "paper model - paper | exact - paper model |", "|---|---|---|---|---|---|---|"]
    for label, pv, key, f in rows:
        a, b, c = sp[key] * f, proj[key] * f, s[key] * f
        d1 = "" if pv is None else f"{a - pv:+.3f}"
        out.append(f"| {label} | {'—' if pv is None else f'{pv:g}'} | {a:.3f} | {b:.3f} | {c:.3f} | {d1} | {c - a:+.3f} |")
    op_p = sp.get("critical_unlock_operating_angle_deg")
    op_e = s.get("critical_unlock_operating_angle_deg")
    if op_p is not None and op_e is not None:
        angle = math.degrees(paper.CRITICAL_UNLOCK_ANGLE)
        out.append(f"| theta_ov at M_act = 0 under the critical force (deg) | {angle:g} (if this is its reading) | "
                   f"{op_p:.3f} | {proj['operating_angle_at_critical_force_deg']:.3f} | {op_e:.3f} | "
                   f"{op_p - angle:+.3f} | {op_e - op_p:+.3f} |")
    lo_p, hi_p = sp["locked_region_N"]["lower"], sp["locked_region_N"]["upper"]
    lo_e, hi_e = s["locked_region_N"]["lower"], s["locked_region_N"]["upper"]
    out.append(f"| locked region F_u (kN) | contains 2.5 | {lo_p * KN:.3f}-{hi_p * KN:.3f} | "
               f"{proj['locked_region_N']['lower'] * KN:.3f}-{proj['locked_region_N']['upper'] * KN:.3f} | "
               f"{lo_e * KN:.3f}-{hi_e * KN:.3f} | | |")
    for i, c in enumerate(s["cases"]):
        F = c["unlock_force_N"]
        out.append(f"| region at F_u = {F * KN:g} kN | {paper.CASE_REGIONS[F]} | {sp['cases'][i]['region']} | "
                   f"{proj['regions'][str(int(F))]} | {c['region']} | "
                   f"{'ok' if sp['cases'][i]['region'] == paper.CASE_REGIONS[F] else 'differs'} | |")
    out += ["", "Table 2 springs (critical unlock force kN / cusp angle deg; the paper: the force rises with "
            f"the case, the angle stays at {math.degrees(paper.CRITICAL_UNLOCK_ANGLE):g}):", "",
            "| case | k (kN/m) | l_u (m) | s_l (m) | paper model | exact model |", "|---|---|---|---|---|---|"]
    for i, (te, tp) in enumerate(zip(s["table2"], sp["table2"])):
        out.append(f"| {i + 1} | {te['k_N_per_m'] * KN_PER_M:g} | {te['free_length_m']:g} | {te['s_l_m']:g} | "
                   f"{tp['critical_unlock_force_N'] * KN:.3f} / {tp['critical_unlock_angle_deg']:.1f} | "
                   f"{te['critical_unlock_force_N'] * KN:.3f} / {te['critical_unlock_angle_deg']:.1f} |")
    out += ["", "F_u holding theta_ov = 0 at M_act = 0 (Fig. 11):", "",
            "| swept | paper | paper model | exact model |", "|---|---|---|---|"]

    def desc(h):
        if h["limit_points"]:
            return f"{len(h['limit_points'])} limit points at " + ", ".join(f"{lp['value']:.4g}" for lp in h["limit_points"])
        lf = h["linear_fit"]
        return (f"no limit point; linear fit slope {lf['slope']:.4g} {lf.get('slope_unit', 'N per SI unit')}, "
                f"R^2 = {lf['r_squared']:.6f}")
    for i, (he, hp) in enumerate(zip(s["hold_force"], sp["hold_force"])):
        out.append(f"| {he['parameter']} | {paper.HOLD_FORCE_SHAPE[i]} | {desc(hp)} | {desc(he)} |")
    return "\n".join(out)


def refresh(summary_path: str, doc: str = DOC) -> str:
    with open(summary_path) as f:
        s = json.load(f)
    if "paper_model" not in s:
        raise ValueError(f"{summary_path} has no paper_model section: run mlg analyze with the paper model")
    proj = projection_column()
    block = ("<!-- BEGIN generated -->\n"
             f"Generated by `python -m mlg_pin.report.comparison {summary_path}` from `mlg analyze` "
             f"(run time {s.get('wall_time_s', float('nan')):.1f} s). The exact frame's Euler angles: "
             + ", ".join(f"{v:.3f}" for v in proj["euler_deg"]) + " deg (Table 1: -10.35, 25.01, 7.75).\n\n"
             + tables(s, proj) + "\n<!-- END generated -->")
    text = open(doc).read() if os.path.exists(doc) else "# Paper vs ours\n\n<!-- BEGIN generated -->\n<!-- END generated -->\n"
    head, rest = text.split("<!-- BEGIN generated -->", 1)
    _, tail = rest.split("<!-- END generated -->", 1)
    text = head + block + tail
    write_text(doc, text)
    return block


if __name__ == "__main__":
    print(refresh(sys.argv[1] if len(sys.argv) > 1 else "out/summary.json"))
