"""The render command as a new user tries it: output-path rules, stdout, exit codes, signals."""

import io
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import glrender
from glrender import cli
from scenes import sphere_scene

ROOT = Path(__file__).resolve().parent.parent


def write_scene(folder, name="scene.json"):
    data = sphere_scene({}, [{"type": "directional", "direction": [0, -1, -1]}], subdivisions=2, width=32, height=24)
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


def test_stats_json_prints_only_json(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert cli.main(["render", str(scene), "-o", str(tmp_path / "a.png"), "--stats-json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["passes_run"] >= 1
    assert f"{scene} -> {tmp_path / 'a.png'}" in captured.err


def test_dash_writes_the_png_to_stdout(tmp_path):
    scene = write_scene(tmp_path)
    result = subprocess.run(
        [sys.executable, "-m", "glrender.cli", "render", str(scene), "-o", "-", "--stats-json"],
        capture_output=True,
        cwd=tmp_path,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == 0, result.stderr
    image = np.asarray(Image.open(io.BytesIO(result.stdout)))
    reference = tmp_path / "ref.png"
    assert cli.main(["render", str(scene), "-o", str(reference), "-q"]) == 0
    assert np.array_equal(image, np.asarray(Image.open(reference)))
    assert not (tmp_path / "-").exists()
    assert json.loads(result.stderr.decode().split("\n", 1)[1])["passes_run"] >= 1  # stats went to stderr


@pytest.mark.parametrize(
    "output, message",
    [
        ("out.jpg", "expected a .png file, a folder"),
        ("/dev/null", "expected a .png file, a folder"),
        ("folder.png", "is a folder"),
        ("plain/x.png", "is not a folder"),
        ("/proc/self/x/y.png", "cannot write"),
        ("n" * 300 + ".png", "longer than 255 bytes"),
    ],
)
def test_output_path_mistakes_exit_2_with_a_message(tmp_path, capsys, output, message, monkeypatch):
    scene = write_scene(tmp_path)
    (tmp_path / "folder.png").mkdir()
    (tmp_path / "plain").write_text("a file")
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert cli.main(["render", str(scene), "-o", output]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert list((tmp_path / "folder.png").iterdir()) == []


def test_folder_rules_and_duplicate_names(tmp_path, capsys):
    a, b = write_scene(tmp_path / "a"), write_scene(tmp_path / "b")
    assert cli.main(["render", str(a), str(b), "-o", f"{tmp_path}/out/"]) == 2
    assert "would both write" in capsys.readouterr().err and not (tmp_path / "out").exists()
    c = write_scene(tmp_path / "b", "other.json")
    assert cli.main(["render", str(a), str(c), "-o", f"{tmp_path}/out/", "-q"]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["other.png", "scene.png"]
    assert cli.main(["render", str(a), "-o", str(tmp_path / "out"), "-q"]) == 0  # an existing folder
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("frames", ["0", "-3", "x"])
def test_frames_must_be_positive(tmp_path, capsys, frames):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["render", str(write_scene(tmp_path)), "--frames", frames])
    assert exit_info.value.code == 2 and ">= 1" in capsys.readouterr().err


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--version"])
    assert exit_info.value.code == 0 and capsys.readouterr().out.strip() == f"glrender {glrender.__version__}"


def test_sigterm_cleans_up_and_exits_143(tmp_path):
    scene = write_scene(tmp_path)
    out = tmp_path / "out" / "a.png"
    process = subprocess.Popen(
        [sys.executable, "-m", "glrender.cli", "render", str(scene), "-o", str(out), "--frames", "1000000"],
        stderr=subprocess.PIPE,
        cwd=ROOT,
    )
    time.sleep(2.0)  # importing and the first frames
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 143
    assert b"Traceback" not in err and b"interrupted" in err
    assert not out.parent.exists() or list(out.parent.iterdir()) == []
