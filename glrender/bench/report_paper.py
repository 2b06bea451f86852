"""The sections of report.md that set the run beside the paper: the headline and targets,
the feature matrix (Table 2), Appendix A, the linear cost model and the relative costs (Table 3).
"""

from __future__ import annotations

from .configs import Config
from .paper import APPENDIX_A, PAPER_GPU, PAPER_HEADLINE_FPS, TARGET_FPS
from .report_markdown import (
    NOT_RUN,
    feature_label,
    fmt,
    image,
    load_range,
    ms_ci,
    ok_records,
    paragraph,
    section,
    table,
)


def render_headline(L, results):
    section(L, "Headline and targets")
    h = results.get("headline")
    if not h:
        paragraph(L, NOT_RUN)
        return
    if h.get("fps_avg") is None:
        L.append("TreeScene, 5 lights, shadow volumes, bump mapping: **not measured** (see Skipped and missing).")
    else:
        L.append(
            f"TreeScene, 5 lights, shadow volumes, bump mapping, static vertex data, culling off, "
            f"{h['size'][0]}x{h['size'][1]}: **{h['fps_avg']:.2f} FPS** average (min {h['fps_min']:.1f}, "
            f"max {h['fps_max']:.1f}; {ms_ci(h)} ms/frame median [95% interval])."
        )
        L.append("")
        L += table(
            ["reference", "FPS", "ours / reference"],
            [
                (f"paper, {PAPER_GPU['nvidia']} (Appendix A)", PAPER_HEADLINE_FPS, fmt(h["ratio_to_paper"], 3)),
                ("our target: 640x480 on 2 CPU cores, llvmpipe", TARGET_FPS, fmt(h["fps_avg"] / TARGET_FPS, 3)),
            ],
        )
        wc = h.get("with_culling")
        if wc:
            L.append("")
            L.append(
                f"The same with the renderer's culling on (frustum, light and shadow-caster culling, light "
                f"scissor; the optimisations study): {wc['fps_avg']:.2f} FPS (min {wc['fps_min']:.1f}, max "
                f"{wc['fps_max']:.1f}; {wc['ms_median']:.2f} ms median), {wc['ratio_to_paper']:.3f} of the "
                f"paper's figure."
            )
        L.append("")
        where = (
            "at the target resolution"
            if tuple(h["size"]) == (640, 480)
            else "at a different resolution than the target: not comparable"
        )
        L.append(f"Target {'**met**' if h.get('meets_target') else '**not met**'} ({where}).")
        passes = (results.get("floors") or {}).get("blinn_phong_ms")
        if passes:
            L.append("")
            L.append(
                f"In units that travel between machines (issue 11's target): the headline frame costs "
                f"{h['ms_median'] / passes:.1f} full-screen Blinn-Phong passes ({passes:.2f} ms each, the floors "
                f"study of the same run); the target is 12 or fewer."
            )
    L.append("")


def render_features(L, results, recs):
    section(L, "The paper's feature matrix (Table 2)")
    feats = [r for r in recs if r["study"] == "features"]
    if not feats:
        paragraph(L, NOT_RUN)
        return
    L.append(
        "Texturing bump / texture / none x lights x shadows off / volumes / maps (1024, PCF 3x3) x vertex data "
        "static (the paper's VBO) / stream (re-sent every frame, the paper's vertex arrays). Culling off and "
        "one lighting pass per light, as in the paper. FPS in Appendix A's format (average over the measuring "
        "period, min and max from the slowest and fastest frame); `floor` is the sum of this machine's floors "
        "for the configuration's passes (Machine floors); `Python` the time per frame spent outside the GL "
        "calls that do the work (draws, glFinish, uploads: planning, uniforms, state changes, Python) and "
        "its share of the frame; `paper` the NVIDIA figure where the "
        "paper measured the configuration, and our FPS over it."
    )
    L.append("")
    rows = []
    for r in feats:
        p = r["params"]
        if r.get("status") != "ok":
            rows.append((feature_label(p), "skipped", "", "", "", "", "", "", "", "", r.get("reason", "")[:90]))
            continue
        share = r.get("python_share")
        rows.append(
            (
                feature_label(p),
                fmt(r["fps_avg"]),
                fmt(r["fps_min"], 1),
                fmt(r["fps_max"], 1),
                ms_ci(r),
                load_range(r),
                fmt(r.get("floor_ms")),
                fmt(r.get("frame_over_floor"), 1, suffix="x"),
                f"{fmt(r.get('python_ms'))} ({fmt(share, 0, pct=True)})" if r.get("python_ms") is not None else "-",
                fmt(r.get("paper_nvidia_fps")),
                fmt(r.get("ratio_to_nvidia"), 3) + (" (" + "; ".join(r["caveats"]) + ")" if r.get("caveats") else ""),
            )
        )
    L += table(
        [
            "configuration",
            "FPS avg",
            "min",
            "max",
            "ms median [95%]",
            "load",
            "floor ms",
            "frame/floor",
            "Python ms (share)",
            "paper FPS",
            "ours/paper",
        ],
        rows,
    )
    L.append("")
    plots = results.get("plots", {})
    image(L, "frame time vs lights", plots.get("features"))
    image(L, "Table 2 as a heatmap of FPS", plots.get("table2"))


def render_appendix(L, results, recs):
    section(L, "Appendix A side by side")
    feats = {Config("", "", r["params"]).key(): r for r in ok_records(recs) if r["study"] == "features"}
    if not feats and not results.get("headline"):
        paragraph(L, NOT_RUN)
        return
    L.append(
        "Every configuration the paper measured (TreeScene, Appendix A), its figures on both cards and ours. "
        'Shadows = volumes. The paper\'s last VBO = No table repeats "Shadows = Yes"; its figures can only be '
        "Shadows = No (they are faster than the Shadows = Yes table), so it is listed as such."
    )
    L.append("")
    rows = []
    for key in APPENDIX_A["nvidia"]:
        vd, n, sh, tex = key
        nv, ati = APPENDIX_A["nvidia"][key], APPENDIX_A["ati"][key]
        r = feats.get(key)
        ours = f"{r['fps_avg']:.2f} / {r['fps_min']:.1f} / {r['fps_max']:.1f}" if r else "not measured"
        rows.append(
            (
                (
                    f"{'VBO' if vd == 'static' else 'no VBO'}, {n} light{'s' if n > 1 else ''}, "
                    f"{'shadows' if sh == 'volume' else 'no shadows'}, {tex}"
                ),
                f"{nv[0]} / {nv[1]} / {nv[2]}",
                f"{ati[0]} / {ati[1]} / {ati[2]}",
                ours,
                fmt(r["fps_avg"] / nv[0], 3) if r else "-",
                fmt(r["fps_avg"] / ati[0], 3) if r else "-",
            )
        )
    L += table(
        [
            "configuration",
            f"{PAPER_GPU['nvidia']} avg/min/max",
            f"{PAPER_GPU['ati']} avg/min/max",
            "ours avg/min/max",
            "ours / NVIDIA",
            "ours / ATI",
        ],
        rows,
    )
    L.append("")


def render_model(L, results):
    section(L, "Linear cost model")
    m = results.get("model")
    if not m:
        paragraph(L, NOT_RUN)
        return
    L.append(
        'Median ms/frame fitted by least squares on the Table 2 variables (paper 6.3.1: "nearly all '
        "features scale linearly\"). The paper's form has fixed texturing and bump costs; the extended form "
        "adds a per-light texturing and bump term (each lighting pass samples the textures again)."
    )
    L.append("")
    for kind in ("paper", "extended"):
        fit = m.get(kind) or {}
        L.append(
            f"**{kind} form**: "
            + (
                f"R^2 = {fit['r2']:.4f} over {fit['n']} configurations, RMS residual "
                f"{fit['rms_residual_ms']:.2f} ms, worst {fit['max_abs_residual_pct']:.1f}%"
                if fit.get("status") == "ok"
                else f"not fitted: {fit.get('reason')}"
            )
        )
        L.append("")
        if fit.get("status") == "ok":
            L += table(
                ["term", "ms", "std. error"],
                [(k, fmt(v["ms"], 3), fmt(v["stderr_ms"], 3)) for k, v in fit["coefficients"].items()],
            )
            if fit.get("dropped_terms"):
                L.append("")
                L.append(
                    "Not identifiable from the configurations run (no variation): " + ", ".join(fit["dropped_terms"])
                )
            L.append("")


def render_table3(L, results):
    section(L, "Relative costs (Table 3)")
    t = results.get("table3")
    if not t:
        paragraph(L, NOT_RUN)
        return
    ours, nv, ati, pub = t["ours"], t["paper_nvidia"], t["paper_ati"], t["published"]
    ci = t.get("ours_ci") or {}

    def mine(key):
        iv = ci.get(key)
        text = fmt(ours.get(key), 1, pct=True)
        return f"{text} [{100 * iv[0]:.1f}, {100 * iv[1]:.1f}]" if iv and ours.get(key) is not None else text

    L.append(
        "Percent slowdown (frame time with / without - 1). The paper's Table 3 as published; the same "
        "definitions applied to the paper's own Appendix A figures (so that the comparison is like for like: "
        "the published figures are not all reproduced by the paper's own tables); and ours."
    )
    L.append("")
    rows = [
        (
            "Shadows (volumes), per light",
            " ".join(pub["shadows"]),
            fmt(nv.get("shadows_volume"), 1, pct=True),
            fmt(ati.get("shadows_volume"), 1, pct=True),
            mine("shadows_volume"),
            "(t[shadows] / t[none] - 1) / 5; bump, 5 lights",
        ),
        (
            "Shadows (maps), per light",
            "-",
            "-",
            "-",
            mine("shadows_map"),
            "the same with shadow maps",
        ),
        (
            "Shadows (volumes), 1 light",
            "-",
            fmt(nv.get("shadows_volume_1light"), 1, pct=True),
            fmt(ati.get("shadows_volume_1light"), 1, pct=True),
            mine("shadows_volume_1light"),
            "t[shadows] / t[none] - 1; bump, 1 light",
        ),
        (
            "Lights, per light",
            " ".join(pub["lights"]),
            fmt(nv.get("lights"), 1, pct=True),
            fmt(ati.get("lights"), 1, pct=True),
            mine("lights"),
            "(t[5 lights] / t[1 light] - 1) / 4; bump, no shadows",
        ),
        (
            "Lights, per shadowed light",
            "-",
            fmt(nv.get("lights_shadowed"), 1, pct=True),
            fmt(ati.get("lights_shadowed"), 1, pct=True),
            mine("lights_shadowed"),
            "the same with shadow volumes",
        ),
        (
            "Bump map",
            pub["bump"][0],
            fmt(nv.get("bump"), 1, pct=True),
            fmt(ati.get("bump"), 1, pct=True),
            mine("bump"),
            "t[bump] / t[texture] - 1; 5 lights, no shadows",
        ),
        (
            "Texturing",
            pub["texturing"][0],
            fmt(nv.get("texturing"), 1, pct=True),
            fmt(ati.get("texturing"), 1, pct=True),
            mine("texturing"),
            "t[texture] / t[none] - 1; 5 lights, no shadows",
        ),
        (
            "VBO (stream vs static), 5 lights",
            " ".join(pub["vbo"]),
            fmt(nv.get("vbo"), 1, pct=True),
            fmt(ati.get("vbo"), 1, pct=True),
            mine("vbo"),
            "t[stream] / t[static] - 1; bump, shadows",
        ),
        (
            "VBO, 1 light",
            "-",
            fmt(nv.get("vbo_1light"), 1, pct=True),
            fmt(ati.get("vbo_1light"), 1, pct=True),
            mine("vbo_1light"),
            "the same, 1 light",
        ),
        (
            "VBO, 5 lights, no shadows",
            "-",
            fmt(nv.get("vbo_unshadowed"), 1, pct=True),
            fmt(ati.get("vbo_unshadowed"), 1, pct=True),
            mine("vbo_unshadowed"),
            "",
        ),
    ]
    L += table(
        [
            "feature",
            "paper Table 3",
            f"paper data, {PAPER_GPU['nvidia']}",
            f"paper data, {PAPER_GPU['ati']}",
            "ours (llvmpipe) [95%]",
            "definition",
        ],
        rows,
    )
    L.append("")
    image(L, "Table 3 beside the paper", results.get("plots", {}).get("table3"))
