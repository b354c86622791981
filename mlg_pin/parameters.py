"""The file's named parameters as a vector: shared by every model of the gear."""
from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError


class NamedParameters:
    """Mixin for a model built from a ``GearDescription`` (``self.description``): parameters in
    file order (``param_names``), their defaults, overrides by name, and validation."""

    def _init_parameters(self) -> None:
        desc = self.description
        self.param_names = tuple(desc.parameters)
        self._pidx = {n: i for i, n in enumerate(self.param_names)}
        self.defaults = np.array([desc.parameters[n].value for n in self.param_names])

    def parameter_vector(self, base: np.ndarray | None = None, **overrides: float) -> np.ndarray:
        """Parameters in ``param_names`` order: the file's defaults (or ``base``) with overrides, SI."""
        p = (self.defaults if base is None else np.asarray(base, float)).copy()
        for name, value in overrides.items():
            p[self.param_index(name)] = float(value)
        self.check_parameters(p)
        return p

    def check_parameters(self, p: np.ndarray) -> None:
        if p.shape != (len(self.param_names),):
            raise ParameterError(f"parameter vector has shape {p.shape}, expected ({len(self.param_names)},)")
        for i, name in enumerate(self.param_names):
            v = p[i]
            if not math.isfinite(v):
                raise ParameterError(f"parameter '{name}' is not finite ({v})")
            mn = self.description.parameters[name].minimum
            if mn is not None and v < mn:
                raise ParameterError(f"parameter '{name}' = {v:g} is below its minimum {mn:g}")

    def param_index(self, name: str) -> int:
        try:
            return self._pidx[name]
        except KeyError:
            raise ParameterError(f"unknown parameter '{name}' (the gear has: {', '.join(self.param_names)})") from None

    def _values(self, p) -> dict[str, float]:
        return dict(zip(self.param_names, p))
