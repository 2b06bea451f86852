"""Output files: written whole or not at all, and the temporary files a killed run left.

`atomic_write(path, write)` writes through a hidden temporary file in the same
folder (`.NAME.XXXXXXXX.glrender-tmp`) and renames it over `path`. A process
killed with SIGKILL cannot remove its temporary file; `remove_stale_temporaries`
finds them by that suffix on the next run.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

TEMP_SUFFIX = ".glrender-tmp"


def _file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask  # mkstemp makes 0600; a normal file is 0666 - umask


def atomic_write(path: Path, write: Callable[[str], None]) -> None:
    """Call `write(tmp)` for a temporary file next to `path`, then rename it to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMP_SUFFIX)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data)

    atomic_write(path, write)


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Delete the temporary files of killed runs in `folder`; the paths removed."""
    removed = []
    if Path(folder).is_dir():
        for path in Path(folder).glob(f".*{TEMP_SUFFIX}"):
            try:
                path.unlink()
                removed.append(path)
            except FileNotFoundError:  # another process finished with it
                pass
    return removed
