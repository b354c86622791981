"""The independent check of the design sensitivities: central differences of a design's
critical unlock force and lock ability, each side re-solved from scratch by the evaluator."""
import numpy as np


def central_differences(ev, design, i: int, h: float) -> tuple[float, float]:
    """(dF_uc/dx_i, dtheta_ov0/dx_i) by central differences of step h in design variable i."""
    up, dn = np.array(design, float), np.array(design, float)
    up[i] += h
    dn[i] -= h
    eu, ed = ev.evaluate(up).raise_if_failed(), ev.evaluate(dn).raise_if_failed()
    return ((eu.critical_unlock_force - ed.critical_unlock_force) / (2 * h),
            (eu.initial_overcentre_angle - ed.initial_overcentre_angle) / (2 * h))
