"""``mlg analyze --actuator``: each unlock actuator force played on the gear (the unlock case at
that force, ``analysis.unlock.unlock_case``) and put beside the analysis' critical unlock force;
the answer's type and words are ``report.actuator``'s."""
from __future__ import annotations

import math

from ..analysis.unlock import unlock_case
from ..errors import GearError, one_line
from ..report.actuator import ActuatorAnswer, fold_name


def _snap(case, moment: float, th_from: float, th_to: float) -> dict:
    """One snap of the retraction, named by the fold it starts at (the fold of the case at that
    moment and angle)."""
    fold = min(case.folds, key=lambda f: abs(f.retraction_moment - moment) / max(1.0, abs(moment))
               + abs(f.theta_ov - th_from))
    return dict(fold=fold_name(fold, case.folds), retraction_moment_Nm=float(moment),
                from_overcentre_angle_deg=math.degrees(th_from), to_overcentre_angle_deg=math.degrees(th_to),
                theta1_deg=math.degrees(fold.theta1))


def actuator_answer(model, unlock_force: float, critical_unlock_force: float, locked_band: tuple,
                    p=None, theta_s: float | None = None, lock=None) -> ActuatorAnswer:
    """Trace the unlock case at ``unlock_force`` (N) on ``model`` (``unlock.unlock_case``) and put it
    beside ``critical_unlock_force`` (N, the cusp) and the locked band (N, (below edge, above edge))."""
    case = unlock_case(model, unlock_force, p, theta_s, lock=lock)
    snaps = [_snap(case, m, a, b) for m, a, b in case.snaps]
    return ActuatorAnswer(case.unlock_force, case.region, float(critical_unlock_force), case.start_theta_ov,
                          (float(locked_band[0]), float(locked_band[1])), snaps)


def answers_for(model, analysis, forces) -> list[dict]:
    """``actuator_answer`` for each force against an ``analysis.study.Analysis`` of the same model."""
    cu = analysis.cusps["above"].critical_unlock_force
    band = (analysis.edges["below"], analysis.edges["above"])
    out = []
    for F in forces:
        try:
            out.append(actuator_answer(model, F, cu, band, analysis.lock_p, analysis.structural_angle,
                                       lock=(analysis.lock_x, analysis.lock_p)).as_dict())
        except GearError as exc:
            # one force that cannot be played (no quasi-static path on an edited gear) is said, not
            # a lost report: the rest of the analysis stands
            out.append(dict(unlock_force_N=float(F), failure=one_line(exc),
                            critical_unlock_force_N=cu, margin_to_critical_unlock_force_N=F - cu,
                            margin_to_critical_unlock_force_percent=100.0 * (F / cu - 1.0)))
    return out

