"""``mlg tolerance``: the distribution of the lock's numbers over the gears a factory makes.

The spec (``spec.load_spec``) gives each toleranced parameter a law about its nominal value.
Samples are drawn with ``scipy.stats.qmc`` (scrambled Sobol or Latin hypercube, seeded), mapped
through each law's inverse CDF, and solved one gear each in chunks on the driver's executor (``engine``): the
Monte Carlo rows, then for the Sobol indices Saltelli's design: per base sample j the rows A_j,
AB_j^1..AB_j^d, B_j (the A and B halves of one 2d-dimensional QMC point), SALib's layout.

Reported (``tolerance.json``): per output the mean, standard deviation and P1/P50/P99/P99.9 with
95 % confidence intervals (t and chi-square intervals, distribution-free order-statistic ones
for the percentiles); the first-order estimate from the nominal gear's exact sensitivities (IFT)
beside it, flagged where the two disagree; the Sobol indices (SALib) ranking the tolerances; a
one-at-a-time tornado of exact solves at each law's +-3 sigma (or its bounds); every failed sample
with its reason; and the sentence the study is for: the force the actuator must deliver to unlock
99.9 % of gears.
"""
from __future__ import annotations

import math
import time
import warnings

import numpy as np

from ..units import DISPLAY
from .engine import DEFAULT_CHUNK, EngineError, check_size, estimate, prepare_state, run_chunks, state_identity
from .evaluate import COLUMNS, SampleEvaluator, make_job
from .spec import U_CLIP

#: the percentiles reported (percent)
PERCENTILES = (1.0, 50.0, 99.0, 99.9)
CONFIDENCE = 0.95
#: the SI unit of each output column of ``evaluate.COLUMNS`` a study reports
OUTPUT_UNITS = {"critical_unlock_force": "N", "critical_unlock_angle": "rad", "initial_overcentre_angle": "rad",
                "locked_band_below": "N", "locked_band_above": "N"}


def columns_of(outputs) -> list[str]:
    """The result columns of the spec's outputs (the locked band is its two edges)."""
    return [c for o in outputs for c in (("locked_band_below", "locked_band_above") if o == "locked_band" else (o,))]


# ------------------------------------------------------------------------ the design
def unit_design(d: int, n: int, sampler: str, seed: int, saltelli: bool) -> np.ndarray:
    """Rows in the unit cube: ``n`` QMC points of dimension d, or with ``saltelli`` the n (d + 2)
    rows of Saltelli's design from n points of dimension 2 d (SALib's order)."""
    from scipy.stats import qmc
    dims = 2 * d if saltelli else d
    eng = qmc.Sobol(dims, scramble=True, seed=seed) if sampler == "sobol" else qmc.LatinHypercube(dims, seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # Sobol's balance warning for n not a power of 2
        U = eng.random(n)
    if not saltelli:
        return U
    A, B = U[:, :d], U[:, d:]
    rows = np.empty((n, d + 2, d))
    rows[:, 0] = A
    for i in range(d):
        rows[:, 1 + i] = A
        rows[:, 1 + i, i] = B[:, i]
    rows[:, d + 1] = B
    return rows.reshape(n * (d + 2), d)


def design(spec, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows of parameter values (SI), the rows of the Monte Carlo sample among them): the n
    Monte Carlo rows first (a d-dimensional QMC sample), then Saltelli's ``spec.sobol_samples``
    (d + 2) rows for the Sobol indices (from an independent 2 d-dimensional one, seed + 1)."""
    d = len(spec.tolerances)
    U = unit_design(d, n, spec.sampler, seed, False)
    if spec.sobol_samples:
        U = np.vstack([U, unit_design(d, spec.sobol_samples, spec.sampler, seed + 1, True)])
    # keep the inverse CDF finite: a scrambled point can sit at 0 exactly
    U = np.clip(U, U_CLIP, 1 - U_CLIP)
    X = np.column_stack([t.ppf(U[:, i]) for i, t in enumerate(spec.tolerances)])
    return X, np.arange(n)


# ------------------------------------------------------------------------ statistics
def describe(y: np.ndarray) -> dict:
    """Mean, standard deviation and percentiles of the finite values of y, with CIs."""
    from scipy.stats import binom, chi2, t as student
    y = np.sort(y[np.isfinite(y)])
    n = y.size
    out = dict(n=int(n))
    if n < 3:
        return out
    mean, sd = float(y.mean()), float(y.std(ddof=1))
    a = 1 - CONFIDENCE
    h = float(student.ppf(1 - a / 2, n - 1)) * sd / math.sqrt(n)
    out.update(mean=mean, mean_ci=[mean - h, mean + h], std=sd,
               std_ci=[sd * math.sqrt((n - 1) / chi2.ppf(1 - a / 2, n - 1)),
                       sd * math.sqrt((n - 1) / chi2.ppf(a / 2, n - 1))], min=float(y[0]), max=float(y[-1]))
    pct = {}
    for q in PERCENTILES:
        v = float(np.percentile(y, q))
        # distribution-free: the order statistics that bracket the q-quantile with 95 % confidence
        lo = int(binom.ppf(a / 2, n, q / 100))
        hi = int(binom.ppf(1 - a / 2, n, q / 100)) + 1
        pct[f"P{q:g}"] = dict(value=v, ci=[float(y[lo - 1]) if lo >= 1 else None,
                                          float(y[hi - 1]) if hi <= n else None])
    out["percentiles"] = pct
    return out


def first_order(ev: SampleEvaluator, spec) -> dict:
    """The first-order (IFT) estimate of each output's mean and standard deviation from the
    nominal gear's exact sensitivities, and the normal percentiles it implies."""
    from scipy.stats import norm
    m = ev.model
    grad_th = np.zeros(m.nx)
    grad_th[: m.nq] = m.overcentre_gradient()
    g = {"critical_unlock_force": ev.cusp_dF,
         "critical_unlock_angle": grad_th @ ev.cusp_dx,
         "initial_overcentre_angle": grad_th @ ev.lock_dx}
    nominal = {"critical_unlock_force": float(ev.cusp_p0[ev.iF]), "critical_unlock_angle": ev.cusp_angle0,
               "initial_overcentre_angle": ev.theta0}
    dm = np.array([t.mean - t.nominal for t in spec.tolerances])
    sd = np.array([t.std for t in spec.tolerances])
    out = {}
    for k, grad in g.items():
        mu = nominal[k] + float(grad @ dm)
        s = float(np.sqrt(np.sum((grad * sd) ** 2)))
        out[k] = dict(nominal=nominal[k], mean=mu, std=s,
                      gradient={t.name: float(gi) for t, gi in zip(spec.tolerances, grad)},
                      percentiles={f"P{q:g}": mu + s * float(norm.ppf(q / 100)) for q in PERCENTILES})
    return out


def compare(mc: dict, fo: dict) -> dict:
    """Where the Monte Carlo and the first-order estimates disagree: outside the MC's 95 %
    interval (mean, standard deviation, P99.9)."""
    out = {}
    for k, f in fo.items():
        s = mc.get(k) or {}
        if "mean" not in s:
            continue
        flags = []
        if not s["mean_ci"][0] <= f["mean"] <= s["mean_ci"][1]:
            flags.append("mean")
        if not s["std_ci"][0] <= f["std"] <= s["std_ci"][1]:
            flags.append("std")
        ci = s["percentiles"]["P99.9"]["ci"]
        fv = f["percentiles"]["P99.9"]
        if ci[0] is not None and ci[1] is not None and not ci[0] <= fv <= ci[1]:
            flags.append("P99.9")
        out[k] = dict(disagree=flags, std_ratio_mc_over_first_order=s["std"] / f["std"] if f["std"] > 0 else None)
    return out


def _salib_seed(seed: int) -> int:
    """SALib seeds its bootstrap only ``if seed:``, so seed 0 (the default --seed) would give other
    confidence intervals on every run; 0 is mapped to a fixed nonzero seed, every other seed is
    passed as it is (their outputs stay what they were)."""
    return seed if seed else 2**31 - 1


def sobol_indices(spec, Y: np.ndarray, seed: int) -> dict:
    """First-order and total Sobol indices (SALib) of each output from the Saltelli rows ``Y``
    (n (d + 2) x outputs); base samples with a failed row are left out (and counted)."""
    from SALib.analyze import sobol
    d = len(spec.tolerances)
    problem = {"num_vars": d, "names": spec.names, "bounds": [t.salib()[1] for t in spec.tolerances],
               "dists": [t.salib()[0] for t in spec.tolerances]}
    out = {}
    for k, col in Y.items():
        blocks = col.reshape(-1, d + 2)
        ok = np.all(np.isfinite(blocks), axis=1)
        if ok.sum() < 8 or float(np.std(blocks[ok])) == 0.0:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            Si = sobol.analyze(problem, blocks[ok].ravel(), calc_second_order=False, conf_level=CONFIDENCE,
                               seed=_salib_seed(seed), print_to_console=False)
        out[k] = {n: dict(S1=float(Si["S1"][i]), S1_conf=float(Si["S1_conf"][i]), ST=float(Si["ST"][i]),
                          ST_conf=float(Si["ST_conf"][i])) for i, n in enumerate(spec.names)}
        out[k]["base_samples_used"] = int(ok.sum())
    return out


def tornado(ev: SampleEvaluator, spec) -> dict:
    """F_uc and theta_ov0 with one tolerance at a time at its -3 sigma / +3 sigma (uniform: its
    bounds), the others nominal: exact solves."""
    out = {}
    v0 = ev.p0[ev.idx].copy()
    for i, t in enumerate(spec.tolerances):
        lo, hi = (t.nominal - 3 * t.sigma, t.nominal + 3 * t.sigma) if t.kind == "normal" else \
                 (t.nominal + t.low, t.nominal + t.high)
        row = {}
        for side, v in (("low", lo), ("high", hi)):
            vals = v0.copy()
            vals[i] = v
            ev._prev = None
            res, why = ev.evaluate(vals)
            row[side] = dict(value=float(v), critical_unlock_force=float(res[0]),
                             initial_overcentre_angle=float(res[2]), failure=why)
        out[t.name] = row
    return out


# ------------------------------------------------------------------------ the study
def gears_of(spec, n: int) -> int:
    """The gears a study solves: n Monte Carlo samples and Saltelli's sobol_samples (d + 2) rows."""
    return int(n) + int(spec.sobol_samples) * (len(spec.tolerances) + 2)


def plan(spec, n: int, workers: int) -> str:
    """The line printed before the study starts: how many gears, and how long it should take on
    ``workers`` workers."""
    g = gears_of(spec, n)
    sal = f" + Saltelli's {spec.sobol_samples} x {len(spec.tolerances) + 2} rows" if spec.sobol_samples else ""
    return (f"mlg tolerance: {g:,} gears to solve ({n:,} samples{sal}), {estimate(g, workers, 'tolerance')} "
            f"on {workers} worker(s)")


def run_tolerance(model, spec, n: int, seed: int, state_dir: str, executor, chunk=None, label: str = "",
                  large: bool = False, on_start=None, progress=None) -> tuple[dict, dict]:
    """The whole study (module docstring): (the study's results, SI, plain names: what
    ``report.studies`` renders; the Monte Carlo rows' results per output column).  Refused before
    any work beyond the size limits (``engine.check_size``: ``large`` confirms a very large study).

    ``executor``: one of ``app.executor``'s, not yet entered: it is entered (a cluster started)
    once the chunk folder is ready and the nominal gear solved, and left when the chunks are done;
    ``on_start(info, how)`` then (where it runs; "new", "resuming", ...), ``progress(done, total)``
    after each chunk."""
    t0 = time.perf_counter()
    chunk = chunk or DEFAULT_CHUNK
    check_size(gears_of(spec, n), large, "tolerance study")
    job = make_job(model, spec.names, spec.outputs, label=label)
    X, mc_rows = design(spec, n, seed)
    ident = state_identity(job, X, chunk, dict(spec=spec.identity(), seed=int(seed), samples=int(n)))
    resumed, how = prepare_state(state_dir, ident)
    ev = SampleEvaluator(job)          # the nominal, here: sensitivities, first order, tornado
    with executor as ex:
        info = ex.info()
        if on_start is not None:
            on_start(info, how)
        t1 = time.perf_counter()
        res = run_chunks(job, X, state_dir, ex, chunk=chunk, progress=progress)
        t_eval = time.perf_counter() - t1
    V = res["values"]
    cols = {c: V[:, j] for j, c in enumerate(COLUMNS)}
    wanted = columns_of(spec.outputs)
    solved = np.isfinite(V[mc_rows][:, [COLUMNS.index(c) for c in wanted]]).all(axis=1)
    if not solved.any():              # nothing to report: one line, nothing written
        first = res["failures"][0][1] if res["failures"] else "no result"
        raise EngineError(f"no gear of the study solved ({len(res['failures'])} failed; the first: {first}); "
                          f"nothing written")
    stats = {c: describe(cols[c][mc_rows]) for c in wanted}
    fo = first_order(ev, spec)
    fo = {k: v for k, v in fo.items() if k in wanted}
    mc_set = set(mc_rows.tolist())
    fails = res["failures"]
    out = dict(
        samples=int(n), seed=int(seed), sampler=spec.sampler, gears_solved=int(X.shape[0]),
        monte_carlo_rows=int(len(mc_rows)),
        spec=dict(path=spec.path, sha256=spec.text_sha256,
                  tolerances=[dict(name=t.name, law=t.kind, written=t.written, nominal_SI=t.nominal,
                                   sigma_SI=t.sigma if t.kind == "normal" else None,
                                   low_SI=t.nominal + t.low if t.kind == "uniform" else None,
                                   high_SI=t.nominal + t.high if t.kind == "uniform" else None,
                                   std_SI=t.std) for t in spec.tolerances],
                  outputs=list(spec.outputs)),
        units={c: OUTPUT_UNITS[c] for c in wanted},
        parameter_units={t.name: model.description.parameters[t.name].si_unit for t in spec.tolerances},
        statistics=stats, first_order=fo, first_order_vs_monte_carlo=compare(stats, fo),
        failures=dict(count=len(fails), monte_carlo=sum(1 for r, _ in fails if r in mc_set),
                      samples=[dict(row=int(r), values_SI=dict(zip(spec.names, map(float, X[r]))), reason=why)
                               for r, why in fails[:200]]),
        tornado=tornado(ev, spec),
        cluster=info, chunks=dict(total=res["chunks"], reused=res["reused"], size=chunk),
        timings_s=dict(evaluation=t_eval, total=time.perf_counter() - t0),
    )
    if spec.sobol_samples:
        out["sobol_indices"] = sobol_indices(spec, {c: cols[c][n:] for c in wanted}, seed)
    out["answer"] = answer(out)
    # every number: each solved gear's sampled values and results (SI; null where it failed)
    out["gears"] = dict(parameters=spec.names, values_SI=X.tolist(), monte_carlo_rows=mc_rows.tolist(),
                        results_SI={c: cols[c].tolist() for c in wanted})
    return out, {c: cols[c][mc_rows] for c in wanted}


def drivers(out: dict, k: str = "critical_unlock_force", n: int = 3) -> list[tuple[str, float, str]]:
    """The tolerances that drive output k, largest first: by total Sobol index, else by the
    first-order variance share."""
    si = (out.get("sobol_indices") or {}).get(k)
    if si:
        ranked = sorted(((name, v["ST"]) for name, v in si.items() if isinstance(v, dict)), key=lambda t: -t[1])
        return [(name, v, "total Sobol index") for name, v in ranked[:n]]
    fo = out["first_order"].get(k)
    if not fo:
        return []
    sd = {t["name"]: t["std_SI"] for t in out["spec"]["tolerances"]}
    var = {name: (g * sd[name]) ** 2 for name, g in fo["gradient"].items()}
    tot = sum(var.values()) or 1.0
    ranked = sorted(var.items(), key=lambda t: -t[1])
    return [(name, v / tot, "first-order variance share") for name, v in ranked[:n]]


#: a tolerance whose share of the variance (Sobol index or first-order share) is below this is
#: "negligible" in the sentence: two decimals of 0.003 read "0.00", which ranks nothing
NEGLIGIBLE = 0.01


def driven_by(out: dict, k: str = "critical_unlock_force") -> str:
    """"it is driven by k (0.97, total Sobol index); the other 16 tolerances are negligible (each
    below 0.01)": the tolerances that matter with two significant digits, the rest counted."""
    ranked = drivers(out, k, n=len(out["spec"]["tolerances"]))
    if not ranked:
        return ""
    shown = [r for r in ranked if r[1] >= NEGLIGIBLE][:3] or ranked[:1]
    words = "it is driven by " + ", ".join(f"{name} ({v:.2g})" for name, v, _ in shown) + f" ({ranked[0][2]})"
    rest = ranked[len(shown):]
    if rest:
        n = len(rest)
        words += (f"; the other {n} tolerance{'s are' if n > 1 else ' is'} negligible (each below {NEGLIGIBLE:g})"
                  if all(v < NEGLIGIBLE for _, v, _ in rest) else f"; {n} more in tolerance.json")
    return words


def answer(out: dict) -> str:
    """The study's sentence: the force that unlocks 99.9 % of gears."""
    s = out["statistics"].get("critical_unlock_force") or {}
    if "percentiles" not in s:
        return "Too few samples solved to size the actuator."
    p = s["percentiles"]["P99.9"]
    lo, hi = p["ci"]
    kn, f = DISPLAY["N"]
    ci = (f"95 % confidence {lo * f:.3f}-{hi * f:.3f} {kn}" if lo is not None and hi is not None else
          "too few samples for its upper confidence bound: run more")
    nominal = out["first_order"]["critical_unlock_force"]["nominal"] if "critical_unlock_force" in out["first_order"] else None
    drive = driven_by(out)
    fails = out["failures"]["monte_carlo"]
    return (f"The unlock actuator must deliver {p['value'] * f:.3f} {kn} ({ci}) to unlock 99.9 % of gears "
            f"(P99.9 of the critical unlock force over {s['n']} solved gears"
            + (f", {fails} failed and kept in failures" if fails else "") + ")"
            + (f"; the nominal gear needs {nominal * f:.3f} {kn}" if nominal is not None else "")
            + (f"; {drive}." if drive else "."))
