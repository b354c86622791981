"""The paper vs the paper model vs the exact model, and what the differences come from.

    .venv/bin/python -m mlg_pin.app.comparison out/summary.json

refreshes the generated tables of ``docs/paper-comparison.md`` (between its BEGIN/END markers)
from a ``mlg analyze`` summary, and adds one more model to isolate the paper's projection: the
paper's formulation (eqs. 1-14) with its local frame T'_g-l replaced by the exact frame of the
side-stay plane (y along OA, x normal to OAB).  What that model shares with the paper model is
the formulation; what it shares with the exact model is the geometry.  The tables' words are
``report.comparison``'s.
"""
from __future__ import annotations

import json
import math
import os
import re
import sys

import numpy as np

from ..analysis import sweep as scan
from ..errors import GearFileError, InputError
from ..files import write_text
from ..model import PaperModel, bundled_urdf
from ..model.description import load_description, parse_description
from ..report.comparison import generated_block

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
    path = urdf or bundled_urdf()
    xml = open(path).read()
    eul = np.degrees(exact_frame_euler(path))
    new = '<mlg:paper_frame euler="%.9f %.9f %.9f" unit="deg"/>' % tuple(eul)
    xml2, n = re.subn(r"<mlg:paper_frame[^>]*/>", new, xml)
    if n != 1:
        raise GearFileError("the URDF has no single <mlg:paper_frame> element")
    return PaperModel(parse_description(xml2, path + " (exact frame)")), eul


def projection_column(urdf: str | None = None) -> dict:
    """Observables of the paper formulation with the exact frame (``mlg_pin.analysis.sweep``)."""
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


def refresh(summary_path: str, doc: str = DOC) -> str:
    with open(summary_path) as f:
        s = json.load(f)
    if "paper_model" not in s:
        raise InputError(f"{summary_path} has no paper_model section: run mlg analyze with the paper model")
    proj = projection_column()
    block = generated_block(s, proj, f"python -m mlg_pin.app.comparison {summary_path}")
    text = open(doc).read() if os.path.exists(doc) else "# Paper vs ours\n\n<!-- BEGIN generated -->\n<!-- END generated -->\n"
    head, rest = text.split("<!-- BEGIN generated -->", 1)
    _, tail = rest.split("<!-- END generated -->", 1)
    text = head + block + tail
    write_text(doc, text)
    return block



if __name__ == "__main__":
    print(refresh(sys.argv[1] if len(sys.argv) > 1 else "out/summary.json"))
