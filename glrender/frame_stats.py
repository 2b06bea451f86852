"""Frame statistics: what the plan decided, what the passes did, and `render --stats`."""

from __future__ import annotations

from .scene import Scene


def plan_stats(scene: Scene, plan) -> dict:
    """The statistics a frame starts with: what the plan decided (culling, lights).

    Pass modules add to them while the frame runs: `draw_calls` and
    `triangles` (FrameState.draw counts its own), and their own entries under
    `stats["lights"][light name]` (merge with `setdefault(name, {}).update(...)`).
    """
    full = scene.settings.width * scene.settings.height
    lights = {}
    for name, lp in plan.lights.items():
        entry: dict = {"type": lp.type, "shadows": lp.shadows}
        if lp.declared_shadows != lp.shadows:
            entry["declared_shadows"] = lp.declared_shadows
        if lp.skipped:
            entry["skipped"] = lp.skipped
        else:
            rect = lp.scissor
            entry["lit_objects"] = len(lp.lit)
            if lp.casters is not None:
                entry["casters"] = len(lp.casters)
            entry["scissor"] = list(rect) if rect is not None else None
            entry["scissor_px"] = rect[2] * rect[3] if rect is not None else full
            entry["scissor_fraction"] = round(entry["scissor_px"] / max(full, 1), 4)
            entry["pass"] = lp.pass_name or None
        lights[name] = entry
    return {
        "draw_calls": 0,
        "triangles": 0,
        "passes": [],
        "passes_run": 0,
        "pass_stats": [],
        "culling": plan.culling,
        "light_batch": plan.light_batch,
        "culled": {reason: len(names) for reason, names in plan.culled.items()},
        "lights_skipped": list(plan.skipped_lights),
        "lights": lights,
    }


def merge_light_stats(stats: dict, planned: dict):
    """Put the plan's per-light entries back beside what the pass modules wrote."""
    lights = stats.setdefault("lights", {})
    for name, entry in planned.items():
        merged = lights.setdefault(name, {})
        for key, value in entry.items():
            merged.setdefault(key, value)


def format_stats(stats: dict) -> str:
    """`render --stats`: the frame statistics as a readable table."""
    lines = [
        f"passes run {stats.get('passes_run', len(stats.get('passes', ())))}, "
        f"draw calls {stats.get('draw_calls', 0)}, triangles {stats.get('triangles', 0):,}, "
        f"cpu {stats.get('cpu_ms', 0.0):.2f} ms (plan {stats.get('plan_ms', 0.0):.2f} ms)"
        + (f", wall {stats['wall_ms']:.2f} ms, gpu queries {stats['gpu_ms']:.2f} ms" if "wall_ms" in stats else "")
    ]
    culled = ", ".join(f"{k} {v}" for k, v in stats.get("culled", {}).items())
    lines.append(
        f"culling {'on' if stats.get('culling', True) else 'off'}: {culled or 'nothing'}; "
        f"light batch {stats.get('light_batch', 1)}"
    )
    if stats.get("lights_skipped"):
        lines.append("lights skipped: " + ", ".join(stats["lights_skipped"]))
    for name, entry in stats.get("lights", {}).items():
        rest = {k: v for k, v in entry.items() if k not in ("type", "shadows")}
        lines.append(
            f"  light {name}: {entry.get('type')}, shadows {entry.get('shadows')}; "
            + ", ".join(f"{k}={v}" for k, v in rest.items())
        )
    timed = any("wall_ms" in p for p in stats.get("pass_stats", ()))
    header = f"  {'pass':<44} {'draws':>6} {'triangles':>10} {'cpu ms':>8}"
    if timed:
        header += f" {'wall ms':>8} {'gpu ms':>8}"
    lines.append(header)
    for p in stats.get("pass_stats", ()):
        row = f"  {p['name'][:44]:<44} {p['draw_calls']:>6} {p['triangles']:>10,} {p['cpu_ms']:>8.2f}"
        if timed:
            row += f" {p.get('wall_ms', 0.0):>8.2f} {p.get('gpu_ms', 0.0):>8.2f}"
        lines.append(row)
    if timed and stats.get("timing_note"):
        lines.append("  " + stats["timing_note"])
    return "\n".join(lines)


TIMING_NOTE = (
    "timing: each pass is followed by glFinish; wall ms = submit + finish (on a software "
    "rasterizer such as llvmpipe this is the pass's real cost); gpu ms = GL_TIME_ELAPSED, "
    "which llvmpipe does not fill with its deferred rasterization"
)
