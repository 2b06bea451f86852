"""Timing configurations: the harness's run state (`Bench`), frame-time summaries, per-pass profiles.

Every renderer of a run shares the run's GL context, one `AssetCache` (meshes
parsed and textures generated once: setup only) and one `GLWorkMeter`: the
renderer routes the GL calls that do a frame's work (draws, uploads, glFinish,
reads) through it, so a frame's "Python side" is its time minus the meter's.
Per-pass times come from the renderer's own timing mode (`render(timing=True)`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
import traceback
from typing import Optional

import numpy as np

from ..assets import AssetCache
from ..context import GLContext, create_context
from ..instrument import GLWorkMeter
from ..renderer import Renderer
from ..shader_library import ShaderLibrary
from .configs import BenchOptions, Config, build_scene, find_treescene, render_options
from .pictures import Pictures
from .records import jsonable, short_error
from .spread import load_fields, spread_fields


def summarize(samples_ms) -> dict:
    a = np.asarray(samples_ms, dtype=np.float64)
    if len(a) == 0:
        return {}
    total = float(a.sum())
    return {
        "frames": len(a),
        "measured_s": round(total / 1e3, 4),
        "fps_avg": len(a) / (total / 1e3),
        "fps_min": 1e3 / float(a.max()),
        "fps_max": 1e3 / float(a.min()),
        "fps_median": 1e3 / float(np.median(a)),
        "ms_median": float(np.median(a)),
        "ms_mean": float(a.mean()),
        "ms_min": float(a.min()),
        "ms_max": float(a.max()),
        "ms_p90": float(np.percentile(a, 90)),
        "ms_iqr": float(np.percentile(a, 75) - np.percentile(a, 25)),
        **spread_fields(a),
    }


def load_average():
    """The 1-minute load average (None where the platform has none)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (OSError, AttributeError):
        return None


PASS_CATEGORY = {  # pass kind -> the per-pass table's column
    "prepass": "prepass",
    "gbuffer": "prepass",  # deferred shading's prepass writes the G-buffer too
    "stencil_volumes": "stencil",
    "shadow_map": "shadow_map",
    "lighting": "lighting",
    "deferred_lighting": "lighting",
    "light_mask": "stencil",  # the masked path: a stencil light's test, resolved into its bit
    "masked_lighting": "lighting",
    "resolve": "resolve",
}
PROFILE_SOURCE = "renderer timing mode (glFinish after each pass: wall = submit + drain; gpu = GL_TIME_ELAPSED)"


def categorize(passes: list, fenced_total: float | None) -> dict:
    """Wall ms per column of the per-pass table (PASS_CATEGORY), and what lay outside the passes."""
    by_cat: dict[str, float] = {}
    for p in passes:
        cat = PASS_CATEGORY.get(p["kind"], p["kind"] or "other")
        by_cat[cat] = by_cat.get(cat, 0.0) + (p["wall_ms"] or 0.0)
    if fenced_total is not None:
        by_cat["outside passes (plan, clear, Python)"] = max(
            0.0, fenced_total - sum(p["wall_ms"] or 0.0 for p in passes)
        )
    return by_cat


def profile_passes(renderer, frames: int) -> dict:
    """Per-pass cost from the renderer's own timing mode (GL finish after every pass,
    wall and timer-query times), median over `frames` frames."""
    ctx = renderer.ctx
    runs = []
    for _ in range(frames):
        ctx.finish()
        t0 = time.perf_counter()
        frame = renderer.render(read=(), timing=True)
        total = (time.perf_counter() - t0) * 1e3
        passes = [
            {
                "name": rec.get("name"),
                "kind": rec.get("kind"),
                "wall_ms": rec.get("wall_ms"),
                "cpu_ms": rec.get("cpu_ms"),
                "gpu_ms": rec.get("gpu_ms"),
                "triangles": rec.get("triangles"),
                "draw_calls": rec.get("draw_calls"),
            }
            for rec in frame.stats.get("pass_stats", ())
        ]
        runs.append((total, passes))
    # median over frames, pass by pass (the plan is the same every frame)
    totals = [t for t, _ in runs]
    passes = []
    n = min(len(p) for _, p in runs) if runs else 0
    for k in range(n):
        recs = [p[k] for _, p in runs]
        entry = dict(recs[0])
        for key in ("wall_ms", "cpu_ms", "gpu_ms"):
            vals = [r[key] for r in recs if r.get(key) is not None]
            entry[key] = float(np.median(vals)) if vals else None
        passes.append(entry)
    fenced_total = float(np.median(totals)) if totals else None
    by_cat = categorize(passes, fenced_total)
    gpu_vals = [p["gpu_ms"] for p in passes if p.get("gpu_ms") is not None]
    return {
        "source": PROFILE_SOURCE,
        "fenced_frame_ms": fenced_total,
        "fenced_frame_samples_ms": totals,
        "passes": passes,
        "by_category_ms": by_cat,
        "gpu_query_total_ms": float(sum(gpu_vals)) if gpu_vals else None,
    }


_SAMPLE_KEYS = ("samples_ms", "gl_work_samples_ms", "main_thread_cpu_samples_ms")


class Bench:
    """One run of the harness: the GL context, the base scene, the shared caches and meter, the records."""

    def __init__(self, opts: BenchOptions):
        self.opts = opts
        self.records: list = []
        self.skipped: list = []
        self.studies: dict = {}
        self.notes: list = []
        self.gl: Optional[GLContext] = None  # open() makes it, close() releases it
        self.assets = AssetCache()
        self.meter = GLWorkMeter()
        self.pictures = Pictures()
        self._coverage: dict = {}
        self._shaders = None

    # -- setup
    def open(self):
        self.gl = create_context(self.opts.backend)
        self.scene_path = find_treescene(self.opts.scene_path)
        self.base = json.loads(self.scene_path.read_text(encoding="utf-8"))

    def close(self):
        if self.gl is not None:
            if self._shaders is not None:
                self._shaders.release()
                self._shaders = None
            self.gl.release()
            self.gl = None
        self.assets.clear()

    def scene(self, p: dict, size):
        return build_scene(self.base, self.scene_path, p, size, assets=self.assets)

    def renderer(self, scene, size, options=None):
        # One shader library for the whole run: programs compile once, not once per
        # configuration (setup only; the measured frames come after the warm-up anyway).
        if self._shaders is None:
            self._shaders = ShaderLibrary(self.gl.ctx)
        return Renderer(
            scene,
            context=self.gl,
            size=tuple(size),
            options=options,
            assets=self.assets,
            gl_meter=self.meter,
            shaders=self._shaders,
        )

    def config_renderer(self, p: dict, size):
        """The scene and a renderer of configuration `p` (its RenderOptions included)."""
        options = render_options(p)
        scene = self.scene(p, size)
        return scene, self.renderer(scene, size, options)

    # -- timed configurations
    def _open(self, cfg: Config, size):
        """(renderer, record) after setup and the first frame (timed, not counted)."""
        rec = {
            "study": cfg.study,
            "name": cfg.name,
            "label": cfg.label or cfg.name,
            "params": jsonable(cfg.params),
            "size": list(size),
            "status": "ok",
        }
        p = cfg.params
        if p.get("skip"):
            rec.update(status="skipped", reason=p["skip"])
            return None, rec
        renderer = None
        try:
            t0 = time.perf_counter()
            _scene, renderer = self.config_renderer(p, size)
            rec["setup_ms"] = (time.perf_counter() - t0) * 1e3
            t0 = time.perf_counter()
            renderer.render(read=())
            rec["first_frame_ms"] = (time.perf_counter() - t0) * 1e3
        except Exception as exc:  # noqa: BLE001 - every failure is a recorded skip
            self._fail(rec, exc, renderer)
            return None, rec
        return renderer, rec

    def _fail(self, rec, exc, renderer=None):
        rec.update(status="skipped", reason=short_error(exc))
        rec["traceback"] = traceback.format_exc(limit=6)
        if renderer is not None:
            with contextlib.suppress(Exception):  # the record already says what failed
                renderer.close()

    def _block(self, renderer, rec: dict, seconds: float, min_frames: int, warm_s: float):
        """Warm-up, then frames for `seconds` (at least `min_frames`); appends to rec's samples.

        The run's GLWorkMeter times the GL calls that do the work on these very frames,
        so the Python side is measured with them. The machine's load before and after
        goes into rec["load_blocks"]."""
        load_before = load_average()
        t_end = time.perf_counter() + warm_s
        warm = 0
        while time.perf_counter() < t_end or warm < 1:
            renderer.render(read=())
            warm += 1
        rec["warmup_frames"] = rec.get("warmup_frames", 0) + warm
        samples, gl_ms, cpu_ms = [], [], []
        meter = self.meter
        meter.reset()
        t_start = time.perf_counter()
        while True:
            before = meter.seconds
            c0, t0 = time.thread_time(), time.perf_counter()
            frame = renderer.render(read=())
            samples.append((time.perf_counter() - t0) * 1e3)
            cpu_ms.append((time.thread_time() - c0) * 1e3)
            gl_ms.append((meter.seconds - before) * 1e3)
            if time.perf_counter() - t_start >= seconds and len(samples) >= min_frames:
                break
        rec.setdefault("samples_ms", []).extend(samples)
        rec.setdefault("gl_work_samples_ms", []).extend(gl_ms)
        rec.setdefault("main_thread_cpu_samples_ms", []).extend(cpu_ms)
        rec.setdefault("block_medians_ms", []).append(float(np.median(samples)))
        rec.setdefault("load_blocks", []).append([load_before, load_average()])
        rec["_frame"] = frame

    def _finish(self, renderer, cfg: Config, rec: dict, profile: bool):
        """Summary, statistics of the last frame, per-pass profile; closes the renderer."""
        try:
            samples = rec["samples_ms"]
            rec.update(summarize(samples), **load_fields(rec.get("load_blocks", ())))
            python_ms = [max(0.0, a - b) for a, b in zip(samples, rec["gl_work_samples_ms"])]
            rec["python_samples_ms"] = python_ms
            rec["python_ms"] = float(np.median(python_ms))
            rec["gl_work_ms"] = float(np.median(rec["gl_work_samples_ms"]))
            rec["main_thread_cpu_ms"] = float(np.median(rec["main_thread_cpu_samples_ms"]))
            rec["python_share"] = float(np.median([p_ / a for p_, a in zip(python_ms, samples) if a > 0]))
            stats = rec.pop("_frame").stats
            rec["stats"] = jsonable({k: v for k, v in stats.items() if k != "pass_stats"})
            rec["triangles"] = int(stats.get("triangles", 0))
            rec["draw_calls"] = int(stats.get("draw_calls", 0))
            rec["passes_run"] = len(stats.get("passes", ()))
            rec["plan_ms"] = stats.get("plan_ms")
            if profile:
                rec["profile"] = profile_passes(renderer, self.opts.profile_frames)
            rec["textures_bound"] = getattr(renderer, "textures", None) is not None
            if cfg.params.get("texturing", "bump") != "none" and not rec["textures_bound"]:
                rec.setdefault("caveats", []).append("no texture was bound (texturing not implemented?)")
            renderer.close()
        except Exception as exc:  # noqa: BLE001
            rec.pop("_frame", None)
            self._fail(rec, exc, renderer)
            for key in _SAMPLE_KEYS:
                rec.pop(key, None)
        return rec

    def time_config(self, cfg: Config, size=None, profile=True) -> dict:
        """Setup, warm-up, a fixed measuring period, per-pass profile, Python share."""
        opts = self.opts
        renderer, rec = self._open(cfg, tuple(size or opts.size))
        if renderer is None:
            return rec
        try:
            self._block(renderer, rec, opts.measure_s, opts.min_frames, opts.warmup_s)
        except Exception as exc:  # noqa: BLE001
            self._fail(rec, exc, renderer)
            rec.pop("_frame", None)
            rec.pop("samples_ms", None)
            return rec
        return self._finish(renderer, cfg, rec, profile)

    def time_rounds(self, configs: list, rounds: int, step=None) -> list:
        """The configurations measured round-robin: `rounds` passes over the whole list,
        each with 1/rounds of the measuring period (a burst of load on a shared machine
        then spreads over many configurations instead of biasing one). Per-pass profiles
        in the first round."""
        opts = self.opts
        recs: dict[str, dict] = {}
        for r in range(rounds):
            for cfg in configs:
                renderer, rec = self._open(cfg, opts.size)
                prev = recs.get(cfg.name)
                if prev is not None and prev.get("status") != "ok":
                    if renderer is not None:
                        renderer.close()
                    continue
                if renderer is None:
                    recs[cfg.name] = rec
                    if step:
                        step(cfg, rec, r)
                    continue
                if prev is not None:
                    for key in (*_SAMPLE_KEYS, "block_medians_ms", "load_blocks", "profile", "warmup_frames"):
                        if key in prev:
                            rec[key] = prev[key]
                try:
                    self._block(
                        renderer,
                        rec,
                        opts.measure_s / rounds,
                        max(2, math.ceil(opts.min_frames / rounds)),
                        opts.warmup_s,
                    )
                except Exception as exc:  # noqa: BLE001
                    self._fail(rec, exc, renderer)
                    rec.pop("_frame", None)
                    recs[cfg.name] = rec
                    continue
                if r < rounds - 1:
                    rec.pop("_frame")
                    if r == 0:
                        rec["profile"] = profile_passes(renderer, opts.profile_frames)
                    renderer.close()
                else:
                    self._finish(renderer, cfg, rec, profile=(rounds == 1))
                recs[cfg.name] = rec
                if step:
                    step(cfg, rec, r)
        return [recs[c.name] for c in configs]

    def time_pair(self, on: Config, off: Config, rounds: int) -> tuple:
        """Two configurations measured in alternating blocks (on, off, off, on, ...), both
        renderers alive: a paired comparison that load drift cannot bias."""
        opts = self.opts
        r_on, rec_on = self._open(on, opts.size)
        r_off, rec_off = self._open(off, opts.size)
        if r_on is None or r_off is None:
            for r in (r_on, r_off):
                if r is not None:
                    r.close()
            if rec_on.get("status") == "ok":
                rec_on.update(status="skipped", reason=f"its pair failed: {rec_off.get('reason')}")
            if rec_off.get("status") == "ok":
                rec_off.update(status="skipped", reason=f"its pair failed: {rec_on.get('reason')}")
            return rec_on, rec_off
        order = [(on, r_on, rec_on), (off, r_off, rec_off)]
        try:
            for k in range(rounds):
                for _cfg, renderer, rec in order if k % 2 == 0 else order[::-1]:
                    self._block(
                        renderer,
                        rec,
                        opts.measure_s / rounds,
                        max(2, math.ceil(opts.min_frames / rounds)),
                        min(opts.warmup_s, 0.1),
                    )
        except Exception as exc:  # noqa: BLE001
            for _cfg, renderer, rec in order:
                rec.pop("_frame", None)
                rec.pop("samples_ms", None)
                self._fail(rec, exc, renderer)
            return rec_on, rec_off
        for cfg, renderer, rec in order:
            rec["paired_rounds"] = rounds
            self._finish(renderer, cfg, rec, profile=False)
        if rec_on.get("status") == "ok" and rec_off.get("status") == "ok":
            ratios = [a / b for a, b in zip(rec_on["block_medians_ms"], rec_off["block_medians_ms"])]
            rec_on["paired_ratio_median"] = float(np.median(ratios))
            rec_on["paired_block_ratios"] = ratios
        return rec_on, rec_off

    def render_images(self, p: dict, size, read=("hdr", "srgb", "depth")):
        """One frame of configuration p at `size`, read back (for error metrics)."""
        scene, renderer = self.config_renderer(p, size)
        try:
            frame = renderer.render(read=read)
        finally:
            renderer.close()
        return scene, frame

    def coverage(self, size, camera="default") -> float:
        """Fraction of the screen covered by geometry (from the depth buffer)."""
        key = (tuple(size), camera)
        if key not in self._coverage:
            try:
                _scene, frame = self.render_images(
                    {"texturing": "none", "lights": 1, "shadows": "none", "camera": camera}, size, read=("depth",)
                )
                self._coverage[key] = float(np.mean(frame.depth < 1.0))
            except Exception:  # noqa: BLE001
                self._coverage[key] = 1.0
        return self._coverage[key]

    def add(self, rec):
        rec.pop("_renderer", None)
        self.records.append(rec)
        if rec.get("status") != "ok":
            self.skipped.append({"study": rec["study"], "name": rec["name"], "reason": rec.get("reason")})
        return rec
