"""Python's share of frame time in Table 2 configurations, two checkouts side by side (issue 11).

    python bench/python_share.py --trees /work/main,. [--configs bump-L5-map,bump-L5-volume]
                                 [--blocks 4] [--frames 12] [--cpu] [--out FILE.json]

Each block runs every tree once, in its own process (a checkout's glrender is imported
from that checkout, its shaders read from `TREE/shaders`), in alternating order, so that
load hits all alike. In a process, each configuration (`glrender.bench.configs._feature`
names: texturing-L<lights>-shadows, static vertex data, maps drawn every frame as in Table
2) gets a renderer from the bench's own `Bench`, three warm-up frames, then `--frames`
measured ones. Python = frame - the time inside the GL calls the run's `GLWorkMeter`
times, as `glrender.bench.measure` computes it. With `--cpu`, the main thread's CPU time
outside those calls too (a measure that load does not inflate, though its clock reads
are system calls that a preempted thread may wait in).

Reports per configuration and tree the medians over blocks of the frame, Python ms and
share (and CPU ms), and each tree's paired frame ratio to the first (the median of the
per-block ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def measure(tree: str, names: list, frames: int, cpu: bool) -> dict:
    """In this process (glrender imported from `tree`): each configuration's medians."""
    sys.path.insert(0, tree)
    os.chdir(tree)
    from glrender.bench.configs import BenchOptions, _feature
    from glrender.bench.measure import Bench
    from glrender.instrument import GLWorkMeter

    class CpuMeter(GLWorkMeter):
        cpu = 0.0

        def measure(self, fn, *args, **kwargs):
            start = time.thread_time()
            try:
                return super().measure(fn, *args, **kwargs)
            finally:
                self.cpu += time.thread_time() - start

    bench = Bench(BenchOptions.make())
    bench.meter = CpuMeter() if cpu else GLWorkMeter()
    bench.open()
    out = {}
    for name in names:
        texturing, lights, shadows = name.split("-")
        config = _feature(texturing, int(lights[1:]), shadows, "static")
        _scene, renderer = bench.config_renderer(config.params, bench.opts.size)
        for _ in range(3):
            renderer.render(read=())
        meter, rows = bench.meter, []
        for _ in range(frames):
            gl, gl_cpu, c0, t0 = meter.seconds, getattr(meter, "cpu", 0.0), time.thread_time(), time.perf_counter()
            renderer.render(read=())
            total, c1 = time.perf_counter() - t0, time.thread_time()
            python = max(0.0, total - (meter.seconds - gl))
            rows.append((total, python, (c1 - c0) - (getattr(meter, "cpu", 0.0) - gl_cpu)))
        renderer.close()
        a = np.asarray(rows) * 1e3
        out[name] = {
            "frame_ms": float(np.median(a[:, 0])),
            "python_ms": float(np.median(a[:, 1])),
            "python_share": float(np.median(a[:, 1] / a[:, 0])),
            **({"python_cpu_ms": float(np.median(a[:, 2]))} if cpu else {}),
        }
    bench.close()
    return out


def run_block(tree: str, args) -> dict:
    command = [sys.executable, __file__, "--measure", tree, "--configs", args.configs, "--frames", str(args.frames)]
    env = dict(os.environ, GLRENDER_SHADERS=str(Path(tree) / "shaders"))
    done = subprocess.run(command + (["--cpu"] if args.cpu else []), env=env, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{tree}: {done.stderr.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary(trees: list, blocks: list) -> dict:
    out: dict = {}
    for name in blocks[0][0]:
        rows = {}
        for k, tree in enumerate(trees):
            got = [block[k][name] for block in blocks]
            row = {key: float(np.median([g[key] for g in got])) for key in got[0]}
            first = [block[0][name]["frame_ms"] for block in blocks]
            row["frame_ratio"] = float(np.median([g["frame_ms"] / f for g, f in zip(got, first)]))
            rows[tree] = row
        out[name] = rows
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trees", default=".")
    parser.add_argument("--configs", default="bump-L1-map,bump-L5-map,bump-L8-map,bump-L5-volume")
    parser.add_argument("--blocks", type=int, default=4)
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--cpu", action="store_true")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--measure", help=argparse.SUPPRESS)  # the child process: one tree
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(args.measure, args.configs.split(","), args.frames, args.cpu)))
        return
    trees = [str(Path(t).resolve()) for t in args.trees.split(",")]
    blocks = []
    for b in range(args.blocks):
        order = list(range(len(trees)))
        order = order if b % 2 == 0 else order[::-1]
        got = {k: run_block(trees[k], args) for k in order}
        blocks.append([got[k] for k in range(len(trees))])
    result = summary(trees, blocks)
    for name, rows in result.items():
        for tree, row in rows.items():
            cells = " ".join(f"{key} {value:.3f}" for key, value in row.items())
            print(f"{name:18s} {tree}: {cells}")
    if args.out:
        args.out.write_text(json.dumps({"trees": trees, "blocks": blocks, "summary": result}, indent=1))


if __name__ == "__main__":
    main()
