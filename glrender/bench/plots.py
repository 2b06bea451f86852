"""The PNG plots of a run: frame time vs lights with the fitted model, Pareto fronts, per-pass bars.

matplotlib is optional (the bench extra): without it there are no plots and
the run's notes say so.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .cost_model import MODEL_TERMS, design
from .study_penumbra_report import make_plot as penumbra_plot


def make_plots(results: dict, out_dir: Path) -> dict:
    try:  # optional, imported only to plot (and then with the non-interactive backend)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        results.setdefault("notes", []).append("matplotlib is not installed: no plots (pip install matplotlib)")
        return {}
    plots = {}
    recs = [r for r in results.get("records", []) if r.get("status") == "ok"]
    # frame time vs lights, per texturing and shadows (the paper's linear scaling) + model
    feats = [r for r in recs if r["study"] == "features" and r["params"].get("vertex_data") == "static"]
    if feats:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
        model = (results.get("model") or {}).get("paper") or {}
        for ax, sh in zip(axes, ("none", "volume", "map")):
            for tex, marker in (("bump", "o"), ("texture", "s"), ("none", "^")):
                pts = sorted(
                    (r["params"]["lights"], r["ms_median"])
                    for r in feats
                    if r["params"]["shadows"] == sh and r["params"]["texturing"] == tex
                )
                if not pts:
                    continue
                xs, ys = zip(*pts)
                line = ax.plot(xs, ys, marker=marker, linestyle="none", label=f"{tex} (measured)")[0]
                if model.get("status") == "ok":
                    coef = model["coefficients"]
                    xx = np.array(sorted(set(xs)), dtype=float)
                    pred = [
                        sum(
                            coef.get(n, {"ms": 0})["ms"] * v
                            for n, v in zip(
                                MODEL_TERMS["paper"],
                                design(
                                    {"lights": x, "shadows": sh, "texturing": tex, "vertex_data": "static"}, "paper"
                                ),
                            )
                        )
                        for x in xx
                    ]
                    ax.plot(xx, pred, color=line.get_color(), linewidth=1)
            ax.set_title(f"shadows: {sh}")
            ax.set_xlabel("lights")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("ms / frame (median)")
        axes[0].legend(fontsize=8)
        fig.suptitle("TreeScene frame time vs lights (points: measured, lines: fitted linear model)")
        fig.tight_layout()
        path = out_dir / "features_ms_vs_lights.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        plots["features"] = path.name
    # Pareto plot per accuracy study
    for study, data in (results.get("studies") or {}).items():
        rows = [r for r in data.get("rows", []) if r.get("ms_median") is not None]
        metric = (
            "wrong_shadow_pct"
            if any(r.get("wrong_shadow_pct") is not None for r in rows)
            else ("flip" if any(r.get("flip") is not None for r in rows) else "color_mean_err")
        )
        points = [(r["ms_median"], r[metric], r["label"]) for r in rows if r.get(metric) is not None]
        if not points:
            continue
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        xs, ys, _labels = zip(*points)
        ax.scatter(xs, ys)
        for x, y, lab in points:
            ax.annotate(lab, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
        front = pareto_front(points)
        if len(front) > 1:
            fx, fy = zip(*[(x, y) for x, y, _ in front])
            ax.plot(fx, fy, linestyle="--", linewidth=1, color="gray", label="Pareto front")
            ax.legend(fontsize=8)
        ax.set_xlabel(f"ms / frame (median, {results['size'][0]}x{results['size'][1]})")
        ax.set_ylabel(
            {
                "wrong_shadow_pct": "wrong shadow-mask pixels (%)",
                "flip": "mean FLIP",
                "color_mean_err": "mean colour error (8-bit levels)",
            }[metric]
        )
        ax.set_title(data.get("title", study), fontsize=10)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out_dir / f"pareto_{study}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        plots[study] = path.name
    # per-pass breakdown of the 5-light configurations
    prof = [r for r in feats if r["params"]["lights"] == 5 and r.get("profile")]
    if prof:
        cats = ["prepass", "stencil", "shadow_map", "lighting", "resolve", "outside passes (plan, clear, Python)"]
        fig, ax = plt.subplots(figsize=(10, 4))
        bottom = np.zeros(len(prof))
        for c in cats:
            vals = np.array([(r["profile"].get("by_category_ms") or {}).get(c, 0.0) for r in prof])
            if vals.any():
                ax.bar(range(len(prof)), vals, bottom=bottom, label=c)
                bottom += vals
        ax.set_xticks(range(len(prof)))
        ax.set_xticklabels([r["label"].replace(" static", "") for r in prof], rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("ms (fenced, per pass)")
        ax.set_title("Per-pass time, 5 lights")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out_dir / "passes_5_lights.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        plots["passes"] = path.name
    plots.update(penumbra_plot(results, out_dir, plt))
    return plots


def pareto_front(points):
    """Points (x, y, label) not dominated in (lower x, lower y), sorted by x."""
    pts = sorted(points, key=lambda p: (p[0], p[1]))
    front, best = [], math.inf
    for p in pts:
        if p[1] < best:
            front.append(p)
            best = p[1]
    return front
