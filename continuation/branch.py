"""Continuation results: `SpecialPoint`, `Branch`, `StopStatus`, printed summary and save/load.

Storage is one unit of two files, ``<stem>.npz`` (all arrays, bit-exact) and
``<stem>.json`` (metadata, human readable).  The JSON records the SHA-256 of
the NPZ (``npz_sha256``) and of its own content (``json_sha256``: the SHA-256
of the canonical JSON text - sorted keys, no spaces - of every other field),
so an edited JSON, a damaged NPZ or an NPZ of another save is refused.

Crash safety.  Every file is written to a temporary file in the same folder,
fsynced, moved into place with ``os.replace`` (then the folder is fsynced),
mode 0644.  ``save`` runs three renames:

1. the new NPZ to a *pending* file named by its hash, ``.<stem>.npz.<sha[:16]>.pending``;
2. the new JSON onto ``<stem>.json`` - the commit point;
3. the pending file onto ``<stem>.npz`` (then stale pending files of the stem are removed).

Before 2 the old pair is untouched and loads (the pending file is an ignored
orphan, removed by the next save); after 2 the JSON names the new NPZ by hash,
and ``load``, finding ``<stem>.npz`` does not match, takes the pending file
that does - so after a crash at any point either the old pair or the new one
loads whole.  ``load`` never writes.  A pair no writer of this design leaves
(e.g. an NPZ replaced by hand, or the two-rename writer of version 2
interrupted) fails with one line: the NPZ does not match, the pair is
inconsistent.  Nothing is ever mixed.

Validation.  ``load`` checks the format version, the top-level type, every
key (no missing, no unknown) and its type, that array shapes agree (points x
state dimension, parameter columns vs ``param_names``, tangents, stability and
observables vs the point count, special-point arrays vs the state), that
special-point indices are on the branch and names are unique; every failure
is a `BranchFileError` ``"<path>: <problem>"``.  ``save`` runs the same checks
first, so it never writes a file ``load`` refuses.

Bounded reading.  Every file is checked before it is read or decompressed: it must be a regular
file (``/dev/zero``, a FIFO or a folder is refused unread), the JSON at most ``MAX_JSON_BYTES``
and nested at most ``MAX_JSON_DEPTH`` deep, the NPZ at most ``MAX_NPZ_BYTES`` on disk; before any
array is decompressed, the sizes its ZIP directory declares add up to at most
``MAX_ARRAY_BYTES`` and each array's ``.npy`` header (dtype, shape) fits in its member's declared
size, so a small "zip bomb" is refused without inflating it.  ``load`` of a path that is not a
``str``/``os.PathLike`` is an `InputError`.

Versions.  Format 3 adds ``json_sha256`` (required), ``units`` and ``metadata``
(what made the branch: e.g. the model file, its hash, the parameter overrides).  Versions 1
and 2 still load, fully validated; they carry the NPZ hash but no JSON hash (it
did not exist), so an edit of an old JSON that keeps it well-formed is not
detectable - re-save to get a checksummed file.  Version 2 added the stop
status codes; for version 1 they are inferred from the recorded stop reason
(`StopStatus.from_reason`).
"""
from __future__ import annotations

import enum
import hashlib
import io
import json
import os
import re
import tempfile
import zipfile
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import BranchFileError, InputError
from .problem import fmt

__all__ = ["SpecialPoint", "Branch", "LABELS", "StopStatus"]

FORMAT = "continuation.Branch/3"

# Limits of what `Branch.load` reads (see "Bounded reading" above).  A branch of 10^5 points of a
# 30-dimensional state is about 50 MB of arrays, far below them.
MAX_JSON_BYTES = 16 * 2**20         # the JSON file
MAX_JSON_DEPTH = 32                 # nesting of lists/objects in the JSON (a branch file needs 5)
MAX_NPZ_BYTES = 160 * 2**20         # the NPZ file on disk
MAX_ARRAY_BYTES = 160 * 2**20       # all arrays of the NPZ, decompressed
_READABLE_FORMATS = ("continuation.Branch/1", "continuation.Branch/2", FORMAT)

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
        """Write ``<stem>.npz`` and ``<stem>.json`` as one unit (see the module docstring).

        Returns both paths.  The branch is first checked as `load` checks a file: one that
        would not load again is a `BranchFileError` naming the JSON path, and nothing is written.
        """
        stem = _stem(path)
        npz_path, json_path = stem + ".npz", stem + ".json"
        arrays, meta = self._file_content()
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        data = buf.getvalue()
        try:
            # check what load will see: JSON turns tuples into lists, numpy floats into floats
            meta = json.loads(json.dumps(meta))
        except (TypeError, ValueError) as e:
            raise BranchFileError(json_path, f"not saved, the metadata is not JSON: {e}") from None
        meta["npz_sha256"] = hashlib.sha256(data).hexdigest()
        meta["json_sha256"] = _json_digest(meta)
        try:
            _check_meta(meta)
            _check_arrays(meta, arrays)
        except _Problem as e:
            raise BranchFileError(json_path, f"not saved, the branch would not load again: {e}") from None
        pending = _pending_path(npz_path, meta["npz_sha256"])
        _atomic_write(pending, data)
        try:
            # the commit point; json's float repr is shortest-round-trip, so metadata floats are exact
            _atomic_write(json_path, json.dumps(meta, indent=1).encode())
        except BaseException:
            _unlink(pending)                # the old pair still stands; the new arrays are no use
            raise
        os.replace(pending, npz_path)
        _fsync_dir(npz_path)
        _remove_stale_pending(npz_path)
        return npz_path, json_path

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
            for a in _SP_ARRAYS:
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
        """Read a pair written by `save` (format 1, 2 or 3), validated (see the module docstring).

        ``path`` with or without ``.json``/``.npz``.  Every problem - a missing, unreadable,
        damaged, edited or inconsistent file, an unknown format - is a `BranchFileError`
        ``"<path>: <problem>"``.
        """
        if not isinstance(path, (str, os.PathLike)):
            raise InputError(f"Branch.load: the path must be a str or os.PathLike, not {type(path).__name__} "
                             f"{_short(path)}")
        stem = _stem(path)
        json_path, npz_path = stem + ".json", stem + ".npz"
        meta = _read_meta(json_path)
        try:
            _check_meta(meta)
        except _Problem as e:
            raise BranchFileError(json_path, str(e)) from None
        data, npz_used = _read_npz(npz_path, meta["npz_sha256"], json_path)
        try:
            _check_npz_sizes(data)
        except _Problem as e:
            raise BranchFileError(npz_used, str(e)) from None
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                arr = {k: z[k] for k in z.files}
        except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, NotImplementedError) as e:
            # the checksum matched: what the writer recorded is not an NPZ (allow_pickle=False
            # refuses object arrays with a ValueError)
            raise BranchFileError(npz_used, f"not a readable NPZ archive ({type(e).__name__}: {e})") from None
        try:
            _check_arrays(meta, arr)
        except _Problem as e:
            raise BranchFileError(json_path if e.in_json else npz_used, str(e)) from None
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


# ---------------------------------------------------------------- file helpers
def _stem(path) -> str:
    stem = os.fspath(path)
    for ext in (".json", ".npz"):
        if stem.endswith(ext):
            stem = stem[: -len(ext)]
    return stem


def _atomic_write(path: str, data: bytes) -> None:
    """Temporary file in the same folder, fsync, ``os.replace``, fsync of the folder; mode 0644."""
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp_", suffix=os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)            # mkstemp makes the file private; branch files are for reading
        os.replace(tmp, path)
    except BaseException:
        _unlink(tmp)
        raise
    _fsync_dir(path)


def _fsync_dir(path: str) -> None:
    """Make a rename in ``path``'s folder durable (where the platform allows opening a folder)."""
    try:
        fd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def _pending_path(npz_path: str, sha256: str) -> str:
    """Where `save` puts the new NPZ, named by its hash, until the new JSON is in place."""
    d, base = os.path.split(os.path.abspath(npz_path))
    return os.path.join(d, f".{base}.{sha256[:16]}.pending")


def _remove_stale_pending(npz_path: str) -> None:
    """Pending NPZ files of earlier interrupted saves of this stem (the pair now in place needs none)."""
    d, base = os.path.split(os.path.abspath(npz_path))
    pattern = re.compile(re.escape(f".{base}.") + "[0-9a-f]{16}" + re.escape(".pending"))
    try:
        names = os.listdir(d)
    except OSError:
        return
    for name in names:
        if pattern.fullmatch(name):
            try:
                os.unlink(os.path.join(d, name))
            except OSError:
                pass


def _json_digest(meta: dict) -> str:
    """SHA-256 of the canonical JSON text of ``meta`` without its ``json_sha256`` (independent
    of indentation and key order, so only a change of content changes it)."""
    body = {k: v for k, v in meta.items() if k != "json_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _read_bounded(path: str, limit: int, what: str) -> bytes | None:
    """The bytes of the regular file ``path`` if it holds at most ``limit`` of them (None if it
    does not exist).  Checked before reading: a device (``/dev/zero``), FIFO or folder is never
    read (opened non-blocking, so a FIFO cannot hang us), nor a file larger than the limit; the
    read itself stops at ``limit + 1`` bytes (a file growing meanwhile, or a size fstat cannot tell)."""
    import stat
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        return None
    except OSError as e:
        raise BranchFileError(path, f"cannot be read ({e.strerror or e})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise BranchFileError(path, f"not a regular file (a device, FIFO or folder), not a branch {what}; "
                                        "not read")
        if st.st_size > limit:
            raise BranchFileError(path, f"{st.st_size} bytes, more than a branch {what} may have "
                                        f"({limit} bytes); not read")
        try:
            raw = fh.read(limit + 1)
        except OSError as e:
            raise BranchFileError(path, f"cannot be read ({e.strerror or e})") from None
    if len(raw) > limit:
        raise BranchFileError(path, f"more than {limit} bytes, more than a branch {what} may have; not read")
    return raw


def _json_depth_problem(text: str) -> str | None:
    """Whether the JSON text nests lists/objects deeper than ``MAX_JSON_DEPTH`` (brackets in strings
    do not count), found before parsing: json's recursive parser is never fed a deep document."""
    # strings removed first (escapes included), so only structural brackets remain
    bare = re.sub(r'"(?:[^"\\]|\\.)*"', '""', text)
    depth = 0
    for m in re.finditer(r"[\[\]{}]", bare):
        if m.group() in "[{":
            depth += 1
            if depth > MAX_JSON_DEPTH:
                return f"not a branch file (JSON nested deeper than {MAX_JSON_DEPTH} levels)"
        else:
            depth -= 1
    return None


def _read_meta(json_path: str) -> dict:
    """The branch JSON as a dict of a readable format, its own checksum verified (format 3)."""
    raw = _read_bounded(json_path, MAX_JSON_BYTES, "JSON")
    if raw is None:
        raise BranchFileError(json_path, "no such file")
    if not raw.strip():
        raise BranchFileError(json_path, "empty file, not a branch file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise BranchFileError(json_path, f"not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}), "
                                         "not a branch file") from None
    problem = _json_depth_problem(text)
    if problem:
        raise BranchFileError(json_path, problem)
    try:
        meta = json.loads(text)
    except ValueError as e:             # JSONDecodeError
        where = f" at line {e.lineno} column {e.colno}" if isinstance(e, json.JSONDecodeError) else ""
        raise BranchFileError(json_path, f"not valid JSON ({getattr(e, 'msg', e)}{where})") from None
    except RecursionError:
        raise BranchFileError(json_path, "not a branch file (JSON nested too deeply)") from None
    if not isinstance(meta, dict):
        raise BranchFileError(json_path, f"the top level is {_jtype(meta)}; a branch file is a JSON object")
    fmt_ = meta.get("format")
    if not isinstance(fmt_, str) or fmt_ not in _READABLE_FORMATS:
        raise BranchFileError(json_path, f"not a branch file this version reads (format {_short(fmt_)}; "
                                         f"known: {list(_READABLE_FORMATS)})")
    if _version(meta) >= 3:
        digest = meta.get("json_sha256")
        if not isinstance(digest, str):
            raise BranchFileError(json_path, f"no 'json_sha256' checksum (required in {fmt_})")
        if digest != _json_digest(meta):
            raise BranchFileError(json_path, "the content does not match its checksum 'json_sha256': "
                                             "the file was edited or damaged; not loaded")
    return meta


def _read_npz(npz_path: str, sha256: str, json_path: str) -> tuple[bytes, str]:
    """The NPZ bytes whose hash the JSON records (and the file they came from): ``<stem>.npz``,
    or the pending file a save interrupted after its commit point left."""
    def read(p):
        return _read_bounded(p, MAX_NPZ_BYTES, "NPZ")

    data = read(npz_path)
    if data is not None and hashlib.sha256(data).hexdigest() == sha256:
        return data, npz_path
    pending = _pending_path(npz_path, sha256)
    pdata = read(pending)
    if pdata is not None and hashlib.sha256(pdata).hexdigest() == sha256:
        return pdata, pending
    js = os.path.basename(json_path)
    if data is None:
        raise BranchFileError(npz_path, f"no such file, and {js} needs it: the pair is incomplete")
    raise BranchFileError(npz_path, f"its checksum (SHA-256) differs from the one {js} records: the pair "
                                    "is inconsistent (a damaged file, or the NPZ of another save); not loaded")


def _check_npz_sizes(data: bytes) -> None:
    """Before anything is decompressed: the ZIP directory's declared sizes add up to at most
    ``MAX_ARRAY_BYTES``, and each ``.npy`` member's header (read alone, a few hundred bytes)
    describes an array that fits in the member's declared size - so numpy never allocates more
    than the directory declares, and zipfile never inflates a member beyond its declared size."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, NotImplementedError) as e:
        raise _Problem(f"not a readable NPZ archive ({type(e).__name__}: {e})", in_json=False) from None
    with zf:
        infos = zf.infolist()
        total = sum(i.file_size for i in infos)
        if total > MAX_ARRAY_BYTES:
            raise _Problem(f"its arrays would take {total} bytes decompressed, more than a branch file may "
                           f"hold ({MAX_ARRAY_BYTES} bytes); not decompressed", in_json=False)
        for info in infos:
            try:
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                    else:
                        raise ValueError(f"unsupported .npy version {version}")
            except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, NotImplementedError,
                    RuntimeError) as e:
                raise _Problem(f"member {info.filename!r} is not a readable .npy array "
                               f"({type(e).__name__}: {e})", in_json=False) from None
            need = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if need > info.file_size:
                raise _Problem(f"member {info.filename!r} declares an array of {need} bytes ({dtype} {shape}) "
                               f"in {info.file_size} bytes; not decompressed", in_json=False)


# ------------------------------------------------------------- validation
class _Problem(Exception):
    """A validation failure; the caller adds the path (``in_json``: the JSON, else the NPZ)."""

    def __init__(self, msg: str, in_json: bool = True):
        super().__init__(msg)
        self.in_json = in_json


def _jtype(v) -> str:
    """The JSON name of a parsed value's type, with an article."""
    for t, name in ((bool, "a boolean"), (int, "an integer"), (float, "a number"), (str, "a string"),
                    (list, "a list"), (dict, "an object"), (type(None), "null")):
        if isinstance(v, t):
            return name
    return f"a {type(v).__name__}"


def _short(v) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


def _version(meta: dict) -> int:
    return int(meta["format"].rsplit("/", 1)[1])


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_count(v):
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _is_names(v):
    return isinstance(v, list) and all(isinstance(s, str) for s in v)


def _is_hex64(v):
    return isinstance(v, str) and re.fullmatch("[0-9a-f]{64}", v) is not None


def _is_status(v):
    return isinstance(v, str) and v in {s.value for s in StopStatus}


def _is_num_dict(v):
    return isinstance(v, dict) and all(_is_num(x) for x in v.values())


_STR = ("a string", lambda v: isinstance(v, str))
_BOOL = ("true or false", lambda v: isinstance(v, bool))
_COUNT = ("a non-negative integer", _is_count)
_NAMES = ("a list of strings", _is_names)
_NUM_OR_NULL = ("a number or null", lambda v: v is None or _is_num(v))

_TOP_KEYS = {           # format version -> key -> (description, check)
    1: {"format": _STR, "param": _STR, "param_names": _NAMES, "stop_reason": _STR, "success": _BOOL,
        "n_residual_evals": _COUNT, "n_jacobian_evals": _COUNT, "n_steps": _COUNT, "n_failed_steps": _COUNT,
        "params": _NAMES, "kind": ("'equilibria' or 'folds'", lambda v: v in ("equilibria", "folds")),
        "observable_names": _NAMES, "special_points": ("a list", lambda v: isinstance(v, list)),
        "npz_sha256": ("a SHA-256 hex digest", _is_hex64)},
}
_TOP_KEYS[2] = {**_TOP_KEYS[1], "status": ("a stop status code", _is_status),
                "backward_status": ("a stop status code or null", lambda v: v is None or _is_status(v))}
_TOP_KEYS[3] = {**_TOP_KEYS[2], "units": ("an object of name -> unit string", lambda v: isinstance(v, dict)),
                "metadata": ("an object", lambda v: isinstance(v, dict)),
                "json_sha256": ("a SHA-256 hex digest", _is_hex64)}

_SP_KEYS = {"label": (f"one of {list(LABELS)}", lambda v: isinstance(v, str) and v in LABELS),
            "index": ("a non-negative integer", _is_count),
            "p": ("an object of name -> number", _is_num_dict), "param": _STR,
            "observables": ("an object of name -> number", _is_num_dict), "located": _BOOL,
            "residual_norm": _NUM_OR_NULL, "stability": _NUM_OR_NULL, "name": _STR,
            "quadratic_coefficient": _NUM_OR_NULL, "message": _STR, "params": _NAMES,
            "arrays": (f"a list of names from {list(_SP_ARRAYS)}",
                       lambda v: _is_names(v) and set(v) <= set(_SP_ARRAYS))}


def _check_keys(d: dict, spec: dict, where: str, fmt_: str) -> None:
    missing = [k for k in spec if k not in d]
    if missing:
        raise _Problem(f"{where}missing {', '.join(map(repr, missing))} (required in {fmt_})")
    unknown = [k for k in d if k not in spec]
    if unknown:
        raise _Problem(f"{where}unknown {', '.join(map(repr, unknown))} (not part of {fmt_})")
    for k, (desc, ok) in spec.items():
        if not ok(d[k]):
            raise _Problem(f"{where}{k!r} must be {desc}, not {_jtype(d[k])} {_short(d[k])}")


def _unique(names: list, what: str) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise _Problem(f"{what} lists {n!r} twice")
        seen.add(n)


def _units_problem(units: dict, param_names, observable_names) -> str | None:
    """What is wrong with a units mapping (None if nothing)."""
    known = set(param_names) | set(observable_names)
    for k, u in units.items():
        if not isinstance(k, str) or not isinstance(u, str) or not u.strip():
            return f"units: {_short(k)}: {_short(u)} is not a name with a non-empty unit string"
        if k not in known:
            return (f"units: {k!r} is neither a parameter {list(param_names)} "
                    f"nor an observable {list(observable_names)}")
    return None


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
    problem = _units_problem(units, [str(n) for n in param_names], list(observables))
    if problem:
        raise InputError(problem)
    return dict(units)


def _check_meta(meta: dict) -> None:
    """Keys, types and internal consistency of a parsed branch JSON (format already known)."""
    fmt_ = meta["format"]
    _check_keys(meta, _TOP_KEYS[_version(meta)], "", fmt_)
    names, obs_names = meta["param_names"], meta["observable_names"]
    if not names:
        raise _Problem("'param_names' is empty")
    _unique(names, "'param_names'")
    _unique(obs_names, "'observable_names'")
    param = meta["param"]
    if param not in names:
        raise _Problem(f"'param' {param!r} is not in 'param_names' {names}")
    params = meta["params"]
    if meta["kind"] == "folds":
        if len(params) != 2 or params[0] == params[1] or params[1] != param or params[0] not in names:
            raise _Problem(f"a fold curve's 'params' must be [p1, {param!r}] with p1 another of {names}, "
                           f"not {params}")
    elif params not in ([], [param]):
        raise _Problem(f"'params' of a branch of {param!r} must be [{param!r}] (or []), not {params}")
    if "units" in meta:
        problem = _units_problem(meta["units"], names, obs_names)
        if problem:
            raise _Problem(problem)
    shown = params or [param]
    for j, d in enumerate(meta["special_points"]):
        where = f"special point #{j}: "
        if not isinstance(d, dict):
            raise _Problem(f"{where}must be an object, not {_jtype(d)}")
        _check_keys(d, _SP_KEYS, where + f"({d.get('label', '?')}) ", fmt_)
        where = f"special point #{j} ({d['label']}): "
        if d["param"] not in names:
            raise _Problem(f"{where}'param' {d['param']!r} is not in 'param_names' {names}")
        for k in d["p"]:
            if k not in names:
                raise _Problem(f"{where}'p' has {k!r}, which is not in 'param_names' {names}")
        for k in dict.fromkeys([d["param"], *shown, *d["params"]]):
            if k not in d["p"]:
                raise _Problem(f"{where}'p' has no value of {k!r}")
        for k in d["observables"]:
            if k not in obs_names:
                raise _Problem(f"{where}'observables' has {k!r}, which is not in 'observable_names' {obs_names}")
        _unique(d["arrays"], where + "'arrays'")


def _check_arrays(meta: dict, arr: dict) -> None:
    """The NPZ's arrays against each other and against the (checked) JSON."""
    expected = ["x", "p", "arclength", "tangent"] + (["stability"] if "stability" in arr else [])
    expected += [f"obs_{i}" for i in range(len(meta["observable_names"]))]
    expected += [f"sp{j}_{a}" for j, d in enumerate(meta["special_points"]) for a in d["arrays"]]
    missing = [k for k in expected if k not in arr]
    if missing:
        raise _Problem(f"no array {', '.join(map(repr, missing))}, which the JSON describes", in_json=False)
    extra = sorted(set(arr) - set(expected))
    if extra:
        raise _Problem(f"array {', '.join(map(repr, extra))} is not described by the JSON", in_json=False)
    for k in expected:
        a = arr[k]
        if not isinstance(a, np.ndarray) or a.dtype.kind not in "biuf":
            raise _Problem(f"array {k!r} is not real numbers (dtype {getattr(a, 'dtype', type(a).__name__)})",
                           in_json=False)

    def shape(k, want, what, in_json=False):
        if arr[k].shape != want:
            raise _Problem(f"array {k!r} has shape {arr[k].shape}, expected {want} ({what})", in_json)

    x = arr["x"]
    if x.ndim != 2:
        raise _Problem(f"array 'x' has shape {x.shape}, expected (points, state dimension)", in_json=False)
    N, n = x.shape
    m = len(meta["param_names"])
    if arr["p"].ndim != 2 or arr["p"].shape[0] != N:
        shape("p", (N, m), f"{N} points x {m} parameters")
    shape("p", (N, m), f"one column per name of 'param_names' {meta['param_names']}", in_json=True)
    shape("arclength", (N,), f"one per point of 'x' {x.shape}")
    nt = n + (2 if meta["kind"] == "folds" else 1)      # a fold curve's state is (x, p1)
    shape("tangent", (N, nt), f"one per point, state + parameter of a {'fold curve' if nt > n + 1 else 'branch'}")
    if "stability" in arr:
        shape("stability", (N,), f"one per point of 'x' {x.shape}")
    for i, k in enumerate(meta["observable_names"]):
        shape(f"obs_{i}", (N,), f"observable {k!r}, one value per point of 'x' {x.shape}")
    for j, d in enumerate(meta["special_points"]):
        if d["index"] >= N:
            raise _Problem(f"special point #{j} ({d['label']}): 'index' {d['index']} is not a point of "
                           f"the branch (0..{N - 1})")
        for a in d["arrays"]:
            shape(f"sp{j}_{a}", (nt,) if a == "tangent" else (n,), f"special point #{j}'s {a}")
