"""`glrender batch --engine ray`: the same jobs on a Ray cluster (`pip install 'glrender[ray]'`).

One long-lived actor per worker slot (`num_cpus=1`), each holding a
`JobRenderer` (its GL context and scene cache). The scene files and the assets
they name travel in Ray's runtime environment: the smallest folder holding
every job's scene is the actors' `working_dir` (uploaded once per batch;
jobs name their scenes relative to it), so the machines need no shared file
system, only glrender and its dependencies installed. Actors return each
job's record and its files' bytes; the driver writes the files (atomically)
into DIR and then the record, as the local engine does. An actor that dies
(a driver crash) or passes `--job-timeout` is recorded failed/timeout and
replaced.

`--ray-address auto` (or host:port) joins a running cluster; without it a
local Ray with one CPU per worker is started for the batch and stopped after.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from .batch_jobs import Job
from .batch_worker import JobRenderer, write_files
from .output_paths import UsageError


class _Actor:
    """The body of the Ray actor (decorated in `RayPool`, so importing this module needs no Ray)."""

    def __init__(self, worker: str, backend, allow_outside_paths: bool):
        self.renderer = JobRenderer(worker, backend, allow_outside_paths)
        self.renderer.warm_up()

    def ready(self) -> bool:
        return True

    def render(self, job: dict) -> tuple:
        return self.renderer.render(Job.from_dict(job))


def _common_root(jobs: list) -> Path:
    return Path(os.path.commonpath([str(Path(j.scene).parent) for j in jobs]))


class RayPool:
    def __init__(
        self,
        out_dir: Path,
        workers: int,
        threads,
        backend=None,
        allow_outside_paths=False,
        job_timeout=None,
        address=None,
    ):
        try:
            import ray
        except ImportError:
            raise UsageError("--engine ray needs Ray: pip install 'glrender[ray]'") from None
        self.ray = ray
        self.out_dir, self.workers, self.threads = Path(out_dir), workers, threads
        self.backend, self.allow_outside_paths = backend, allow_outside_paths
        self.job_timeout, self.address = job_timeout, address
        self._started = 0

    def _runtime_env(self, root: Path) -> dict:
        env_vars = {"PYTHONPATH": str(Path(__file__).resolve().parent.parent)} if self.address is None else {}
        if self.threads is not None:
            env_vars["LP_NUM_THREADS"] = str(self.threads)
        excludes = [".git"]
        if self.out_dir.resolve().is_relative_to(root):
            excludes.append("/" + str(self.out_dir.resolve().relative_to(root)))
        return {"working_dir": str(root), "excludes": excludes, "env_vars": env_vars}

    def _actors(self, actor_class, count: int) -> list:
        """`count` new actors, returned once each has started (job timeouts count from then)."""
        names = [f"ray-{self._started + i}" for i in range(count)]
        self._started += count
        actors = [(name, actor_class.remote(name, self.backend, self.allow_outside_paths)) for name in names]
        self.ray.get([actor.ready.remote() for _, actor in actors])
        return actors

    def run(self, jobs: list, on_record) -> None:
        ray = self.ray
        root = _common_root(jobs)
        options = {"runtime_env": self._runtime_env(root), "logging_level": "ERROR", "log_to_driver": False}
        if self.address is None:
            ray.init(num_cpus=self.workers, include_dashboard=False, **options)
        else:
            ray.init(address=self.address, **options)
        try:
            self._run(jobs, root, on_record, ray.remote(num_cpus=1)(_Actor))
        finally:
            ray.shutdown()

    def _run(self, jobs: list, root: Path, on_record, actor_class) -> None:
        ray = self.ray
        pending = list(reversed(jobs))
        actors = self._actors(actor_class, min(self.workers, len(jobs)))
        running: dict = {}  # object ref -> (slot, job, start)
        try:
            while pending or running:
                busy = {slot for slot, _, _ in running.values()}
                for slot in range(len(actors)):
                    if slot not in busy and pending:
                        job = pending.pop()
                        shipped = Job(job.name, os.path.relpath(job.scene, root), job.overrides, job.outputs, job.where)
                        running[actors[slot][1].render.remote(shipped.to_dict())] = (slot, job, time.monotonic())
                ready, _ = ray.wait(list(running), num_returns=1, timeout=self._wait(running))
                for ref in ready:
                    slot, job, start = running.pop(ref)
                    on_record(self._finished(ref, job, start, actors, slot, actor_class))
                for ref in self._overdue(running):
                    slot, job, start = running.pop(ref)
                    ray.kill(actors[slot][1])
                    reason = f"took longer than --job-timeout {self.job_timeout:g} s"
                    on_record(_lost(job, "timeout", reason, start, actors[slot][0]))
                    actors[slot] = self._actors(actor_class, 1)[0]
        finally:
            for _, actor in actors:
                ray.kill(actor)

    def _wait(self, running: dict) -> float:
        if self.job_timeout is None:
            return 1.0
        now = time.monotonic()
        return max(0.0, min([1.0] + [start + self.job_timeout - now for _, _, start in running.values()]))

    def _overdue(self, running: dict) -> list:
        if self.job_timeout is None:
            return []
        now = time.monotonic()
        return [ref for ref, (_, _, start) in running.items() if now - start > self.job_timeout]

    def _finished(self, ref, job: Job, start: float, actors: list, slot: int, actor_class) -> dict:
        try:
            record, files = self.ray.get(ref)
        except self.ray.exceptions.RayActorError as exc:
            actors[slot] = self._actors(actor_class, 1)[0]
            return _lost(
                job, "failed", f"the worker crashed ({type(exc).__name__}) on this job", start, actors[slot][0]
            )
        record.update(scene=job.scene, job=job.key())  # the driver's names, not the shipped copy's
        if record["status"] == "ok":
            try:
                record["outputs"] = write_files(self.out_dir, job, files)
            except OSError as exc:
                record.update(status="failed", error=f"{job.where}: cannot write: {exc}")
        return record


def _lost(job: Job, status: str, reason: str, start: float, worker: str) -> dict:
    return {
        "name": job.name,
        "scene": job.scene,
        "status": status,
        "outputs": {},
        "seconds": round(time.monotonic() - start, 4),
        "worker": worker,
        "error": f"{job.where}: {reason}; the worker was restarted",
        "camera": None,
        "job": job.key(),
    }
