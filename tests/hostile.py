"""Running CLI commands on hostile input in a child process, with its time and peak memory measured.

`run_batch(argvs)` runs each argv through `glrender.cli.main` (or, for
``["check", path]``, validate's checks with a shared AssetCache) in ONE child
process (imports and GL start-up are paid once), each under an alarm of
CASE_SECONDS, with the child's address space limited to ADDRESS_LIMIT (so a
mistake fails the test instead of swapping the machine). It returns one
`Outcome` per argv and the child's peak resident set size (ru_maxrss from
wait4), which bounds every case's peak.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASE_SECONDS = 30
PEAK_RSS_LIMIT = 2 << 30
ADDRESS_LIMIT = 12 << 30  # llvmpipe reserves address space well beyond what it touches

_DRIVER = r"""
import contextlib, io, json, signal, sys, time
from glrender import cli

def _alarm(*_):
    raise TimeoutError("case ran past its time limit")

def _check(path):
    # validate's checks (mesh headers only), as cmd_validate does them
    from glrender.budget import check_resources
    from glrender.errors import SceneError
    from glrender.limits import DEFAULT_DRIVER_LIMITS
    from glrender.scene_loader import load_scene

    try:
        scene = load_scene(path, assets=_ASSETS, mesh_headers_only=True)
        problems = check_resources(scene, DEFAULT_DRIVER_LIMITS)
    except SceneError as exc:
        problems = exc.problems
    print("\n".join(problems), file=sys.stderr)
    return 2 if problems else 0

from glrender.assets import AssetCache
_ASSETS = AssetCache()
signal.signal(signal.SIGALRM, _alarm)
out = []
for argv in json.loads(sys.stdin.read()):
    err, std = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    signal.alarm(int(sys.argv[1]))
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
            rc = _check(argv[1]) if argv[0] == "check" else cli.main(argv)
    except SystemExit as exc:
        rc = exc.code
    except BaseException as exc:
        rc = f"raised {type(exc).__name__}: {exc}"
    finally:
        signal.alarm(0)
    out.append({"rc": rc, "stderr": err.getvalue(), "stdout": std.getvalue(), "seconds": time.perf_counter() - start})
with open("/proc/self/status") as status:  # this process's own high-water mark (see run_batch)
    peak = next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmHWM:"))
sys.__stdout__.write(json.dumps({"outcomes": out, "peak": peak}))
"""


@dataclass
class Outcome:
    rc: object
    stderr: str
    stdout: str
    seconds: float


def _limit_address_space():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_LIMIT, ADDRESS_LIMIT))


def run_batch(argvs: list[list[str]], env: dict | None = None) -> tuple[list[Outcome], int]:
    """(an Outcome per argv, the child's peak RSS in bytes).

    The peak is the child's VmHWM, not wait4's ru_maxrss: Linux carries the forking parent's
    resident size into the child's ru_maxrss at exec, so under a pytest process of 1.3 GB a
    child that touched 300 MB would report 1.3 GB."""
    child_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    with tempfile.TemporaryFile() as err_file:
        proc = subprocess.Popen(
            [sys.executable, "-c", _DRIVER, str(CASE_SECONDS)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=err_file,
            env=child_env,
            cwd=ROOT,
            preexec_fn=_limit_address_space,
        )
        assert proc.stdin is not None and proc.stdout is not None
        timer = threading.Timer(CASE_SECONDS * len(argvs) + 60, proc.kill)
        timer.start()
        try:
            proc.stdin.write(json.dumps(argvs).encode())
            proc.stdin.close()
            stdout = proc.stdout.read()
            _, status, _usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)
        err_file.seek(0)
        stderr = err_file.read().decode(errors="replace")
    assert proc.returncode == 0, stderr[-3000:]
    report = json.loads(stdout)
    return [Outcome(**o) for o in report["outcomes"]], report["peak"]


def assert_located_refusal(outcome: Outcome, source: str, *fragments: str) -> None:
    """Exit 2, each stderr line a located message about `source`, naming each fragment, no traceback."""
    assert outcome.rc == 2, (outcome.rc, outcome.stderr[-2000:])
    assert "Traceback" not in outcome.stderr and "Warning" not in outcome.stderr, outcome.stderr
    lines = [line for line in outcome.stderr.splitlines() if line]
    assert lines and all(line.startswith(f"{source}: ") for line in lines), outcome.stderr
    for fragment in fragments:
        assert fragment in outcome.stderr, (fragment, outcome.stderr)
    assert outcome.seconds < CASE_SECONDS
