"""The continuation problem: residual, derivatives, callbacks and scales.

`Problem` is the single place where user callbacks are invoked.  It validates
shapes once, counts evaluations (the benchmark and the branch summaries report
them), and supplies finite-difference Jacobians when analytic ones are absent.
Everything else in the package talks to the user's model only through it.
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from .errors import ConvergenceError, InputError

__all__ = ["Problem", "ConvergenceError"]   # ConvergenceError re-exported for old imports


def _finite_vector(name: str, value, n: int | None = None) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim != 1:
        raise InputError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InputError(f"{name} must have length {n}, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains non-finite values")
    return arr


class Problem:
    """A parametrised system ``F(x, p) = 0`` with optional derivatives and monitors.

    Parameters
    ----------
    residual : callable ``F(x, p) -> ndarray(n)``; ``p`` is an ndarray ordered as
        ``param_names`` (the key order of ``p0``).
    x0 : ndarray(n), starting state (need not solve F exactly; it is corrected).
    p0 : dict name -> float, starting parameters; their order defines ``param_names``.
    jac_x : optional ``(x, p) -> ndarray(n, n)``; central finite differences if None.
    jac_p : optional ``(x, p) -> ndarray(n, m)`` for all parameters; central FD
        (only of the needed columns) if None.
    observables : optional dict name -> ``f(x, p) -> float`` recorded along branches.
    stability : optional ``(x, p) -> float``, > 0 means stable.
    events : optional dict name -> ``g(x, p) -> float``; zero crossings give "UZ" points.
    x_scale : optional ndarray(n) of typical magnitudes (default ones).
    p_scale : optional dict name -> typical magnitude (default ``max(|p0|, 1)``).
    fd_step : relative step for finite differences of the residual (default eps**(1/3),
        optimal for central differences).

    All callbacks receive ``p`` as an ndarray in ``param_names`` order.
    """

    def __init__(
        self,
        residual: Callable,
        x0,
        p0: Mapping[str, float],
        jac_x: Callable | None = None,
        jac_p: Callable | None = None,
        observables: Mapping[str, Callable] | None = None,
        stability: Callable | None = None,
        events: Mapping[str, Callable] | None = None,
        x_scale=None,
        p_scale: Mapping[str, float] | None = None,
        fd_step: float | None = None,
    ):
        if not callable(residual):
            raise InputError("residual must be callable F(x, p) -> ndarray(n)")
        if not isinstance(p0, Mapping) or len(p0) == 0:
            raise InputError("p0 must be a non-empty dict name -> float")
        self.residual_fn = residual
        self.jac_x_fn = jac_x
        self.jac_p_fn = jac_p
        self.param_names: list[str] = [str(k) for k in p0.keys()]
        self._pindex = {k: i for i, k in enumerate(self.param_names)}
        self.p0 = _finite_vector("p0", [float(v) for v in p0.values()])
        self.x0 = _finite_vector("x0", x0)
        self.n = self.x0.shape[0]
        self.m = self.p0.shape[0]
        self.observables = dict(observables or {})
        self.events = dict(events or {})
        self.stability_fn = stability
        for name, d in (("observables", self.observables), ("events", self.events)):
            for k, f in d.items():
                if not callable(f):
                    raise InputError(f"{name}[{k!r}] must be callable f(x, p) -> float")
        if x_scale is None:
            self.x_scale = np.ones(self.n)
        else:
            self.x_scale = _finite_vector("x_scale", x_scale, self.n)
            if np.any(self.x_scale <= 0):
                raise InputError("x_scale entries must be > 0")
        self.p_scale = np.maximum(np.abs(self.p0), 1.0)
        for k, v in (p_scale or {}).items():
            self.p_scale[self.param_index(k)] = float(v)
        if np.any(~np.isfinite(self.p_scale)) or np.any(self.p_scale <= 0):
            raise InputError("p_scale entries must be finite and > 0")
        self.fd_step = float(fd_step) if fd_step is not None else np.finfo(float).eps ** (1 / 3)
        self.n_residual_evals = 0
        self.n_jacobian_evals = 0          # calls of jac_x (analytic or finite differences)
        self.n_param_jacobian_evals = 0    # calls of the analytic jac_p (its FD costs residuals)
        # Validate the residual's shape and finiteness once, at the start, so a
        # wrong model fails loudly here rather than as a mysterious Newton failure.
        f0 = self.residual(self.x0, self.p0)
        if not np.all(np.isfinite(f0)):
            raise InputError("residual is not finite at (x0, p0)")

    # ---------------------------------------------------------------- helpers
    def param_index(self, name: str) -> int:
        """Position of parameter ``name`` in the parameter vector."""
        try:
            return self._pindex[name]
        except KeyError:
            raise InputError(f"unknown parameter {name!r}; known: {self.param_names}") from None

    def p_vector(self, values: Mapping[str, float] | np.ndarray | None = None) -> np.ndarray:
        """Full parameter vector from a dict of (possibly partial) overrides of p0."""
        p = self.p0.copy()
        if values is None:
            return p
        if isinstance(values, Mapping):
            for k, v in values.items():
                p[self.param_index(k)] = float(v)
            return p
        return _finite_vector("p", values, self.m)

    def p_dict(self, p: np.ndarray) -> dict[str, float]:
        return {k: float(p[i]) for i, k in enumerate(self.param_names)}

    # ------------------------------------------------------------ evaluations
    def residual(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """F(x, p) with shape check; counts one residual evaluation."""
        self.n_residual_evals += 1
        f = np.asarray(self.residual_fn(x, p), dtype=float)
        if f.shape != (self.n,):
            f = f.reshape(-1) if f.size == self.n else f
            if f.shape != (self.n,):
                raise InputError(f"residual must return shape ({self.n},), got {np.shape(f)}")
        return f

    def jac_x(self, x: np.ndarray, p: np.ndarray, f0: np.ndarray | None = None) -> np.ndarray:
        """dF/dx, analytic if given, else central differences (2n residual calls)."""
        self.n_jacobian_evals += 1
        if self.jac_x_fn is not None:
            J = np.asarray(self.jac_x_fn(x, p), dtype=float)
            if J.shape != (self.n, self.n):
                raise InputError(f"jac_x must return shape ({self.n}, {self.n}), got {J.shape}")
            return J
        J = np.empty((self.n, self.n))
        xp = x.copy()
        for j in range(self.n):
            h = self.fd_step * max(abs(x[j]), self.x_scale[j])
            xj = x[j]
            xp[j] = xj + h
            fp = self.residual(xp, p)
            xp[j] = xj - h
            fm = self.residual(xp, p)
            xp[j] = xj
            J[:, j] = (fp - fm) / (2 * h)
        return J

    def jac_p_col(self, x: np.ndarray, p: np.ndarray, k: int) -> np.ndarray:
        """dF/dp_k (one column): analytic if jac_p given, else central differences."""
        if self.jac_p_fn is not None:
            return self.jac_p(x, p)[:, k]
        h = self.fd_step * max(abs(p[k]), self.p_scale[k])
        pp = p.copy()
        pp[k] = p[k] + h
        fp = self.residual(x, pp)
        pp[k] = p[k] - h
        fm = self.residual(x, pp)
        return (fp - fm) / (2 * h)

    def jac_p(self, x: np.ndarray, p: np.ndarray, cols=None) -> np.ndarray:
        """dF/dp for all parameters (or the given column indices)."""
        if self.jac_p_fn is not None:
            self.n_param_jacobian_evals += 1
            Jp = np.asarray(self.jac_p_fn(x, p), dtype=float)
            if Jp.ndim == 1 and self.m == 1:
                Jp = Jp.reshape(self.n, 1)
            if Jp.shape != (self.n, self.m):
                raise InputError(f"jac_p must return shape ({self.n}, {self.m}), got {Jp.shape}")
            if cols is None:
                return Jp
            # an index array (the fold and cusp systems pass one) as it is: converting a list on every
            # Jacobian point cost as much as the model's own dF/dp
            return Jp[:, cols if isinstance(cols, np.ndarray) else list(cols)]
        cols = range(self.m) if cols is None else cols
        return np.column_stack([self.jac_p_col(x, p, k) for k in cols])

    def observe(self, x: np.ndarray, p: np.ndarray) -> dict[str, float]:
        return {k: float(f(x, p)) for k, f in self.observables.items()}

    def stability(self, x: np.ndarray, p: np.ndarray) -> float | None:
        return None if self.stability_fn is None else float(self.stability_fn(x, p))

    def event_values(self, x: np.ndarray, p: np.ndarray) -> dict[str, float]:
        return {k: float(g(x, p)) for k, g in self.events.items()}

    def counts(self) -> tuple[int, int]:
        """``(residual evaluations, jac_x evaluations)`` so far (see also ``n_param_jacobian_evals``)."""
        return self.n_residual_evals, self.n_jacobian_evals

    def __repr__(self) -> str:
        return f"Problem(n={self.n}, params={self.param_names})"


def fmt(v: float) -> str:
    """Compact number formatting for summaries and messages."""
    if v is None or not math.isfinite(v):
        return str(v)
    return f"{v:.6g}"
