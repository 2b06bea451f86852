"""SIGINT and SIGTERM at any point of `glrender render` (start-up, context creation, shader
compilation, rendering, writing) end it cleanly: exit 130 / 143 (or 0 when it had finished), no
traceback or crash, nothing half-written left (issue 14; before the fix a SIGINT during shader
compilation segfaulted in about 1 of 12 trials: moderngl's C code calls Python helpers while
creating a program and does not check their result)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
TRIALS = 12
LAST_DELAY = 0.4  # seconds after start-up: a 160x120 showcase render on one core takes about 0.3 s


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has a SIGTERM handler yet (glrender's code has started; /proc's SigCgt)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            mask = next(int(line.split()[1], 16) for line in status if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(mask & (1 << (signal.SIGTERM - 1)))


def _signalled_render(out: Path, signum: int, delay: float) -> tuple[int, bytes]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "glrender.cli", "render", "scenes/showcase.json", "-o", str(out), "--size", "160x120"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    deadline = time.monotonic() + 20
    while proc.poll() is None and not _catches_sigterm(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.002)  # the interpreter's own start-up is Python's, not glrender's
    time.sleep(delay)
    if proc.poll() is None:
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


def test_signals_at_any_point_of_a_render_exit_cleanly(tmp_path):
    outcomes = []
    for trial in range(TRIALS):
        signum = signal.SIGINT if trial % 2 == 0 else signal.SIGTERM
        out = tmp_path / str(trial) / "out.png"
        code, err = _signalled_render(out, signum, LAST_DELAY * trial / (TRIALS - 1))
        left = sorted(p.name for p in out.parent.iterdir()) if out.parent.exists() else []
        outcomes.append((trial, signum.name, code, left))
        interrupted = 130 if signum == signal.SIGINT else 143
        assert code in (0, interrupted), (outcomes, err.decode(errors="replace")[-3000:])
        assert b"Traceback" not in err and b"Fatal Python error" not in err, err.decode(errors="replace")
        # Interrupted after the rename (closing the context), the image is whole; never a temporary.
        assert left == ["out.png"] if code == 0 else left in ([], ["out.png"]), outcomes
        if left:
            with Image.open(out) as image:
                image.load()
                assert image.size == (160, 120)
