"""`glrender batch`: parallel workers, the manifest, isolation of bad and crashing jobs, resume."""

import io
import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

from glrender import cli
from glrender.batch_progress import Progress
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from scenes import sphere_scene

ROOT = Path(__file__).resolve().parent.parent


def write_jobs(folder, count=24, extra=()):
    data = sphere_scene({"diffuse": [0.8, 0.5, 0.2]}, [{"type": "directional", "direction": [0, -1, -1]}])
    data["settings"].update(width=64, height=48)
    (folder / "ball.json").write_text(json.dumps(data))
    jobs = [
        {"scene": "ball.json", "name": f"f{i:02d}", "set": [f"camera.position=[{0.2 * i - 2},1,4]"]}
        for i in range(count)
    ]
    path = folder / "jobs.jsonl"
    path.write_text("".join(json.dumps(j) + "\n" for j in [*jobs, *extra]))
    return path, jobs


def records(out):
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


def test_24_jobs_on_two_workers_match_single_process_renders(tmp_path, gl_default, capsys):
    jobs_file, jobs = write_jobs(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["batch", str(jobs_file), "--out", str(out), "--workers", "2", "--outputs", "rgb,depth"]) == 0
    err = capsys.readouterr().err.splitlines()  # stderr is no terminal: the summary line only
    assert len(err) == 1 and err[0].startswith("batch: 24/24 jobs: 24 ok in "), err
    manifest = records(out)
    assert sorted(r["name"] for r in manifest) == [j["name"] for j in jobs]
    assert all(r["status"] == "ok" and r["error"] is None for r in manifest)
    assert {r["worker"] for r in manifest} == {"local-0", "local-1"}
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["manifest.jsonl"] + [f"{j['name']}{s}" for j in jobs for s in (".png", ".depth.npy")]
    )
    for job in jobs:  # each frame as the Python API renders the scene loaded with the job's overrides
        scene = load_scene(tmp_path / "ball.json", overrides=job["set"])
        with Renderer(scene, context=gl_default) as renderer:
            expected = renderer.render().srgb
        assert np.array_equal(np.asarray(Image.open(out / f"{job['name']}.png")), expected), job["name"]
        record = next(r for r in manifest if r["name"] == job["name"])
        position = np.array(record["camera"]["world_from_camera_opengl"])[:3, 3]
        assert np.allclose(position, scene.camera.position)


def test_bad_jobs_and_a_crashing_worker_are_recorded_and_the_rest_completes(tmp_path, monkeypatch):
    extra = [
        {"scene": "missing.json", "name": "no_scene"},
        {"scene": "ball.json", "name": "bad_set", "set": ['camera.fov_y="wide"']},
        {"scene": "ball.json", "name": "crash"},
        {"scene": "ball.json", "name": "hang"},
    ]
    jobs_file, jobs = write_jobs(tmp_path, 6, extra)
    monkeypatch.setenv("GLRENDER_BATCH_TEST_ABORT", "crash")
    monkeypatch.setenv("GLRENDER_BATCH_TEST_HANG", "hang")
    out = tmp_path / "out"
    code = cli.main(["batch", str(jobs_file), "--out", str(out), "--workers", "2", "--job-timeout", "2", "-q"])
    assert code == 1  # failed beats bad input
    by_name = {r["name"]: r for r in records(out)}
    assert len(by_name) == 10 and all(by_name[j["name"]]["status"] == "ok" for j in jobs)
    assert by_name["no_scene"]["status"] == "bad-input"
    assert by_name["no_scene"]["error"] == f"{jobs_file}:7: {tmp_path / 'missing.json'}: file not found"
    assert by_name["bad_set"]["status"] == "bad-input"
    assert by_name["bad_set"]["error"].startswith(f"{jobs_file}:8: {tmp_path / 'ball.json'}: camera.fov_y:")
    assert by_name["crash"]["status"] == "failed" and "SIGABRT" in by_name["crash"]["error"]
    assert by_name["hang"]["status"] == "timeout" and by_name["hang"]["seconds"] >= 2.0
    assert sorted(p.name for p in out.glob("*.png")) == [f"{j['name']}.png" for j in jobs]


def test_interrupt_at_a_random_job_then_resume_renders_only_what_was_missing(tmp_path):
    jobs_file, jobs = write_jobs(tmp_path)
    out = tmp_path / "out"
    stop_after = random.randrange(1, 12)
    command = [sys.executable, "-m", "glrender.cli", "batch", str(jobs_file), "--out", str(out), "--workers", "1"]
    driver = subprocess.Popen(command, stderr=subprocess.PIPE, cwd=ROOT)
    manifest = out / "manifest.jsonl"
    while not manifest.exists() or len(manifest.read_text().splitlines()) < stop_after:
        assert driver.poll() is None, f"finished before job {stop_after}"
        time.sleep(0.005)
    driver.send_signal(signal.SIGTERM)
    _, err = driver.communicate(timeout=30)
    assert driver.returncode == 143, err
    assert b"Traceback" not in err and b"batch interrupted" in err
    assert not list(out.glob(".*")), "temporary files left behind"
    first = records(out)
    done = {r["name"] for r in first}
    assert stop_after <= len(done) < 24, stop_after
    truncated = sorted(done)[0]  # a file that no longer decodes is rendered again
    (out / f"{truncated}.png").write_bytes((out / f"{truncated}.png").read_bytes()[:100])
    (out / ".f00.png.x1y2z3.glrender-tmp").write_bytes(b"left by a killed run")

    assert cli.main(["batch", str(jobs_file), "--out", str(out), "--workers", "2", "--resume", "-q"]) == 0
    second = records(out)
    assert sorted(r["name"] for r in second) == [j["name"] for j in jobs]  # one record per job
    rerun = {r["name"] for r in second if r["run"] != first[0]["run"]}
    assert rerun == {j["name"] for j in jobs} - done | {truncated}, stop_after
    assert not list(out.glob(".*"))
    reference = tmp_path / "reference"
    assert cli.main(["batch", str(jobs_file), "--out", str(reference), "--workers", "2", "-q"]) == 0
    for job in jobs:
        png = f"{job['name']}.png"
        assert np.array_equal(np.asarray(Image.open(out / png)), np.asarray(Image.open(reference / png)))


def test_jobs_file_problems_are_all_located_before_anything_renders(tmp_path, capsys):
    path = tmp_path / "jobs.jsonl"
    path.write_text(
        '{"scene": "a.json", "name": "x"}\n'
        "{not json\n"
        '{"scene": "a.json", "name": "x"}\n'
        '{"scene": "a.json", "colour": 1, "outputs": ["rgb", "alpha"]}\n'
        '{"name": "../up"}\n'
    )
    out = tmp_path / "out"
    assert cli.main(["batch", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f"{path}:2: not JSON:")
    assert err[1:] == [
        f'{path}:3: name "x" is already used on line 1',
        f'{path}:4: unknown key "colour" (known: scene, set, name, outputs)',
        f"{path}:4: outputs: expected a non-empty array of rgb, depth, hdr, camera, normal, segmentation",
        f"{path}:5: scene: required, a path to a scene file",
        f'{path}:5: name: "../up" is not a file name (letters, digits, _ - .)',
    ]
    assert not out.exists()


def test_orbit_circles_the_target_at_the_camera_distance_and_height(tmp_path):
    views = 4
    write_jobs(tmp_path, 1)
    out = tmp_path / "out"
    scene = tmp_path / "ball.json"
    outputs = ["--outputs", "camera,segmentation"]
    assert cli.main(["batch", str(scene), "--orbit", str(views), "--out", str(out), *outputs, "-q"]) == 0
    manifest = sorted(records(out), key=lambda r: r["name"])
    assert [r["name"] for r in manifest] == [f"ball_{k:04d}" for k in range(views)]
    eyes = np.array([np.array(r["camera"]["world_from_camera_opengl"])[:3, 3] for r in manifest])
    assert np.allclose(eyes[0], [0, 0, 4]) and np.allclose(eyes[:, 1], 0)  # view 0 is the scene's camera
    angles = np.degrees(np.arctan2(eyes[:, 0], eyes[:, 2]))
    assert np.allclose(np.hypot(eyes[:, 0], eyes[:, 2]), 4) and np.allclose(np.diff(angles) % 360, 360 / views)
    for r in manifest:  # every view looks at the target
        forward = -np.array(r["camera"]["world_from_camera_opengl"])[:3, 2]
        assert np.allclose(forward, -np.array(r["camera"]["world_from_camera_opengl"])[:3, 3] / 4)
    assert json.loads((out / "ball_0001.camera.json").read_text()) == manifest[1]["camera"]
    single = tmp_path / "single.png"  # view 0 is the scene's camera: the render command's mask
    assert cli.main(["render", str(scene), "-o", str(single), "--outputs", "segmentation", "-q"]) == 0
    mask = np.load(out / "ball_0000.segmentation.npy")
    assert np.array_equal(mask, np.load(tmp_path / "single.segmentation.npy")) and set(np.unique(mask)) == {-1, 0}


def test_ray_engine_renders_the_same_pixels_as_the_local_engine(tmp_path):
    jobs_file, jobs = write_jobs(tmp_path, 8)
    local, ray = tmp_path / "local", tmp_path / "ray"
    common = [str(jobs_file), "--workers", "2", "--outputs", "rgb,depth", "-q"]
    assert cli.main(["batch", *common, "--out", str(local)]) == 0
    assert cli.main(["batch", *common, "--out", str(ray), "--engine", "ray"]) == 0  # a local Ray of 2 CPUs
    manifest = {r["name"]: r for r in records(ray)}
    assert sorted(manifest) == [j["name"] for j in jobs]
    assert {r["worker"] for r in manifest.values()} == {"ray-0", "ray-1"}
    local_manifest = {r["name"]: r for r in records(local)}
    for job in jobs:
        name = job["name"]
        assert manifest[name]["status"] == "ok" and manifest[name]["camera"] == local_manifest[name]["camera"]
        assert manifest[name]["scene"] == str(tmp_path / "ball.json")
        assert np.array_equal(
            np.asarray(Image.open(ray / f"{name}.png")), np.asarray(Image.open(local / f"{name}.png"))
        )
        assert np.array_equal(np.load(ray / f"{name}.depth.npy"), np.load(local / f"{name}.depth.npy"))


def test_progress_bar_counts_and_summary():
    stream = io.StringIO()
    progress = Progress(4, 2, live=True, stream=stream)
    for status in ("ok", "failed", "ok", "ok"):
        progress.add(status)
    progress.finish("out")
    bar, summary = stream.getvalue().rsplit("\r", 1)[1].split("\n")[:2]
    assert bar.startswith("[" + "#" * 24 + "] 4/4 jobs, 1 not ok, ") and "ETA 0s" in bar
    assert summary.startswith("batch: 4/4 jobs: 3 ok, 1 failed, 2 already done in ")
    assert summary.endswith("manifest: out/manifest.jsonl")
