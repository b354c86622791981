"""``mlg check``'s printout: each check's status, name, measured value and cause, one per line
(the checks themselves and the driver are ``mlg_pin.app.check``)."""
from __future__ import annotations


def format_checks(checks) -> str:
    """The lines of ``mlg check`` for ``app.check.Check`` results: a FAIL's cause on a line of its
    own below it, a WARN's or SKIP's in brackets, an INFO's details indented."""
    lines = []
    for c in checks:
        line = f"{c.status:<4}  {c.name}" + (f": {c.value}" if c.value else "")
        if c.cause and c.status != "FAIL":
            line += f" ({c.cause})"
        elif c.cause:
            line += f"\n      cause: {c.cause}"
        lines.append(line)
        lines += [f"      {d}" for d in c.details or ()]
    return "\n".join(lines)
