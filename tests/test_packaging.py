"""A plain `pip install .` must ship the GLSL files and the JSON Schema."""

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_wheel_contains_shaders_and_schema(tmp_path):
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
    )
    wheel = next(tmp_path.glob("glrender-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    sources = [
        p.relative_to(ROOT / "shaders").as_posix()
        for p in (ROOT / "shaders").rglob("*")
        if p.suffix in (".glsl", ".vert", ".frag", ".geom")
    ]
    assert sources
    missing = [s for s in sources if f"glrender/shaders/{s}" not in names]
    assert not missing, f"shaders not in the wheel: {missing}"
    assert "glrender/schema/scene-v1.schema.json" in names
    assert any(n.endswith("entry_points.txt") for n in names)
