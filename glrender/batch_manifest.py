"""`DIR/manifest.jsonl`: one record per finished job, appended as each job ends.

A record: name, scene, status (ok, bad-input, failed, timeout), outputs
(kind -> file name in DIR), seconds, worker, error (the located message, or
null), camera (frame_outputs.camera_record, or null), job (a digest of the
job's description) and run (which run of the batch wrote it). Records are
appended only after the job's files are complete. A resumed run first
rewrites the manifest with the records it keeps, so each job has one record.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .files import atomic_write_bytes
from .frame_outputs import file_decodes

MANIFEST = "manifest.jsonl"
STATUSES = ("ok", "bad-input", "failed", "timeout")


def read_records(path: Path) -> dict:
    """name -> the last record of each job; a torn last line (a killed run) is ignored."""
    records: dict = {}
    if not path.exists():
        return records
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and "name" in record:
            records[record["name"]] = record
    return records


def is_complete(record: dict, job, out_dir: Path) -> bool:
    """An ok record of this very job whose files all exist and decode."""
    if record.get("status") != "ok" or record.get("job") != job.key():
        return False
    outputs = record.get("outputs") or {}
    if set(outputs) != set(job.outputs):
        return False
    return all(file_decodes(out_dir / name, kind) for kind, name in outputs.items())


class Manifest:
    """Appends records to DIR/manifest.jsonl, one write and flush per record."""

    def __init__(self, out_dir: Path, keep: list):
        self.path = Path(out_dir) / MANIFEST
        text = "".join(json.dumps(r) + "\n" for r in keep)
        atomic_write_bytes(self.path, text.encode())
        self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (open for the whole batch)

    def append(self, record: dict) -> None:
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()
