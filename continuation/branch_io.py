"""The branch file format: one checksummed, crash-safe pair ``<stem>.npz`` + ``<stem>.json``.

``Branch.save``/``Branch.load`` (``branch``) turn a branch into the arrays and metadata written
here (``write_pair``) and back (``read_pair``); this module knows files, checksums and the
format's validation, not what a branch means.  ``fsync_folder`` and ``atomic_write`` are the
crash-safe writing steps, public so that an application writing its own files uses the same.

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

import hashlib
import io
import json
import os
import re
import stat
import tempfile
import zipfile

import numpy as np

from .errors import BranchFileError, InputError
from .status import LABELS, StopStatus

__all__ = ["FORMAT", "SPECIAL_POINT_ARRAYS", "read_pair", "write_pair", "atomic_write", "fsync_folder",
           "units_problem"]

FORMAT = "continuation.Branch/3"

# Limits of what `Branch.load` reads (see "Bounded reading" above).  A branch of 10^5 points of a
# 30-dimensional state is about 50 MB of arrays, far below them.
MAX_JSON_BYTES = 16 * 2**20         # the JSON file
MAX_JSON_DEPTH = 32                 # nesting of lists/objects in the JSON (a branch file needs 5)
MAX_NPZ_BYTES = 160 * 2**20         # the NPZ file on disk
MAX_ARRAY_BYTES = 160 * 2**20       # all arrays of the NPZ, decompressed
_READABLE_FORMATS = ("continuation.Branch/1", "continuation.Branch/2", FORMAT)

#: the arrays a special point may carry, each stored in the NPZ (``sp<j>_<name>``) when it has one
SPECIAL_POINT_ARRAYS = ("x", "tangent", "v", "w")


def write_pair(path, arrays: dict, meta: dict) -> tuple[str, str]:
    """Write ``arrays`` (the NPZ) and ``meta`` (the JSON, without its two checksums) as one unit at
    ``path`` (with or without ``.json``/``.npz``), in the three renames of the module docstring.

    Returns both paths.  The pair is first checked as `read_pair` checks a file: one that would
    not load again is a `BranchFileError` naming the JSON path, and nothing is written."""
    stem = _stem(path)
    npz_path, json_path = stem + ".npz", stem + ".json"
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
    atomic_write(pending, data)
    try:
        # the commit point; json's float repr is shortest-round-trip, so metadata floats are exact
        atomic_write(json_path, json.dumps(meta, indent=1).encode())
    except BaseException:
        _unlink(pending)                # the old pair still stands; the new arrays are no use
        raise
    os.replace(pending, npz_path)
    fsync_folder(os.path.dirname(os.path.abspath(npz_path)))
    _remove_stale_pending(npz_path)
    return npz_path, json_path


def read_pair(path) -> tuple[dict, dict]:
    """The metadata (JSON) and arrays (NPZ) of a pair written by `write_pair` (format 1, 2 or 3),
    validated (see the module docstring).

    ``path`` with or without ``.json``/``.npz``.  Every problem - a missing, unreadable,
    damaged, edited or inconsistent file, an unknown format - is a `BranchFileError`
    ``"<path>: <problem>"``; a ``path`` that is not a path is an `InputError`."""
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
    return meta, arr


# ---------------------------------------------------------------- file helpers
def _stem(path) -> str:
    stem = os.fspath(path)
    for ext in (".json", ".npz"):
        if stem.endswith(ext):
            stem = stem[: -len(ext)]
    return stem


def atomic_write(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` crash-safely: a temporary file in the same folder, fsync,
    ``os.replace``, fsync of the folder; mode 0644.  A crash leaves the old file or the new one."""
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
    fsync_folder(os.path.dirname(os.path.abspath(path)))


def fsync_folder(folder: str) -> None:
    """Make the renames and removals in ``folder`` durable: fsync the folder itself (where the
    platform allows opening a folder; elsewhere, and on a file system that refuses it, nothing)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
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
            "arrays": (f"a list of names from {list(SPECIAL_POINT_ARRAYS)}",
                       lambda v: _is_names(v) and set(v) <= set(SPECIAL_POINT_ARRAYS))}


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


def units_problem(units: dict, param_names, observable_names) -> str | None:
    """What is wrong with a branch's units mapping (name -> unit text), None if nothing: each key
    a parameter or observable name, each unit a non-empty string (the file's rule and
    ``Branch``'s, one definition)."""
    known = set(param_names) | set(observable_names)
    for k, u in units.items():
        if not isinstance(k, str) or not isinstance(u, str) or not u.strip():
            return f"units: {_short(k)}: {_short(u)} is not a name with a non-empty unit string"
        if k not in known:
            return (f"units: {k!r} is neither a parameter {list(param_names)} "
                    f"nor an observable {list(observable_names)}")
    return None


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
        problem = units_problem(meta["units"], names, obs_names)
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
