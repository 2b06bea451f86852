"""The PNG plots of a run: frame time vs lights with the fitted model, Table 2 as a heatmap of FPS,
Table 3 and the optimisations' savings as bars beside the paper's figures, one Pareto plot per
accuracy study, per-pass bars.

Every timing is drawn with its interval (the 95% bootstrap interval of the median,
`spread`); an axis of a cost or an error rate starts at zero; a relative cost or a
saving, which can be negative, is drawn on an axis through zero. `build_figures`
returns the figures (with the axes that obey which rule, for the tests);
`make_plots` writes them. matplotlib is imported only here, with the Agg backend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np

from .cost_model import MODEL_TERMS, design
from .study_penumbra_report import make_figure as penumbra_figure

DPI = 90
SHADOW_NAMES = {"none": "no shadows", "volume": "shadow volumes", "map": "shadow maps (1024, PCF 3x3)"}
CI_NOTE = "bars: 95% interval of the median"


@dataclass
class Plot:
    fig: object
    file: str
    zero_axes: list = field(default_factory=list)  # y from 0 (a cost, an error rate)
    signed_axes: list = field(default_factory=list)  # y through 0 (a relative cost, a saving)
    fraction_axes: list = field(default_factory=list)  # y from 0 to 1, no timing (a visibility profile)


def pyplot():
    """matplotlib.pyplot with the non-interactive backend, or None when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def make_plots(results: dict, out_dir: Path) -> dict:
    plt = pyplot()
    if plt is None:
        results.setdefault("notes", []).append("matplotlib is not installed: no plots (pip install matplotlib)")
        return {}
    out = {}
    for name, plot in build_figures(results, plt).items():
        plot.fig.savefig(Path(out_dir) / plot.file, dpi=DPI)
        plt.close(plot.fig)
        out[name] = plot.file
    return out


def build_figures(results: dict, plt) -> dict:
    """{name: Plot} of every plot the run's data allows (a plot without data is left out)."""
    recs = [r for r in results.get("records", []) if r.get("status") == "ok"]
    feats = [r for r in recs if r["study"] == "features"]
    builders: list[tuple[str, Callable[[], Plot | None]]] = [
        ("features", lambda: features_plot(plt, feats, results)),
        ("table2", lambda: table2_heatmap(plt, feats)),
        ("table3", lambda: table3_bars(plt, results.get("table3"))),
        ("savings", lambda: savings_bars(plt, results.get("savings") or [])),
        ("passes", lambda: passes_plot(plt, feats)),
        ("penumbra", lambda: penumbra_plot(plt, results)),
    ]
    for study, data in (results.get("studies") or {}).items():
        if study == "penumbra":  # its own profile plot above: no time-error front
            continue
        builders.append((study, partial(pareto_plot, plt, study, data, results["size"])))
    out = {}
    for name, build in builders:
        plot = build()
        if plot is not None:
            out[name] = plot
    return out


# --------------------------------------------------------------------------- helpers


def _yerr(rows, key="ms_median", ci="ms_median_ci"):
    """Matplotlib's asymmetric error bars from each row's interval of `key`."""
    lo = [r[key] - (r.get(ci) or [r[key]] * 2)[0] for r in rows]
    hi = [(r.get(ci) or [r[key]] * 2)[1] - r[key] for r in rows]
    return np.maximum([lo, hi], 0.0)


def _from_zero(ax, top: float):
    ax.set_ylim(0.0, top * 1.15 if top > 0 else 1.0)


def _through_zero(ax, values):
    lo, hi = min([0.0, *values]), max([0.0, *values])
    pad = 0.12 * (hi - lo or 1.0)
    ax.set_ylim(lo - pad if lo < 0 else 0.0, hi + pad)
    ax.axhline(0.0, color="black", linewidth=0.8)


# --------------------------------------------------------------------------- the paper's variables


def features_plot(plt, feats, results) -> Plot | None:
    static = [r for r in feats if r["params"].get("vertex_data") == "static"]
    shadows = [sh for sh in ("none", "volume", "map") if any(r["params"]["shadows"] == sh for r in static)]
    if not shadows:
        return None
    fig, axes = plt.subplots(1, len(shadows), figsize=(4.4 * len(shadows), 4), squeeze=False)
    model = (results.get("model") or {}).get("paper") or {}
    top = max(r.get("ms_median_ci", [0, r["ms_median"]])[1] for r in static)
    for ax, sh in zip(axes[0], shadows):
        for tex, marker in (("bump", "o"), ("texture", "s"), ("none", "^")):
            rows = sorted(
                (r for r in static if r["params"]["shadows"] == sh and r["params"]["texturing"] == tex),
                key=lambda r: r["params"]["lights"],
            )
            if not rows:
                continue
            xs = [r["params"]["lights"] for r in rows]
            bars = ax.errorbar(
                xs, [r["ms_median"] for r in rows], yerr=_yerr(rows), fmt=marker, capsize=3, label=f"{tex} (measured)"
            )
            if model.get("status") == "ok":
                ax.plot(xs, [_model_ms(model, x, sh, tex) for x in xs], color=bars.lines[0].get_color(), linewidth=1)
        ax.set_title(f"{SHADOW_NAMES[sh]}", fontsize=10)
        ax.set_xticks(sorted({r["params"]["lights"] for r in static}))
        ax.set_xlabel("lights")
        ax.grid(alpha=0.3)
        _from_zero(ax, top)
    axes[0][0].set_ylabel("ms / frame (median)")
    axes[0][0].legend(fontsize=8, loc="upper left")
    fig.suptitle(
        f"TreeScene frame time vs lights (points: measured, {CI_NOTE}; lines: fitted linear model)", fontsize=10
    )
    fig.tight_layout()
    return Plot(fig, "features_ms_vs_lights.png", zero_axes=list(axes[0]))


def _model_ms(model, lights, shadows, texturing) -> float:
    coef = model["coefficients"]
    values = design({"lights": lights, "shadows": shadows, "texturing": texturing, "vertex_data": "static"}, "paper")
    return sum(coef.get(n, {"ms": 0})["ms"] * v for n, v in zip(MODEL_TERMS["paper"], values))


def table2_heatmap(plt, feats) -> Plot | None:
    """FPS (from the median frame) per feature combination x lights, each cell with its interval."""
    if not feats:
        return None
    rows = sorted(
        {(r["params"]["shadows"], r["params"]["texturing"], r["params"]["vertex_data"]) for r in feats},
        key=lambda k: (("none", "volume", "map").index(k[0]), k[2], ("bump", "texture", "none").index(k[1])),
    )
    lights = sorted({r["params"]["lights"] for r in feats})
    cell = {(r["params"]["shadows"], r["params"]["texturing"], r["params"]["vertex_data"], r["params"]["lights"]): r
            for r in feats}  # fmt: skip
    fps = np.full((len(rows), len(lights)), np.nan)
    for i, key in enumerate(rows):
        for j, n in enumerate(lights):
            if (*key, n) in cell:
                fps[i, j] = 1e3 / cell[(*key, n)]["ms_median"]
    fig, ax = plt.subplots(figsize=(1.1 * len(lights) + 5.0, 0.42 * len(rows) + 1.6))
    image = ax.imshow(fps, cmap="viridis", aspect="auto", vmin=0.0)
    for (i, j), v in np.ndenumerate(fps):
        if math.isfinite(v):
            ci = cell[(*rows[i], lights[j])].get("ms_median_ci")
            text = f"{v:.1f}\n[{1e3 / ci[1]:.1f}-{1e3 / ci[0]:.1f}]" if ci else f"{v:.1f}"
            dark = v > 0.6 * np.nanmax(fps)
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color="black" if dark else "white")
        else:
            ax.text(j, i, "not run", ha="center", va="center", fontsize=7, color="gray")
    ax.set_xticks(range(len(lights)), [str(n) for n in lights])
    ax.set_yticks(range(len(rows)), [f"{tex}, {SHADOW_NAMES[sh].split(' (')[0]}, {vd}" for sh, tex, vd in rows])
    ax.set_xlabel("lights")
    ax.set_title("Table 2: FPS = 1000 / median ms [95% interval]", fontsize=10)
    fig.colorbar(image, ax=ax, label="FPS")
    fig.tight_layout()
    return Plot(fig, "table2_fps_heatmap.png")


TABLE3_BARS = [  # (label, our key, the published Table 3 key)
    ("shadow volumes,\nper light", "shadows_volume", "shadows"),
    ("lights,\nper light", "lights", "lights"),
    ("bump map", "bump", "bump"),
    ("texturing", "texturing", "texturing"),
    ("stream vs\nstatic vertices", "vbo", "vbo"),
]


def table3_bars(plt, t3) -> Plot | None:
    """Table 3's relative costs: the published figure, the paper's own data on both cards, ours."""
    if not t3:
        return None
    ours, ci = t3.get("ours") or {}, t3.get("ours_ci") or {}
    series = [
        ("paper, Table 3 as published", [_pct(t3["published"][p][0]) for _l, _k, p in TABLE3_BARS], None),
        ("paper's Appendix A, NVIDIA", [t3["paper_nvidia"].get(k) for _l, k, _p in TABLE3_BARS], None),
        ("paper's Appendix A, ATI", [t3["paper_ati"].get(k) for _l, k, _p in TABLE3_BARS], None),
        ("ours (llvmpipe)", [ours.get(k) for _l, k, _p in TABLE3_BARS], [ci.get(k) for _l, k, _p in TABLE3_BARS]),
    ]
    fig, ax = plt.subplots(figsize=(9, 4.2))
    width = 0.2
    values = []
    for s, (label, vals, intervals) in enumerate(series):
        xs = np.arange(len(TABLE3_BARS)) + (s - 1.5) * width
        v = np.array([np.nan if x is None else 100 * x for x in vals])
        err = None
        if intervals is not None:
            err = np.array(
                [[0, 0] if iv is None or x is None else [100 * (x - iv[0]), 100 * (iv[1] - x)]
                 for x, iv in zip(vals, intervals)]
            ).T  # fmt: skip
            values += [100 * iv[k] for iv in intervals if iv is not None for k in (0, 1)]
            err = np.maximum(err, 0.0)
        ax.bar(xs, np.nan_to_num(v), width, label=label, yerr=err, capsize=3 if err is not None else 0)
        values += [x for x in v if math.isfinite(x)]
    ax.set_xticks(range(len(TABLE3_BARS)), [label for label, _k, _p in TABLE3_BARS], fontsize=8)
    ax.set_ylabel("slowdown, % (frame time with / without - 1)")
    ax.set_title("Relative costs (Table 3): the paper's figures beside ours (" + CI_NOTE + ")", fontsize=10)
    _through_zero(ax, values)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return Plot(fig, "table3_relative_costs.png", signed_axes=[ax])


def _pct(text):
    try:
        return float(str(text).rstrip("%")) / 100.0
    except ValueError:
        return None


def savings_bars(plt, savings) -> Plot | None:
    if not savings:
        return None
    switches = list(dict.fromkeys(s["switch"] for s in savings))
    views = list(dict.fromkeys(s["view"] for s in savings))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.5 * len(switches) + 2), 4.4))
    width = 0.8 / len(views)
    values = []
    for k, view in enumerate(views):
        rows = [next((s for s in savings if s["switch"] == sw and s["view"] == view), None) for sw in switches]
        xs = np.arange(len(switches)) + (k - (len(views) - 1) / 2) * width
        v = np.array([100 * r["saving"] if r else np.nan for r in rows])
        iv = [r.get("interval") if r else None for r in rows]
        err = np.maximum(
            np.array([[0, 0] if i is None else [x - 100 * i[0], 100 * i[1] - x] for x, i in zip(v, iv)]).T, 0.0
        )
        ax.bar(xs, np.nan_to_num(v), width, yerr=err, capsize=3, label=f"{view} view")
        values += [x for x in v if math.isfinite(x)] + [100 * e for i in iv if i for e in i]
    ax.set_xticks(range(len(switches)), [_short(sw) for sw in switches], fontsize=8, rotation=20, ha="right")
    ax.set_ylabel("saving, % of the frame time off")
    ax.set_title("Optimisations: 1 - t[on] / t[off] (bars: interval over blocks and resamples)", fontsize=10)
    _through_zero(ax, values)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return Plot(fig, "savings.png", signed_axes=[ax])


def _short(switch: str) -> str:
    head = switch.split(":")[0].split(" (")[0]
    tail = switch.split(":")[1].split("(on)")[0].strip() if ":" in switch else ""
    return f"{head}:\n{tail}" if tail else head


def passes_plot(plt, feats) -> Plot | None:
    prof = [r for r in feats if r["params"]["lights"] == 5 and r.get("profile")]
    if not prof:
        return None
    cats = ["prepass", "stencil", "shadow_map", "lighting", "resolve", "outside passes (plan, clear, Python)"]
    fig, ax = plt.subplots(figsize=(10, 4))
    bottom = np.zeros(len(prof))
    for c in cats:
        vals = np.array([(r["profile"].get("by_category_ms") or {}).get(c, 0.0) for r in prof])
        if vals.any():
            ax.bar(range(len(prof)), vals, bottom=bottom, label=c)
            bottom += vals
    totals = [r["profile"].get("fenced_frame_samples_ms") or [r["profile"]["fenced_frame_ms"]] for r in prof]
    mid = [r["profile"]["fenced_frame_ms"] for r in prof]
    err = np.maximum([[m - min(t) for m, t in zip(mid, totals)], [max(t) - m for m, t in zip(mid, totals)]], 0.0)
    ax.errorbar(range(len(prof)), mid, yerr=err, fmt="_", color="black", capsize=4, label="fenced frame (min-max)")
    ax.set_xticks(range(len(prof)), [r["label"].replace(" static", "") for r in prof], rotation=30, ha="right")
    ax.tick_params(axis="x", labelsize=8)
    ax.set_ylabel("ms (fenced, per pass)")
    ax.set_title(f"Per-pass time, 5 lights (median of {len(totals[0])} profiled frame(s))", fontsize=10)
    _from_zero(ax, max(max(t) for t in totals))
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return Plot(fig, "passes_5_lights.png", zero_axes=[ax])


# --------------------------------------------------------------------------- accuracy studies


def penumbra_plot(plt, results) -> Plot | None:
    made = penumbra_figure(results, plt)
    if made is None:
        return None
    fig, axes, file = made
    return Plot(fig, file, fraction_axes=axes)


METRIC_LABELS = {
    "wrong_shadow_pct": "wrong shadow-mask pixels (%)",
    "flip": "mean FLIP",
    "color_mean_err": "mean colour error (8-bit levels)",
}


def study_metric(rows) -> str:
    """The error a study is scored by: wrong shadow pixels, else FLIP, else the mean colour error."""
    for metric in ("wrong_shadow_pct", "flip"):
        if any(r.get(metric) is not None for r in rows):
            return metric
    return "color_mean_err"


def pareto_plot(plt, study, data, size) -> Plot | None:
    rows = [r for r in data.get("rows", []) if r.get("ms_median") is not None]
    metric = study_metric(rows)
    rows = [r for r in rows if r.get(metric) is not None]
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    xs, ys = [r["ms_median"] for r in rows], [r[metric] for r in rows]
    ax.errorbar(xs, ys, xerr=_yerr(rows), fmt="o", capsize=3)
    x_top = max((r.get("ms_median_ci") or [0, r["ms_median"]])[1] for r in rows) * 1.15
    ax.set_xlim(0.0, x_top)
    _from_zero(ax, max(ys))
    front = pareto_front([(x, y, r["label"]) for x, y, r in zip(xs, ys, rows)])
    if len(front) > 1:
        fx, fy = zip(*[(x, y) for x, y, _ in front])
        ax.plot(fx, fy, linestyle="--", linewidth=1, color="gray", label="Pareto front")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_xlabel(f"ms / frame (median, {size[0]}x{size[1]}; {CI_NOTE})")
    ax.set_ylabel(METRIC_LABELS[metric])
    ax.set_title(data.get("title", study), fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    _place_labels(fig, ax, xs, ys, [r["label"] for r in rows])  # after the layout: in its final frame
    return Plot(fig, f"pareto_{study}.png", zero_axes=[ax])


LABEL_OFFSETS = [(5, 6), (5, -14), (-5, 6), (-5, -14), (5, 18), (-5, 18), (5, -26), (-5, -26), (5, 30), (-5, 30)]


def _place_labels(fig, ax, xs, ys, labels):
    """Each point's label at the first offset where it stays inside the axes and clear of the labels
    placed before it (the last offset tried when none is)."""
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    legend = ax.get_legend()
    placed: list = [legend.get_window_extent(renderer)] if legend is not None else []
    for x, y, label in sorted(zip(xs, ys, labels)):
        for dx, dy in LABEL_OFFSETS:
            note = ax.annotate(
                label, (x, y), textcoords="offset points", xytext=(dx, dy), ha="left" if dx > 0 else "right", fontsize=8
            )
            box = note.get_window_extent(renderer)
            inside = frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
            if inside and not any(box.overlaps(b) for b in placed):
                break
            if (dx, dy) != LABEL_OFFSETS[-1]:
                note.remove()
        placed.append(box)


def pareto_front(points):
    """Points (x, y, label) not dominated in (lower x, lower y), sorted by x."""
    pts = sorted(points, key=lambda p: (p[0], p[1]))
    front, best = [], math.inf
    for p in pts:
        if p[1] < best:
            front.append(p)
            best = p[1]
    return front
