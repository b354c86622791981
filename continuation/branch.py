"""Continuation results: `SpecialPoint`, `Branch`, printed summary and save/load.

Storage is two files, ``<stem>.npz`` (all arrays, bit-exact) and ``<stem>.json``
(metadata, human readable).  Each is written to a temporary file in the same
directory and moved with ``os.replace`` so a crash never leaves a torn file;
the JSON records the SHA-256 of the NPZ so a mismatched pair is detected.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from .problem import fmt

__all__ = ["SpecialPoint", "Branch", "LABELS"]

LABELS = {
    "EP": "end point",
    "LP": "limit point (fold)",
    "BP": "branch point",
    "UZ": "user event",
    "SC": "stability change",
    "CP": "cusp",
}

_SP_ARRAYS = ("x", "tangent", "v", "w")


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

    # ------------------------------------------------------------ accessors
    def param_values(self, name: str | None = None) -> np.ndarray:
        name = self.param if name is None else name
        try:
            i = self.param_names.index(name)
        except ValueError:
            raise ValueError(f"unknown parameter {name!r}; known: {self.param_names}") from None
        return self.p[:, i]

    def __post_init__(self):
        # ``param`` is both the continuation parameter name (attribute, as in
        # the API) and a method ``br.param("M_act")``; a str subclass gives both.
        object.__setattr__(self, "param", _ParamName(self.param, self))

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
        meta = {"format": "continuation.Branch/1", "param": str(self.param),
                "param_names": list(self.param_names), "stop_reason": self.stop_reason,
                "success": bool(self.success), "n_residual_evals": int(self.n_residual_evals),
                "n_jacobian_evals": int(self.n_jacobian_evals), "n_steps": int(self.n_steps),
                "n_failed_steps": int(self.n_failed_steps), "params": list(self.params),
                "kind": self.kind, "observable_names": obs_names, "special_points": sp_meta,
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
        with open(stem + ".npz", "rb") as fh:
            data = fh.read()
        if hashlib.sha256(data).hexdigest() != meta.get("npz_sha256"):
            raise ValueError(f"{stem}.npz does not match {stem}.json (checksum differs)")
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
                   params=tuple(meta["params"]), kind=meta["kind"])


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
