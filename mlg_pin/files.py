"""Writing outputs: atomic files, a staging directory committed at the end, one JSON policy.

Atomic: a temporary file in the target's directory, flushed to disk, then ``os.replace`` (atomic
on one file system), so a crash or an interrupt never leaves a half-written output.

JSON: strict (no NaN or Infinity, which are not JSON): numpy scalars and arrays become Python
numbers and lists, a non-finite number becomes ``null``.  Every JSON file mlg-pin writes goes
through ``write_json``.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile

import numpy as np


def _temp(path: str, suffix: str) -> str:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=suffix)
    os.close(fd)
    return tmp


def _commit(tmp: str, path: str) -> None:
    os.chmod(tmp, 0o644)            # mkstemp makes the file private; outputs are for reading
    os.replace(tmp, path)


def write_bytes(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    tmp = _temp(path, os.path.basename(path))
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        _commit(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def save_figure(fig, path: str, **savefig_kw) -> None:
    """``fig.savefig`` to ``path`` atomically (PNG)."""
    tmp = _temp(path, ".png")
    try:
        fig.savefig(tmp, format="png", **savefig_kw)
        _commit(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def json_value(obj):
    """The JSON form of a result: dict keys as strings, numpy to Python, non-finite to None."""
    if isinstance(obj, dict):
        return {str(k): json_value(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [json_value(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def json_text(data) -> str:
    return json.dumps(json_value(data), indent=2, allow_nan=False) + "\n"


def write_json(path: str, data) -> None:
    """Write ``data`` as strict JSON (see the module docstring), atomically."""
    write_text(path, json_text(data))


class Staging:
    """A temporary directory inside ``out`` whose files are moved into ``out`` on commit."""

    def __init__(self, out: str):
        self.out = os.path.abspath(out)
        os.makedirs(self.out, exist_ok=True)
        self.tmp = tempfile.mkdtemp(prefix=".mlg-partial-", dir=self.out)

    @classmethod
    def attach(cls, tmp: str) -> "Staging":
        """The same staging directory, seen from a worker process (no commit there)."""
        st = cls.__new__(cls)
        st.tmp, st.out = tmp, os.path.dirname(tmp)
        return st

    def path(self, rel: str) -> str:
        p = os.path.join(self.tmp, rel)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        return p

    def commit(self):
        for root, _, files in os.walk(self.tmp):
            for f in files:
                src = os.path.join(root, f)
                dst = os.path.join(self.out, os.path.relpath(src, self.tmp))
                os.makedirs(os.path.dirname(dst), exist_ok=True)
                os.replace(src, dst)

    def close(self):
        shutil.rmtree(self.tmp, ignore_errors=True)
