"""Choose the paper's open attachment options by how well each reproduces the paper's numbers.

The paper leaves open (MODEL-NOTES, "Force elements"): where s_l is measured from, where u_l is
measured from, the direction of s_u and u_u from the CG of link 2, and whether the unlock actuator
pushes or pulls.  Each is an attribute of an ``<mlg:end>`` or ``<mlg:actuator>`` of the URDF, so a
variant is the shipped XML with attributes changed, built in memory (the file is never edited):

    edits = {"lock_spring/end1/from": "lock_knee", "lock_spring/end1/toward": "lock_joint"}

(``element/endN/attr`` for an end, N = 0 the side-stay end, 1 the lock-link end; ``element/attr``
for the element itself).  ``evaluate`` computes the observables of MODEL-NOTES' table with
``mlg_pin.analysis.sweep`` on a model class (``PaperModel`` or ``Gear``); ``table`` does it for every
variant and scores the paper model against the paper's targets.

    .venv/bin/python -m mlg_pin.app.calibration     # prints the markdown table of docs/calibration.md

The tables' words are ``report.calibration``'s.
"""
from __future__ import annotations

import itertools
import math
import sys
import time
import xml.etree.ElementTree as ET

from .. import paper
from ..analysis import sweep as scan
from ..errors import GearError
from ..model import Gear, PaperModel, bundled_urdf
from ..model.description import NS, load_description, parse_description
from ..report.calibration import cases_markdown, markdown
from ..units import DEG


# The paper's observables (Table 3, Sec. V.C, Fig. 7) and the tolerance each is judged with.
TARGETS = dict(
    structural_angle=(paper.STRUCTURAL_ANGLE, 0.5 * DEG),
    critical_unlock_angle=(paper.CRITICAL_UNLOCK_ANGLE, 1.0 * DEG),
    theta_ov0=(paper.INITIAL_OVERCENTRE_ANGLE, 3.0 * DEG),
    critical_unlock_force=(paper.CRITICAL_UNLOCK_FORCE, 0.1 * paper.CRITICAL_UNLOCK_FORCE),
)
PAPER_REGIONS = paper.CASE_REGIONS

# ---------------------------------------------------------------------------- the options
# s_l: "from the joint point" -- the lock joint P (towards the lock knee) or the lock knee (towards P)
S_L = {
    "sl@P": {"lock_spring/end1/from": "lock_joint", "lock_spring/end1/toward": "lock_knee"},
    "sl@E": {"lock_spring/end1/from": "lock_knee", "lock_spring/end1/toward": "lock_joint"},
}
# u_l: from the centre of link 4 towards the knee or towards P (appendix C4: (l4/2 - u_l) from P),
# or from either end
U_L = {
    "ul@c>E": {"unlock_actuator/end1/from": "com", "unlock_actuator/end1/toward": "lock_knee"},
    "ul@c>P": {"unlock_actuator/end1/from": "com", "unlock_actuator/end1/toward": "lock_joint"},
    "ul@P": {"unlock_actuator/end1/from": "lock_joint", "unlock_actuator/end1/toward": "lock_knee"},
    "ul@E": {"unlock_actuator/end1/from": "lock_knee", "unlock_actuator/end1/toward": "lock_joint"},
}
# s_u and u_u: from the CG of link 2 towards A (appendix C3 for u_u) or towards the side-stay knee
S_U = {
    "su>A": {"lock_spring/end0/from": "com", "lock_spring/end0/toward": "side_stay_swing"},
    "su>K": {"lock_spring/end0/from": "com", "lock_spring/end0/toward": "side_stay_knee"},
}
U_U = {
    "uu>A": {"unlock_actuator/end0/from": "com", "unlock_actuator/end0/toward": "side_stay_swing"},
    "uu>K": {"unlock_actuator/end0/from": "com", "unlock_actuator/end0/toward": "side_stay_knee"},
}
ACTION = {"push": {"unlock_actuator/action": "push"}, "pull": {"unlock_actuator/action": "pull"}}


def variants() -> dict[str, dict[str, str]]:
    """Every plausible combination: s_l x u_l x s_u x u_u with a pushing actuator (32), and the
    pulling actuator on the shipped readings of the ends (eq. 8 read literally is a pull)."""
    out = {}
    for (a, ea), (b, eb), (c, ec), (d, ed) in itertools.product(S_L.items(), U_L.items(), S_U.items(), U_U.items()):
        out[" ".join((a, b, c, d, "push"))] = {**ea, **eb, **ec, **ed, **ACTION["push"]}
    for a, b in (("sl@P", "ul@c>E"), ("sl@P", "ul@c>P")):
        out[" ".join((a, b, "su>A", "uu>A", "pull"))] = {**S_L[a], **U_L[b], **S_U["su>A"],
                                                         **U_U["uu>A"], **ACTION["pull"]}
    return out


def apply_edits(xml: str, edits: dict[str, str]) -> str:
    """The XML with the attribute edits applied (see the module docstring for the keys)."""
    ET.register_namespace("mlg", NS)
    root = ET.fromstring(xml)
    by_name = {e.get("name"): e for tag in ("spring", "actuator") for e in root.iter("{%s}%s" % (NS, tag))}
    for key, value in edits.items():
        parts = key.split("/")
        if parts[0] not in by_name:
            raise GearError(f"calibration edit '{key}': no spring or actuator named '{parts[0]}'")
        el = by_name[parts[0]]
        if len(parts) == 3:
            ends = el.findall("{%s}end" % NS)
            el = ends[int(parts[1].removeprefix("end"))]
        el.set(parts[-1], value)
    return ET.tostring(root, encoding="unicode")


def variant_description(edits: dict[str, str], path: str | None = None):
    """The gear's description with a variant's edits (built in memory; the file is never edited)."""
    base = load_description(bundled_urdf() if path is None else path)
    return parse_description(apply_edits(base.xml, edits), base.path + " (calibration variant)")


def evaluate(model_cls, edits: dict[str, str], path: str | None = None) -> dict:
    """Observables (rad, N) of one variant on one model class; NaN where one does not exist."""
    model = model_cls(variant_description(edits, path))
    try:
        return scan.observables(model)
    except (GearError, ValueError, ArithmeticError) as exc:
        return dict(error=str(exc))


def score(obs: dict) -> tuple[int, float]:
    """(targets met out of 10, sum of |error| in tolerances + 2 per wrong region): 4 numbers and
    6 regions.  Ranked by targets met, then by the error sum; linear, not squared, so that a
    target no variant can reach (the cusp angle) does not outweigh the others."""
    met, err = 0, 0.0
    for k, (target, tol) in TARGETS.items():
        v = obs.get(k, math.nan)
        if v is None or not math.isfinite(v):
            err += 100.0
            continue
        e = (v - target) / tol
        met += abs(e) <= 1.0
        err += abs(e)
    regs = obs.get("regions", {})
    for F, want in PAPER_REGIONS.items():
        ok = regs.get(F) == want
        met += ok
        err += 0.0 if ok else 2.0
    return met, err


def table() -> list[dict]:
    """Rows (one per variant): the observables on the paper model and on the exact model, and the
    paper model's score; best first.  Sequential: a dev-time table (docs/calibration.md), on no
    user's path, and the one executor (``run_jobs``) forks one process per job, no pool: 68 jobs
    at once would crowd a 2-core machine."""
    vs = variants()
    res = {(n, cls.__name__): evaluate(cls, e) for n, e in vs.items() for cls in (PaperModel, Gear)}
    rows = []
    for n, e in vs.items():
        paper, exact = res[(n, "PaperModel")], res[(n, "Gear")]
        met, err = score(paper)
        rows.append(dict(name=n, edits=e, paper=paper, exact=exact, met=met, err=err,
                         exact_score=score(exact)))
    rows.sort(key=lambda r: (-r["met"], r["err"]))
    return rows


# Parameter cases of the paper (Table 2: the critical unlock angle should not move; Table 3: the
# optimum, theta_ov0 -45.2 deg and F_c 2.664 kN): lock springs (stiffness, free length, lower
# attachment), quoted from the paper for the study.
PAPER_CASES = {**{f"Table 2 case {i + 1}": spring for i, spring in enumerate(paper.TABLE2)},
               "Table 3 optimum": paper.TABLE3_OPTIMUM["spring"]}


def parameter_cases(edits: dict[str, str], model_cls=None) -> dict[str, dict]:
    """Observables of one variant at the paper's Table 2 and Table 3 springs."""
    model = (model_cls or PaperModel)(variant_description(edits))
    names = [r.name for r in model.roles.spring]
    out = {}
    for name, spring in PAPER_CASES.items():
        try:
            out[name] = scan.observables(model, model.parameter_vector(**dict(zip(names, spring))), forces=())
        except (GearError, ValueError) as exc:
            out[name] = dict(error=str(exc))
    return out


def main(argv=None) -> int:
    t = time.time()
    rows = table()
    print(markdown(rows))
    best = rows[0]
    print()
    print(f"best on the paper model: {best['name']}  ({best['met']}/10 targets, error {best['err']:.2f})")
    for k, v in best["edits"].items():
        print(f"  {k} = {v}")
    print()
    print("paper model, chosen variant, the paper's parameter cases:")
    print(cases_markdown(parameter_cases(best["edits"])))
    print(f"({len(rows)} variants x 2 models and 4 parameter cases in {time.time() - t:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
