"""One batch worker: its own GL context, a renderer per scene, one job at a time.

`JobRenderer.render(job)` returns the job's record and its files' bytes;
scenes stay loaded (the last few, with their GPU resources and one shader
library per worker), so a sweep of one scene loads it once: overrides that
touch only `camera.*` reuse the loaded scene and change the view.

`python -m glrender.batch_worker --out DIR --slot N` is the local engine's
worker process: it reads one job (JSON) per line on stdin, writes the job's
files into DIR (atomically) and then one record (JSON) per line on stdout.

Test hooks: a job whose name equals $GLRENDER_BATCH_TEST_ABORT calls
os.abort() (a driver crash); one named $GLRENDER_BATCH_TEST_HANG never ends.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

from .batch_jobs import Job, split_overrides
from .errors import GlrenderError, SceneError
from .files import atomic_write_bytes
from .frame_outputs import camera_record, encode_outputs, frame_reads, output_names
from .interrupts import sigterm_as_interrupt

SCENES_KEPT = 4


def _camera_data(camera) -> dict:
    far = "infinite" if camera.far == float("inf") else camera.far
    return {
        "position": list(camera.position),
        "target": list(camera.target),
        "up": list(camera.up),
        "fov_y": camera.fov_y,
        "near": camera.near,
        "far": far,
    }


class JobRenderer:
    """Renders jobs on one GL context, keeping the last `SCENES_KEPT` scenes loaded."""

    def __init__(self, worker: str, backend: str | None = None, allow_outside_paths: bool = False):
        self.worker = worker
        self.backend = backend
        self.allow_outside_paths = allow_outside_paths
        self.context: Any = None
        self.shaders: Any = None
        self.assets: Any = None
        self.renderers: OrderedDict = OrderedDict()
        self.extra_passes: dict = {}  # id(renderer) -> IdsNormalsPass, for normal and segmentation outputs

    def warm_up(self) -> None:
        """Import the renderer and make the GL context now, so the first job's time is its own."""
        from . import renderer  # noqa: F401
        from .context import create_context
        from .shader_library import ShaderLibrary

        with contextlib.suppress(GlrenderError):  # no GL: every job then reports it
            self.context = create_context(self.backend)
            self.shaders = ShaderLibrary(self.context.ctx)

    def render(self, job: Job) -> tuple:
        """(record, {kind: bytes}) of one job; the record's status says how it went."""
        start = time.perf_counter()
        record = {"name": job.name, "scene": job.scene, "status": "ok", "outputs": {}, "seconds": 0.0}
        record.update(worker=self.worker, error=None, camera=None, job=job.key())
        files: dict = {}
        _test_hooks(job)
        try:
            camera_overrides, scene_overrides = split_overrides(job.overrides)
            renderer = self._renderer(job.scene, scene_overrides)
            camera = self._camera(job.scene, renderer.scene.camera, camera_overrides)
            view = renderer.view(camera)
            frame = renderer.render(camera, read=frame_reads(job.outputs))
            files = encode_outputs(frame, view, job.outputs, lambda: self._ids_normals(renderer).run(renderer, view))
            record["camera"] = camera_record(view)
        except SceneError as exc:
            record.update(status="bad-input", error=f"{job.where}: " + "\n".join(exc.problems))
        except GlrenderError as exc:
            record.update(status="failed", error=f"{job.where}: {exc}")
        except Exception as exc:  # a render-time failure of this job; the worker goes on
            record.update(status="failed", error=f"{job.where}: internal error: {type(exc).__name__}: {exc}")
            self._forget(job.scene, scene_overrides)
        record["seconds"] = round(time.perf_counter() - start, 4)
        return record, files

    def _renderer(self, scene_path: str, overrides: tuple):
        from .assets import AssetCache
        from .renderer import Renderer
        from .scene_loader import load_scene
        from .shader_library import ShaderLibrary

        mtime = os.stat(scene_path).st_mtime_ns if os.path.exists(scene_path) else None
        key = (scene_path, mtime, overrides)
        renderer = self.renderers.get(key)
        if renderer is not None:
            self.renderers.move_to_end(key)
            return renderer
        if self.assets is None:
            self.assets = AssetCache()
        scene = load_scene(
            scene_path, overrides=overrides, allow_outside_paths=self.allow_outside_paths, assets=self.assets
        )
        if self.context is None:
            from .context import create_context

            self.context = create_context(self.backend)
            self.shaders = ShaderLibrary(self.context.ctx)
        renderer = Renderer(scene, context=self.context, shaders=self.shaders, assets=self.assets)
        self.renderers[key] = renderer
        while len(self.renderers) > SCENES_KEPT:
            self._close(self.renderers.popitem(last=False)[1])
        return renderer

    def _ids_normals(self, renderer):
        from .ids_normals import IdsNormalsPass

        extra_pass = self.extra_passes.get(id(renderer))
        if extra_pass is None:
            extra_pass = self.extra_passes[id(renderer)] = IdsNormalsPass(renderer)
        return extra_pass

    def _close(self, renderer):
        extra_pass = self.extra_passes.pop(id(renderer), None)
        if extra_pass is not None:
            extra_pass.release()
        renderer.close()

    def _forget(self, scene_path: str, overrides: tuple):
        for key in [k for k in self.renderers if k[0] == scene_path and k[2] == overrides]:
            with contextlib.suppress(Exception):  # a renderer that failed may not close cleanly: drop it
                self._close(self.renderers.pop(key))

    def _camera(self, scene_path: str, camera, overrides: tuple):
        if not overrides:
            return camera
        from .scene_loader import FORMAT, load_scene

        data = {"format": FORMAT, "camera": _camera_data(camera)}
        return load_scene(scene_path, data=data, overrides=overrides).camera

    def close(self):
        for renderer in self.renderers.values():
            self._close(renderer)
        self.renderers.clear()
        if self.shaders is not None:
            self.shaders.release()
        if self.context is not None:
            self.context.release()
        self.context = self.shaders = None


def _test_hooks(job: Job):
    if job.name == os.environ.get("GLRENDER_BATCH_TEST_ABORT"):
        os.abort()
    if job.name == os.environ.get("GLRENDER_BATCH_TEST_HANG"):
        while True:
            time.sleep(3600)


def write_files(out_dir: Path, job: Job, files: dict) -> dict:
    """Write a job's files atomically; kind -> file name (relative to out_dir)."""
    names = output_names(job.name, files)
    for kind, data in files.items():
        atomic_write_bytes(out_dir / names[kind], data)
    return names


def serve(out_dir: Path, worker: str, backend: str | None, allow_outside_paths: bool) -> int:
    """The worker process's loop: a job per stdin line, a record per stdout line."""
    results = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # stray prints must not corrupt the records
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver decides; it stops workers with SIGTERM
    renderer = JobRenderer(worker, backend, allow_outside_paths)
    try:
        with sigterm_as_interrupt():
            renderer.warm_up()
            results.write(json.dumps({"ready": worker}) + "\n")
            results.flush()
            for line in sys.stdin:
                job = Job.from_dict(json.loads(line))
                record, files = renderer.render(job)
                if record["status"] == "ok":
                    try:
                        record["outputs"] = write_files(out_dir, job, files)
                    except OSError as exc:
                        record.update(status="failed", error=f"{job.where}: cannot write: {exc}")
                results.write(json.dumps(record) + "\n")
                results.flush()
    except KeyboardInterrupt:
        return 143
    finally:
        renderer.close()
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="glrender-batch-worker")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--worker", required=True)
    parser.add_argument("--backend", default=None)
    parser.add_argument("--allow-outside-paths", action="store_true")
    args = parser.parse_args(argv)
    return serve(args.out, args.worker, args.backend, args.allow_outside_paths)


if __name__ == "__main__":
    sys.exit(main())
