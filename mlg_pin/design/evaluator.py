"""One design of the lock spring, evaluated: the critical unlock force and the lock ability with
their exact gradients (paper Sec. V.C, Table 3).

The design is X = the lock spring's (stiffness, free length, lower attachment) (N/m, m, m), the
paper's (k, l_u, s_l), found by role (``model.roles.spring``), or any list of named parameters the
balances depend on (``variables``; e.g. the spring's upper attachment s_u as a fourth).  For each design two numbers are
computed by direct solves, warm-started from earlier designs:

* the critical unlock force F_uc(X): the cusp of the fold locus on the above branch, by Newton on
  the cusp's defining system (``mlg_pin.analysis.cusp.critical_unlock``); its gradient is exact
  by the implicit function theorem on that system (``Cusp.sensitivity``);
* the lock ability theta_ov0(X): the equilibrium at zero unlock force and moment without stops
  (the lock), by Newton on F(x; p) = 0; its gradient by the implicit function theorem,
  d x / d p = -F_x^{-1} F_p, then d theta_ov0 / d p = grad theta_ov . d q / d p.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from .. import paper
from ..errors import GearError, InputError
from ..analysis.branches import structural_angle
from ..analysis.nearby import Known, nearby_cusp, nearby_lock
from ..model import statics
from ..units import DEG
from .pareto import from_unit_box, to_unit_box


#: a design variable with no bound given and no paper bound: its file value +- this fraction of
#: |value|, clipped to the minimum the gear file declares (``default_bound``)
DEFAULT_BOUND_FRACTION = 0.5

#: the JSON keys of the paper's three variables (the lock spring's roles, in order); any other
#: variable's key is its name and SI unit (``variable_key``)
SPRING_KEYS = ("k_N_per_m", "free_length_m", "s_l_m")


def unit_suffix(si: str) -> str:
    """An SI unit as a key suffix: 'N/m' -> 'N_per_m', 'N*m' -> 'N_m', '1' -> '1'."""
    return si.replace("/", "_per_").replace("*", "_")


def variable_key(model, name: str) -> str:
    """The key of a design variable in every design row: the paper's names for the spring's three
    roles (k_N_per_m, free_length_m, s_l_m), else NAME_UNIT (e.g. s_u_m)."""
    spring = [r.name for r in model.roles.spring]
    if name in spring:
        return SPRING_KEYS[spring.index(name)]
    return f"{name}_{unit_suffix(model.description.parameters[name].si_unit)}"


def check_variables(model, names) -> tuple:
    """The design variables, validated in one line each: known parameter names, each once, not
    the unlock force or the retraction moment (the two loads the cusp and the lock are solved in),
    and entering the balances (their derivative at a probe state with a nonzero unlock force is
    not exactly zero: else F_uc and theta_ov0 would not depend on them).  Cheap: one assembly."""
    names = tuple(names)
    if not names:
        raise InputError("design variables: none given")
    roles = model.roles
    loads = (roles.unlock_force.name, roles.retraction_moment.name)
    for n in names:
        model.param_index(n)                    # unknown name -> one clear line
        if n in loads:
            raise InputError(f"design variable '{n}' is the "
                             f"{'unlock force' if n == loads[0] else 'retraction moment'}: F_uc and "
                             f"theta_ov0 are solved in it, it cannot be a design variable")
        if names.count(n) > 1:
            raise InputError(f"design variable '{n}' is given twice")
    # the probe: the default parameters at a mid-stroke angle with an unlock force (so that the
    # actuator's attachments count too: they enter the cusp, not the lock), M_act solved
    p = model.parameter_vector(**{loads[0]: 1000.0})
    try:
        x, pp = model.static_state(-30.0 * DEG, p, free=loads[1])
        _, Jp = model.jacobian(x, pp)
    except (GearError, np.linalg.LinAlgError):
        return names                            # no probe state: the solves will tell
    for n in names:
        if not np.any(Jp[:, model.param_index(n)]):
            raise InputError(f"design variable '{n}' does not enter the equilibrium (the derivative of the "
                             f"balances in it is zero): F_uc and theta_ov0 do not depend on it")
    return names


def default_bound(model, name: str, base=None) -> tuple[float, float, str]:
    """A design variable's bound when none is given (SI) and how it was chosen: the paper's bound
    (``paper.SPRING_BOUNDS``) for the spring's three roles, else the value in ``base`` (default:
    the file's) +- DEFAULT_BOUND_FRACTION x |value|, clipped to the file's declared minimum."""
    spring = [r.name for r in model.roles.spring]
    if name in spring:
        lo, hi = paper.SPRING_BOUNDS[spring.index(name)]
        return float(lo), float(hi), "the paper's bound"
    v = float(model.parameter_vector(base=base)[model.param_index(name)])
    lo, hi = v - DEFAULT_BOUND_FRACTION * abs(v), v + DEFAULT_BOUND_FRACTION * abs(v)
    minimum = model.description.parameters[name].minimum
    how = f"its value {v:g} +- {100 * DEFAULT_BOUND_FRACTION:g} %"
    if minimum is not None and lo < minimum:
        lo, how = float(minimum), how + f", clipped to its declared minimum {minimum:g}"
    if not lo < hi:
        raise InputError(f"design variable '{name}': no default bound ({how} is empty); give one, "
                         f"--bound {name}=LO:HI")
    return lo, hi, how


def design_space(model, variables=None, bounds=None, base=None) -> tuple[tuple, np.ndarray, list]:
    """The design variables (validated, ``check_variables``; default the paper's three by role),
    their bounds (n x 2, SI) and how each bound was chosen.  ``bounds``: {name: (low, high)} in SI
    for some of them; the others get ``default_bound``.  A geometric variable's bound is clipped to
    where the side-stay straightens (``straightening_region``: structural-angle checks only, no
    equilibrium or cusp solve).  Every problem is one line, before any solve."""
    names = tuple(r.name for r in model.roles.spring) if variables is None else check_variables(model, variables)
    bounds = dict(bounds or {})
    for n in bounds:
        if n not in names:
            raise InputError(f"bound of '{n}': '{n}' is not a design variable (the variables: {', '.join(names)})")
    rows, how = [], []
    for n in names:
        if n in bounds:
            lo, hi = map(float, bounds[n])
            rows.append((lo, hi))
            how.append("given")
        else:
            lo, hi, h = default_bound(model, n, base)
            rows.append((lo, hi))
            how.append(h)
    box = _design_bounds(rows, names)
    box, how = straightening_region(model, names, box, how, base)
    return names, box, how


#: the structural-angle check finds the edge of the region where the side-stay straightens to this
#: fraction of a geometric variable's bound width (bisection; each check is one walk of the
#: configuration curve)
REGION_TOL = 1e-4


def side_stay_straightens(model, p) -> bool:
    """Whether the side-stay of the design p straightens (``branches.structural_angle`` finds the
    straight side-stay of ``model.at(p)``): the region where F_uc and theta_ov0 exist."""
    try:
        structural_angle(model.at(p))
        return True
    except (GearError, np.linalg.LinAlgError):
        return False


def straightening_region(model, names, box: np.ndarray, how: list, base=None) -> tuple[np.ndarray, list]:
    """The design box clipped, along each geometric variable (the others at ``base``), to the
    region where the side-stay straightens: the spring's parameters do not move that region, so
    with one geometric variable the clipped box lies inside it.  A bound outside it moves to the
    edge found by bisection on ``side_stay_straightens`` (the last design that passes, within
    REGION_TOL of the bound width) and ``how`` says so; a variable whose whole bound range is
    outside it is one line, before any solve."""
    geometric = [i for i, n in enumerate(names) if n in model.geometric_parameters]
    if not geometric:
        return box, how
    box, how = box.copy(), list(how)
    p0 = model.parameter_vector(base=base)
    for i in geometric:
        n = names[i]
        j = model.param_index(n)
        lo, hi = box[i]

        def ok(v):
            q = p0.copy()
            q[j] = v
            return side_stay_straightens(model, q)
        ends = ok(lo), ok(hi)
        if all(ends):
            continue
        v0 = float(p0[j])
        inside = v0 if lo < v0 < hi and ok(v0) else None
        if inside is None:                 # the file's value is outside the bounds: look inside them
            inside = next((float(v) for v in np.linspace(lo, hi, 11)[1:-1] if ok(v)), None)
        if inside is None:
            raise InputError(f"design variable '{n}': the side-stay never straightens for {n} in "
                             f"[{lo:g}, {hi:g}] (checked at 11 values, the others at the file's): no design "
                             f"there locks; widen or move --bound {n}=LO:HI")
        new = [lo, hi]
        for k, end in ((0, lo), (1, hi)):
            if ends[k]:
                continue
            good, bad = inside, end
            while abs(bad - good) > REGION_TOL * (hi - lo):
                mid = 0.5 * (good + bad)
                good, bad = (mid, bad) if ok(mid) else (good, mid)
            new[k] = good
        box[i] = new
        unit = model.description.parameters[n].si_unit
        edges = [f"{'raised' if k == 0 else 'lowered'} to {new[k]:.6g} {unit}" for k in (0, 1) if not ends[k]]
        how[i] = (f"{how[i]}, {' and '.join(edges)}: the side-stay straightens only inside (beyond it "
                  f"F_uc and theta_ov0 do not exist)")
    return box, how


def _design_bounds(bounds, names) -> np.ndarray:
    """The design box (n x 2, SI) of the variables ``names``: finite, each low end below its high
    end (the scaled variables divide by the width)."""
    n = len(names)
    try:
        b = np.array(bounds, float)
    except (TypeError, ValueError):
        raise InputError(f"DesignEvaluator: bounds must be {n} (low, high) pairs of numbers") from None
    if b.shape != (n, 2):
        raise InputError(f"DesignEvaluator: bounds has shape {b.shape}, expected ({n}, 2): (low, high) of "
                         f"{', '.join(names)}")
    if not np.all(np.isfinite(b)) or not np.all(b[:, 0] < b[:, 1]):
        i = int(np.flatnonzero(~(np.isfinite(b).all(axis=1) & (b[:, 0] < b[:, 1])))[0])
        raise InputError(f"DesignEvaluator: bounds of {names[i]} = ({b[i, 0]:g}, {b[i, 1]:g}) must be finite "
                         f"with low < high")
    return b


class DesignError(GearError):
    """A design where F_uc or theta_ov0 does not exist (no cusp near it, or the spring no longer
    locks the gear); ``reason`` is one of ``DesignEvaluation.REASONS``."""

    def __init__(self, message: str, reason: str = "no_cusp"):
        super().__init__(message)
        self.reason = reason


@dataclass
class DesignEvaluation:
    """F_uc and theta_ov0 of one design, with their exact gradients w.r.t. the design variables
    (default the paper's (k, l_u, s_l); ``keys`` are the variables' JSON keys, ``SPRING_KEYS``).

    ``ok`` False means the design left the region where the quantities exist: ``reason`` says
    which (``"no_lock"``: no stable lock at F_u = 0, M_act = 0; ``"no_cusp"``: no cusp of the fold
    locus on the above branch) and ``message`` how; the numbers are then NaN."""

    REASONS = ("no_lock", "no_cusp", "invalid_parameters")

    design: np.ndarray
    ok: bool
    reason: str = ""
    message: str = ""
    critical_unlock_force: float = math.nan      # N
    critical_unlock_angle: float = math.nan      # rad
    initial_overcentre_angle: float = math.nan   # rad
    grad_force: np.ndarray | None = None       # N per SI unit of each variable (NaN if not ok)
    grad_angle: np.ndarray | None = None       # rad per SI unit
    grad_cusp_angle: np.ndarray | None = None  # rad per SI unit
    lock_x: np.ndarray | None = None
    lock_dx: np.ndarray | None = None        # d lock_x / d design (nx, n variables)
    cusp_x: np.ndarray | None = None
    cusp_p: np.ndarray | None = None
    keys: tuple = SPRING_KEYS

    def __post_init__(self):
        for f in ("grad_force", "grad_angle", "grad_cusp_angle"):
            if getattr(self, f) is None:
                setattr(self, f, np.full(len(self.design), np.nan))

    def raise_if_failed(self) -> "DesignEvaluation":
        if not self.ok:
            raise DesignError(self.message, self.reason)
        return self

    def as_dict(self) -> dict:
        d = dict(zip(self.keys, map(float, self.design)), ok=bool(self.ok))
        if self.ok:
            d.update(initial_overcentre_angle_deg=math.degrees(self.initial_overcentre_angle),
                     critical_unlock_force_N=float(self.critical_unlock_force),
                     critical_unlock_angle_deg=math.degrees(self.critical_unlock_angle))
        else:
            d.update(reason=self.reason, message=self.message)
        return d


@dataclass
class Counts:
    """Model evaluations: direct solves and the residual / Jacobian evaluations inside them."""

    cusp_solves: int = 0
    equilibrium_solves: int = 0
    cold_starts: int = 0            # solves that needed a scan for their start (no usable warm start)
    designs: int = 0                # distinct designs evaluated
    failures: int = 0
    residual_evals: int = 0
    jacobian_evals: int = 0

    @property
    def model_evaluations(self) -> int:
        return self.cusp_solves + self.equilibrium_solves

    def as_dict(self) -> dict:
        return dict(model_evaluations=self.model_evaluations, cusp_solves=self.cusp_solves,
                    equilibrium_solves=self.equilibrium_solves, cold_starts=self.cold_starts,
                    designs=self.designs, failures=self.failures, residual_evals=self.residual_evals,
                    jacobian_evals=self.jacobian_evals)

    def __sub__(self, other: "Counts") -> "Counts":
        return Counts(*(getattr(self, f) - getattr(other, f) for f in
                        ("cusp_solves", "equilibrium_solves", "cold_starts", "designs", "failures",
                         "residual_evals", "jacobian_evals")))

    def copy(self) -> "Counts":
        return copy.copy(self)


def _counting_model(model, counts: Counts):
    """A shallow copy of the model whose residual / Jacobian evaluations (the protocol's
    ``residual``, ``jacobian``, ``residual_and_jacobian``) are counted; the model given is left
    untouched."""
    m = copy.copy(model)
    res, jac, raj = model.residual, model.jacobian, model.residual_and_jacobian

    def residual(x, p):
        counts.residual_evals += 1
        return res(x, p)

    def jacobian(x, p):
        counts.jacobian_evals += 1
        return jac(x, p)

    def residual_and_jacobian(x, p):
        counts.jacobian_evals += 1
        return raj(x, p)
    m.residual, m.jacobian, m.residual_and_jacobian = residual, jacobian, residual_and_jacobian
    return m


class DesignEvaluator:
    """F_uc(X) and theta_ov0(X) with exact gradients, by direct solves warm-started from earlier designs.

    ``warm="previous"`` starts each solve from the last successful design (for paths: SLSQP, the
    trade-off curve, scan rows); ``warm="nearest"`` from the nearest successful design evaluated so
    far, in scaled variables (for population methods).  A failed warm start is retried from a coarse
    scan (cold start) before the design is declared outside the region (``ok=False``).  Results are
    cached per design; ``counts`` has the model evaluations.

    ``variables``: the design variables, any named parameters the balances depend on
    (``check_variables``; default the paper's (k, l_u, s_l), by role); ``bounds`` their (low, high)
    in SI (default ``default_bound`` of each: the paper's bounds for the paper's three)."""

    def __init__(self, model=None, base: np.ndarray | None = None, bounds=None,
                 warm: str = "previous", theta_s: float | None = None, variables=None):
        from ..model import Gear
        model = Gear.load() if model is None else model
        self.counts = Counts()
        roles = model.roles
        if variables is None:
            variables = tuple(r.name for r in roles.spring)
        elif isinstance(variables, str):
            variables = [v.strip() for v in variables.split(",")]
        # a geometric design variable changes the gear (``model.at``): its column of dF/dp exact
        # (``differentiating``), and the structural angle re-solved for each design
        self._geometric = tuple(v for v in variables if v in model.geometric_parameters)
        self.model = _counting_model(model.differentiating(self._geometric), self.counts)
        # the same equations without the geometric columns of dF/dp (they cost more than the
        # residual and Jacobian): for the solves that need only F and dF/dx (the straight side-stay,
        # the lock's search and Newton), which a design outside the region spends most on
        self._plain = _counting_model(model, self.counts) if self._geometric else self.model
        self.variables = check_variables(self.model, variables)
        self.base = self.model.parameter_vector(base=base, **{roles.unlock_force.name: 0.0,
                                                              roles.retraction_moment.name: 0.0})
        self.idx = [self.model.param_index(n) for n in self.variables]
        self.keys = tuple(variable_key(self.model, n) for n in self.variables)
        self.iF, self.iM = roles.unlock_force.index, roles.retraction_moment.index
        if bounds is None:
            bounds = [default_bound(self.model, n, self.base)[:2] for n in self.variables]
        self.bounds = _design_bounds(bounds, self.variables)
        if warm not in ("previous", "nearest"):
            raise InputError(f"DesignEvaluator: warm = {str(warm)[:20]!r} must be 'previous' or 'nearest'")
        self.warm = warm
        self.theta_s = structural_angle(self.model) if theta_s is None else theta_s
        self._cache: dict[bytes, DesignEvaluation] = {}
        self._good: list[DesignEvaluation] = []
        self._locks: list = []          # every lock solved (``nearby.Known``: x, theta_ov0, p, dx/d design)
        self._grad_theta = np.concatenate([self.model.overcentre_gradient(),
                                           np.zeros(self.model.nx - self.model.nq)])

    # ------------------------------------------------------------------ helpers
    @property
    def default_design(self) -> np.ndarray:
        return self.base[self.idx].copy()

    def scale(self, design) -> np.ndarray:
        return to_unit_box(self.bounds, design)

    def unscale(self, z) -> np.ndarray:
        return from_unit_box(self.bounds, z)

    def params(self, design, **overrides) -> np.ndarray:
        p = self.base.copy()
        p[self.idx] = np.asarray(design, float)
        for n, v in overrides.items():
            p[self.model.param_index(n)] = v
        return p

    def _start(self, design):
        if not self._good:
            return None
        if self.warm == "previous":
            return self._good[-1]
        z = self.scale(design)
        zs = np.array([self.scale(e.design) for e in self._good])
        return self._good[int(np.argmin(np.linalg.norm(zs - z, axis=1)))]

    # ------------------------------------------------------------------ the two solves
    def _lock(self, p):
        """The lock at F_u = 0, M_act = 0 as a nearby gear (``analysis.nearby``) of the nearest (or
        previous) lock solved so far, predicted to first order with its IFT tangent, else the
        search of ``branches.lock``.  Returns (x, dx/d design)."""
        design = p[self.idx]
        known = None
        if self._locks:
            if self.warm == "previous":
                known = self._locks[-1]
            else:
                zs = np.array([self.scale(k.p[self.idx]) for k in self._locks])
                known = self._locks[int(np.argmin(np.linalg.norm(zs - self.scale(design), axis=1)))]
        r = nearby_lock(self._plain, p, self.theta_s, known)
        self.counts.equilibrium_solves += r.warm + r.cold
        self.counts.cold_starts += r.cold
        if not r.success:
            raise DesignError(r.message, "no_lock")
        dx = self.lock_tangent(r.x, p)
        self._locks.append(Known(r.x, r.angle, p.copy(), dx, self.idx))
        if len(self._locks) > 4000:
            del self._locks[: 1000]
        return r.x, dx

    def _cusp_prediction(self, p, start):
        """The first-order prediction of the cusp from an earlier design ``start`` (its IFT
        sensitivities), put on the equilibrium manifold of p at the predicted force and angle (or
        the start's state and loads where that does not assemble); None if the prediction is no
        force or its balance is singular."""
        m = self.model
        dd = p[self.idx] - start.design
        Fp = start.critical_unlock_force + float(start.grad_force @ dd)
        thp = start.critical_unlock_angle + float(start.grad_cusp_angle @ dd)
        if not (np.isfinite(Fp) and np.isfinite(thp)) or Fp <= 0:
            return None
        try:
            pg = p.copy()
            pg[self.iF] = Fp
            return m.static_state(thp, pg, seed=start.cusp_x[: m.nq])
        except np.linalg.LinAlgError:
            return None
        except GearError:
            gp = p.copy()
            gp[[self.iF, self.iM]] = start.cusp_p[[self.iF, self.iM]]
            return start.cusp_x, gp

    def _cusp(self, p, start):
        """The cusp as a nearby gear (``analysis.nearby``) of the design ``start`` (None: cold)."""
        guess = None if start is None else self._cusp_prediction(p, start)
        r = nearby_cusp(self.model, p, self.theta_s, [] if guess is None else [("prediction", guess)],
                        None if start is None else start.critical_unlock_angle, sensitive_to=self.variables)
        self.counts.cusp_solves += (start is not None) + r.cold
        self.counts.cold_starts += r.cold
        if not r.success:
            raise DesignError(r.message, "no_cusp")
        return r.cusp

    @property
    def n(self) -> int:
        """The number of design variables."""
        return len(self.variables)

    def lock_tangent(self, x, p) -> np.ndarray:
        """d x / d(design variables) at the lock (x, p): implicit function theorem, -F_x^{-1} F_p."""
        return statics.parameter_tangent(self.model, x, p, self.variables)

    def angle_gradient(self, x, p) -> np.ndarray:
        """d theta_ov0 / d(design variables) at the lock (x, p): grad theta_ov . d q / d p."""
        return self._grad_theta @ self.lock_tangent(x, p)

    # ------------------------------------------------------------------ public
    def evaluate(self, design) -> DesignEvaluation:
        """The design's F_uc and theta_ov0 with gradients; ``ok=False`` (never garbage) outside."""
        design = np.array(design, float).reshape(self.n)
        key = design.tobytes()
        if key in self._cache:
            return self._cache[key]
        self.counts.designs += 1
        try:
            p = self.model.parameter_vector(base=self.params(design))
        except GearError as exc:
            ev = DesignEvaluation(design, False, "invalid_parameters", str(exc), keys=self.keys)
            self.counts.failures += 1
            self._cache[key] = ev
            return ev
        start = self._start(design)
        try:
            if self._geometric:
                try:
                    self.theta_s = structural_angle(self._plain.at(p))
                except GearError as exc:
                    raise DesignError(f"the side-stay of this design never straightens ({exc})", "no_lock") from None
            x, dx = self._lock(p)
            th0 = self.model.overcentre_angle(x)
            gth = self._grad_theta @ dx
            cu = self._cusp(p, start)
            ev = DesignEvaluation(design, True, critical_unlock_force=cu.critical_unlock_force,
                                  critical_unlock_angle=cu.critical_unlock_angle, initial_overcentre_angle=th0,
                                  grad_force=np.array([cu.sensitivity[n] for n in self.variables]),
                                  grad_angle=gth, lock_x=x, lock_dx=dx, cusp_x=cu.x, cusp_p=cu.p,
                                  grad_cusp_angle=np.array([cu.angle_sensitivity.get(n, 0.0) for n in self.variables]),
                                  keys=self.keys)
            self._good.append(ev)
        except DesignError as exc:
            ev = DesignEvaluation(design, False, exc.reason, str(exc), keys=self.keys)
            self.counts.failures += 1
        self._cache[key] = ev
        return ev

    def cusp(self, design):
        """The cusp alone (``mlg_pin.analysis.folds.Cusp``) of a design, warm-started like ``evaluate``;
        raises DesignError(reason="no_cusp") where there is no cusp with a positive force."""
        design = np.array(design, float).reshape(self.n)
        return self._cusp(self.model.parameter_vector(base=self.params(design)), self._start(design))

    def __call__(self, design) -> DesignEvaluation:
        return self.evaluate(design)

    def lock_angle(self, design) -> float:
        """theta_ov0 (rad) only: one equilibrium solve, no cusp (for constraint checks)."""
        design = np.array(design, float).reshape(self.n)
        key = design.tobytes()
        if key in self._cache:
            ev = self._cache[key]
            if ev.ok:
                return ev.initial_overcentre_angle
            if ev.reason != "no_cusp":
                raise DesignError(ev.message, ev.reason)
        p = self.model.parameter_vector(base=self.params(design))
        if self._geometric:             # this design's straight side-stay, not the last design's
            try:
                self.theta_s = structural_angle(self._plain.at(p))
            except GearError as exc:
                raise DesignError(f"the side-stay of this design never straightens ({exc})", "no_lock") from None
        x, _ = self._lock(p)
        return self.model.overcentre_angle(x)
