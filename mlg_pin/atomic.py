"""Atomic file writes: a temporary file in the target's directory, then ``os.replace`` (atomic
on one file system), so a crash or an interrupt never leaves a half-written output."""
from __future__ import annotations

import os
import tempfile


def _temp(path: str, suffix: str) -> str:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=suffix)
    os.close(fd)
    return tmp


def _commit(tmp: str, path: str) -> None:
    os.chmod(tmp, 0o644)            # mkstemp makes the file private; outputs are for reading
    os.replace(tmp, path)


def write_text(path: str, text: str) -> None:
    tmp = _temp(path, os.path.basename(path))
    try:
        with open(tmp, "w") as f:
            f.write(text)
        _commit(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def save_figure(fig, path: str, **savefig_kw) -> None:
    """``fig.savefig`` to ``path`` atomically (PNG)."""
    tmp = _temp(path, ".png")
    try:
        fig.savefig(tmp, format="png", **savefig_kw)
        _commit(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
