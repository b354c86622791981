"""Continuation results: `SpecialPoint` and `Branch`, a branch's printed summary and its
operations (``join``, ``subset``, ``upto``).

A branch is saved as one checksummed, crash-safe pair ``<stem>.npz`` + ``<stem>.json`` and
loaded validated: ``Branch.save``/``Branch.load`` turn it into the file's arrays and metadata and
back; the format itself (checksums, the renames, bounded reading, validation, the versions that
still load) is ``branch_io``'s.  The labels and stop codes are ``status``'s.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import numpy as np

from .branch_io import FORMAT, SPECIAL_POINT_ARRAYS, read_pair, units_problem, write_pair
from .errors import InputError
from .problem import fmt
from .status import LABELS, StopStatus

__all__ = ["SpecialPoint", "Branch", "LABELS", "StopStatus"]


def _split_joined(reason: str):
    """``(backward, forward)`` reasons of a joined branch's ``"backward: ...; forward: ..."``, else None."""
    if reason and reason.startswith("backward: ") and "; forward: " in reason:
        back, fwd = reason[len("backward: "):].split("; forward: ", 1)
        return back, fwd
    return None


@dataclass
class SpecialPoint:
    """A labelled point of a branch (see ``LABELS``).

    ``index`` is the position in the branch arrays (located points are inserted
    into the branch).  For LP, ``v``/``w`` are the right/left null vectors
    (|v| = 1) and ``quadratic_coefficient`` is ``a = w.F_xx(v,v) / w.F_p``
    (near the fold ``p - p* = -a/2 xi^2`` along ``x = x* + xi v``).
    """

    label: str
    index: int
    x: np.ndarray
    p: dict
    param: str
    observables: dict = field(default_factory=dict)
    tangent: np.ndarray | None = None
    located: bool = False
    residual_norm: float = float("nan")
    stability: float | None = None
    name: str = ""                      # event name for UZ, bound name for EP
    v: np.ndarray | None = None
    w: np.ndarray | None = None
    quadratic_coefficient: float | None = None
    message: str = ""
    params: tuple = ()                  # for fold-curve points: (p1, p2)

    @property
    def a(self):
        return self.quadratic_coefficient

    def __repr__(self) -> str:
        loc = "" if self.located else " (not located)"
        extra = f" [{self.name}]" if self.name else ""
        return f"SpecialPoint({self.label}{extra} at {self.param} = {fmt(self.p[self.param])}{loc})"


@dataclass
class Branch:
    """A computed branch.  Arrays have one row per point (N points)."""

    param: str
    param_names: list
    x: np.ndarray
    p: np.ndarray
    arclength: np.ndarray
    tangent: np.ndarray
    observables: dict
    stability: np.ndarray | None
    special_points: list
    stop_reason: str
    success: bool
    n_residual_evals: int = 0
    n_jacobian_evals: int = 0
    n_steps: int = 0
    n_failed_steps: int = 0
    params: tuple = ()                  # (p1, p2) for a fold curve, else (param,)
    kind: str = "equilibria"            # or "folds"
    status: StopStatus | None = None    # why it stopped at its last point (see StopStatus)
    backward_status: StopStatus | None = None   # joined branches: why it stopped at its first point
    units: dict = field(default_factory=dict)   # parameter/observable name -> unit, e.g. {"M_act": "N*m"}
    metadata: dict = field(default_factory=dict)  # what made it (JSON values), e.g. the model file and its hash

    # ------------------------------------------------------------ accessors
    def param_values(self, name: str | None = None) -> np.ndarray:
        name = self.param if name is None else name
        try:
            i = self.param_names.index(name)
        except ValueError:
            raise InputError(f"unknown parameter {name!r}; known: {self.param_names}") from None
        return self.p[:, i]

    def __post_init__(self):
        # ``param`` is both the continuation parameter name (attribute, as in
        # the API) and a method ``br.param("M_act")``; a str subclass gives both.
        object.__setattr__(self, "param", _ParamName(self.param, self))
        if self.status is None:
            # Built without a code (version-1 file, or by code older than the codes):
            # infer it from the reason this package wrote.
            joined = _split_joined(self.stop_reason)
            if joined is None:
                self.status = StopStatus.from_reason(self.stop_reason)
            else:
                self.status = StopStatus.from_reason(joined[1])
                if self.backward_status is None:
                    self.backward_status = StopStatus.from_reason(joined[0])
        self.status = StopStatus(self.status)
        if self.backward_status is not None:
            self.backward_status = StopStatus(self.backward_status)
        self.units = _check_units(self.units, self.param_names, self.observables)
        self.metadata = _check_metadata(self.metadata)

    @property
    def stable(self):
        return None if self.stability is None else self.stability > 0

    def __len__(self) -> int:
        return self.x.shape[0]

    def points(self, label: str):
        return [sp for sp in self.special_points if sp.label == label]

    def __str__(self) -> str:
        head = f"fold curve in ({', '.join(self.params)})" if self.kind == "folds" else f"Branch of {self.param}"
        lines = [f"{head}, {len(self)} points, stopped: {self.stop_reason}",
                 f" evaluations: {self.n_residual_evals} residual, {self.n_jacobian_evals} Jacobian;"
                 f" steps: {self.n_steps} accepted, {self.n_failed_steps} rejected"]
        sps = [sp for sp in self.special_points if sp.label != "EP"]
        if sps:
            lines.append(" special points:")
            for i, sp in enumerate(sps, 1):
                pv = ", ".join(f"{k} = {fmt(sp.p[k])}{self._unit(k)}" for k in (self.params or (str(self.param),)))
                obs = "".join(f"  {k} = {fmt(v)}{self._unit(k)}" for k, v in sp.observables.items())
                nm = f" {sp.name}" if sp.name else ""
                loc = "" if sp.located else "  (not located)"
                lines.append(f"  #{i} {sp.label}{nm} at {pv}{obs}{loc}")
        else:
            lines.append(" no special points")
        return "\n".join(lines)

    __repr__ = __str__

    def _unit(self, name: str) -> str:
        """`` <unit>`` of a parameter or observable for printing ("" without one)."""
        u = self.units.get(name, "")
        return f" {u}" if u else ""

    # ------------------------------------------------------------------- IO
    def save(self, path) -> tuple[str, str]:
        """Write ``<stem>.npz`` and ``<stem>.json`` as one unit (``branch_io.write_pair``).

        Returns both paths.  The branch is first checked as `load` checks a file: one that
        would not load again is a `BranchFileError` naming the JSON path, and nothing is written.
        """
        arrays, meta = self._file_content()
        return write_pair(path, arrays, meta)

    def _file_content(self) -> tuple[dict, dict]:
        """The arrays of the NPZ and the JSON metadata (without the two checksums)."""
        arrays = {"x": np.asarray(self.x), "p": np.asarray(self.p), "arclength": np.asarray(self.arclength),
                  "tangent": np.asarray(self.tangent)}
        if self.stability is not None:
            arrays["stability"] = np.asarray(self.stability)
        obs_names = list(self.observables)
        for i, k in enumerate(obs_names):
            arrays[f"obs_{i}"] = np.asarray(self.observables[k])
        sp_meta = []
        for j, sp in enumerate(self.special_points):
            d = {"label": sp.label, "index": int(sp.index), "p": sp.p, "param": str(sp.param),
                 "observables": sp.observables, "located": bool(sp.located),
                 "residual_norm": sp.residual_norm, "stability": sp.stability, "name": sp.name,
                 "quadratic_coefficient": sp.quadratic_coefficient, "message": sp.message,
                 "params": list(sp.params), "arrays": []}
            for a in SPECIAL_POINT_ARRAYS:
                val = getattr(sp, a)
                if val is not None:
                    arrays[f"sp{j}_{a}"] = np.asarray(val)
                    d["arrays"].append(a)
            sp_meta.append(d)
        meta = {"format": FORMAT, "param": str(self.param),
                "param_names": list(self.param_names), "stop_reason": self.stop_reason,
                "success": bool(self.success), "n_residual_evals": int(self.n_residual_evals),
                "n_jacobian_evals": int(self.n_jacobian_evals), "n_steps": int(self.n_steps),
                "n_failed_steps": int(self.n_failed_steps), "params": list(self.params),
                "kind": self.kind, "status": self.status.value,
                "backward_status": None if self.backward_status is None else self.backward_status.value,
                "observable_names": obs_names, "special_points": sp_meta, "units": dict(self.units or {}),
                "metadata": dict(self.metadata or {})}
        return arrays, meta

    @classmethod
    def load(cls, path) -> "Branch":
        """Read a pair written by `save` (format 1, 2 or 3), validated (``branch_io.read_pair``).

        ``path`` with or without ``.json``/``.npz``.  Every problem - a missing, unreadable,
        damaged, edited or inconsistent file, an unknown format - is a `BranchFileError`
        ``"<path>: <problem>"``.
        """
        meta, arr = read_pair(path)
        obs = {k: arr[f"obs_{i}"] for i, k in enumerate(meta["observable_names"])}
        sps = []
        for j, d in enumerate(meta["special_points"]):
            kw = {a: arr[f"sp{j}_{a}"] for a in d["arrays"]}
            sps.append(SpecialPoint(label=d["label"], index=d["index"], p=d["p"], param=d["param"],
                                    observables=d["observables"], located=d["located"],
                                    residual_norm=d["residual_norm"], stability=d["stability"],
                                    name=d["name"], quadratic_coefficient=d["quadratic_coefficient"],
                                    message=d["message"], params=tuple(d["params"]),
                                    x=kw.pop("x", None), **kw))
        return cls(param=meta["param"], param_names=meta["param_names"], x=arr["x"], p=arr["p"],
                   arclength=arr["arclength"], tangent=arr["tangent"], observables=obs,
                   stability=arr.get("stability"),
                   special_points=sps, stop_reason=meta["stop_reason"], success=meta["success"],
                   n_residual_evals=meta["n_residual_evals"], n_jacobian_evals=meta["n_jacobian_evals"],
                   n_steps=meta["n_steps"], n_failed_steps=meta["n_failed_steps"],
                   params=tuple(meta["params"]), kind=meta["kind"],
                   # version 1 has no codes: None lets __post_init__ infer them from the reason
                   status=meta.get("status"), backward_status=meta.get("backward_status"),
                   units=meta.get("units", {}), metadata=meta.get("metadata", {}))

    # ------------------------------------------------------------ utilities
    @classmethod
    def join(cls, backward: "Branch", forward: "Branch") -> "Branch":
        """One branch from two traces started at the same point in opposite directions.

        The backward trace is reversed and put first; the shared start point
        appears once and is not a special point of the result (it is no end);
        special points are re-indexed into the joined arrays.  Arclength and
        tangent of the backward part change sign so both run along the joined
        branch.  ``stop_reason`` is ``"backward: ...; forward: ..."``,
        ``status`` the forward trace's code and ``backward_status`` the
        backward one's; evaluation and step counts are summed; ``units`` are
        the union of both (a name with two different units is an InputError).
        """
        def cat(a, b):
            return np.concatenate([a[::-1], b[1:]]) if a is not None else None

        units = dict(backward.units)
        for k, u in forward.units.items():
            if units.setdefault(k, u) != u:
                raise InputError(f"cannot join branches that give {k!r} different units "
                                 f"({units[k]!r} backward, {u!r} forward)")
        n_back = len(backward)
        sps = [replace(sp, index=n_back - 1 - sp.index) for sp in backward.special_points if sp.index != 0]
        sps += [replace(sp, index=n_back - 1 + sp.index) for sp in forward.special_points if sp.index != 0]
        sps.sort(key=lambda s: s.index)
        return cls(
            param=str(forward.param), param_names=list(forward.param_names),
            x=cat(backward.x, forward.x), p=cat(backward.p, forward.p),
            arclength=np.concatenate([-backward.arclength[::-1], forward.arclength[1:]]),
            tangent=np.concatenate([-backward.tangent[::-1], forward.tangent[1:]]),
            observables={k: cat(backward.observables[k], forward.observables[k]) for k in forward.observables},
            stability=cat(backward.stability, forward.stability),
            special_points=sps,
            stop_reason=f"backward: {backward.stop_reason}; forward: {forward.stop_reason}",
            success=backward.success and forward.success,
            n_residual_evals=backward.n_residual_evals + forward.n_residual_evals,
            n_jacobian_evals=backward.n_jacobian_evals + forward.n_jacobian_evals,
            n_steps=backward.n_steps + forward.n_steps,
            n_failed_steps=backward.n_failed_steps + forward.n_failed_steps,
            params=forward.params, kind=forward.kind,
            status=forward.status, backward_status=backward.status,
            # a unit of a name only the backward trace has would name nothing on the result
            units={k: u for k, u in units.items() if k in forward.param_names or k in forward.observables},
            metadata={**backward.metadata, **forward.metadata})

    def subset(self, indices, keep_special_points: bool = True) -> "Branch":
        """The points ``indices`` (in that order) as a branch of their own.

        Special points on the chosen rows are kept (copies, re-indexed to their
        new rows, ordered along the result) unless ``keep_special_points`` is
        False.  Rows are copied as they are (a reversed subset keeps the
        original tangents and arclengths).  Everything else - stop reason and
        codes, evaluation and step counts, ``params``, ``kind``, ``units`` - is the
        parent's: the subset describes part of the same computation.
        """
        idx = np.asarray(indices, dtype=int).reshape(-1)
        sps = []
        if keep_special_points:
            row = {}
            for new, old in enumerate(idx):
                row.setdefault(int(old) % len(self), new)
            sps = [replace(sp, index=row[sp.index]) for sp in self.special_points if sp.index in row]
            sps.sort(key=lambda s: s.index)
        return Branch(param=str(self.param), param_names=list(self.param_names), x=self.x[idx], p=self.p[idx],
                      arclength=self.arclength[idx], tangent=self.tangent[idx],
                      observables={k: np.asarray(v)[idx] for k, v in self.observables.items()},
                      stability=None if self.stability is None else self.stability[idx],
                      special_points=sps, stop_reason=self.stop_reason, success=self.success,
                      n_residual_evals=self.n_residual_evals, n_jacobian_evals=self.n_jacobian_evals,
                      n_steps=self.n_steps, n_failed_steps=self.n_failed_steps, params=self.params,
                      kind=self.kind, status=self.status, backward_status=self.backward_status,
                      units=dict(self.units), metadata=dict(self.metadata))

    def upto(self, last: int) -> "Branch":
        """The branch up to and including point ``last`` (with the special points on it)."""
        if not -len(self) <= last < len(self):
            raise InputError(f"point {last} is not on a branch of {len(self)} points")
        return self.subset(np.arange(0, last % len(self) + 1))


class _ParamName(str):
    """The continuation parameter's name that can also be called: ``br.param("k")``."""

    def __new__(cls, name, branch):
        obj = super().__new__(cls, name)
        obj._branch = branch
        return obj

    def __call__(self, name: str | None = None) -> np.ndarray:
        return self._branch.param_values(str(self) if name is None else name)

    def __reduce__(self):
        return (str, (str(self),))


def _check_metadata(metadata) -> dict:
    """``Branch.metadata`` as a new dict: string keys, values that JSON writes back unchanged."""
    metadata = {} if metadata is None else metadata
    if not isinstance(metadata, dict) or not all(isinstance(k, str) for k in metadata):
        raise InputError("metadata must be a dict with string keys")
    try:
        if json.loads(json.dumps(metadata, allow_nan=False)) != metadata:
            raise ValueError
    except (TypeError, ValueError):
        raise InputError("metadata must hold JSON values only (strings, finite numbers, lists, dicts)") from None
    return dict(metadata)


def _check_units(units, param_names, observables) -> dict:
    """``Branch.units`` as a new dict, checked (InputError naming the bad entry)."""
    units = {} if units is None else units
    if not isinstance(units, dict):
        raise InputError(f"units must be a dict of name -> unit string, not {type(units).__name__}")
    problem = units_problem(units, [str(n) for n in param_names], list(observables))
    if problem:
        raise InputError(problem)
    return dict(units)
