"""The down-lock against the gear's geometry: the deflection study (beyond the paper).

Knowles et al. (Nonlinear Dynamics 2013, a 3-D main gear with Airbus) follow the downlock in the
attachment points' deflections (the airframe bends under flight loads) and in the side-stay plane
angle.  ``geometry_study`` does the same for any geometric parameters (``mlg_pin.model.geometry``):
at each value it re-solves what sizes the lock, on the gear at that geometry (``model.at``):

- the critical unlock force F_uc and its angle (the cusp, ``critical_unlock``),
- the lock ability theta_ov0 (the lock at F_u = 0, M_act = 0, without stops),
- the locked band's edges: the unlock force at theta_ov = +-theta_s (``locked_region_edges``),
- the structural angle theta_s (the side-stay straight), which moves with the geometry.

Each value is warm-started from its neighbour's cusp, walking out from the file's value, and
every result is a converged solve of the equations at that geometry (no interpolation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import GearError, InputError, NoEquilibriumError, ParameterError, one_line
from ..units import DEG
from .branches import structural_angle
from .nearby import Known, nearby_cusp, nearby_lock
from .unlock import locked_region_edges

#: the default study's half-ranges (after Knowles 2013): an airframe attachment point's
#: deflection (m, each component) and a turn of the side-stay plane (rad)
AIRFRAME_DEFLECTION = 0.005
PLANE_TURN = 2 * DEG
#: points per parameter (odd: the file's value is one of them)
DEFAULT_POINTS = 5


@dataclass
class GeometryPoint:
    parameter: str
    value: float                       # SI
    critical_unlock_force: float       # N
    critical_unlock_angle: float       # rad
    initial_overcentre_angle: float    # rad (theta_ov0)
    locked_band: tuple[float, float]   # N: (below edge, above edge), F_u at theta_ov = -theta_s, +theta_s
    structural_angle: float            # rad
    cusp: object = None                # the Cusp (x, p), for the next warm start
    lock_x: np.ndarray | None = None   # the lock's state, for the next warm start
    failure: str = ""                  # why this geometry has no lock or no cusp (its numbers NaN)

    def as_dict(self, unit: str) -> dict:
        return {f"value_{unit.replace('*', '_').replace('/', '_per_')}": self.value,
                "critical_unlock_force_N": self.critical_unlock_force,
                "critical_unlock_angle_deg": math.degrees(self.critical_unlock_angle),
                "initial_overcentre_angle_deg": math.degrees(self.initial_overcentre_angle),
                "locked_band_below_N": self.locked_band[0], "locked_band_above_N": self.locked_band[1],
                "structural_angle_deg": math.degrees(self.structural_angle),
                **({"failure": self.failure} if self.failure else {})}


def default_study(model) -> dict[str, tuple[float, float]]:
    """The study of the gear's declared geometry, by what each element does (not by name): every
    component of a move of a joint on the airframe (the root link: an attachment point's
    deflection) over +-AIRFRAME_DEFLECTION, and every turn (the side-stay plane angle) over
    +-PLANE_TURN, each about its value in the file.  Empty for a gear without them."""
    d = model.root_description
    values = d.parameter_values()
    out = {}
    for ed in d.geometry:
        airframe = ed.kind == "move" and ed.joint is not None and d.joints[ed.joint].parent == d.root_link
        half = AIRFRAME_DEFLECTION if airframe else PLANE_TURN if ed.kind == "turn" else None
        if half is not None:
            for n in ed.parameters:
                out[n] = (values[n] - half, values[n] + half)
    return out


def _point(model, name: str, value: float, p: np.ndarray, guess) -> GeometryPoint:
    """The numbers at one geometry, each solve started from the neighbour's (``guess``: its
    GeometryPoint, None for the file's geometry) as a nearby gear (``nearby``: no tangent in a
    geometric parameter here, so the neighbour's states themselves), else cold."""
    roles = model.roles
    q = p.copy()
    q[model.param_index(name)] = value
    m = model.at(q)
    theta_s = structural_angle(m)
    edges = locked_region_edges(m, q, theta_s=theta_s)
    lock_p = m.parameter_vector(base=q, **{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})
    known = None if guess is None else Known(guess.lock_x, guess.initial_overcentre_angle)
    lock = nearby_lock(m, lock_p, theta_s, known)
    if not lock.success:
        raise NoEquilibriumError(lock.message)
    starts, reference = (), None
    if guess is not None:            # the neighbour's cusp, its loads at this geometry
        gp = q.copy()
        loads = [roles.unlock_force.index, roles.retraction_moment.index]
        gp[loads] = guess.cusp.p[loads]
        starts, reference = [("previous", (guess.cusp.x, gp))], guess.critical_unlock_angle
    cusp = nearby_cusp(m, q, theta_s, starts, reference)
    if not cusp.success:
        raise NoEquilibriumError(cusp.message)
    cu = cusp.cusp
    return GeometryPoint(name, float(value), cu.critical_unlock_force, cu.critical_unlock_angle,
                         float(lock.angle), (float(edges["below"]), float(edges["above"])),
                         float(theta_s), cu, lock.x)


def geometry_study(model, study: dict[str, tuple[float, float]] | None = None, n: int = DEFAULT_POINTS,
                   p: np.ndarray | None = None, progress=None) -> dict[str, list[GeometryPoint]]:
    """For each geometric parameter of ``study`` (name -> (low, high), SI; default
    ``default_study``: the airframe point's deflection and the side-stay plane angle), the lock's numbers at ``n`` values from low to high (and the file's value),
    the others at ``p`` (default the file's, with F_u = M_act = 0).  ``progress(name)`` after each."""
    roles = model.roles
    study = default_study(model) if study is None else study
    p = model.parameter_vector(base=p, **{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})
    if n < 3:
        raise InputError(f"geometry_study: n = {n} points per parameter (needs at least 3)")
    for name, (lo, hi) in study.items():
        model.param_index(name)
        if name not in model.geometric_parameters:
            raise ParameterError(f"geometry_study: '{name}' is not a geometric parameter of the gear "
                            f"(those are: {', '.join(model.geometric_parameters) or 'none'})")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError(f"geometry_study: the range of '{name}' [{lo:g}, {hi:g}] is empty or not finite")
    nominal = _point(model, next(iter(study)), p[model.param_index(next(iter(study)))], p, None) if study else None
    out = {}
    for name, (lo, hi) in study.items():
        v0 = float(p[model.param_index(name)])
        values = sorted(set(np.linspace(lo, hi, n).tolist()) | {v0})
        pts = {v0: GeometryPoint(name, v0, nominal.critical_unlock_force, nominal.critical_unlock_angle,
                                 nominal.initial_overcentre_angle, nominal.locked_band, nominal.structural_angle,
                                 nominal.cusp, nominal.lock_x)}
        for side in (sorted(v for v in values if v > v0), sorted((v for v in values if v < v0), reverse=True)):
            guess = nominal
            for v in side:           # outward from the file's value: each warm-starts the next
                try:
                    pt = _point(model, name, v, p, guess)
                    guess = pt
                except GearError as exc:
                    # e.g. the spring no longer locks, or the side-stay never straightens, at
                    # this geometry: a result of the study, said as such (NaN, and why)
                    nan = math.nan
                    pt = GeometryPoint(name, float(v), nan, nan, nan, (nan, nan), nan,
                                       failure=one_line(exc))
                pts[v] = pt
        out[name] = [pts[v] for v in sorted(pts)]
        if progress is not None:
            progress(name)
    return out
