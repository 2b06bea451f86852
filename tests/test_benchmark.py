"""The benchmark harness (glrender.bench): a CI smoke test of `--quick` at a tiny
resolution (the report is complete and well formed; no speed is asserted), and the
harness's own CPU references and arithmetic against independent ones."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from glrender import reference as R
from glrender.bench import configs, cost_model, outputs, plots, report
from glrender.bench import references as refs
from glrender.context import available_backends
from glrender.scene_loader import load_scene

ROOT = Path(__file__).resolve().parent.parent
TREESCENE = ROOT / "scenes" / "treescene.json"


def _treescene(p, size):
    base = json.loads(TREESCENE.read_text())
    return load_scene(TREESCENE, data=configs.scene_data(base, p, size))


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    if not available_backends():
        pytest.skip("no GL backend on this machine")
    # the harness imports the renderer and GL; the reference and arithmetic tests below need neither
    from glrender.bench.run import main

    out = tmp_path_factory.mktemp("bench")
    done = main(quick=True, size=(64, 48), out=out, progress=False, pyrender_python="")
    return out, done["results"]


def test_quick_writes_every_output(quick_run):
    out, _results = quick_run
    for name in ("results.json", "results.csv", "report.md"):
        assert (out / name).is_file(), name
    data = json.loads((out / "results.json").read_text())
    for key in ("machine", "floors", "records", "studies", "model", "table3", "headline", "skipped", "size"):
        assert key in data, key
    machine = data["machine"]
    for key in ("gl_renderer", "cpu_model", "cpu_count", "LP_NUM_THREADS", "packages"):
        assert machine.get(key) is not None, key
    assert data["size"] == [64, 48]


def test_every_configuration_has_raw_samples_or_a_reason(quick_run):
    _out, results = quick_run
    studies = {r["study"] for r in results["records"]}
    assert {"features", "optimisations"} <= studies
    for rec in results["records"]:
        if rec["status"] == "ok":
            assert len(rec["samples_ms"]) == rec["frames"] >= 2, rec["name"]
            assert rec["fps_min"] <= rec["fps_avg"] <= rec["fps_max"] * (1 + 1e-9), rec["name"]
            assert rec["ms_median"] > 0
        else:
            assert rec["status"] == "skipped" and rec.get("reason"), rec["name"]
    features = [r for r in results["records"] if r["study"] == "features"]
    assert {r["params"]["texturing"] for r in features} == {"bump", "texture", "none"}
    assert {r["params"]["lights"] for r in features} >= {1, 5}


def test_csv_has_the_columns(quick_run):
    out, results = quick_run
    with open(out / "results.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        assert reader.fieldnames == outputs.CSV_COLUMNS
    assert len(rows) == len(results["records"])
    for column in (
        "fps_avg",
        "fps_min",
        "fps_max",
        "ms_median",
        "python_share",
        "floor_ms",
        "ratio_to_nvidia",
        "wrong_shadow_pct",
        "color_mean_err",
        "flip",
    ):
        assert column in rows[0]
    assert any(r["ratio_to_nvidia"] for r in rows if r["status"] == "ok")


def test_report_has_every_section_and_its_images(quick_run):
    out, _results = quick_run
    text = (out / "report.md").read_text()
    for section in report.SECTIONS:
        assert f"\n## {section}\n" in text, section
    for study in ("shadow_map_size", "shadow_filter", "cascades", "shadow_volumes", "shading_rate", "brdf"):
        assert f"### {configs.STUDY_TITLES[study]}" in text, study
    for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (out / image).is_file(), image
    assert "pyrender" in text and "Skipped" in text
    assert "37.86" in text  # the paper's headline figure is reported against


def test_model_and_table3_are_computed(quick_run):
    _out, results = quick_run
    model = results["model"]["paper"]
    if model["status"] == "ok":
        assert isinstance(model["r2"], float) and model["r2"] <= 1.0 + 1e-9
        assert "per light" in model["coefficients"]
    assert set(results["table3"]) == {"ours", "paper_nvidia", "paper_ati", "published"}


# -- the harness's references and arithmetic ------------------------------------


def test_raster_hit_matches_the_ray_cast():
    scene = _treescene({"lights": 5}, (24, 18))
    mine = refs.raster_hit(scene, 24, 18)
    ref = R.raycast_instances(scene, 24, 18)
    assert np.array_equal(mine["instance"], ref["instance"])
    assert np.array_equal(mine["face"], ref["face"])
    hit = ref["instance"] >= 0
    assert np.allclose(mine["position"][hit], ref["position"][hit], atol=1e-9)
    assert np.allclose(mine["normal"][hit], ref["normal"][hit], atol=1e-9)
    assert np.allclose(mine["depth"], ref["depth"], atol=1e-9)


@pytest.mark.parametrize("kind", ["point", "sun"])
def test_fast_shadow_mask_matches_the_reference(kind):
    scene = _treescene({"lights": 5, "light_kind": kind}, (24, 18))
    hit = refs.raster_hit(scene, 24, 18)
    valid = hit["instance"] >= 0
    for light in scene.lights:
        fast = refs.shadow_mask_fast(scene, light, hit["position"], hit["geometric_normal"], valid)
        ref = R.shadow_mask(scene, light, hit["position"], hit["geometric_normal"], valid)
        assert np.array_equal(fast, ref), light.name


def test_cost_model_recovers_a_linear_law():
    truth = {
        "constant": 2.0,
        "per light": 3.0,
        "per light with shadow volumes": 1.5,
        "per light with shadow maps": 0.7,
        "texturing (fixed)": 4.0,
        "bump mapping (fixed)": 2.5,
        "stream vertex data (fixed)": 1.0,
        "stream vertex data per light": 0.25,
    }
    records = []
    for tex in ("bump", "texture", "none"):
        for n in (1, 2, 5):
            for sh in ("none", "volume", "map"):
                for vd in ("static", "stream"):
                    p = {"texturing": tex, "lights": n, "shadows": sh, "vertex_data": vd}
                    ms = sum(
                        truth[k] * x for k, x in zip(cost_model.MODEL_TERMS["paper"], cost_model.design(p, "paper"))
                    )
                    records.append({"study": "features", "status": "ok", "name": "x", "params": p, "ms_median": ms})
    fit = cost_model.fit_cost_model(records, "paper")
    assert fit["r2"] == pytest.approx(1.0)
    for k, v in truth.items():
        assert fit["coefficients"][k]["ms"] == pytest.approx(v, abs=1e-9)


def test_table3_definitions_on_the_papers_own_figures():
    nv = cost_model.relative_costs(cost_model.paper_times("nvidia"))
    assert nv["shadows_volume"] == pytest.approx((62.7 / 37.86 - 1) / 5)  # "13% x lights"
    assert nv["bump"] == pytest.approx(96.64 / 62.7 - 1)  # "55%"
    assert nv["texturing"] == pytest.approx(141.89 / 96.64 - 1)
    assert nv["vbo"] == pytest.approx(37.86 / 29.64 - 1)


def test_subdivision_keeps_the_surface():
    from glrender.geometry import build_primitive

    mesh = build_primitive("s", "sphere", {"radius": 1.0, "subdivisions": 2})
    fine = configs.subdivide(mesh, 2)
    assert fine.triangle_count == 16 * mesh.triangle_count

    def area(m):
        p = m.positions.astype(np.float64)[m.indices]
        return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()

    assert area(fine) == pytest.approx(area(mesh), rel=1e-6)


def test_pareto_front():
    pts = [(1, 5, "a"), (2, 3, "b"), (3, 4, "c"), (4, 1, "d")]
    assert [p[2] for p in plots.pareto_front(pts)] == ["a", "b", "d"]


def test_scene_configurations_validate():
    scene = _treescene(
        {
            "lights": 8,
            "shadows": "map",
            "shadow_map": {"size": 512, "filter": "pcf5"},
            "texturing": "texture",
            "model": "cook-torrance",
        },
        (64, 48),
    )
    assert len(scene.lights) == 8 and all(l.shadows == "map" for l in scene.lights)
    assert all(m.model == "cook-torrance" for m in scene.materials.values())
    sun = _treescene({"light_kind": "sun", "shadows": "map", "shadow_map": {"cascades": 3}}, (64, 48))
    assert [l.type for l in sun.lights] == ["directional"] and sun.lights[0].shadow_map.cascades == 3


def test_switches_are_render_options():
    """Every optimisation switch and accuracy variant is a RenderOptions change (no module global)."""
    for label, on, off, _where in configs.optimisation_switches():
        on_opts, off_opts = configs.render_options(on), configs.render_options(off)
        if "options" in on:
            assert on_opts != off_opts, label
            for name, value in on["options"].items():
                assert getattr(on_opts, name) == value, label
    for cfg in configs.optimisation_configs(False) + configs.accuracy_configs("shadow_volumes", False):
        assert "module_attr" not in cfg.params, cfg.name
        configs.render_options(cfg.params)
    with pytest.raises(TypeError):
        configs.render_options({"options": {"no_such_switch": True}})
