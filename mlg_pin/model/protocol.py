"""What every statics model of a mechanism provides, and the parts all models share.

A model is the exact Pinocchio model (``mlg_pin.model.exact.Gear``) or the paper's formulation
(``mlg_pin.model.paper_model.PaperModel``).  They differ only in their equations and in how they
close the loops; everything else (static states, tangents, stiffness, the stop, the search for
stable equilibria) is written once, in ``mlg_pin.model.statics``, against ``Model`` below.

The state ``x`` is ``(configuration, internal forces)``: ``x[:nq]`` fixes the geometry (the
configuration), ``x[nq:]`` are the closure or joint forces.  The equations ``F(x; p) = 0`` split
into geometric rows (``geometry_rows``: they involve the configuration only) and force rows
(``force_rows``), which at a fixed configuration are affine in the internal forces and in each of
the ``affine_parameters`` (force magnitudes, spring constants): that is what makes a static state
at a prescribed over-centre angle one linear solve.

Parameters ``p`` are one ndarray in ``param_names`` order from the command line to the residual.
Names and units are resolved at the edge; analyses find the parameters they need by role
(``model.roles``: the unlock force, the retraction moment, the stop, the retracted angle, the lock
spring's constants), never by the bundled gear's names.
"""
from __future__ import annotations

import copy
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import GearFileError, ParameterError, ParameterRangeError
from . import checks, geometry
from .description import GearDescription, ValueRef, parse_description


@dataclass(frozen=True)
class Role:
    """One role of the model (``what``, in words): a parameter (``index`` into p, ``parameter`` its
    name) or a constant of the file."""
    what: str
    parameter: str | None = None
    index: int | None = None
    constant: float | None = None
    source: str = ""                 # the file, for messages

    @property
    def present(self) -> bool:
        return self.index is not None or self.constant is not None

    @property
    def name(self) -> str:
        """The parameter's name (to vary it); a clear error if the file fixes it as a number."""
        if self.parameter is None:
            if self.constant is None:
                raise GearFileError(f"{self.source}: the model has no {self.what}")
            raise GearFileError(f"{self.source}: the {self.what} is the constant {self.constant:g}; "
                                f"make it a <mlg:parameter> to vary it")
        return self.parameter

    def value(self, p: np.ndarray) -> float:
        """Its value (SI) at the parameters p."""
        if self.index is not None:
            return float(p[self.index])
        if self.constant is None:
            raise GearFileError(f"{self.source}: the model has no {self.what}")
        return float(self.constant)


@dataclass(frozen=True)
class ParameterRoles:
    """The roles of the model's parameters (see ``GearDescription.roles``)."""
    unlock_force: Role
    retraction_moment: Role
    stop_angle: Role
    retracted_angle: Role
    spring_stiffness: Role
    spring_free_length: Role
    spring_lower_attachment: Role      # the lock spring's end on the lower lock link (the paper's s_l)
    spring_upper_attachment: Role      # its end on the upper side-stay (the paper's s_u)

    @property
    def spring(self) -> tuple[Role, Role, Role]:
        """The paper's design variables (k, l_u, s_l), in that order."""
        return self.spring_stiffness, self.spring_free_length, self.spring_lower_attachment


class NamedParameters:
    """Mixin for a model built from a ``GearDescription`` (``self.description``): parameters in
    file order (``param_names``), their defaults, overrides by name, validation, and roles."""

    def _init_parameters(self) -> None:
        desc = self.description
        self.param_names = tuple(desc.parameters)
        self._pidx = {n: i for i, n in enumerate(self.param_names)}
        self.defaults = np.array([desc.parameters[n].value for n in self.param_names])
        self._minima = np.array([math.nan if desc.parameters[n].minimum is None else desc.parameters[n].minimum
                                 for n in self.param_names])
        self.roles = self._resolve_roles()
        self.affine_parameters = self._affine_parameters()
        # geometric parameters (``mlg_pin.model.geometry``): a model has one geometry, theirs
        # at ``defaults``; ``at(p)`` is the model at p's
        self.geometric_parameters = tuple(desc.geometric_parameters)
        self._geo_idx = np.array([self._pidx[n] for n in self.geometric_parameters], dtype=int)
        self._geo_values = self.defaults[self._geo_idx].copy()
        self._family: _Family | None = None
        self._fd_idx: tuple[int, ...] = ()       # geometric columns of dF/dp to compute (see differentiating)
        self.root_description = desc            # the file (a model at other geometry: its source)

    def _role(self, what: str, ref: ValueRef | None) -> Role:
        src = self.description.path
        if ref is None:
            return Role(what, source=src)
        if ref.parameter is None:
            return Role(what, constant=ref.constant, source=src)
        return Role(what, ref.parameter, self._pidx[ref.parameter], source=src)

    def _resolve_roles(self) -> ParameterRoles:
        r = self.description.roles
        spring = r.lock_spring
        lower = self.description.overcentre.lower_link
        ends = {} if spring is None else {("lower" if a.link == lower else "upper"): a for a in spring.ends}
        return ParameterRoles(
            unlock_force=self._role("unlock force", r.unlock_force),
            retraction_moment=self._role("retraction moment", r.retraction_moment),
            stop_angle=self._role("stop angle", r.stop_angle),
            retracted_angle=self._role("retracted strut angle (<mlg:uplock>)", r.retracted_angle),
            spring_stiffness=self._role("lock spring stiffness", spring.stiffness if spring else None),
            spring_free_length=self._role("lock spring free length", spring.free_length if spring else None),
            spring_lower_attachment=self._role("lock spring attachment on the lower lock link",
                                               ends["lower"].distance if "lower" in ends else None),
            spring_upper_attachment=self._role("lock spring attachment on the upper side-stay",
                                               ends["upper"].distance if "upper" in ends else None))

    def _affine_parameters(self) -> tuple[str, ...]:
        """Parameters the force rows are affine in at a fixed configuration: force magnitudes,
        moments, spring stiffness and free length (each on its own)."""
        d = self.description
        refs = [e.stiffness for e in d.springs] + [e.free_length for e in d.springs]
        refs += [e.force for e in d.actuators] + [jm.moment for jm in d.joint_moments]
        names = {r.parameter for r in refs if r is not None and r.parameter is not None}
        return tuple(n for n in self.param_names if n in names)

    # --- geometric parameters ----------------------------------------------------------------
    def at(self, p: np.ndarray):
        """The model at the geometry of ``p`` (its geometric parameters' values): itself when they
        are its own, else the same file with those values applied (``geometry.apply``: built once
        per geometry and kept).  Analyses run on one geometry: give them ``model.at(p)``."""
        if not self._geo_idx.size:
            return self
        try:
            p = np.asarray(p, float)
        except (TypeError, ValueError):
            return self                  # not numbers: the model's own input checks say so
        if p.shape != self.defaults.shape:
            return self
        g = p[self._geo_idx]
        if (g == self._geo_values).all():        # (the hot path: array_equal costs 5x more)
            return self
        self.check_parameters(p)         # a NaN or negative length: one line, naming it
        if self._family is None:
            self._family = _Family(self)
        return self._family.get(g, self._fd_idx)

    def differentiating(self, names) -> "NamedParameters":
        """This model with dF/dp computed for the geometric parameters ``names`` too (exact, from
        the kinematics: ``_geometric_columns``; other geometric columns of dF/dp are NaN: not
        computed, as the residual and Jacobian alone are cheaper)."""
        if isinstance(names, (str, bytes)) or not hasattr(names, "__iter__"):
            raise ParameterError(f"differentiating: names = {str(names)[:40]!r} is not a list of parameter names "
                                 f"(e.g. gear.differentiating(['l4']))")
        names = list(names)
        for n in names:
            self.param_index(n)                 # an unknown name: one line naming it (not ignored)
        idx = tuple(sorted({self.param_index(n) for n in names if n in self.geometric_parameters}))
        if idx == self._fd_idx:
            return self
        m = copy.copy(self)
        m._fd_idx = idx
        if m._family is None:
            m._family = self._family = _Family(self)
        return m

    def _variant(self, values: dict[str, float]):
        """The model of this file with the geometric parameters at ``values`` (SI), for ``at``:
        built from the edited text here; the exact model makes it in place
        (``mlg_pin.model.variant``)."""
        return self._build_variant(values)

    def _build_variant(self, values: dict[str, float]):
        """The model of this file with the geometric parameters at ``values`` (SI), built from the
        edited URDF text (``geometry.apply``, then parsed): the gear an engineer would get by
        editing the file (the exact model's tests check its in-place variants against it)."""
        d = self.root_description
        xml = geometry.apply(d, d.geometry, values)
        desc = parse_description(xml, variant_path(d, values))
        desc.source_path, desc.xacro_args, desc.sha256 = d.source_path, d.xacro_args, d.sha256
        m = type(self)(desc)
        m.root_description = d
        # the values exactly as asked (a value in degrees goes through the file's unit)
        for n, v in values.items():
            m.defaults[m.param_index(n)] = v
        m._geo_values = m.defaults[m._geo_idx].copy()
        return m

    def _geometric_columns(self, x: np.ndarray, p: np.ndarray, Jp: np.ndarray) -> None:
        """Fill dF/dp's geometric columns: exact (``_exact_columns``, from the kinematics of the
        evaluation just made) for those asked for (``differentiating``), NaN else."""
        if not self._geo_idx.size:
            return
        Jp[:, self._geo_idx] = np.nan
        if self._fd_idx:
            which = [self.geometric_parameters.index(self.param_names[k]) for k in self._fd_idx]
            Jp[:, list(self._fd_idx)] = self._exact_columns(x, p, which)

    def provenance(self, p: np.ndarray | None = None) -> dict:
        """What a result was computed from: the model file, the sha256 of its bytes, the xacro args
        it was expanded with, and the parameters ``p`` sets away from the file's values (SI)."""
        d = self.root_description
        out = dict(model_file=str(d.path), sha256=getattr(d, "sha256", "") or "",
                   xacro_args=dict(getattr(d, "xacro_args", {}) or {}))
        if p is not None:
            p = np.asarray(p, float)
            file_values = d.parameter_values()
            out["parameter_overrides_SI"] = {n: float(v) for n, v in zip(self.param_names, p)
                                             if v != file_values[n]}
        return out

    def parameter_vector(self, base: np.ndarray | None = None, **overrides: float) -> np.ndarray:
        """Parameters in ``param_names`` order: the file's defaults (or ``base``) with overrides, SI."""
        p = self.defaults.copy() if base is None else checks.parameters(self, base, "parameter_vector: base")
        for name, value in overrides.items():
            i = self.param_index(name)
            try:
                p[i] = float(value)
            except (TypeError, ValueError):
                raise ParameterError(f"parameter '{name}' = {str(value)[:40]!r} is not a number") from None
        self.check_parameters(p)
        return p

    def check_parameters(self, p: np.ndarray) -> None:
        """Refuse a parameter vector of the wrong shape, with a non-finite entry or a value below
        its parameter's minimum (ParameterError, naming it)."""
        try:
            p = np.asarray(p, float)
        except (TypeError, ValueError):
            raise ParameterError("the parameter vector is not a vector of numbers") from None
        if p.shape != (len(self.param_names),):
            raise ParameterError(f"parameter vector has shape {p.shape}, expected ({len(self.param_names)},)")
        if np.isfinite(p).all() and not (p < self._minima).any():     # (a NaN minimum: none)
            return
        for i, name in enumerate(self.param_names):
            v = p[i]
            if not math.isfinite(v):
                raise ParameterError(f"parameter '{name}' is not finite ({v})")
            mn = self.description.parameters[name].minimum
            if mn is not None and v < mn:
                raise ParameterRangeError(f"parameter '{name}' = {v:g} is below its minimum {mn:g}")

    def param_index(self, name: str) -> int:
        try:
            return self._pidx[name]
        except (KeyError, TypeError):
            raise ParameterError(f"unknown parameter '{name}' (the gear has: {', '.join(self.param_names)})") from None

    def _values(self, p) -> dict[str, float]:
        return dict(zip(self.param_names, p))

    def check_solution(self, x: np.ndarray, what: str) -> None:
        """Refuse a solution the model's equations cannot vouch for (``Gear``: a planar loop whose
        dropped component is not small, ``PlanarityError``); the statics call it on every state
        they return.  The paper's formulation is planar by construction: nothing to check."""

    # --- the statics algorithms, as methods for convenience (they live in ``statics``) ---------
    def static_state(self, theta_ov: float, p: np.ndarray, free: str | None = None, seed=None):
        """``statics.static_state(self, ...)``: the equilibrium at a prescribed theta_ov (rad)."""
        from . import statics
        return statics.static_state(self, theta_ov, p, free=free, seed=seed)

    def solve_equilibrium(self, x0: np.ndarray, p: np.ndarray, tol: float = 1e-9, max_iter: int = 50):
        """``statics.solve_equilibrium(self, ...)``: Newton on F(x; p) = 0 from x0."""
        from . import statics
        return statics.solve_equilibrium(self, x0, p, tol=tol, max_iter=max_iter)

    def reduced_stiffness(self, x: np.ndarray, p: np.ndarray) -> float:
        """``statics.reduced_stiffness(self, ...)``: stiffness about theta_ov (N*m/rad)."""
        from . import statics
        return statics.reduced_stiffness(self, x, p)

    def stop_state(self, p: np.ndarray, stop_angle: float | None = None):
        """``statics.stop_state(self, ...)``: resting on the lock-link stop."""
        from . import statics
        return statics.stop_state(self, p, stop_angle)


def variant_path(d: GearDescription, values: dict[str, float]) -> str:
    """The name of the file ``d`` at the geometric values ``values`` (SI), in messages: the file's
    path and the values that differ from its own."""
    changed = ", ".join(f"{n} = {v:.6g}" for n, v in values.items() if v != d.parameters[n].value)
    return f"{d.path} (at {changed} SI)"


class _Family:
    """The models of one file at other values of its geometric parameters, built on demand and
    kept (the last ``SIZE``): a continuation in a deflection asks for the same few again and again."""
    SIZE = 64

    def __init__(self, root):
        self.root = root
        self.cache: OrderedDict = OrderedDict()

    def get(self, g: np.ndarray, fd: tuple[int, ...]):
        key = (g.tobytes(), fd)
        m = self.cache.get(key)
        if m is None:
            plain = self.cache.get((g.tobytes(), ()))
            if plain is None:
                plain = self.root._variant(dict(zip(self.root.geometric_parameters, map(float, g))))
                plain._family = self
                self._put((g.tobytes(), ()), plain)
            m = plain
            if fd:
                m = copy.copy(plain)
                m._fd_idx = fd
                self._put(key, m)
        else:
            self.cache.move_to_end(key)
        return m

    def _put(self, key, m) -> None:
        self.cache[key] = m
        while len(self.cache) > self.SIZE:
            self.cache.popitem(last=False)


@runtime_checkable
class Model(Protocol):
    """The interface ``statics`` and the analyses use; both models implement it."""

    description: GearDescription
    param_names: tuple[str, ...]
    defaults: np.ndarray
    roles: ParameterRoles
    affine_parameters: tuple[str, ...]
    nq: int                        # configuration unknowns: x[:nq]
    nx: int                        # state size
    geometry_rows: slice           # rows of F that involve the configuration only
    force_rows: slice              # rows affine in x[nq:] and in each affine parameter

    def residual(self, x: np.ndarray, p: np.ndarray) -> np.ndarray: ...

    def jacobian(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def residual_and_jacobian(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def assemble(self, theta_ov: float, seed: np.ndarray | None = None) -> np.ndarray:
        """The configuration (nq) closing the loops at the over-centre angle theta_ov (rad)."""

    def overcentre_angle(self, x: np.ndarray) -> float:
        """theta_ov (rad) of a state or configuration: positive above over-centre."""

    def overcentre_gradient(self) -> np.ndarray:
        """d theta_ov / d configuration (nq,), constant."""

    def retraction_angle(self, x: np.ndarray) -> float:
        """theta1 (rad), the angle of the strut joint: positive retracting."""

    def retraction_gradient(self) -> np.ndarray:
        """d theta1 / d configuration (nq,), constant."""

    def stop_column(self, x: np.ndarray) -> np.ndarray:
        """dF/dr (nx,): how a reaction moment r of the over-centre stop (N*m, positive pushing
        theta_ov up, acting between the two lock links) enters the equations."""

    def state_scale(self) -> np.ndarray:
        """Typical magnitudes of the state components, for norms and continuation."""

    def check_solution(self, x: np.ndarray, what: str) -> None:
        """Raise a GearError if the state x, a solution of F = 0, is not one of the mechanism
        (a planar loop that is no longer planar)."""

    def parameter_vector(self, base: np.ndarray | None = None, **overrides: float) -> np.ndarray: ...

    def param_index(self, name: str) -> int: ...
