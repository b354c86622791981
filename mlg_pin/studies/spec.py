"""A tolerance study's specification (``mlg tolerance --spec SPEC.toml``), read and checked.

The spec names parameters of the gear (any ``<mlg:parameter>``, geometric ones included) with a
distribution about the file's (nominal) value, and what to compute::

    [study]
    sampler = "sobol"            # or "lhs": scipy.stats.qmc, scrambled, seeded by --seed
    outputs = ["critical_unlock_force", "initial_overcentre_angle", "locked_band"]
    sobol_samples = 256          # global sensitivity (SALib): Saltelli's 256 (d + 2) more gears; 0: none

    [parameters]
    k = { normal = "3%" }                    # sigma, as a quantity ("180N/m") or % of the nominal
    l_u = { tolerance = "0.5mm" }            # a drawing tolerance +-t, read as +-3 sigma (normal)
    delta_A_y = { uniform = "2mm" }          # uniform within +-2 mm of the nominal
    s_l = { uniform = ["-1mm", "0.5mm"] }    # uniform between two offsets from the nominal

Every number may carry a unit (``units.parse_quantity``) or be a percentage of the nominal value.
A mistake (an unknown parameter, a unit of the wrong kind, a negative sigma, an unknown key) is one
``SpecError`` line naming the file and the entry, before any gear is solved.  So is a law that can
draw a value below the minimum the gear file declares for its parameter (a mass, a length, the
spring's stiffness: ``min`` in its ``<mlg:parameter>``): a normal law's lowest sample is
``nominal - Z_LOWEST sigma`` (the sampler's inverse CDF is clipped at ``U_CLIP``), a uniform law's
its low bound.  A spec file is at most ``MAX_SPEC_BYTES`` (read no further) and its values nest at
most ``MAX_DEPTH`` deep; ``sobol_samples`` is at most ``engine.MAX_GEARS`` (docs/tolerance.md).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from ..errors import GearError, one_line
from ..units import UnitError, parse_quantity

SAMPLERS = ("sobol", "lhs")
#: what a sample can compute (SI); ``locked_band`` is its two edges
OUTPUTS = ("critical_unlock_force", "critical_unlock_angle", "initial_overcentre_angle", "locked_band")
DEFAULT_OUTPUTS = OUTPUTS
KINDS = ("normal", "tolerance", "uniform")
#: a spec is a few lines: a larger file (or /dev/zero) is refused before it is parsed
MAX_SPEC_BYTES = 256 * 1024
#: tables and arrays nest at most this deep in a spec (a law is a table in [parameters]: 3)
MAX_DEPTH = 4
#: the unit-cube coordinates are clipped to [U_CLIP, 1 - U_CLIP] (the inverse CDF stays finite)
U_CLIP = 1e-12
#: a normal law's lowest sample is this many sigma below its nominal value (-norm.ppf(U_CLIP))
Z_LOWEST = 7.035          # rounded up


class SpecError(GearError):
    """A tolerance spec that cannot be used: the message names the file and the entry."""


@dataclass(frozen=True)
class Tolerance:
    """One parameter's spread about its nominal value (SI): a normal law of ``sigma`` or a
    uniform one on [nominal + low, nominal + high]."""
    name: str
    kind: str                # "normal" (also for a drawing tolerance) | "uniform"
    nominal: float
    sigma: float = 0.0
    low: float = 0.0
    high: float = 0.0
    written: str = ""        # as the spec wrote it, for the report

    def ppf(self, u):
        """The values at the unit-cube coordinates ``u`` (inverse CDF)."""
        import numpy as np
        from scipy.stats import norm
        u = np.asarray(u, float)
        if self.kind == "normal":
            return self.nominal + self.sigma * norm.ppf(u)
        return self.nominal + self.low + (self.high - self.low) * u

    @property
    def std(self) -> float:
        return self.sigma if self.kind == "normal" else (self.high - self.low) / math.sqrt(12.0)

    @property
    def mean(self) -> float:
        return self.nominal if self.kind == "normal" else self.nominal + 0.5 * (self.low + self.high)

    def salib(self) -> tuple[str, list[float]]:
        """SALib's (dist, bounds) for this law."""
        if self.kind == "normal":
            return "norm", [self.nominal, self.sigma]
        return "unif", [self.nominal + self.low, self.nominal + self.high]


@dataclass
class Spec:
    path: str
    tolerances: list[Tolerance]
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS
    sampler: str = "sobol"
    sobol_samples: int = 256
    text_sha256: str = ""
    raw: dict = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [t.name for t in self.tolerances]

    def identity(self) -> str:
        """A digest of everything that fixes the samples and their numbers (for resuming)."""
        body = json.dumps(dict(t=[(t.name, t.kind, t.nominal, t.sigma, t.low, t.high) for t in self.tolerances],
                               o=list(self.outputs), s=self.sampler, i=self.sobol_samples), sort_keys=True)
        return hashlib.sha256(body.encode()).hexdigest()


def _quantity(text, si: str, nominal: float, what: str) -> float:
    """A spread written as a quantity with a unit, a plain SI number, or a percentage of the nominal."""
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise SpecError(f"{what}: {text!r} is not a number")
    if isinstance(text, (int, float)):
        v = float(text)
    elif text.strip().endswith("%"):
        try:
            pct = float(text.strip()[:-1])
        except ValueError:
            raise SpecError(f"{what}: {text!r} is not a percentage") from None
        if nominal == 0.0:
            raise SpecError(f"{what}: {text!r} is a percentage of a nominal value of 0; give it with a unit")
        v = abs(nominal) * pct / 100.0
    else:
        try:
            v = parse_quantity(text, si)
        except UnitError as exc:
            raise SpecError(f"{what}: {exc}") from None
    if not math.isfinite(v):
        raise SpecError(f"{what}: {text!r} is not finite")
    return v


def _depth(v) -> int:
    if isinstance(v, dict):
        return 1 + max(map(_depth, v.values()), default=0)
    if isinstance(v, list):
        return 1 + max(map(_depth, v), default=0)
    return 0


def read_spec_bytes(path) -> bytes:
    """The spec file's bytes, at most MAX_SPEC_BYTES of them: a larger file, a device or a FIFO
    that never ends (``/dev/zero``) is refused without reading it all."""
    if not isinstance(path, (str, bytes, os.PathLike)):
        raise SpecError(f"a spec must be the path of a TOML file, not {type(path).__name__} {path!r}")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError(f"cannot read spec '{path}': {exc.strerror}") from None
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError(f"{path}: larger than {MAX_SPEC_BYTES // 1024} KiB, not a tolerance spec")
    return data


def _within_minimum(t: Tolerance, lowest: float, model, what: str, how: str) -> None:
    """A law must not draw a value at or below the minimum the file declares (a negative mass),
    nor one that is not finite (a sigma of 1e307 overflows), nor an angle beyond +-180 deg."""
    highest = 2 * t.nominal - lowest if t.kind == "normal" else t.nominal + t.high
    si = model.description.parameters[t.name].si_unit
    with np.errstate(over="ignore", invalid="ignore"):
        extremes = (float(t.ppf(U_CLIP)), float(t.ppf(1 - U_CLIP)))
    if not all(math.isfinite(v) for v in extremes + (lowest, highest)):
        raise SpecError(f"{what}: {t.written} draws values that are not finite numbers")
    if si == "rad" and max(abs(lowest), abs(highest)) > math.pi:
        raise SpecError(f"{what}: {t.written} reaches {math.degrees(max(abs(lowest), abs(highest))):.6g} deg ({how}), "
                        f"beyond +-180 deg")
    minimum = model.description.parameters[t.name].minimum
    if minimum is not None and not lowest > minimum:
        raise SpecError(f"{what}: {t.written} reaches {lowest:.6g} {si} ({how}), not above the file's minimum "
                        f"{minimum:g} {si}: a narrower law, or a uniform one within the range")


def load_spec(path: str, model) -> Spec:
    """Read and check the spec at ``path`` against ``model`` (its parameters, units, nominal values)."""
    raw_bytes = read_spec_bytes(path)
    try:
        raw = tomllib.loads(raw_bytes.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SpecError(f"{path}: not a TOML file ({one_line(exc)})") from None
    except RecursionError:
        raise SpecError(f"{path}: values nested too deeply (a spec nests at most {MAX_DEPTH} deep)") from None
    if _depth(raw) > MAX_DEPTH:
        raise SpecError(f"{path}: values nested {_depth(raw)} deep (a spec nests at most {MAX_DEPTH} deep)")
    unknown = sorted(set(raw) - {"study", "parameters"})
    if unknown:
        raise SpecError(f"{path}: unknown table(s) {', '.join(unknown)} (a spec has [study] and [parameters])")
    study = raw.get("study", {})
    if not isinstance(study, dict):
        raise SpecError(f"{path}: [study] must be a table")
    bad = sorted(set(study) - {"sampler", "outputs", "sobol_samples"})
    if bad:
        raise SpecError(f"{path}: [study] has unknown key(s) {', '.join(bad)} (sampler, outputs, sobol_samples)")
    sampler = study.get("sampler", "sobol")
    if sampler not in SAMPLERS:
        raise SpecError(f"{path}: [study] sampler = {sampler!r}: one of {', '.join(SAMPLERS)}")
    outputs = study.get("outputs", list(DEFAULT_OUTPUTS))
    if not isinstance(outputs, list) or not outputs or any(o not in OUTPUTS for o in outputs):
        raise SpecError(f"{path}: [study] outputs = {outputs!r}: a list of {', '.join(OUTPUTS)}")
    sobol = study.get("sobol_samples", 256)
    from .engine import MAX_GEARS
    if isinstance(sobol, bool) or not isinstance(sobol, int) or not (sobol == 0 or 8 <= sobol <= MAX_GEARS):
        raise SpecError(f"{path}: [study] sobol_samples = {sobol!r}: a whole number, 0 (no Sobol indices) or "
                        f"8 to {MAX_GEARS:,}")
    params = raw.get("parameters")
    if not isinstance(params, dict) or not params:
        raise SpecError(f"{path}: needs a [parameters] table naming at least one parameter")
    roles = model.roles
    loads = {roles.unlock_force.name, roles.retraction_moment.name}
    tols = []
    for name, law in params.items():
        what = f"{path}: [parameters] {name}"
        if name not in model.param_names:
            raise SpecError(f"{what}: the gear has no parameter '{name}' (it has: {', '.join(model.param_names)})")
        if name in loads:
            raise SpecError(f"{what}: the unlock force and the retraction moment are solved for, not sampled")
        if not isinstance(law, dict) or len(law) != 1 or next(iter(law)) not in KINDS:
            raise SpecError(f"{what}: write one of {{ normal = SIGMA }}, {{ tolerance = T }}, "
                            f"{{ uniform = HALF_WIDTH }} or {{ uniform = [LOW, HIGH] }}")
        kind, val = next(iter(law.items()))
        si = model.description.parameters[name].si_unit
        nominal = float(model.defaults[model.param_index(name)])
        if kind in ("normal", "tolerance"):
            s = _quantity(val, si, nominal, f"{what} {kind}")
            if not s > 0.0:
                raise SpecError(f"{what}: {kind} = {val!r} must be > 0")
            t = Tolerance(name, "normal", nominal, sigma=s / 3.0 if kind == "tolerance" else s,
                          written=f"{kind} {val}")
            _within_minimum(t, t.nominal - Z_LOWEST * t.sigma, model, what,
                            f"its lowest sample, nominal - {Z_LOWEST:g} sigma")
            tols.append(t)
        else:
            if isinstance(val, list):
                if len(val) != 2:
                    raise SpecError(f"{what}: uniform = [LOW, HIGH] needs two offsets")
                lo, hi = (_quantity(v, si, nominal, f"{what} uniform") for v in val)
            else:
                h = _quantity(val, si, nominal, f"{what} uniform")
                lo, hi = -abs(h), abs(h)
            if not lo < hi:
                raise SpecError(f"{what}: uniform bounds {val!r} are empty (LOW must be below HIGH)")
            t = Tolerance(name, "uniform", nominal, low=lo, high=hi, written=f"uniform {val}")
            _within_minimum(t, nominal + lo, model, what, "its low bound")
            tols.append(t)
    spec = Spec(str(path), tols, tuple(outputs), sampler, sobol, hashlib.sha256(raw_bytes).hexdigest(), raw)
    return spec
