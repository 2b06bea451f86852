"""The machine a run measured: GL renderer, CPU, threads, packages, git commit."""

from __future__ import annotations

import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def _version(dist):
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def _git(*args):
    if not (REPO_ROOT / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10, check=False)
        return out.stdout.strip() if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def machine_info(gl) -> dict:
    cpu = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        affinity = None
    ctx = gl.ctx
    info = {
        "gl_renderer": gl.renderer,
        "gl_version": gl.version,
        "gl_vendor": ctx.info.get("GL_VENDOR"),
        "backend": gl.backend,
        "cpu_model": cpu or platform.processor() or "unknown",
        "cpu_count": os.cpu_count(),
        "cpu_affinity": affinity,
        "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS", "(unset: llvmpipe uses one thread per core)"),
        "GALLIUM_DRIVER": os.environ.get("GALLIUM_DRIVER"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "packages": {
            name: _version(name)
            for name in (
                "glrender",
                "moderngl",
                "glcontext",
                "numpy",
                "scipy",
                "trimesh",
                "rtree",
                "Pillow",
                "matplotlib",
                "flip-evaluator",
            )
        },
        "git_commit": _git("rev-parse", "--short", "HEAD"),
        "git_dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
    }
    try:
        load = os.getloadavg()
        info["load_average_at_start"] = [round(v, 2) for v in load]
    except OSError:
        pass
    return info
