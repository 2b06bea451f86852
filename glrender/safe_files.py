"""Reading files that a scene names, as a service reading untrusted uploads must.

- `read_regular(path, max_bytes)`: only a regular file (no FIFO, device,
  folder or socket: opened without blocking, then checked with fstat), at
  most `max_bytes`;
- `inflate(data, method, cap)`: zlib, gzip and bzip2 streams decompressed in
  steps, stopping with `FileRefused` as soon as the output passes `cap`
  (a bomb never reaches the allocator);
- `unzip(data, cap)`: the members of a zip archive, their total capped alike;
- `confined(base, name, allow_outside)`: a sub-asset's path, refused when it
  resolves outside the scene's folder (symlinks resolved).

All refusals raise `FileRefused`, a ValueError whose message says why.
"""

from __future__ import annotations

import bz2
import io
import os
import stat
import zipfile
import zlib
from pathlib import Path

from .limits import MAX_ASSET_FILE_BYTES, MAX_INFLATED_BYTES, format_bytes

_CHUNK = 1 << 20
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


class FileRefused(ValueError):
    """A file that glrender will not read (not a regular file, too big, outside the folder)."""


def file_kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def read_regular(path: str | os.PathLike, max_bytes: int = MAX_ASSET_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most `max_bytes`; FileRefused otherwise (OSError if unreadable)."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(path, flags)
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise FileRefused(f"not a regular file ({file_kind(info.st_mode)})")
        if info.st_size > max_bytes:
            raise FileRefused(f"file too large: {format_bytes(info.st_size)} (the limit is {format_bytes(max_bytes)})")
        chunks, total = [], 0
        while chunk := os.read(fd, _CHUNK):
            total += len(chunk)
            if total > max_bytes:  # grew while being read
                raise FileRefused(f"file too large: over {format_bytes(max_bytes)}")
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def check_regular(path: str | os.PathLike) -> str | None:
    """Why `path` is not a readable regular file (None when it is); never opens it."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return "file not found"
    except OSError as exc:
        return f"cannot read file: {exc.strerror or exc}"
    except ValueError as exc:  # a NUL byte
        return f"unusable path: {exc}"
    if not stat.S_ISREG(info.st_mode):
        return f"not a regular file ({file_kind(info.st_mode)})"
    return None


def _too_big(cap: int, what: str) -> FileRefused:
    return FileRefused(f"{what} inflates beyond {format_bytes(cap)} (a decompression bomb?)")


def _inflate_zlib(data: bytes, wbits: int, cap: int, what: str) -> bytes:
    out = bytearray()
    while data:
        stream = zlib.decompressobj(wbits)
        pending = data
        while pending and not stream.eof:
            out += stream.decompress(pending, cap + 1 - len(out))
            if len(out) > cap:
                raise _too_big(cap, what)
            pending = stream.unconsumed_tail
        if not stream.eof:
            out += stream.flush()
            if len(out) > cap:
                raise _too_big(cap, what)
            if wbits & 16 == 0:  # zlib: a truncated stream is an error
                raise FileRefused(f"{what} is truncated")
            break
        data = stream.unused_data if wbits & 16 else b""  # gzip: further members
    return bytes(out)


def _inflate_bz2(data: bytes, cap: int, what: str) -> bytes:
    out = bytearray()
    while data:
        stream = bz2.BZ2Decompressor()
        pending = data
        while not stream.eof:
            out += stream.decompress(pending, cap + 1 - len(out))
            pending = b""
            if len(out) > cap:
                raise _too_big(cap, what)
            if stream.needs_input:
                raise FileRefused(f"{what} is truncated")
        data = stream.unused_data
    return bytes(out)


def inflate(data: bytes, method: str, cap: int = MAX_INFLATED_BYTES, what: str = "the file") -> bytes:
    """Decompress `data` ("zlib", "gzip" or "bz2") to at most `cap` bytes; FileRefused beyond."""
    try:
        if method == "bz2":
            return _inflate_bz2(data, cap, what)
        return _inflate_zlib(data, {"zlib": zlib.MAX_WBITS, "gzip": 16 + zlib.MAX_WBITS}[method], cap, what)
    except (zlib.error, OSError, EOFError) as exc:
        raise FileRefused(f"{what} is not valid {method} data: {exc}") from None


def unzip(data: bytes, cap: int = MAX_INFLATED_BYTES, what: str = "the archive") -> dict[str, bytes]:
    """The files of a zip archive by name, read in steps with their total capped at `cap`."""
    members: dict[str, bytes] = {}
    total = 0
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            for info in archive.infolist():
                if info.is_dir():
                    continue
                parts = bytearray()
                with archive.open(info) as member:
                    while chunk := member.read(min(_CHUNK, cap + 1 - total)):
                        parts += chunk
                        total += len(chunk)
                        if total > cap:
                            raise _too_big(cap, what)
                members[info.filename] = bytes(parts)
    except (zipfile.BadZipFile, zlib.error, NotImplementedError, EOFError, RuntimeError) as exc:
        raise FileRefused(f"{what} is not a readable zip archive: {exc}") from None
    return members


def confined(base: Path, name: str, allow_outside: bool = False) -> Path:
    """The path `name` (relative to `base`, or absolute) resolved; FileRefused when it leaves `base`."""
    try:
        target = (base / name).resolve()
    except (OSError, ValueError, RuntimeError) as exc:  # NUL byte, name too long, link loop
        raise FileRefused(f"unusable path {name!r}: {getattr(exc, 'strerror', None) or exc}") from None
    if not allow_outside and not target.is_relative_to(base.resolve()):
        raise FileRefused(f"path {name!r} is outside the scene's folder")
    return target
