"""`glrender batch`: many jobs, worker processes, a manifest, resume.

    glrender batch JOBS.jsonl --out DIR [--workers N] [--resume] [--job-timeout S]
    glrender batch SCENE.json --orbit N --out DIR

The driver (this module, no GL) reads the jobs (batch_jobs.py), skips on
`--resume` those whose manifest record is ok with files that decode, and hands
the rest to an engine: local worker processes (`LocalPool`, each a
`python -m glrender.batch_worker` with its own GL context and scene cache) or
Ray actors (batch_ray.py). A worker that dies (a crash in the driver, the
kernel's OOM killer) or passes `--job-timeout` is recorded as failed/timeout
and replaced; the batch goes on. Exit code: 0 all ok, 2 some bad input, 1 some
failed or timed out (the worst wins: 1 over 2).
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

from .batch_jobs import Job, orbit_jobs, read_jobs
from .batch_manifest import Manifest, is_complete, read_records
from .batch_progress import Progress
from .errors import SceneError
from .files import remove_stale_temporaries
from .output_paths import UsageError, check_writable

EXIT_FOR_STATUS = {"ok": 0, "bad-input": 2, "failed": 1, "timeout": 1}
_SEVERITY = {0: 0, 2: 1, 1: 2}
# Measured on this 2-core machine (bench/batch.py, bench/README.md "Batch": a 64-view TreeScene orbit at
# 320x240, shared load): one worker with two llvmpipe threads was the fastest (1.07x the single-process
# API; two workers 0.76-0.93x): a second worker pays its own start (+1.8 s CPU: imports, scene load,
# shader compiles) and gains only where a core is free, and two llvmpipe threads cost no more CPU than one.
# So: one worker per two cores, two llvmpipe threads each.
DEFAULT_THREADS_PER_WORKER = 2


def default_workers() -> int:
    return max(1, (os.cpu_count() or 1) // DEFAULT_THREADS_PER_WORKER)


def worst_exit(statuses) -> int:
    return max((EXIT_FOR_STATUS[s] for s in statuses), key=lambda code: _SEVERITY[code], default=0)


def _package_root() -> str:
    return str(Path(__file__).resolve().parent.parent)


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class _Slot:
    """One local worker process and the job it is rendering."""

    def __init__(self, index: int, pool: LocalPool):
        self.name = f"local-{index}"
        self.pool = pool
        self.proc: subprocess.Popen | None = None
        self.job: Job | None = None
        self.started = 0.0

    def start(self):
        self.proc = subprocess.Popen(
            self.pool.command(self.name), stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=self.pool.env
        )

    def wait_ready(self):
        """Block until the worker has imported and made its GL context (a line "ready"), or died."""
        if self.proc is not None and self.proc.stdout is not None:
            self.proc.stdout.readline()  # EOF if it died: its first job then finds it gone

    def send(self, job: Job):
        if self.proc is None:
            self.start()
            self.wait_ready()
        line = (json.dumps(job.to_dict()) + "\n").encode()
        try:
            self._write(line)
        except OSError:  # it died while idle (the OOM killer?): a fresh one takes the job
            self.stop(kill=True)
            self.start()
            self.wait_ready()
            self._write(line)
        self.job, self.started = job, time.monotonic()

    def _write(self, line: bytes):
        assert self.proc is not None and self.proc.stdin is not None
        self.proc.stdin.write(line)
        self.proc.stdin.flush()

    def lost(self, status: str, reason: str) -> dict:
        """The record of the job this worker was on when it died or was killed; the worker is gone."""
        job = self.job
        assert job is not None
        record: dict = {"name": job.name, "scene": job.scene, "status": status, "outputs": {}}
        record.update(seconds=round(time.monotonic() - self.started, 4), worker=self.name)
        record.update(error=f"{job.where}: {reason}; the worker was restarted", camera=None, job=job.key())
        self.stop(kill=True)
        return record

    def stop(self, kill: bool = False):
        proc, self.proc, self.job = self.proc, None, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL if kill else signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        for stream in (proc.stdin, proc.stdout):
            try:
                if stream is not None:
                    stream.close()
            except OSError:  # a pipe to a dead worker
                pass


class LocalPool:
    """`workers` worker processes on this machine, LP_NUM_THREADS=`threads` each."""

    def __init__(
        self,
        out_dir: Path,
        workers: int,
        threads: int | None,
        backend=None,
        allow_outside_paths=False,
        job_timeout: float | None = None,
    ):
        self.out_dir, self.backend, self.allow_outside_paths = out_dir, backend, allow_outside_paths
        self.job_timeout = job_timeout
        self.env = dict(os.environ)
        self.env["PYTHONPATH"] = os.pathsep.join(p for p in (_package_root(), self.env.get("PYTHONPATH")) if p)
        if threads is not None:
            self.env["LP_NUM_THREADS"] = str(threads)
        self.slots = [_Slot(i, self) for i in range(workers)]

    def command(self, worker: str) -> list:
        command = [sys.executable, "-m", "glrender.batch_worker", "--out", str(self.out_dir), "--worker", worker]
        if self.backend:
            command += ["--backend", self.backend]
        return command + (["--allow-outside-paths"] if self.allow_outside_paths else [])

    def run(self, jobs: list, on_record) -> None:
        pending = deque(jobs)
        try:
            starting = self.slots[: len(jobs)]
            for slot in starting:  # in parallel; the job timeout counts from a worker's ready line
                slot.start()
            for slot in starting:
                slot.wait_ready()
            while pending or any(s.job for s in self.slots):
                for slot in self.slots:
                    if slot.job is None and pending:
                        slot.send(pending.popleft())
                self._collect(on_record)
        finally:
            for slot in self.slots:
                slot.stop()

    def _collect(self, on_record) -> None:
        busy = [s for s in self.slots if s.job is not None and s.proc is not None]
        wait = 1.0
        if self.job_timeout is not None:
            wait = min([wait] + [max(0.0, s.started + self.job_timeout - time.monotonic()) for s in busy])
        readable, _, _ = select.select([s.proc.stdout for s in busy if s.proc and s.proc.stdout], [], [], wait)
        for slot in busy:
            if slot.proc is not None and slot.proc.stdout is not None and slot.proc.stdout in readable:
                line = slot.proc.stdout.readline()
                if line:
                    slot.job = None
                    on_record(json.loads(line))
                else:
                    code = slot.proc.wait()
                    on_record(slot.lost("failed", f"the worker crashed ({_describe_exit(code)}) on this job"))
            elif self.job_timeout is not None and time.monotonic() - slot.started > self.job_timeout:
                on_record(slot.lost("timeout", f"took longer than --job-timeout {self.job_timeout:g} s"))


def make_engine(args, out_dir: Path):
    if args.engine == "ray":
        from .batch_ray import RayPool

        return RayPool(
            out_dir,
            args.workers,
            args.threads,
            args.backend,
            args.allow_outside_paths,
            args.job_timeout,
            args.ray_address,
        )
    return LocalPool(out_dir, args.workers, args.threads, args.backend, args.allow_outside_paths, args.job_timeout)


def plan_resume(jobs: list, out_dir: Path, resume: bool) -> tuple:
    """(jobs to run, records kept): on resume, jobs whose ok record has files that decode are kept."""
    if not resume:
        return jobs, []
    records = read_records(out_dir / "manifest.jsonl")
    kept = [records[j.name] for j in jobs if j.name in records and is_complete(records[j.name], j, out_dir)]
    done = {r["name"] for r in kept}
    return [j for j in jobs if j.name not in done], kept


def run_batch(jobs: list, out_dir: Path, args, engine, stream=None) -> int:
    """Run the jobs into out_dir on `engine` as `args` (the CLI's options) say; the exit code."""
    stream = stream or sys.stderr
    out_dir.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out_dir)
    todo, kept = plan_resume(jobs, out_dir, args.resume)
    manifest = Manifest(out_dir, kept)
    progress = Progress(len(todo), len(kept), live=not args.quiet and stream.isatty(), stream=stream)
    run_id = time.strftime("%Y%m%dT%H%M%S") + f"-{os.getpid()}"
    statuses = [r["status"] for r in kept]

    def on_record(record: dict) -> None:
        record["run"] = run_id
        manifest.append(record)
        statuses.append(record["status"])
        if record["status"] != "ok" and not args.quiet:
            stream.write(("\n" if progress.live else "") + f"{record['name']}: {record['status']}: {record['error']}\n")
        progress.add(record["status"])

    try:
        if todo:
            engine.run(todo, on_record)
    except KeyboardInterrupt:
        progress.finish(out_dir, interrupted=True)
        raise
    finally:
        manifest.close()
        remove_stale_temporaries(out_dir)
    progress.finish(out_dir)
    return worst_exit(statuses)


def jobs_from_args(args) -> list:
    outputs = tuple(args.outputs)
    if args.orbit is not None:
        return orbit_jobs(args.input, args.orbit, outputs, tuple(args.overrides))
    if args.overrides:
        raise UsageError('--set applies to an --orbit sweep; a jobs file gives each job its own "set"')
    return read_jobs(args.input, outputs)


def run_from_cli(args) -> int:
    try:
        if args.out.exists() and not args.out.is_dir():
            raise UsageError(f"--out {args.out}: is not a folder")
        check_writable(args.out / "manifest.jsonl")
        jobs = jobs_from_args(args)
        engine = make_engine(args, args.out)
    except UsageError as exc:
        print(f"glrender batch: {exc}", file=sys.stderr)
        return 2
    except SceneError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return 2
    return run_batch(jobs, args.out, args, engine)
