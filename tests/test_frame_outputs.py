"""Dataset outputs: metric depth against a CPU ray cast, the camera record against the projection."""

import json

import numpy as np
from PIL import Image

from glrender import cli
from glrender.frame_outputs import intrinsics_matrix, metric_depth
from glrender.reference import camera_rays, project_to_window, raycast_instances
from glrender.scene_loader import load_scene
from scenes import sphere_scene

CAMERA = {"position": [0.7, 1.1, 3.2], "target": [0.1, -0.2, 0.0], "up": [0, 1, 0], "fov_y": 50, "near": 0.5, "far": 20}


def _render(tmp_path, outputs, camera=CAMERA, size=(80, 60)):
    data = sphere_scene({}, [{"type": "directional", "direction": [0, -1, -1]}], subdivisions=5, camera=camera)
    data["settings"].update(width=size[0], height=size[1])
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    assert cli.main(["render", str(path), "-o", str(tmp_path / "f.png"), "--outputs", outputs, "-q"]) == 0
    return load_scene(path)


def test_metric_depth_matches_ray_cast_distances(tmp_path):
    scene = _render(tmp_path, "depth")
    depth = np.load(tmp_path / "f.depth.npy")
    assert depth.shape == (60, 80) and depth.dtype == np.float32
    hit = raycast_instances(scene, 80, 60)
    origins, dirs = camera_rays(scene.camera, 80, 60)
    forward = np.subtract(scene.camera.target, scene.camera.position)
    expected = hit["t"] * (dirs @ (forward / np.linalg.norm(forward)))  # distance along the view axis
    inside = np.isfinite(expected)
    # compare away from the silhouette, where one pixel may be covered by the rasterizer and not the ray
    near = lambda mask: mask | np.roll(mask, 1, 0) | np.roll(mask, -1, 0) | np.roll(mask, 1, 1) | np.roll(mask, -1, 1)
    interior, outside = ~near(~inside), ~near(inside)
    assert interior.sum() > 400 and outside.sum() > 1000
    assert np.max(np.abs(depth[interior] - expected[interior]) / expected[interior]) < 1e-5  # measured 1.9e-6
    assert np.all(depth[outside] == 0.0)


def test_metric_depth_with_an_infinite_far_plane():
    from glrender.transforms import perspective

    projection = perspective(np.tan(np.radians(30)), 4 / 3, 0.25, np.inf)
    distances = np.array([0.25, 1.0, 7.5, 300.0])
    clip = projection @ np.stack([np.zeros(4), np.zeros(4), -distances, np.ones(4)])
    window = (clip[2] / clip[3] + 1.0) / 2.0
    assert np.allclose(metric_depth(window, projection), distances, rtol=1e-5)
    assert metric_depth(np.array([1.0]), projection)[0] == 0.0


def test_camera_record_reproduces_projected_pixels(tmp_path):
    scene = _render(tmp_path, "camera", size=(96, 64))
    record = json.loads((tmp_path / "f.camera.json").read_text())
    assert not (tmp_path / "f.png").exists()  # only what was asked for
    K = intrinsics_matrix(record)
    cv = np.array(record["world_from_camera_opencv"])
    gl = np.array(record["world_from_camera_opengl"])
    points = np.random.default_rng(3).uniform(-1.5, 1.5, (200, 3))
    camera_points = (np.linalg.inv(cv) @ np.c_[points, np.ones(200)].T)[:3]
    assert np.all(camera_points[2] > 0)  # in front of the camera: OpenCV looks down +z
    uv = (K @ camera_points)[:2] / camera_points[2]
    row, col = project_to_window(scene.camera, 96, 64, points)[:2]  # GL's projection and viewport
    assert np.max(np.abs(uv[0] - col)) < 0.01 and np.max(np.abs(uv[1] - row)) < 0.01
    assert np.allclose(gl[:3, 3], scene.camera.position) and np.allclose(cv[:3, 3], scene.camera.position)
    # the eye ray of every pixel centre, from the intrinsics, is the reference's camera ray
    u, v = np.meshgrid(np.arange(96), np.arange(64))
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T @ cv[:3, :3].T
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    assert np.allclose(rays, camera_rays(scene.camera, 96, 64)[1], atol=1e-9)


def test_normals_and_segmentation_match_the_ray_cast(tmp_path):
    data = sphere_scene({}, [{"type": "directional", "direction": [0, -1, -1]}], subdivisions=5, camera=CAMERA)
    data["settings"].update(width=80, height=60)
    data["meshes"]["floor"] = {"primitive": "plane", "size": [6, 6]}
    data["nodes"].append({"name": "floor", "mesh": "floor", "material": "m", "translation": [0, -1.0, 0]})
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "f.png"
    assert cli.main(["render", str(path), "-o", str(out), "--outputs", "rgb,normal,segmentation", "-q"]) == 0
    normals, ids = np.load(tmp_path / "f.normal.npy"), np.load(tmp_path / "f.segmentation.npy")
    scene = load_scene(path)
    hit = raycast_instances(scene, 80, 60)
    same = lambda a: a & np.roll(a, 1, 0) & np.roll(a, -1, 0) & np.roll(a, 1, 1) & np.roll(a, -1, 1)
    for index in (-1, 0, 1):  # background, ball, floor: away from the edges between them
        region = same(hit["instance"] == index)
        assert region.sum() > 300 and np.all(ids[region] == index), index
    seen = same(hit["instance"] >= 0)
    eye_normals = hit["normal"] @ scene.camera.view_matrix()[:3, :3].T
    assert np.max(np.linalg.norm(normals[seen] - eye_normals[seen], axis=-1)) < 2e-3
    assert np.all(normals[ids == -1] == 0.0)
    # the extra pass changes nothing in the image
    plain = tmp_path / "plain.png"
    assert cli.main(["render", str(path), "-o", str(plain), "-q"]) == 0
    assert np.array_equal(np.asarray(Image.open(out)), np.asarray(Image.open(plain)))
