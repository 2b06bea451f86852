"""What a run writes: results.json, results.csv (one row per configuration) and report.md, with the plots."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from . import report
from .plots import make_plots
from .records import jsonable

CSV_COLUMNS = [
    "study",
    "name",
    "status",
    "reason",
    "width",
    "height",
    "texturing",
    "lights",
    "light_kind",
    "shadows",
    "vertex_data",
    "culling",
    "light_batch",
    "camera",
    "shadow_map_size",
    "shadow_filter",
    "cascades",
    "shading",
    "model",
    "tessellation",
    "switch",
    "state",
    "frames",
    "fps_avg",
    "fps_min",
    "fps_max",
    "fps_median",
    "ms_median",
    "ms_mean",
    "ms_p90",
    "ms_iqr",
    "ms_p10",
    "ms_median_ci_lo",
    "ms_median_ci_hi",
    "load_min",
    "load_max",
    "first_frame_ms",
    "setup_ms",
    "triangles",
    "draw_calls",
    "passes_run",
    "python_ms",
    "python_share",
    "main_thread_cpu_ms",
    "floor_ms",
    "frame_over_floor",
    "paper_nvidia_fps",
    "ratio_to_nvidia",
    "paper_ati_fps",
    "ratio_to_ati",
    "pass_prepass_ms",
    "pass_stencil_ms",
    "pass_shadow_map_ms",
    "pass_lighting_ms",
    "pass_resolve_ms",
    "pass_outside_ms",
    "gpu_query_ms",
    "wrong_shadow_pct",
    "wrong_shadow_pct_beyond_edge",
    "color_mean_err",
    "color_p99_err",
    "flip",
]


def csv_row(rec: dict) -> dict:
    p = rec.get("params", {})
    sm = p.get("shadow_map") or {}
    prof = rec.get("profile") or {}
    cat = prof.get("by_category_ms") or {}
    err = rec.get("errors") or {}
    row = {
        "study": rec["study"],
        "name": rec["name"],
        "status": rec.get("status"),
        "reason": rec.get("reason"),
        "width": rec["size"][0],
        "height": rec["size"][1],
        "texturing": p.get("texturing"),
        "lights": p.get("lights") if p.get("light_kind") != "sun" else 1,
        "light_kind": p.get("light_kind", "point"),
        "shadows": p.get("shadows"),
        "vertex_data": p.get("vertex_data"),
        "culling": p.get("culling"),
        "light_batch": p.get("light_batch"),
        "camera": p.get("camera", "default"),
        "shadow_map_size": sm.get("size"),
        "shadow_filter": sm.get("filter"),
        "cascades": sm.get("cascades"),
        "shading": p.get("shading"),
        "model": p.get("model"),
        "tessellation": p.get("tessellation"),
        "switch": p.get("switch"),
        "state": p.get("state"),
        "pass_prepass_ms": cat.get("prepass"),
        "pass_stencil_ms": cat.get("stencil"),
        "pass_shadow_map_ms": cat.get("shadow_map"),
        "pass_lighting_ms": cat.get("lighting"),
        "pass_resolve_ms": cat.get("resolve"),
        "pass_outside_ms": cat.get("outside passes (plan, clear, Python)"),
        "gpu_query_ms": prof.get("gpu_query_total_ms"),
        "wrong_shadow_pct": err.get("wrong_shadow_pct"),
        "wrong_shadow_pct_beyond_edge": err.get("wrong_shadow_pct_beyond_edge"),
        "color_mean_err": err.get("color_mean_err"),
        "color_p99_err": err.get("color_p99_err"),
        "flip": err.get("flip"),
        "ms_median_ci_lo": (rec.get("ms_median_ci") or [None, None])[0],
        "ms_median_ci_hi": (rec.get("ms_median_ci") or [None, None])[1],
    }
    for k in CSV_COLUMNS:
        if k not in row:
            row[k] = rec.get(k)
    out = {}
    for k in CSV_COLUMNS:
        v = row.get(k)
        if isinstance(v, float):
            v = f"{v:.6g}"
        out[k] = "" if v is None else v
    return out


def write_outputs(results: dict, out_dir: Path) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pictures = results.pop("_pictures", None)
    results["pictures"] = pictures.write(out_dir) if pictures is not None else {}
    plots = make_plots(results, out_dir)
    results["plots"] = plots
    (out_dir / "results.json").write_text(json.dumps(jsonable(results), indent=1) + "\n", encoding="utf-8")
    with open(out_dir / "results.csv", "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for rec in results.get("records", []):
            writer.writerow(csv_row(rec))
    (out_dir / "report.md").write_text(report.render(results), encoding="utf-8")
    return {
        "json": out_dir / "results.json",
        "csv": out_dir / "results.csv",
        "report": out_dir / "report.md",
        "plots": plots,
        "pictures": results["pictures"],
    }
