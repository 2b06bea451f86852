"""Batch jobs: a JSON-lines jobs file, or an orbit sweep of one scene (no GL here).

A jobs file holds one JSON object per line (blank lines are skipped):

    {"scene": "scenes/a.json", "set": ["camera.position=[0,2,5]"], "name": "frame_0001", "outputs": ["rgb", "depth"]}

`scene` is required (a path relative to the jobs file); `set` lists `--set`
overrides; `name` (default `<scene stem>_<line number, 4 digits>`) names the
output files and must be unique, made of letters, digits, `_`, `-` and `.`;
`outputs` defaults to the batch's `--outputs`. Every problem of the file is
reported at once, located as `jobs.jsonl:LINE: ...`, before anything renders.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SceneError
from .frame_outputs import OUTPUT_KINDS

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_KEYS = ("scene", "set", "name", "outputs")
_CAMERA_OVERRIDE = re.compile(r"^\s*camera(\s*$|[.\[])")


@dataclass(frozen=True)
class Job:
    name: str
    scene: str  # absolute path
    overrides: tuple = ()
    outputs: tuple = ("rgb",)
    where: str = ""  # "jobs.jsonl:3": where the job was written, for messages

    def key(self) -> str:
        """A digest of what the job renders: resume redoes a job whose description changed."""
        text = json.dumps([self.scene, list(self.overrides), list(self.outputs)])
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "scene": self.scene,
            "set": list(self.overrides),
            "outputs": list(self.outputs),
            "where": self.where,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Job:
        return cls(data["name"], data["scene"], tuple(data["set"]), tuple(data["outputs"]), data["where"])


def read_jobs(path: Path, default_outputs=("rgb",)) -> list:
    """The jobs of a jobs file; SceneError listing every located problem."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError([f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}"], str(path)) from None
    problems: list = []
    jobs: list = []
    names: dict = {}
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        where = f"{path}:{number}"
        job = _parse_job(where, line, path.parent, number, default_outputs, problems)
        if job is None:
            continue
        if job.name in names:
            problems.append(f"{where}: name {json.dumps(job.name)} is already used on line {names[job.name]}")
            continue
        names[job.name] = number
        jobs.append(job)
    if not jobs and not problems:
        problems.append(f"{path}: no jobs (one JSON object per line)")
    if problems:
        raise SceneError(problems, str(path))
    return jobs


def _parse_job(where, line, base: Path, number, default_outputs, problems):
    try:
        data = json.loads(line)
    except ValueError as exc:
        problems.append(f"{where}: not JSON: {exc}")
        return None
    if not isinstance(data, dict):
        problems.append(f"{where}: expected a JSON object, got {type(data).__name__}")
        return None
    before = len(problems)
    for key in data:
        if key not in _KEYS:
            problems.append(f"{where}: unknown key {json.dumps(key)} (known: {', '.join(_KEYS)})")
    scene = data.get("scene")
    if not isinstance(scene, str) or not scene:
        problems.append(f"{where}: scene: required, a path to a scene file")
    overrides = data.get("set", [])
    if not isinstance(overrides, list) or not all(isinstance(v, str) for v in overrides):
        problems.append(f'{where}: set: expected an array of "path=value" strings')
    outputs = data.get("outputs", list(default_outputs))
    if not isinstance(outputs, list) or not outputs or not all(v in OUTPUT_KINDS for v in outputs):
        problems.append(f"{where}: outputs: expected a non-empty array of {', '.join(OUTPUT_KINDS)}")
    name = data.get("name")
    if name is None and isinstance(scene, str):
        name = f"{Path(scene).stem}_{number:04d}"
    if not isinstance(name, str) or not _NAME.match(name):
        problems.append(f"{where}: name: {json.dumps(name)} is not a file name (letters, digits, _ - .)")
    if len(problems) > before or not isinstance(scene, str) or not isinstance(name, str):
        return None
    return Job(name, str((base / scene).resolve()), tuple(overrides), tuple(dict.fromkeys(outputs)), where)


def split_overrides(overrides) -> tuple:
    """(camera overrides, the rest): the first change only the view of a loaded scene."""
    camera = tuple(o for o in overrides if _CAMERA_OVERRIDE.match(o.partition("=")[0]))
    return camera, tuple(o for o in overrides if o not in camera)


def _scene_camera(scene_path: Path, overrides: tuple):
    """The scene's camera after the overrides, validated without loading the meshes (the workers do)."""
    from .scene_loader import FORMAT, load_scene

    try:
        camera_data = json.loads(scene_path.read_text(encoding="utf-8"))["camera"]
    except (OSError, ValueError, KeyError, TypeError):
        return load_scene(scene_path, overrides=overrides).camera  # raises the located problems
    data = {"format": FORMAT, "camera": camera_data}
    return load_scene(scene_path, data=data, overrides=split_overrides(overrides)[0]).camera


def orbit_jobs(scene_path: Path, count: int, outputs=("rgb",), overrides=()) -> list:
    """`count` views on a circle around the camera's target, at the camera's distance and height.

    The circle lies in the plane through the camera position perpendicular to
    the camera's up vector; view k is the camera position turned by 360 k / count
    degrees about the axis through the target along up (view 0 is the scene's own).
    """
    camera = _scene_camera(Path(scene_path), tuple(overrides))
    target, up = np.asarray(camera.target, float), np.asarray(camera.up, float)
    up = up / np.linalg.norm(up)
    offset = np.asarray(camera.position, float) - target
    height = up * float(offset @ up)
    radial = offset - height
    side = np.cross(up, radial)
    jobs = []
    for k in range(count):
        angle = 2.0 * math.pi * k / count
        position = target + height + radial * math.cos(angle) + side * math.sin(angle)
        text = json.dumps([round(float(v), 9) for v in position])
        jobs.append(
            Job(
                f"{Path(scene_path).stem}_{k:04d}",
                str(Path(scene_path).resolve()),
                (*overrides, f"camera.position={text}"),
                tuple(outputs),
                f"{scene_path} (orbit view {k})",
            )
        )
    return jobs
