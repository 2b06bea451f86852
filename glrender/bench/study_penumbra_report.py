"""report.md's section and plot of the `penumbra` study (glrender/bench/study_penumbra.py,
which measures it); no GL here."""

from __future__ import annotations

import numpy as np

TITLE = "Soft shadows: penumbra width against a physical area light"


def _fmt(value, digits=2) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def render_markdown(L: list, results: dict) -> None:
    """The study's section of report.md (after the accuracy studies)."""
    data = (results.get("studies") or {}).get("penumbra")
    L.append(f"### {TITLE}")
    L.append("")
    if not data:
        L.append("_Not run in this invocation._")
        L.append("")
        return
    L.append(
        f"A card's straight edge 2 m above a floor, the light 4 m up, at {data['size'][0]}x{data['size'][1]}. "
        f"Reference: {data['reference']}. Error: the GPU's 10-90% width less the reference's, in %; the fixed "
        "filters do not know the light's size. Cost: median ms of the shadowed frame and its excess over the "
        "unshadowed one (interleaved rounds, shared machine)."
    )
    L.append("")
    L.append(
        "| light | filter | map | radius (m at 4 m) | width (mm) | reference (mm) | error % | ms/frame "
        "| ms over unshadowed |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|")
    for r in data["rows"]:
        if r.get("status") != "ok":
            L.append(f"| {r['label']} | skipped | | | | | | | {r.get('reason', '')} |")
            continue
        L.append(
            f"| {r['light']} | {r['filter']} | {r['map_size']} | {r['radius']} | {_fmt(1e3 * r['width_m'], 1)} | "
            f"{_fmt(1e3 * r['reference_width_m'], 1)} | {r['width_error_pct']:+.1f} | {_fmt(r['ms_median'])} | "
            f"{_fmt(r['ms_over_unshadowed'])} |"
        )
    L.append("")
    plot = (results.get("plots") or {}).get("penumbra")
    if plot:
        L.append(f"![penumbra profiles]({plot})")
        L.append("")


def make_figure(results: dict, plt):
    """Penumbra profiles (visibility across the edge) of each filter, one panel per light type,
    at the middle radius and the largest map, over the physical light's; (figure, axes, file name)
    or None when the study did not run."""
    data = (results.get("studies") or {}).get("penumbra")
    rows = [r for r in (data or {}).get("rows", []) if r.get("status") == "ok"]
    if not rows:
        return None
    kinds = sorted({r["light"] for r in rows})
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.5 * len(kinds), 3.6), squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        mine = [r for r in rows if r["light"] == kind]
        radius = sorted({r["radius"] for r in mine})[len({r["radius"] for r in mine}) // 2]
        size = max(r["map_size"] for r in mine)
        shown = [r for r in mine if r["radius"] == radius and r["map_size"] == size]
        if shown and shown[0].get("reference_x"):
            ax.plot(1e3 * np.asarray(shown[0]["reference_x"]), shown[0]["reference_v"], "k--", label="physical light")
        for r in shown:
            label = f"{r['filter']} ({r['width_error_pct']:+.0f}%)"
            ax.plot(1e3 * np.asarray(r["profile_x"]), r["profile_v"], label=label)
        ax.set_title(f"{kind}, radius {radius} m, map {size}", fontsize=9)
        ax.set_xlabel("floor x (mm), edge at 0")
        ax.set_ylim(0.0, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0][0].set_ylabel("visible fraction")
    fig.tight_layout()
    return fig, list(axes[0]), "penumbra_profiles.png"
