"""The first page of report.md: what to take away, with its pictures, and how far the numbers hold.

The headline against the paper and the peers, the three most expensive features
(the fitted cost model), the best accuracy per millisecond of each accuracy
study, and the noise warnings (`spread.noise_warnings`).
"""

from __future__ import annotations

import math

from .configs import STUDY_TITLES
from .paper import PAPER_GPU, PAPER_HEADLINE_FPS, TARGET_FPS
from .plots import METRIC_LABELS, study_metric
from .report_markdown import fmt, image, ms_ci, paragraph, section, table
from .spread import overlap


def render_summary(L, results):
    section(L, "Summary")
    _warnings(L, results, short=True)
    pictures = results.get("pictures") or {}
    image(L, "the headline frame", (pictures.get("images") or {}).get("headline"))
    L += _headline_lines(results)
    L += _peer_lines(results)
    L += _expensive_lines(results)
    L.append("")
    peers = results.get("peers_report")
    if peers:
        image(
            L,
            "glrender, VTK and Panda3D",
            (pictures.get("images") or {}).get("peers"),
            f"The peers' study ({peers.get('image_title')}): glrender | VTK | Panda3D; VTK's image is linear "
            "(no sRGB encoding), hence darker.",
        )
    knobs = best_knobs(results)
    if knobs:
        paragraph(
            L,
            "Best accuracy per millisecond in each study: against the study's cheapest setting, the setting that "
            "removes the most error per extra ms of frame time (a setting that is both cheaper and more accurate "
            "wins outright).",
        )
        sheets = pictures.get("sheets") or {}
        rows = []
        for k in knobs:
            picture = f"[contact sheet]({sheets[k['study']]})" if sheets.get(k["study"]) else "-"
            rows.append((STUDY_TITLES.get(k["study"], k["study"]), k["label"], k["text"], picture))
        L += table(["study", "best knob", "what it buys", "picture"], rows)
        L.append("")


def _headline_lines(results) -> list:
    h = results.get("headline") or {}
    if h.get("fps_avg") is None:
        return ["- Headline (5 lights, shadow volumes, bump): not measured in this run."]
    ci = h.get("ms_median_ci")
    fps_ci = f" [{1e3 / ci[1]:.1f}-{1e3 / ci[0]:.1f}]" if ci else ""
    out = [
        f"- **Headline**: TreeScene, 5 lights, shadow volumes, bump mapping, {h['size'][0]}x{h['size'][1]}, "
        f"culling off: **{1e3 / h['ms_median']:.1f} FPS**{fps_ci} (from the median frame, 95% interval), "
        f"{h['ratio_to_paper']:.2f}x the paper's {PAPER_HEADLINE_FPS} FPS on a {PAPER_GPU['nvidia']} and "
        f"{h['fps_avg'] / TARGET_FPS:.2f}x the {TARGET_FPS} FPS target."
    ]
    wc = h.get("with_culling")
    if wc:
        out.append(f"  With the renderer's culling on: {1e3 / wc['ms_median']:.1f} FPS.")
    return out


def _peer_lines(results) -> list:
    out = []
    pr = results.get("pyrender") or {}
    if pr.get("status") == "ok" and pr.get("ratio_fps"):
        out.append(
            f"- **pyrender** (this run, same TreeScene geometry, one shadow-mapped sun): glrender runs at "
            f"{pr['ratio_fps']:.2f}x pyrender's frame rate."
        )
    peers = results.get("peers_report")
    if peers and peers.get("rows"):
        parts = []
        for peer in peers["peers"]:
            ratios = [r["ratios"][peer] for r in peers["rows"] if peer in r["ratios"]]
            if ratios:
                parts.append(
                    f"{min(r[0] for r in ratios):.2f}-{max(r[0] for r in ratios):.2f}x {peer} over "
                    f"{len(ratios)} configurations"
                )
        shown = next((r for r in peers["rows"] if "volumes vs" in r["config"] and r["ratios"]), None)
        extra = (
            f"; with 5 shadowed point lights ({shown['config']}): "
            + ", ".join(f"{v[0]:.2f}x {p}" for p, v in shown["ratios"].items())
            if shown
            else ""
        )
        out.append(
            f"- **C++ peers** (not run here: `{peers['source']}`, its own 16,050-triangle scene at 640x480): "
            f"glrender's FPS is {'; '.join(parts)}{extra}."
        )
    elif not out:
        out.append("- Peers: not run, and no bench/peers/REPORT.md to quote (not a checkout).")
    return out


def _expensive_lines(results) -> list:
    fit = (results.get("model") or {}).get("paper") or {}
    if fit.get("status") != "ok":
        return []
    terms = [(k, v) for k, v in fit["coefficients"].items() if k != "constant"]
    terms.sort(key=lambda kv: -kv[1]["ms"])
    text = "; ".join(f"{k} {v['ms']:.2f} ms (+-{v['stderr_ms']:.2f})" for k, v in terms[:3])
    return [f"- **Most expensive features** (the fitted cost model, ms per frame, +- its standard error): {text}."]


def best_knobs(results) -> list:
    """Per accuracy study: the setting with the largest error reduction per extra ms over the cheapest."""
    out = []
    for study, data in (results.get("studies") or {}).items():
        rows = [r for r in data.get("rows", []) if r.get("status") == "ok" and r.get("ms_median") is not None]
        metric = study_metric(rows)
        rows = [r for r in rows if r.get(metric) is not None]
        if not rows:
            continue
        base = min(rows, key=lambda r: r["ms_median"])
        best, gain = base, 0.0
        for r in rows:
            less = base[metric] - r[metric]
            if r is base or less <= 0:
                continue
            extra = r["ms_median"] - base["ms_median"]
            g = math.inf if extra <= 0 else less / extra
            if g > gain:
                best, gain = r, g
        out.append({"study": study, "label": best["label"], "text": _knob_text(best, base, metric)})
    return out


def _knob_text(best, base, metric) -> str:
    unit = METRIC_LABELS[metric]
    if best is base:
        return f"the cheapest setting ({ms_ci(base)} ms) is also the most accurate ({unit} {fmt(base[metric], 3)})"
    noise = (
        " (the extra time is within the noise)" if overlap(best.get("ms_median_ci"), base.get("ms_median_ci")) else ""
    )
    return (
        f"{unit} {fmt(base[metric], 3)} -> {fmt(best[metric], 3)} for "
        f"{best['ms_median'] - base['ms_median']:+.2f} ms over {base['label']}{noise}"
    )


def _warnings(L, results, short: bool):
    noise = results.get("noise") or {}
    if noise.get("quick"):
        paragraph(L, f"> **Warning.** {noise['quick']}")
    warnings = noise.get("warnings") or []
    if warnings:
        if short:
            paragraph(
                L,
                f"> **Noise.** {len(warnings)} of the differences below are smaller than their spread (95% "
                "intervals): see [Noise](#noise) for the list. Every timing is given as median [95% interval].",
            )
        else:
            L += [f"- {w}" for w in warnings]
            L.append("")


def render_noise(L, results):
    section(L, "Noise")
    paragraph(
        L,
        "Every timing in this report is the median frame time with the 95% bootstrap interval of the median "
        "(frames resampled with replacement) in brackets; the plots draw the same interval as error bars. "
        "results.json and results.csv also give p10 and p90 of the frames. The 1-minute load average "
        "(os.getloadavg) was recorded before and after every measuring block (the `load` columns: the lowest "
        "and highest); the machine is shared, so a load above the core count means that other work competed "
        "for the CPU. A difference is listed here when its interval includes no difference at all "
        "(a saving or a relative cost whose interval includes 0; two settings of a study whose intervals overlap).",
    )
    loads = [r.get(k) for r in results.get("records", []) for k in ("load_min", "load_max") if r.get(k) is not None]
    if loads:
        paragraph(L, f"Load average over all the run's blocks: {min(loads):.2f} to {max(loads):.2f}.")
    if not (results.get("noise") or {}).get("warnings"):
        paragraph(L, "No stated difference is smaller than its spread.")
        return
    _warnings(L, results, short=False)
