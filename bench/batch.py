"""Batch throughput: a 64-view orbit of the TreeScene through `glrender batch` vs one Python process.

    python bench/batch.py [--views 64] [--size 320x240] [--repeats 3] [--engines local,ray] [--out FILE]

Every configuration runs as its own process, timed end to end (interpreter
start, imports, scene load, 64 renders, PNG files written), in interleaved
blocks (each repeat runs every configuration once, in a rotated order), and the
median of the repeats is reported:

- `api`: one process with the Python API: load the scene once, a `Renderer`,
  `render(camera)` per view, the PNG written (llvmpipe's default threads: one
  per core);
- `local wN tT`: `glrender batch --workers N --threads T` (LP_NUM_THREADS=T per worker);
- `ray wN tT`: the same with `--engine ray` (a local Ray started by the run).

The overhead per job of an engine is (its time - api's time) / views; the
per-job seconds in the manifest (render + encode inside the worker) are reported too.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's glrender, before importing it

SCENE = ROOT / "scenes" / "treescene.json"


def api_run(views: int, size: tuple, out: Path) -> None:
    """The single-process baseline (run in a child process by `measure`)."""
    from glrender.batch_jobs import orbit_jobs
    from glrender.files import atomic_write_bytes
    from glrender.frame_outputs import png_bytes
    from glrender.renderer import Renderer
    from glrender.scene import Camera
    from glrender.scene_loader import load_scene

    sizes = [f"settings.width={size[0]}", f"settings.height={size[1]}"]
    scene = load_scene(SCENE, overrides=sizes)
    camera = scene.camera
    with Renderer(scene) as renderer:
        for job in orbit_jobs(SCENE, views, overrides=sizes):
            position = json.loads(job.overrides[-1].partition("=")[2])
            view_camera = Camera(tuple(position), camera.target, camera.up, camera.fov_y, camera.near, camera.far)
            frame = renderer.render(view_camera, read=("srgb",))
            atomic_write_bytes(out / f"{job.name}.png", png_bytes(frame.srgb))


def command(config: dict, views: int, size: tuple, out: Path) -> tuple:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("LP_NUM_THREADS", None)
    if config["engine"] == "api":
        return [sys.executable, __file__, "--api-child", str(out), "--views", str(views), "--size", _text(size)], env
    cmd = [sys.executable, "-m", "glrender.cli", "batch", str(SCENE), "--orbit", str(views), "--out", str(out)]
    cmd += ["--set", f"settings.width={size[0]}", "--set", f"settings.height={size[1]}", "-q"]
    cmd += ["--engine", config["engine"], "--workers", str(config["workers"]), "--threads", str(config["threads"])]
    return cmd, env


def measure(config: dict, views: int, size: tuple) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "out"
        out.mkdir()
        cmd, env = command(config, views, size, out)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        result = subprocess.run(cmd, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        if result.returncode != 0:
            raise SystemExit(f"{config['label']} failed:\n{result.stderr}")
        assert len(list(out.glob("*.png"))) == views, config["label"]
        manifest = out / "manifest.jsonl"
        per_job = (
            [json.loads(line)["seconds"] for line in manifest.read_text().splitlines()] if manifest.exists() else []
        )
    median = statistics.median(per_job) if per_job else None
    return {"seconds": seconds, "cpu_s": cpu, "job_seconds_median": median}


def _text(size) -> str:
    return f"{size[0]}x{size[1]}"


def configs(engines) -> list:
    out = [{"label": "api", "engine": "api"}]
    for engine in engines:
        for workers, threads in ((1, 2), (1, 1), (2, 1), (2, 2)):
            if engine == "ray" and (workers, threads) in ((1, 1), (2, 2)):
                continue
            out.append(
                {"label": f"{engine} w{workers} t{threads}", "engine": engine, "workers": workers, "threads": threads}
            )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--views", type=int, default=64)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--engines", default="local")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "batch.json")
    parser.add_argument("--api-child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    if args.api_child:
        api_run(args.views, size, args.api_child)
        return 0
    runs = configs([e for e in args.engines.split(",") if e])
    times: dict = {c["label"]: [] for c in runs}
    cpu: dict = {c["label"]: [] for c in runs}
    job_times: dict = {c["label"]: [] for c in runs}
    for repeat in range(args.repeats):
        order = runs[repeat % len(runs) :] + runs[: repeat % len(runs)]
        for config in order:
            result = measure(config, args.views, size)
            times[config["label"]].append(result["seconds"])
            cpu[config["label"]].append(result["cpu_s"])
            if result["job_seconds_median"] is not None:
                job_times[config["label"]].append(result["job_seconds_median"])
            print(f"repeat {repeat} {config['label']:<12} {result['seconds']:.2f} s", file=sys.stderr)
    api = statistics.median(times["api"])
    api_cpu = statistics.median(cpu["api"])
    rows = []
    for config in runs:
        median = statistics.median(times[config["label"]])
        rows.append(
            {
                "label": config["label"],
                "seconds": times[config["label"]],
                "median_s": median,
                "fps": args.views / median,
                "vs_api": api / median,
                "overhead_ms_per_job": (median - api) / args.views * 1e3,
                "cpu_s": cpu[config["label"]],
                # Ray's actors are not the driver's children: their CPU time is not counted
                "cpu_overhead_ms_per_job": None
                if config["engine"] == "ray"
                else (statistics.median(cpu[config["label"]]) - api_cpu) / args.views * 1e3,
                "job_s_median": statistics.median(job_times[config["label"]]) if job_times[config["label"]] else None,
            }
        )
    print("| config | median s | fps | fps / api | overhead ms/job | CPU overhead ms/job | worker s/job |")
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        job = f"{row['job_s_median'] * 1e3:.1f} ms" if row["job_s_median"] else "-"
        cpu_text = "-" if row["cpu_overhead_ms_per_job"] is None else f"{row['cpu_overhead_ms_per_job']:+.1f}"
        print(
            f"| {row['label']} | {row['median_s']:.2f} | {row['fps']:.1f} | {row['vs_api']:.2f} | "
            f"{row['overhead_ms_per_job']:+.1f} | {cpu_text} | {job} |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "views": args.views,
        "size": size,
        "repeats": args.repeats,
        "cpus": os.cpu_count(),
        "load": os.getloadavg(),
        "note": "shared machine: other processes ran at the same time",
    }
    args.out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
