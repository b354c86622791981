"""Continuation results: `SpecialPoint`, `Branch`, `StopStatus`, printed summary and save/load.

Storage is two files, ``<stem>.npz`` (all arrays, bit-exact) and ``<stem>.json``
(metadata, human readable).  Each is written to a temporary file in the same
directory and moved with ``os.replace`` so a crash never leaves a torn file;
the JSON records the SHA-256 of the NPZ so a mismatched pair is detected.
File format version 2 adds the stop status codes; version-1 files still load
(their codes are inferred from the recorded stop reason, see
`StopStatus.from_reason`).
"""
from __future__ import annotations

import enum
import hashlib
import io
import json
import os
import tempfile
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import InputError
from .problem import fmt

__all__ = ["SpecialPoint", "Branch", "LABELS", "StopStatus"]

FORMAT = "continuation.Branch/2"
_READABLE_FORMATS = ("continuation.Branch/1", FORMAT)

LABELS = {
    "EP": "end point",
    "LP": "limit point (fold)",
    "BP": "branch point",
    "UZ": "user event",
    "SC": "stability change",
    "CP": "cusp",
}

_SP_ARRAYS = ("x", "tangent", "v", "w")


class StopStatus(str, enum.Enum):
    """Why a trace stopped: the machine-readable twin of ``Branch.stop_reason``.

    Control flow should test these codes; the reason text is for people.
    """

    BOUND = "bound"                                  # reached a parameter or observable bound
    MAX_STEPS = "max_steps"                          # took ``max_steps`` accepted steps
    SPECIAL_POINT = "special_point"                  # found the first point with a label in ``stop_at``
    CLOSED_LOOP = "closed_loop"                      # came back to the start point
    CORRECTOR_FAILED = "corrector_failed"            # the step shrank below ``ds_min`` (success=False)
    STARTED_OUT_OF_BOUNDS = "started_out_of_bounds"  # started on or outside a bound, moving out of it
    UNKNOWN = "unknown"                              # an old branch whose reason is not one of the above

    @classmethod
    def from_reason(cls, reason: str) -> "StopStatus":
        """The code of a stop reason written by this package (for version-1 files and for
        branches built without a status); ``UNKNOWN`` if the text is not recognised."""
        reason = reason or ""
        for prefix, status in (("reached max_steps", cls.MAX_STEPS), ("reached the first ", cls.SPECIAL_POINT),
                               ("closed loop", cls.CLOSED_LOOP), ("corrector failed", cls.CORRECTOR_FAILED),
                               ("started on or ", cls.STARTED_OUT_OF_BOUNDS)):
            if reason.startswith(prefix):
                return status
        if reason.startswith("reached ") and reason.endswith(" bound)"):
            return cls.BOUND
        return cls.UNKNOWN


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
                pv = ", ".join(f"{k} = {fmt(sp.p[k])}" for k in (self.params or (str(self.param),)))
                obs = "".join(f"  {k} = {fmt(v)}" for k, v in sp.observables.items())
                nm = f" {sp.name}" if sp.name else ""
                loc = "" if sp.located else "  (not located)"
                lines.append(f"  #{i} {sp.label}{nm} at {pv}{obs}{loc}")
        else:
            lines.append(" no special points")
        return "\n".join(lines)

    __repr__ = __str__

    # ------------------------------------------------------------------- IO
    def save(self, path) -> tuple[str, str]:
        """Write ``<stem>.npz`` and ``<stem>.json`` atomically; returns both paths."""
        stem = os.fspath(path)
        for ext in (".json", ".npz"):
            if stem.endswith(ext):
                stem = stem[: -len(ext)]
        arrays = {"x": self.x, "p": self.p, "arclength": self.arclength, "tangent": self.tangent}
        if self.stability is not None:
            arrays["stability"] = self.stability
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
            for a in _SP_ARRAYS:
                val = getattr(sp, a)
                if val is not None:
                    arrays[f"sp{j}_{a}"] = np.asarray(val)
                    d["arrays"].append(a)
            sp_meta.append(d)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        data = buf.getvalue()
        meta = {"format": FORMAT, "param": str(self.param),
                "param_names": list(self.param_names), "stop_reason": self.stop_reason,
                "success": bool(self.success), "n_residual_evals": int(self.n_residual_evals),
                "n_jacobian_evals": int(self.n_jacobian_evals), "n_steps": int(self.n_steps),
                "n_failed_steps": int(self.n_failed_steps), "params": list(self.params),
                "kind": self.kind, "status": self.status.value,
                "backward_status": None if self.backward_status is None else self.backward_status.value,
                "observable_names": obs_names, "special_points": sp_meta,
                "npz_sha256": hashlib.sha256(data).hexdigest()}
        npz_path, json_path = stem + ".npz", stem + ".json"
        _atomic_write(npz_path, data)
        # json's float repr is shortest-round-trip, so metadata floats are exact.
        _atomic_write(json_path, json.dumps(meta, indent=1).encode())
        return npz_path, json_path

    @classmethod
    def load(cls, path) -> "Branch":
        stem = os.fspath(path)
        for ext in (".json", ".npz"):
            if stem.endswith(ext):
                stem = stem[: -len(ext)]
        with open(stem + ".json", "rb") as fh:
            meta = json.loads(fh.read())
        if meta.get("format") not in _READABLE_FORMATS:
            raise InputError(f"{stem}.json is not a branch file this version reads "
                             f"(format {meta.get('format')!r}; known: {list(_READABLE_FORMATS)})")
        with open(stem + ".npz", "rb") as fh:
            data = fh.read()
        if hashlib.sha256(data).hexdigest() != meta.get("npz_sha256"):
            raise InputError(f"{stem}.npz does not match {stem}.json (checksum differs)")
        arr = np.load(io.BytesIO(data))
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
                   stability=arr["stability"] if "stability" in arr.files else None,
                   special_points=sps, stop_reason=meta["stop_reason"], success=meta["success"],
                   n_residual_evals=meta["n_residual_evals"], n_jacobian_evals=meta["n_jacobian_evals"],
                   n_steps=meta["n_steps"], n_failed_steps=meta["n_failed_steps"],
                   params=tuple(meta["params"]), kind=meta["kind"],
                   # version 1 has no codes: None lets __post_init__ infer them from the reason
                   status=meta.get("status"), backward_status=meta.get("backward_status"))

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
        backward one's; evaluation and step counts are summed.
        """
        def cat(a, b):
            return np.concatenate([a[::-1], b[1:]]) if a is not None else None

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
            status=forward.status, backward_status=backward.status)

    def subset(self, indices, keep_special_points: bool = True) -> "Branch":
        """The points ``indices`` (in that order) as a branch of their own.

        Special points on the chosen rows are kept (copies, re-indexed to their
        new rows, ordered along the result) unless ``keep_special_points`` is
        False.  Rows are copied as they are (a reversed subset keeps the
        original tangents and arclengths).  Everything else - stop reason and
        codes, evaluation and step counts, ``params``, ``kind`` - is the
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
                      kind=self.kind, status=self.status, backward_status=self.backward_status)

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


def _atomic_write(path: str, data: bytes) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp_", suffix=os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
