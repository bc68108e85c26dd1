"""Figures of the evaluation layer, drawn from rows (dicts or :class:`RunRow`).

Each ``plot_*`` function writes one PNG and returns the numbers it drew (a dict),
so a test can check the figure against an independent computation from the rows.

* :func:`plot_evaluation`: one scenario (``rmpp evaluate``): the running observed
  success rate of each loop over the worlds with its 95 % Wilson band, and the
  predicted ``P(success)``.
* :func:`plot_calibration`: predicted vs observed success, open loop, binned by
  the predicted value, with 95 % intervals; the diagonal is perfect calibration.
* :func:`plot_success_vs_team`: success rate against team size, one colour per
  map, solid = closed loop, dashed = open loop.
* :func:`plot_planning_time`: planning time of the first plan against robots,
  log-log, median and interquartile range per map.
* :func:`plot_tracking`: thesis 5.4/5.5 tracking metrics (mean position error,
  mean speed) over tolerance x points per cell.
* :func:`plot_success_vs_failure_rate`: success rate against the per-robot
  failure probability, recovery on (solid) and off (dashed), per map.
* :func:`plot_success_vs_sensor`: closed-loop success against the sensor's
  detection probability, one line per false-alarm probability, one panel per
  scenario source, beside the open loop and perfect sensing.
* :func:`plot_posterior_reliability`: the reliability diagram of the final
  posteriors of the closed loop's looked-at zone memberships: per posterior bin,
  the fraction truly in the zone with its 95 % Wilson interval, against the bin's
  mean posterior.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from rmpp.evaluation.stats import binomial_interval

__all__ = [
    "plot_evaluation",
    "plot_calibration",
    "plot_success_vs_team",
    "plot_planning_time",
    "plot_tracking",
    "plot_success_vs_failure_rate",
    "plot_success_vs_sensor",
    "plot_posterior_reliability",
    "sensor_table",
    "reliability_table",
]

_LOOP_STYLE = {"open": "--", "closed": "-", "faults": "-.", "faults-off": ":"}
_LOOP_MARKER = {"open": "s", "closed": "o", "faults": "^", "faults-off": "v"}
_LOOP_COLOUR = {
    "open": "tab:orange",
    "closed": "tab:blue",
    "faults": "tab:green",
    "faults-off": "tab:red",
}
_LOOP_LABEL = {
    "open": "open loop",
    "closed": "closed loop",
    "faults": "robot faults, recovery on",
    "faults-off": "robot faults, recovery off",
}


def _get(r, k, default=None):
    if isinstance(r, dict):
        return r.get(k, default)
    return getattr(r, k, default)


def _figure(ncols=1, width=6.4):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols if ncols > 1 else width, 4.4))
    return plt, fig, axes


def _save(plt, fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_evaluation(rows: Sequence, path, title: str = "") -> dict:
    """Running observed success per loop (with 95 % Wilson band) vs predicted."""
    plt, fig, ax = _figure()
    drawn: dict = {}
    for loop in _LOOP_STYLE:
        sel = sorted((r for r in rows if _get(r, "loop") == loop), key=lambda r: _get(r, "world"))
        if not sel:
            continue
        ok = np.array([bool(_get(r, "success")) for r in sel], dtype=float)
        n = np.arange(1, len(ok) + 1)
        k = np.cumsum(ok)
        ivs = [binomial_interval(int(a), int(b)) for a, b in zip(k, n)]
        lo, hi = [iv.low for iv in ivs], [iv.high for iv in ivs]
        rate = k / n
        c = _LOOP_COLOUR[loop]
        name = _LOOP_LABEL[loop]
        ax.plot(n, rate, _LOOP_STYLE[loop], color=c, label=f"{name}: observed")
        ax.fill_between(n, lo, hi, color=c, alpha=0.15, label=f"{name}: 95% Wilson interval")
        drawn[loop] = {"n": len(ok), "k": int(k[-1]), "rate": float(rate[-1])}
    pred = [float(_get(r, "predicted_success")) for r in rows if _get(r, "loop") == "open"]
    if pred:
        p = float(np.mean(pred))
        ax.axhline(p, color="black", lw=1, label=f"predicted P(success) = {p:.3f}")
        drawn["predicted"] = p
    ax.set_xlabel("sampled worlds")
    ax.set_ylabel("success rate (fraction of worlds)")
    ax.set_ylim(0, 1.02)
    ax.set_xscale("log")
    ax.set_title(title or "predicted vs observed success")
    ax.legend(fontsize=8, loc="lower right")
    _save(plt, fig, path)
    return drawn


def plot_calibration(rows: Iterable, path, bins: int = 10, loop: str = "open") -> dict:
    """Observed success rate per bin of predicted P(success), with 95 % Wilson intervals."""
    sel = [r for r in rows if _get(r, "loop") == loop and _get(r, "outcome") != "error"]
    pred = np.array([float(_get(r, "predicted_success")) for r in sel])
    ok = np.array([bool(_get(r, "success")) for r in sel])
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, pred, side="right") - 1, 0, bins - 1)
    out: dict[str, list[float]] = {
        "bin": [],
        "predicted": [],
        "observed": [],
        "low": [],
        "high": [],
        "n": [],
    }
    for b in range(bins):
        m = which == b
        if not m.any():
            continue
        iv = binomial_interval(int(ok[m].sum()), int(m.sum()))
        out["bin"].append(b)
        out["predicted"].append(float(pred[m].mean()))
        out["observed"].append(iv.rate)
        out["low"].append(iv.low)
        out["high"].append(iv.high)
        out["n"].append(iv.n)
    plt, fig, ax = _figure(width=5.2)
    ax.plot([0, 1], [0, 1], color="grey", lw=1, label="perfect calibration")
    if out["bin"]:
        y = np.array(out["observed"])
        err = np.array([y - np.array(out["low"]), np.array(out["high"]) - y])
        ax.errorbar(
            out["predicted"],
            y,
            yerr=err,
            fmt="o",
            color="tab:blue",
            capsize=3,
            label=f"{loop} loop, one point per bin of width {1 / bins:g} (95% Wilson)",
        )
        for px, py, n in zip(out["predicted"], y, out["n"]):
            ax.annotate(f"{n}", (px, py), textcoords="offset points", xytext=(5, -10), fontsize=7)
    ax.set_xlabel("predicted P(success) (mean within the bin)")
    ax.set_ylabel("observed success rate")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_title(f"calibration, {loop} loop: {len(sel)} runs (numbers: runs per bin)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    _save(plt, fig, path)
    return out


def _map_of(r) -> str:
    return str(_get(r, "map") or _get(r, "scenario") or "?")


def _success_counts(rows: Iterable, key_of) -> dict:
    """``key -> [successes, runs]`` over the mission rows that are not errors;
    ``key_of(row)`` gives a row's key, or None to leave it out."""
    groups: dict = defaultdict(lambda: [0, 0])
    for r in rows:
        if _get(r, "kind", "mission") != "mission" or _get(r, "outcome") == "error":
            continue
        key = key_of(r)
        if key is not None:
            groups[key][0] += bool(_get(r, "success"))
            groups[key][1] += 1
    return groups


def plot_success_vs_team(rows: Iterable, path) -> dict:
    """Success rate against team size, per map and loop, with 95 % intervals."""
    groups = _success_counts(
        rows, lambda r: (_map_of(r), _get(r, "loop"), int(_get(r, "n_robots")))
    )
    plt, fig, ax = _figure()
    maps = sorted({k[0] for k in groups})
    colours = {m: f"C{i % 10}" for i, m in enumerate(maps)}
    out: dict = {}
    for m in maps:
        for loop in ("open", "closed"):
            ns = sorted(k[2] for k in groups if k[0] == m and k[1] == loop)
            if not ns:
                continue
            ivs = [binomial_interval(*groups[(m, loop, n)]) for n in ns]
            y = np.array([iv.rate for iv in ivs])
            err = np.array([y - [iv.low for iv in ivs], [iv.high for iv in ivs] - y])
            # the loops differ by marker too (filled circle / hollow square): with one team
            # size there is no line, and a legend's short dashed line looks solid
            ax.errorbar(
                ns,
                y,
                yerr=err,
                fmt=_LOOP_MARKER[loop] + _LOOP_STYLE[loop],
                color=colours[m],
                mfc=colours[m] if loop == "closed" else "white",
                capsize=3,
                label=f"{m}, {loop} loop",
            )
            out[(m, loop)] = {
                "n_robots": ns,
                "rate": y.tolist(),
                "runs": [iv.n for iv in ivs],
                "marker": _LOOP_MARKER[loop],
            }
    single = all(len(v["n_robots"]) == 1 for v in out.values()) and out
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("team size (robots)")
    ax.set_ylabel("success rate (95% Wilson interval)")
    ax.set_ylim(0, 1.02)
    how = "one team size: points, no lines; " if single else ""
    ax.set_title(
        f"success rate vs team size ({how}colour: map; closed loop: filled circles, solid; "
        "open loop: hollow squares, dashed)",
        fontsize=8,
    )
    ax.legend(fontsize=7, handlelength=3.5)
    _save(plt, fig, path)
    return out


def plot_planning_time(rows: Iterable, path) -> dict:
    """First-plan time against robots, log-log: median and interquartile range per map."""
    groups: dict = defaultdict(list)
    for r in rows:
        t = _get(r, "first_plan_time_s")
        if _get(r, "kind", "mission") != "mission" or t is None or _get(r, "loop") != "open":
            continue
        if _get(r, "world", 0) != 0:  # one value per planned configuration
            continue
        groups[(_map_of(r), int(_get(r, "n_robots")))].append(float(t))
    plt, fig, ax = _figure()
    out: dict = {}
    for i, m in enumerate(sorted({k[0] for k in groups})):
        ns = sorted(k[1] for k in groups if k[0] == m)
        q = np.array([np.percentile(groups[(m, n)], [25, 50, 75]) for n in ns])
        ax.errorbar(
            ns,
            q[:, 1],
            yerr=[q[:, 1] - q[:, 0], q[:, 2] - q[:, 1]],
            fmt="o-",
            color=f"C{i % 10}",
            capsize=3,
            label=m,
        )
        out[m] = {"n_robots": ns, "median_s": q[:, 1].tolist()}
    ax.set_xscale("log")
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ns_all = sorted({n for v in out.values() for n in v["n_robots"]})
    if ns_all:
        ax.set_xticks(ns_all)
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(plain)
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("robots")
    ax.set_ylabel("planning time of the first plan, s (median, IQR)")
    ax.set_title("planning time vs robots (colour: map)", fontsize=10)
    if out:
        ax.legend(fontsize=8)
    _save(plt, fig, path)
    return out


def plot_success_vs_failure_rate(rows: Iterable, path) -> dict:
    """Success rate against the per-robot failure probability, per map, recovery on
    (solid) and off (dashed), with 95 % Wilson intervals."""
    groups = _success_counts(
        rows,
        lambda r: (
            (_map_of(r), _get(r, "loop"), float(_get(r, "fail_prob") or 0.0))
            if _get(r, "loop") in ("faults", "faults-off")
            else None
        ),
    )
    plt, fig, ax = _figure()
    maps = sorted({k[0] for k in groups})
    colours = {m: f"C{i % 10}" for i, m in enumerate(maps)}
    out: dict = {}
    span = max((k[2] for k in groups), default=1.0) or 1.0
    styles = (("faults", "o-", 0.0, "recovery on"), ("faults-off", "s--", 0.012, "recovery off"))
    for m in maps:
        for loop, style, dodge, what in styles:
            ps = sorted(k[2] for k in groups if k[0] == m and k[1] == loop)
            if not ps:
                continue
            ivs = [binomial_interval(*groups[(m, loop, p)]) for p in ps]
            y = np.array([iv.rate for iv in ivs])
            err = np.array([y - [iv.low for iv in ivs], [iv.high for iv in ivs] - y])
            ax.errorbar(  # "off" drawn a little to the right, so equal rates stay visible
                np.array(ps) + dodge * span,
                y,
                yerr=err,
                fmt=style,
                color=colours[m],
                mfc="white" if loop == "faults-off" else colours[m],
                capsize=3,
                label=f"{m}, {what}",
            )
            out[(m, loop)] = {"fail_prob": ps, "rate": y.tolist(), "runs": [iv.n for iv in ivs]}
    ax.set_xlabel("probability that each robot stops at a random time")
    ax.set_ylabel("success rate (95% Wilson interval)")
    ax.set_ylim(0, 1.02)
    ax.set_title(
        "success vs robot failure rate (colour: map; solid, filled: recovery on; "
        "dashed, open: off)",
        fontsize=9,
    )
    if out:
        ax.legend(fontsize=7)
    _save(plt, fig, path)
    return out


def plot_tracking(rows: Iterable, path) -> dict:
    """Mean position error and mean speed over tolerance x points per cell (heat maps)."""
    groups: dict = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if _get(r, "kind") != "tracking" or _get(r, "outcome") == "error":
            continue
        key = (float(_get(r, "tolerance_m")), int(_get(r, "points_per_cell")))
        groups[key]["err"].append(float(_get(r, "mean_error_m")))
        groups[key]["speed"].append(float(_get(r, "mean_speed_mps")))
        groups[key]["failed"].append(not _get(r, "success"))
    tols = sorted({k[0] for k in groups})
    ppcs = sorted({k[1] for k in groups})
    err = np.full((len(tols), len(ppcs)), np.nan)
    spd = np.full_like(err, np.nan)
    for (t, p), v in groups.items():
        err[tols.index(t), ppcs.index(p)] = np.mean(v["err"]) * 100  # cm
        spd[tols.index(t), ppcs.index(p)] = np.mean(v["speed"]) * 100  # cm/s
    plt, fig, axes = _figure(ncols=2, width=4.6)
    for ax, data, what, cmap in (
        (axes[0], err, "mean position error to the planned curve, cm", "viridis"),
        (axes[1], spd, "mean speed, cm/s", "magma"),
    ):
        im = ax.imshow(data, origin="lower", cmap=cmap, aspect="auto")
        ax.set_xticks(range(len(ppcs)), [str(p) for p in ppcs])
        ax.set_yticks(range(len(tols)), [f"{t * 100:g}" for t in tols])
        ax.set_xlabel("points per cell")
        ax.set_ylabel("tolerance E_limit, cm")
        ax.set_title(what, fontsize=9)
        for i in range(len(tols)):
            for j in range(len(ppcs)):
                if np.isfinite(data[i, j]):
                    bright = im.norm(data[i, j]) > 0.6  # dark text on the light end
                    n_failed = sum(groups[(tols[i], ppcs[j])]["failed"])
                    text = f"{data[i, j]:.1f}" + (f"\n{n_failed} failed" if n_failed else "")
                    ax.text(
                        j,
                        i,
                        text,
                        ha="center",
                        va="center",
                        fontsize=7,
                        color="black" if bright else "white",
                    )
        fig.colorbar(im, ax=ax, label=what.split(",")[-1].strip())
    fig.suptitle(
        "thesis 5.4/5.5 tracking metrics (one robot, rectangular loop; 'failed': laps that "
        "missed a checkpoint or left their cells)",
        fontsize=9,
    )
    _save(plt, fig, path)
    return {
        "tolerance_m": tols,
        "points_per_cell": ppcs,
        "mean_error_cm": err,
        "mean_speed_cmps": spd,
    }


# ----------------------------------------------------------------------------- sensing


def _source_of(r) -> str:
    return str(_get(r, "source") or _get(r, "scenario") or "?")


def sensor_table(rows: Iterable) -> dict:
    """Success counts per (source, loop, detection, false alarm): ``[k, n]``.

    Open-loop runs do not depend on the sensor; they are counted once per
    (source, seed, world) under the key ``(source, "open", None, None)``.
    """
    groups: dict = defaultdict(lambda: [0, 0])
    seen_open: set = set()
    for r in rows:
        if _get(r, "kind", "mission") != "mission" or _get(r, "outcome") == "error":
            continue
        src, loop = _source_of(r), _get(r, "loop")
        if loop == "open":
            key = (src, _get(r, "seed"), _get(r, "world"))
            if key in seen_open:
                continue
            seen_open.add(key)
            g = groups[(src, "open", None, None)]
        else:
            d, f = _get(r, "detection"), _get(r, "false_alarm")
            d = 1.0 if d is None else float(d)  # no sensor: the perfect one
            f = 0.0 if f is None else float(f)
            g = groups[(src, "closed", d, f)]
        g[0] += bool(_get(r, "success"))
        g[1] += 1
    return dict(groups)


def plot_success_vs_sensor(rows: Iterable, path) -> dict:
    """Closed-loop success vs detection probability (a line per false alarm), per source.

    Beside it, the open loop (grey band: its 95 % interval) and perfect sensing
    (``d = 1, f = 0``, a star) when the grid has it.  Returns :func:`sensor_table`'s
    counts with their rates and intervals.
    """
    table = sensor_table(rows)
    sources = sorted({k[0] for k in table})
    plt, fig, axes = _figure(ncols=max(1, len(sources)), width=5.0)
    axes = np.atleast_1d(axes)
    out: dict = {}
    for ax, src in zip(axes, sources):
        closed = {k: v for k, v in table.items() if k[0] == src and k[1] == "closed"}
        fs = sorted({k[3] for k in closed})
        for i, f in enumerate(fs):
            ds = sorted(k[2] for k in closed if k[3] == f)
            ivs = [binomial_interval(*closed[(src, "closed", d, f)]) for d in ds]
            y = np.array([iv.rate for iv in ivs])
            err = np.array([y - [iv.low for iv in ivs], [iv.high for iv in ivs] - y])
            ax.errorbar(
                ds,
                y,
                yerr=err,
                fmt="o-",
                color=f"C{i % 10}",
                capsize=3,
                label=f"closed loop, false alarm f = {f:g}",
            )
            for d, iv in zip(ds, ivs):
                out[(src, "closed", d, f)] = {
                    "k": iv.k,
                    "n": iv.n,
                    "rate": iv.rate,
                    "low": iv.low,
                    "high": iv.high,
                }
        if (src, "closed", 1.0, 0.0) in closed:
            iv = binomial_interval(*closed[(src, "closed", 1.0, 0.0)])
            ax.plot(
                [1.0],
                [iv.rate],
                "*",
                ms=14,
                color="gold",
                mec="black",
                zorder=5,
                label=f"perfect sensing (d = 1, f = 0): {iv.rate:.2f}",
            )
        if (src, "open", None, None) in table:
            iv = binomial_interval(*table[(src, "open", None, None)])
            ax.axhspan(iv.low, iv.high, color="grey", alpha=0.2)
            ax.axhline(
                iv.rate,
                color="grey",
                ls="--",
                label=f"open loop: {iv.rate:.2f} (band: 95% interval)",
            )
            out[(src, "open", None, None)] = {
                "k": iv.k,
                "n": iv.n,
                "rate": iv.rate,
                "low": iv.low,
                "high": iv.high,
            }
        ax.set_xlabel("detection probability d = P(report yes | true)")
        ax.set_ylabel("success rate (95% Wilson interval)")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"{src}: success vs sensor quality", fontsize=10)
        ax.legend(fontsize=7, loc="lower right")
    _save(plt, fig, path)
    return out


def reliability_table(rows: Iterable, *, imperfect_only: bool = True) -> dict:
    """The pooled posterior counts of the closed-loop rows (``posterior_counts``).

    Returns ``{"n", "k", "mean_posterior", "rate", "low", "high"}`` lists, one entry
    per posterior bin (empty bins: rate and mean None).  ``imperfect_only``: leave
    out perfect-sensor rows (their posteriors are 0 or 1 and always right).
    """
    import json

    # pooled (n, k, sum of posteriors) per bin; None until a row counts
    pooled: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    for r in rows:
        text = _get(r, "posterior_counts")
        if _get(r, "loop") != "closed" or not text or _get(r, "outcome") == "error":
            continue
        d, f = _get(r, "detection"), _get(r, "false_alarm")
        if imperfect_only and (d is None or (float(d) == 1.0 and float(f or 0.0) == 0.0)):
            continue
        cn, ck, cm = (np.asarray(v, dtype=float) for v in json.loads(text))
        if pooled is None:
            pooled = (cn, ck, cm)
        else:
            pooled = (pooled[0] + cn, pooled[1] + ck, pooled[2] + cm)
    out: dict = {"n": [], "k": [], "mean_posterior": [], "rate": [], "low": [], "high": []}
    if pooled is None:
        return out
    n, k, m = pooled
    for nj, kj, mj in zip(n, k, m):
        iv = binomial_interval(int(kj), int(nj))
        out["n"].append(int(nj))
        out["k"].append(int(kj))
        out["mean_posterior"].append(float(mj / nj) if nj else None)
        out["rate"].append(iv.rate if nj else None)
        out["low"].append(iv.low)
        out["high"].append(iv.high)
    return out


def plot_posterior_reliability(rows: Iterable, path, *, imperfect_only: bool = True) -> dict:
    """Reliability diagram of the final posteriors (closed loop; imperfect sensors).

    Per posterior bin of width 0.1: the fraction of looked-at zone memberships truly
    holding, with its 95 % Wilson interval, against the bin's mean posterior; the
    diagonal is a calibrated belief.  Returns :func:`reliability_table`.  The
    interval treats memberships as independent: rows of several sensor settings on
    the same worlds (a sweep's grid) repeat each world's truth, and the title says
    so (their intervals are then too narrow).
    """
    rows = list(rows)
    table = reliability_table(rows, imperfect_only=imperfect_only)
    settings = {
        (_get(r, "detection"), _get(r, "false_alarm"))
        for r in rows
        if _get(r, "loop") == "closed"
        and _get(r, "posterior_counts")
        and not (
            imperfect_only
            and _get(r, "detection") in (None, 1.0)
            and float(_get(r, "false_alarm") or 0.0) == 0.0
        )
    }
    plt, fig, ax = _figure(width=5.2)
    ax.plot([0, 1], [0, 1], color="grey", lw=1, label="calibrated belief")
    pts = [
        (x, y, lo, hi, n)
        for x, y, lo, hi, n in zip(
            table["mean_posterior"], table["rate"], table["low"], table["high"], table["n"]
        )
        if n
    ]
    if pts:
        x, y, lo, hi, n = (np.array(v, dtype=float) for v in zip(*pts))
        ax.errorbar(
            x,
            y,
            yerr=[y - lo, hi - y],
            fmt="o",
            color="tab:blue",
            capsize=3,
            label="fraction truly in the zone, per posterior bin (95% Wilson)",
        )
        for px, py, c in zip(x, y, n):
            ax.annotate(
                f"{int(c)}", (px, py), textcoords="offset points", xytext=(5, -10), fontsize=7
            )
    total = sum(table["n"])
    ax.set_xlabel("final posterior P(cell in zone) (mean within the bin)")
    ax.set_ylabel("fraction truly in the zone")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    shared = (
        f"; {len(settings)} sensor settings share their worlds (intervals too narrow)"
        if len(settings) > 1
        else ""
    )
    ax.set_title(
        f"posterior calibration, closed loop\n{total} zone memberships looked at "
        f"(numbers: per bin){shared}",
        fontsize=8,
    )
    ax.legend(fontsize=7, loc="upper left")
    _save(plt, fig, path)
    return table
