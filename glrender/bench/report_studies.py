"""The sections of report.md about this machine and the harness's own studies: the machine,
per-pass time, machine floors, the optimisations, accuracy vs time, pyrender, what was
skipped, and the method.
"""

from __future__ import annotations

from .configs import HEADLINE, STUDIES, STUDY_TITLES
from .paper import ISSUE_FLOORS
from .report_markdown import feature_label, fmt, image, load_range, measured, ms_ci, ok_records, section, table
from .study_penumbra_report import render_markdown as render_penumbra


def render_machine(L, results):
    m = results.get("machine", {})
    section(L, "Machine")
    rows = [
        ("GL renderer", m.get("gl_renderer")),
        ("GL version", m.get("gl_version")),
        ("GL vendor", m.get("gl_vendor")),
        ("backend", m.get("backend")),
        ("CPU", m.get("cpu_model")),
        ("cores (os.cpu_count / affinity)", f"{m.get('cpu_count')} / {m.get('cpu_affinity')}"),
        ("LP_NUM_THREADS", m.get("LP_NUM_THREADS")),
        (
            "load average (1, 5, 15 min) at start / end",
            (f"{m.get('load_average_at_start')} / {results.get('load_average_at_end')}"),
        ),
        ("resolution", f"{results.get('size', ['?'])[0]}x{results.get('size', ['?', '?'])[1]}"),
        ("platform", m.get("platform")),
        ("python", m.get("python")),
        ("glrender commit", f"{m.get('git_commit')}{' (working tree modified)' if m.get('git_dirty') else ''}"),
    ]
    rows += [(f"package {k}", v or "not installed") for k, v in (m.get("packages") or {}).items()]
    t = results.get("timing", {})
    rows.append(
        (
            "timing",
            (
                f"warm-up {t.get('warmup_s')} s, measuring period {t.get('measure_s')} s "
                f"(at least {t.get('min_frames')} frames) per configuration"
            ),
        )
    )
    L += table(["", ""], rows)
    L.append("")


def render_passes(L, results, recs):
    section(L, "Per-pass time")
    prof = [r for r in ok_records(recs) if r["study"] == "features" and r.get("profile")]
    if not prof:
        L.append("_No profiled configuration (the features study was not run or every configuration was skipped)._")
        L.append("")
        return
    src = prof[0]["profile"].get("source")
    L.append(
        f"Source: {src}. Every pass is followed by glFinish, so on llvmpipe (which rasterises on the CPU "
        "when the queue is flushed) the wall time of a pass is its whole cost: Python + driver front-end "
        "(vertex shading, binning) + rasterisation. Fencing serialises the frame, so the fenced total can "
        "exceed the unfenced median. `GL queries` is the sum of GL_TIME_ELAPSED over the passes "
        "(llvmpipe does not count its deferred rasterisation in it). `outside passes` = fenced frame minus "
        "the passes: planning, clear, Python between passes. Deferred shading's G-buffer pass counts as "
        "`prepass` and its light passes as `lighting`; a frame drawn in one pass has no prepass."
    )
    L.append("")
    cats = ["prepass", "stencil", "shadow_map", "lighting", "resolve", "outside passes (plan, clear, Python)"]
    rows = []
    for r in prof:
        c = r["profile"].get("by_category_ms", {})
        rows.append(
            [feature_label(r["params"])]
            + [fmt(c.get(k)) for k in cats]
            + [
                fmt(r["profile"].get("fenced_frame_ms")),
                fmt(r["ms_median"]),
                fmt(r["profile"].get("gpu_query_total_ms")),
                fmt(r.get("python_ms")),
            ]
        )
    L += table(
        [
            "configuration",
            "prepass",
            "stencil (volumes)",
            "shadow maps",
            "lighting",
            "resolve",
            "outside passes",
            "fenced frame",
            "unfenced median",
            "GL queries",
            "Python",
        ],
        rows,
    )
    L.append("")
    head = [r for r in prof if all(r["params"].get(k) == v for k, v in HEADLINE.items())]
    if head:
        L.append("Headline configuration, pass by pass (median over the profiled frames):")
        L.append("")
        rows = [
            (
                q.get("name"),
                q.get("kind"),
                q.get("draw_calls"),
                q.get("triangles"),
                fmt(q.get("cpu_ms")),
                fmt(q.get("wall_ms")),
                fmt(q.get("gpu_ms"), 3),
            )
            for q in head[0]["profile"]["passes"]
        ]
        L += table(["pass", "kind", "draws", "triangles", "submit ms", "wall ms", "GL query ms"], rows)
        L.append("")
    if results.get("plots", {}).get("passes"):
        L.append(f"![per-pass time]({results['plots']['passes']})")
        L.append("")


def render_floors(L, results):
    section(L, "Machine floors")
    f = measured(L, results.get("floors"), "_Not measured (the floors study was not run)._", "Not measured")
    if f is None:
        return
    issue = ISSUE_FLOORS
    L.append(
        f"Measured here at {f['size'][0]}x{f['size'][1]}, beside the figures quoted for this project's machines "
        "(llvmpipe, 2 threads, 640x480). Screen coverage of the TreeScene (pixels with geometry): "
        f"{fmt(results.get('coverage'), 1, pct=True)}. The lighting passes' 95% interval: the slope fitted to "
        "bootstrap medians of every light count (the other floors are medians of a few repeated runs). "
        f"1-minute load average before and after (lowest-highest): {load_range(f)}."
    )
    L.append("")
    L += table(
        ["floor", "measured", "quoted", "how"],
        [
            (
                "full-screen Blinn-Phong lighting pass",
                f"{ms_ci({'ms_median': f['blinn_phong_ms'], 'ms_median_ci': f.get('blinn_phong_ms_ci')}, 3)} ms",
                f"{issue['blinn_phong_ms']} ms",
                "renderer's lighting pass on a screen-filling plane: slope of frame time over 0..4 lights",
            ),
            (
                "full-screen GGX (Cook-Torrance) pass",
                f"{ms_ci({'ms_median': f['ggx_ms'], 'ms_median_ci': f.get('ggx_ms_ci')}, 3)} ms",
                f"{issue['ggx_ms']} ms",
                "the same, cook-torrance",
            ),
            (
                "depth-only full-screen pass",
                f"{fmt(f['depth_only_ms'], 3)} ms",
                f"{issue['depth_only_ms']} ms",
                "raw moderngl, full-screen triangle, depth test + write, no colour",
            ),
            (
                "geometry",
                f"{f['geometry_tris_per_s'] / 1e6:.2f} M triangles/s",
                f"{issue['geometry_tris_per_s'] / 1e6} M/s",
                (
                    f"the TreeScene's {f['geometry_triangles']:,} triangles drawn depth-only, "
                    f"{fmt(f['geometry_ms_per_treescene'], 2)} ms per copy"
                ),
            ),
            (
                "fixed frame (clear + full-screen prepass + resolve)",
                f"{fmt(f['fixed_frame_ms'], 3)} ms",
                "-",
                "the plane scene with no light",
            ),
        ],
    )
    L.append("")
    L.append(
        "A configuration's floor = fixed frame + triangles submitted / geometry rate + lighting passes x "
        "coverage x full-screen shading pass + shadow-map texels x the depth-only rate. Texture fetches, "
        "stencil fill and blending have no floor of their own, so `frame/floor` also shows what they cost."
    )
    L.append("")


def render_optimisations(L, results, recs):
    section(L, "Culling, scissor, batching and z-pass savings")
    opt = [r for r in recs if r["study"] == "optimisations"]
    if not opt:
        L.append("_The optimisations study was not run._")
        L.append("")
        return
    L.append(
        "The headline configuration (5 lights, shadow volumes, bump; unshadowed lights for batching) with each "
        "optimisation on and off, from the default view and a close-up of one tree (where culling has "
        "something to cull). The two are measured in alternating blocks (on, off, off, on, ...) with both "
        "renderers alive, so that load on a shared machine hits both alike; saving = 1 - the median over "
        "the blocks of t[on] / t[off]."
    )
    L.append("")
    savings = {(x["switch"], x["view"]): x for x in results.get("savings") or []}
    rows = []
    seen = set()
    for r in opt:
        p = r["params"]
        sw, view = p.get("switch"), p.get("camera", "default")
        if (sw, view) in seen:
            continue
        seen.add((sw, view))
        pair = {
            x["params"].get("state"): x
            for x in opt
            if (x["params"].get("switch"), x["params"].get("camera", "default")) == (sw, view)
        }
        on, off, sav = pair.get("on"), pair.get("off"), savings.get((sw, view))
        if sav is None:
            reason = next((x.get("reason") for x in (on, off) if x and x.get("status") != "ok"), "not measured")
            rows.append((sw, view, ms_ci(on), ms_ci(off), "-", "-", f"skipped: {reason}"))
            continue
        iv = sav.get("interval")
        rows.append(
            (
                sw,
                view,
                ms_ci(on),
                ms_ci(off),
                fmt(sav["saving"], 1, pct=True) + (f" [{100 * iv[0]:.1f}, {100 * iv[1]:.1f}]" if iv else ""),
                f"{load_range(on)} / {load_range(off)}",
                (
                    f"draws {on.get('draw_calls')} vs {off.get('draw_calls')}, triangles "
                    f"{on.get('triangles'):,} vs {off.get('triangles'):,}"
                ),
            )
        )
    L += table(["optimisation", "view", "on ms [95%]", "off ms [95%]", "saving [95%]", "load on / off", "notes"], rows)
    L.append("")
    L.append(
        "The saving's interval: the ratio of the two medians over bootstrap resamples of both sides' frames, "
        "widened to include every block's own ratio."
    )
    L.append("")
    image(L, "optimisation savings", results.get("plots", {}).get("savings"))


def render_accuracy(L, results):
    section(L, "Accuracy vs time")
    studies = results.get("studies") or {}
    acc = [s for s in STUDIES if s not in ("floors", "features", "optimisations", "penumbra", "pyrender")]
    L.append(
        "Each accuracy knob: its error against an independent CPU reference and its cost (median ms/frame on "
        f"the TreeScene at {results['size'][0]}x{results['size'][1]}, culling on). Errors are computed at "
        f"{results.get('accuracy_size', ['?'])[0]}x{results.get('accuracy_size', ['?', '?'])[1]}: "
        "shadow masks light by light (one light at a time, no ambient, GL lit where the shadowed image is "
        "above half the unshadowed one) against CPU ray casts from the CPU's own eye-visibility hit; "
        "colours (texturing off) against reference.shade. Pixels within 1 pixel of an object silhouette are "
        "left out of the pixel counts (the GL and CPU sample positions differ there); FLIP covers the whole "
        "image. `beyond edge` counts only wrong pixels more than 1 pixel from a reference shadow edge. The "
        "reference is the exact hard shadow: filtered maps (PCF, Poisson, PCSS) are scored by where their "
        "50% contour lies, so a wider kernel shows up as more wrong pixels near the edges."
    )
    L.append("")
    rt = results.get("reference_timings")
    if rt:
        L.append(
            "Reference cost: eye visibility "
            + ", ".join(f"{k} {v} s" for k, v in rt["eye_visibility_s"].items())
            + "; shadow rays "
            + ", ".join(f"{k} {v} s" for k, v in rt["shadow_rays_s"].items())
            + "."
        )
        L.append("")
    for s in acc:
        L.append(f"### {STUDY_TITLES[s]}")
        L.append("")
        data = studies.get(s)
        if not data:
            L.append("_Not run in this invocation._")
            L.append("")
            continue
        L.append(f"Reference: {data.get('reference')}.")
        L.append("")
        rows = []
        shadow = s in ("shadow_map_size", "shadow_filter", "cascades", "shadow_volumes")
        for r in data["rows"]:
            if r.get("status") != "ok":
                rows.append([r["label"], "skipped", "", "", "", (r.get("reason") or "")[:100]])
                continue
            note = r.get("error_status", "")
            if shadow:
                rows.append(
                    [
                        r["label"],
                        ms_ci(r),
                        load_range(r),
                        fmt(r.get("wrong_shadow_pct"), 3),
                        fmt(r.get("wrong_shadow_pct_beyond_edge"), 3),
                        note,
                    ]
                )
            else:
                rows.append(
                    [
                        r["label"],
                        ms_ci(r),
                        load_range(r),
                        fmt(r.get("color_mean_err"), 3),
                        fmt(r.get("color_p99_err"), 1),
                        fmt(r.get("flip"), 4),
                        note,
                    ]
                )
        if shadow:
            L += table(["setting", "ms/frame [95%]", "load", "wrong shadow pixels %", "beyond edge %", "notes"], rows)
        else:
            rows = [r if len(r) == 7 else r[:5] + ["", r[5]] for r in rows]
            L += table(
                ["setting", "ms/frame [95%]", "load", "mean colour error (8-bit)", "p99 colour error", "FLIP", "notes"],
                rows,
            )
        L.append("")
        pictures = results.get("pictures") or {}
        image(
            L,
            f"{s}: frames, reference and errors",
            (pictures.get("sheets") or {}).get(s),
            (pictures.get("notes") or {}).get(s, ""),
        )
        image(L, f"{s}: error vs time", results.get("plots", {}).get(s))
    render_penumbra(L, results)


def render_pyrender(L, results):
    section(L, "Side by side with pyrender")
    pr = measured(L, results.get("pyrender"), "_Not run in this invocation._", "Skipped")
    if pr is None:
        return
    peer = pr["peer"]
    L.append(
        f"The TreeScene's geometry ({pr['triangles']:,} triangles, exported in world space), the same camera "
        f"and resolution ({pr['size'][0]}x{pr['size'][1]}), one shadow-mapped directional light, no textures. "
        f"pyrender {peer.get('pyrender_version')} ({peer.get('gl_renderer')}) renders with its metallic-roughness "
        "shader, a 2048 directional shadow map, 4x MSAA, and reads colour and depth back every frame; "
        "glrender uses Cook-Torrance (GGX) with a 2048 shadow map, PCF 3x3."
    )
    L.append("")
    rows = [
        (
            f"pyrender {peer.get('pyrender_version')}",
            fmt(peer.get("fps_avg")),
            fmt(peer.get("fps_min"), 1),
            fmt(peer.get("fps_max"), 1),
            ms_ci({"ms_median": peer.get("ms_median"), "ms_median_ci": peer.get("ms_median_ci")}),
            "1.00",
        )
    ]
    for label, r in pr.get("glrender", {}).items():
        if r.get("status") == "ok":
            rows.append(
                (
                    label,
                    fmt(r["fps_avg"]),
                    fmt(r["fps_min"], 1),
                    fmt(r["fps_max"], 1),
                    ms_ci(r),
                    fmt(r["fps_median"] / peer["fps_median"], 2),
                )
            )
        else:
            rows.append((label, "skipped", "", "", "", r.get("reason")))
    L += table(["renderer", "FPS avg", "min", "max", "ms median [95%]", "FPS / pyrender's"], rows)
    L.append("")
    image(L, "glrender beside pyrender", ((results.get("pictures") or {}).get("images") or {}).get("pyrender"))
    if pr.get("ratio_fps"):
        L.append(
            f"glrender (with readback) / pyrender: **{pr['ratio_fps']:.2f}x** the frame rate "
            f"(quoted pyrender figure for this machine: about {ISSUE_FLOORS['pyrender_ms']:.0f} ms)."
        )
        L.append("")


def render_skipped(L, results):
    section(L, "Skipped and missing")
    skipped = results.get("skipped") or []
    notes = list(results.get("notes") or [])
    caveats = [(r["name"], c) for r in results.get("records", []) for c in r.get("caveats", ())]
    not_run = [s for s in STUDIES if s not in results.get("studies_run", [])]
    if not skipped and not notes and not caveats and not not_run:
        L.append("Nothing was skipped.")
        L.append("")
        return
    if not_run:
        L.append("Studies not run in this invocation: " + ", ".join(not_run) + ".")
        L.append("")
    if skipped:
        reasons = {}
        for s in skipped:
            reasons.setdefault((s["study"], s.get("reason")), []).append(s["name"])
        L += table(
            ["study", "reason", "configurations"],
            [
                (k[0], k[1], ", ".join(v) if len(v) <= 6 else f"{len(v)} configurations ({', '.join(v[:3])}, ...)")
                for k, v in reasons.items()
            ],
        )
        L.append("")
    for name, c in caveats:
        L.append(f"- {name}: {c}")
    for n in notes:
        L.append(f"- {n}")
    L.append("")


def render_method(L, results):
    section(L, "Method")
    L += [
        (
            "- One GL context for the whole run; a fresh `Renderer` per configuration (setup and first frame, "
            "which compiles the shaders, are timed separately and not counted)."
        ),
        (
            "- Warm-up, then frames are rendered back to back for the fixed measuring period with "
            "`render(read=())` (no readback; the renderer finishes the GL queue so that each frame's time is "
            "its whole cost on llvmpipe)."
        ),
        (
            "- FPS avg = frames / measured time; min / max FPS = 1000 / slowest and fastest frame (ms). The cost "
            "model and every ratio use the median frame time."
        ),
        (
            "- Per-pass times come from a separate profiled run (the renderer's timing mode: glFinish after every "
            "pass). Python time from the measured frames themselves: the renderer runs the GL calls that do the "
            "work (draws, glFinish, buffer uploads, reads) through a `GLWorkMeter` (glrender.instrument), and "
            "Python = frame - their time. "
            "The main thread's CPU time (time.thread_time: Python + llvmpipe's front-end, vertex shading and "
            "binning, which run in the calling thread) is in results.csv."
        ),
        (
            "- Configurations are built from `scenes/treescene.json` in memory: lights 1-5 are the TreeScene's, "
            "6-8 extra point lights above the trees with the same radius and falloff; the sun (cascades, pyrender) "
            "replaces them. Cook-Torrance / Oren-Nayar roughness is derived from each material's Blinn-Phong "
            "exponent (sqrt(2 / (s + 2)))."
        ),
        (
            "- Eye visibility for the references is computed on the CPU (`bench.references.raster_hit`: z-buffered "
            "point-in-triangle tests at pixel centres, then the exact ray-plane hit), equivalent to "
            "`reference.raycast_instances` and much faster; shadow visibility with "
            "`bench.references.shadow_mask_fast`, the same rays, offsets and occluders as `reference.shadow_mask` "
            "with light-space binning instead of trimesh's ray-box candidates (tests/test_benchmark.py checks both "
            "agree pixel for pixel)."
        ),
    ]
    L.append("")
