"""Running the benchmark: every study in order, the derived figures, the outputs; `glrender bench`.

``glrender bench [--quick] [--study NAME ...] [--out DIR] [--size WxH] [--backend B]``
(or ``python bench/run.py``) reproduces the experiment of the paper "Real-time
rendering of small, expensive environments" (Table 2 variables, Appendix A
format, Table 3 relative costs) on the TreeScene (``scenes/treescene.json``),
fits a linear cost model, measures the machine's floors, the savings of the
optimisations, and the error-versus-time trade-off of every accuracy knob
against independent CPU references. See ``bench/README.md``.

Outputs in DIR: ``results.json`` (every raw frame time), ``results.csv`` (one
row per configuration), ``report.md`` (tables, plots, machine) and PNG plots.

Every configuration is attempted; one that cannot be built or rendered (a
feature that has not landed, a render option this build rejects) is recorded
as skipped with the reason, and the report says so. Nothing here asserts a speed.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import sys
import time
import traceback
from pathlib import Path

from .configs import (
    HEADLINE,
    STUDIES,
    STUDY_TITLES,
    BenchOptions,
    Config,
    accuracy_configs,
    feature_configs,
    optimisation_configs,
)
from .cost_model import fit_cost_model, model_rows, paper_times, relative_costs
from .floors import floor_for, measure_floors
from .machine import machine_info
from .measure import Bench
from .outputs import write_outputs
from .paper import APPENDIX_A, PAPER_HEADLINE_FPS, PAPER_TABLE3, TARGET_FPS
from .peer_report import peer_image, read_peer_report
from .peers import run_pyrender
from .pictures import DIFF_LEGEND, FLIP_LEGEND, SHADOW_LEGEND
from .records import short_error
from .references import References, shading_errors, shadow_errors
from .spread import noise_warnings, quick_warning, saving_interval, table3_intervals
from .study_penumbra import run_penumbra_study
from .study_penumbra import steps as penumbra_steps

SHADOW_STUDIES = ("shadow_map_size", "shadow_filter", "cascades", "shadow_volumes")

# --------------------------------------------------------------------------- progress


class Progress:
    """A text progress bar on stderr (one line per step when stderr is not a terminal)."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.done, self.enabled = max(total, 1), 0, enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def add(self, n: int):
        self.total += n

    def step(self, label: str):
        self.done = min(self.done + 1, self.total)
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        frac = self.done / self.total
        width = 28
        bar = "#" * round(frac * width) + "-" * (width - round(frac * width))
        eta = elapsed / frac - elapsed if frac > 0 else 0
        line = f"[{bar}] {self.done:3d}/{self.total} {elapsed:5.0f}s eta {eta:4.0f}s  {label}"
        if self.tty:
            self.stream.write("\r\033[K" + line[:160])
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def note(self, text: str):
        if self.enabled:
            self.stream.write(("\r\033[K" if self.tty else "") + text + "\n")
            self.stream.flush()

    def finish(self):
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


# --------------------------------------------------------------------------- running the studies


def _planned_steps(opts: BenchOptions, studies) -> int:
    n = 0
    for s in studies:
        if s == "floors":
            n += 1
        elif s == "features":
            n += len(feature_configs(opts.quick)) * opts.rounds
        elif s == "optimisations":
            n += len(optimisation_configs(opts.quick))
        elif s == "pyrender":
            n += 1
        elif s == "penumbra":
            n += penumbra_steps(opts.quick)
        else:
            n += len(accuracy_configs(s, opts.quick)) + 1
    return n


def run(opts: BenchOptions) -> dict:
    studies = list(opts.studies) or list(STUDIES)
    unknown = [s for s in studies if s not in STUDIES]
    if unknown:
        raise ValueError(f"unknown studies {unknown} (known: {', '.join(STUDIES)})")
    if any(s in studies for s in ("features", "optimisations")) and "floors" not in studies:
        studies = ["floors"] + studies  # floors are needed for the floor ratios
    studies = [s for s in STUDIES if s in studies]
    bench = Bench(opts)
    started = time.perf_counter()
    bench.open()
    results = {
        "format": "glrender-bench/1",
        "command": " ".join(
            ["glrender", "bench"]
            + (["--quick"] if opts.quick else [])
            + [f"--size {opts.size[0]}x{opts.size[1]}"]
            + [f"--study {s}" for s in opts.studies]
        ),
        "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "quick": opts.quick,
        "size": list(opts.size),
        "accuracy_size": list(opts.accuracy_size),
        "timing": {
            "warmup_s": opts.warmup_s,
            "measure_s": opts.measure_s,
            "min_frames": opts.min_frames,
            "profile_frames": opts.profile_frames,
            "rounds": opts.rounds,
            "pair_rounds": opts.pair_rounds,
        },
        "studies_run": studies,
        "scene": display_path(bench.scene_path, opts.out),
    }
    try:
        results["machine"] = machine_info(bench.gl)
        floors = _run_studies(bench, results, studies)
        _derive(bench, results, floors, studies)
        peers = read_peer_report()
        results["peers_report"] = peers
        if peers and peers.get("image"):
            bench.pictures.load("peers", peer_image())
        results["noise"] = {"quick": quick_warning(results), "warnings": noise_warnings(results)}
        results["_pictures"] = bench.pictures  # written (and removed) by write_outputs
        with contextlib.suppress(OSError):
            results["load_average_at_end"] = [round(v, 2) for v in os.getloadavg()]
        results["duration_s"] = time.perf_counter() - started
        results["notes"] = bench.notes
    finally:
        bench.close()
    return results


def _run_studies(bench: Bench, results: dict, studies: list):
    """Every study of `studies` in order, into bench's records and `results`; returns the floors."""
    opts = bench.opts
    progress = Progress(_planned_steps(opts, studies), opts.progress)
    floors = None
    if "floors" in studies:
        try:
            floors = measure_floors(bench)
            floors["status"] = "ok"
        except Exception as exc:  # noqa: BLE001
            floors = {"status": "skipped", "reason": short_error(exc), "traceback": traceback.format_exc(limit=6)}
        progress.step("floors")
    results["floors"] = floors
    coverage = bench.coverage(opts.size) if floors and floors.get("status") == "ok" else 1.0
    results["coverage"] = coverage
    if "features" in studies:

        def step(cfg, rec, r):
            ms = rec.get("block_medians_ms")
            progress.step(
                f"features {cfg.label} (round {r + 1}/{opts.rounds}): "
                + (
                    f"{ms[-1]:.1f} ms"
                    if rec.get("status") == "ok" and ms
                    else f"skipped ({(rec.get('reason') or '')[:60]})"
                )
            )

        for rec in bench.time_rounds(feature_configs(opts.quick), opts.rounds, step):
            bench.add(rec)
        _headline_picture(bench)
    if "optimisations" in studies:
        configs = optimisation_configs(opts.quick)
        k = 0
        while k < len(configs):
            cfg = configs[k]
            pair = configs[k + 1] if k + 1 < len(configs) else None
            if pair is not None and cfg.params.get("state") == "on" and pair.params.get("state") == "off":
                for rec in bench.time_pair(cfg, pair, opts.pair_rounds):
                    bench.add(rec)
                progress.step(f"optimisations {cfg.params.get('switch')} ({cfg.params.get('camera')})")
                progress.step(f"optimisations {cfg.params.get('switch')} ({cfg.params.get('camera')})")
                k += 2
            else:
                bench.add(bench.time_config(cfg, profile=False))
                progress.step(f"optimisations {cfg.label}")
                k += 1
    accuracy = [s for s in studies if s not in ("floors", "features", "optimisations", "penumbra", "pyrender")]
    if accuracy:
        refs = References(bench, opts.accuracy_size)
        for study in accuracy:
            bench.studies[study] = run_accuracy_study(bench, refs, study, progress)
            progress.step(f"{study}: references and errors")
        results["reference_timings"] = refs.timings()
    if "penumbra" in studies:
        bench.studies["penumbra"] = run_penumbra_study(bench, progress.step)
    if "pyrender" in studies:
        try:
            results["pyrender"] = run_pyrender(bench)
        except Exception as exc:  # noqa: BLE001
            results["pyrender"] = {"status": "skipped", "reason": short_error(exc)}
        progress.step("pyrender")
    progress.finish()
    return floors


def display_path(path: Path, out_dir) -> str:
    """`path` as the report shows it: relative to the project, the home folder or the report."""
    path = Path(path).resolve()
    for root, prefix in ((Path(__file__).resolve().parents[2], ""), (Path.home().resolve(), "~/")):
        with contextlib.suppress(ValueError):
            return prefix + path.relative_to(root).as_posix()
    return Path(os.path.relpath(path, Path(out_dir).resolve())).as_posix()


def _headline_picture(bench: Bench):
    """The headline configuration's frame, at the benchmark size, for the report."""
    try:
        _scene, frame = bench.render_images(dict(HEADLINE, culling=False, light_batch=1), bench.opts.size, ("srgb",))
        bench.pictures.image("headline", frame.srgb)
    except Exception as exc:  # noqa: BLE001 - a missing picture is noted, the numbers stand
        bench.notes.append(f"headline frame not rendered: {short_error(exc)}")


def _savings(records: list) -> list:
    """Each optimisation's saving (1 - median block ratio on / off) and its interval."""
    out = []
    pairs: dict[tuple, dict] = {}
    for r in records:
        p = r["params"]
        if r["study"] == "optimisations" and r.get("status") == "ok":
            pairs.setdefault((p.get("switch"), p.get("camera", "default")), {})[p.get("state")] = r
    for (switch, view), pair in pairs.items():
        on, off = pair.get("on"), pair.get("off")
        if on and off:
            ratio = on.get("paired_ratio_median") or on["ms_median"] / off["ms_median"]
            out.append(
                {
                    "switch": switch,
                    "view": view,
                    "saving": 1 - ratio,
                    "interval": saving_interval(on, off),
                    "on_ms": on["ms_median"],
                    "off_ms": off["ms_median"],
                }
            )
    return out


def _derive(bench: Bench, results: dict, floors, studies: list):
    """The figures computed from the records: floors, ratios to the paper, the cost model, Table 3, headline."""
    opts = bench.opts
    for rec in bench.records:
        cov = (
            bench.coverage(rec["size"], rec["params"].get("camera", "default"))
            if floors and floors.get("status") == "ok"
            else 1.0
        )
        rec["floor_ms"] = floor_for(rec, floors, cov) if floors and floors.get("status") == "ok" else None
        if rec.get("floor_ms") and rec.get("ms_median"):
            rec["frame_over_floor"] = rec["ms_median"] / rec["floor_ms"]
        if rec["study"] == "features" and rec.get("status") == "ok":
            key = Config("", "", rec["params"]).key()
            for card in ("nvidia", "ati"):
                paper = APPENDIX_A[card].get(key)
                if paper:
                    rec[f"paper_{card}_fps"] = paper[0]
                    rec[f"ratio_to_{card}"] = rec["fps_avg"] / paper[0]
    results["records"] = bench.records
    results["studies"] = bench.studies
    results["skipped"] = bench.skipped
    if "features" in studies:
        results["model"] = {
            "paper": fit_cost_model(bench.records, "paper"),
            "extended": fit_cost_model(bench.records, "extended"),
        }
        ours = {Config("", "", r["params"]).key(): r["ms_median"] for r in model_rows(bench.records)}
        results["table3"] = {
            "ours": relative_costs(ours),
            "paper_nvidia": relative_costs(paper_times("nvidia")),
            "paper_ati": relative_costs(paper_times("ati")),
            "published": PAPER_TABLE3,
            "ours_ci": table3_intervals(bench.records),
        }
        head = [
            r
            for r in bench.records
            if r["study"] == "features"
            and r.get("status") == "ok"
            and all(r["params"].get(k) == v for k, v in HEADLINE.items())
        ]
        results["headline"] = {
            "config": HEADLINE,
            "paper_fps": PAPER_HEADLINE_FPS,
            "target_fps": TARGET_FPS,
            "size": list(opts.size),
        }
        if head:
            h = head[0]
            results["headline"].update(
                fps_avg=h["fps_avg"],
                fps_min=h["fps_min"],
                fps_max=h["fps_max"],
                ms_median=h["ms_median"],
                ms_median_ci=h.get("ms_median_ci"),
                ratio_to_paper=h["fps_avg"] / PAPER_HEADLINE_FPS,
                meets_target=h["fps_avg"] >= TARGET_FPS,
            )
    results["savings"] = _savings(bench.records)
    defaults = [
        r
        for r in bench.records
        if r["study"] == "optimisations"
        and r.get("status") == "ok"
        and r["params"].get("switch") == "culling"
        and r["params"].get("state") == "on"
        and r["params"].get("camera") == "default"
    ]
    if defaults and results.get("headline") is not None:
        d = defaults[0]
        results["headline"]["with_culling"] = {
            "fps_avg": d["fps_avg"],
            "fps_min": d["fps_min"],
            "fps_max": d["fps_max"],
            "ms_median": d["ms_median"],
            "ms_median_ci": d.get("ms_median_ci"),
            "ratio_to_paper": d["fps_avg"] / PAPER_HEADLINE_FPS,
        }


def run_accuracy_study(bench: Bench, refs: References, study: str, progress: Progress) -> dict:
    out: dict = {"title": STUDY_TITLES[study], "rows": [], "accuracy_size": list(refs.size)}
    configs = accuracy_configs(study, bench.opts.quick)
    for cfg in configs:
        rec = bench.add(bench.time_config(cfg, profile=False))
        row = {
            "name": cfg.name,
            "label": cfg.label,
            "status": rec.get("status"),
            "reason": rec.get("reason"),
            "ms_median": rec.get("ms_median"),
            "ms_median_ci": rec.get("ms_median_ci"),
            "ms_p10": rec.get("ms_p10"),
            "ms_p90": rec.get("ms_p90"),
            "load_min": rec.get("load_min"),
            "load_max": rec.get("load_max"),
            "fps_avg": rec.get("fps_avg"),
        }
        if rec.get("status") == "ok":
            try:
                picture = (study, cfg.label)
                if study in SHADOW_STUDIES:
                    err = shadow_errors(bench, refs, cfg.params, picture)
                elif study == "shading_rate":
                    err = shading_errors(bench, refs, cfg.params, "fine", picture)
                else:
                    err = shading_errors(bench, refs, cfg.params, "same-model", picture)
                row.update(err)
                rec["errors"] = {k: v for k, v in err.items() if k != "per_light"}
                if "per_light" in err:
                    rec["errors"]["per_light"] = err["per_light"]
            except Exception as exc:  # noqa: BLE001
                row["error_status"] = f"error metrics failed: {short_error(exc)}"
                row["traceback"] = traceback.format_exc(limit=6)
        out["rows"].append(row)
        progress.step(
            f"{study} {cfg.label}: "
            + (
                f"{rec['ms_median']:.1f} ms"
                if rec.get("status") == "ok"
                else f"skipped ({(rec.get('reason') or '')[:60]})"
            )
        )
    legend = (
        SHADOW_LEGEND
        if study in SHADOW_STUDIES
        else (FLIP_LEGEND if any(r.get("flip") is not None for r in out["rows"]) else DIFF_LEGEND)
    )
    captions = {r["label"]: f"{r['ms_median']:.1f} ms" for r in out["rows"] if r.get("ms_median") is not None}
    bench.pictures.finish(study, legend, captions)
    if study == "brdf":
        out["reference"] = "the CPU shade (reference.shade) of the same model, per pixel, on the same mesh"
    elif study == "shading_rate":
        out["reference"] = "CPU per-pixel shading (reference.shade) on the mesh subdivided twice (16x triangles)"
    else:
        out["reference"] = (
            "CPU ray casts (reference.shadow_mask) from the CPU eye-visibility hit (raster_hit) towards each light"
        )
    return out


# --------------------------------------------------------------------------- entry points


def print_summary(results: dict, paths: dict, stream=None):
    stream = stream or sys.stdout
    h = results.get("headline") or {}
    print(
        f"glrender bench: {len(results.get('records', []))} configurations in {results.get('duration_s', 0):.0f} s "
        f"on {results['machine']['gl_renderer']}",
        file=stream,
    )
    if h.get("fps_avg"):
        print(
            f"  headline (TreeScene, 5 lights, shadow volumes, bump, {h['size'][0]}x{h['size'][1]}): "
            f"{h['fps_avg']:.2f} fps avg (min {h['fps_min']:.1f}, max {h['fps_max']:.1f}); paper "
            f"{PAPER_HEADLINE_FPS} fps -> ratio {h['ratio_to_paper']:.3f}; target {TARGET_FPS} fps "
            f"{'met' if h['meets_target'] else 'not met'}",
            file=stream,
        )
    for rec in results.get("records", []):
        if rec.get("ratio_to_nvidia") is not None:
            print(
                f"  {rec['label']:<34} {rec['fps_avg']:8.2f} fps  paper {rec['paper_nvidia_fps']:7.2f}  "
                f"ratio {rec['ratio_to_nvidia']:.3f}",
                file=stream,
            )
    m = (results.get("model") or {}).get("paper") or {}
    if m.get("status") == "ok":
        terms = ", ".join(f"{k} {v['ms']:.2f}" for k, v in m["coefficients"].items())
        print(f"  cost model (ms): {terms}; R^2 {m['r2']:.4f}", file=stream)
    pr = results.get("pyrender") or {}
    if pr.get("status") == "ok" and pr.get("ratio_fps"):
        print(f"  pyrender: {pr['peer']['fps_median']:.2f} fps, glrender {pr['ratio_fps']:.2f}x", file=stream)
    elif pr:
        print(f"  pyrender: skipped ({pr.get('reason')})", file=stream)
    if results.get("skipped"):
        print(f"  skipped: {len(results['skipped'])} configurations (see report)", file=stream)
    print(f"  report: {paths['report']}", file=stream)


def main(
    quick=False,
    studies=(),
    out="bench/out",
    size=None,
    backend=None,
    progress=True,
    pyrender_python=None,
    scene_path=None,
) -> dict:
    opts = BenchOptions.make(
        quick=quick,
        size=size,
        out=Path(out),
        backend=backend,
        studies=list(studies),
        progress=progress,
        pyrender_python=pyrender_python,
        scene_path=scene_path,
    )
    results = run(opts)
    paths = write_outputs(results, opts.out)
    warn_about_noise(results, paths)
    return {"results": results, "paths": paths}


def warn_about_noise(results: dict, paths: dict, stream=None):
    """The report's noise warnings, in short, on stderr."""
    stream = stream or sys.stderr
    noise = results.get("noise") or {}
    if noise.get("quick"):
        print(f"glrender bench: warning: {noise['quick']}", file=stream)
    warnings = noise.get("warnings") or []
    if warnings:
        print(
            f"glrender bench: warning: {len(warnings)} difference(s) in the report are smaller than their spread "
            f"(see 'Noise' in {paths['report']}), e.g. {warnings[0]}",
            file=stream,
        )


def run_from_cli(args) -> int:
    try:
        done = main(quick=args.quick, studies=args.study, out=args.out, size=args.size, backend=args.backend)
    except (ValueError, FileNotFoundError) as exc:
        print(f"glrender bench: {exc}", file=sys.stderr)
        return 2
    print_summary(done["results"], done["paths"])
    return 0
