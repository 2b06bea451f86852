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
from glrender.bench import configs, cost_model, outputs, plots, report, shader_edits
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
    assert set(results["table3"]) == {"ours", "ours_ci", "paper_nvidia", "paper_ati", "published"}
    for name, (lo, hi) in results["table3"]["ours_ci"].items():
        assert lo <= results["table3"]["ours"][name] <= hi, name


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


# -- what the report shows: pictures, intervals, honest axes --------------------

ACCURACY = ("shadow_map_size", "shadow_filter", "cascades", "shadow_volumes", "shading_rate", "brdf")


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n#", start + len(heading))
    return text[start : end if end > 0 else len(text)]


def test_report_shows_a_picture_per_study_and_the_headline(quick_run):
    out, results = quick_run
    text = (out / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)|\]\(([^)#]+\.png)\)", text)
    files = {a or b for a, b in links}
    assert files and all((out / f).is_file() for f in files), sorted(f for f in files if not (out / f).is_file())
    assert all(not Path(f).is_absolute() for f in files)
    summary = _section(text, "## Summary")
    assert "![the headline frame](headline.png)" in summary
    for study in ACCURACY:
        part = _section(text, f"### {configs.STUDY_TITLES[study]}")
        assert f"(sheet_{study}.png)" in part, study
    total = sum(p.stat().st_size for p in out.iterdir())
    assert total < 4_000_000, total
    assert str(ROOT) not in text and "Scene: `scenes/treescene.json`" in text


def test_contact_sheet_is_the_studys_frames(quick_run):
    """The sheet's tiles are crops of the frames the study scored: its width is one tile per setting plus
    the reference, and its lower-left tile (the cropped reference) is not blank."""
    from PIL import Image

    from glrender.bench import pictures

    out, results = quick_run
    rows = [r for r in results["studies"]["shadow_map_size"]["rows"] if r.get("status") == "ok"]
    sheet = np.asarray(Image.open(out / "sheet_shadow_map_size.png").convert("RGB"))
    w, h = results["accuracy_size"]
    x, y, cw, ch = pictures.crop_window(np.zeros((h, w)))
    scale = max(1, -(-pictures.MIN_TILE_WIDTH // cw))
    assert sheet.shape == (pictures.HEADER + 2 * ch * scale, (1 + len(rows)) * cw * scale, 3)
    assert sheet[pictures.HEADER + ch * scale :, : cw * scale].std() > 0


def test_cost_and_error_plots_start_at_zero_and_have_error_bars(quick_run):
    from matplotlib.container import ErrorbarContainer

    _out, results = quick_run
    plt = plots.pyplot()
    figures = plots.build_figures(results, plt)
    assert {"features", "table2", "table3", "savings", "passes", "penumbra", *ACCURACY} <= set(figures)
    shadows = {r["params"]["shadows"] for r in results["records"] if r["study"] == "features"}
    assert len(figures["features"].fig.axes) == len(shadows)  # quick mode has no shadow maps: no empty panel
    for name, plot in figures.items():
        for ax in plot.zero_axes:
            assert ax.get_ylim()[0] == 0.0, name
        for ax in plot.signed_axes:
            assert ax.get_ylim()[0] <= 0.0 <= ax.get_ylim()[1], name
        for ax in plot.fraction_axes:  # the penumbra profiles: a visible fraction, no timing to bar
            low, high = ax.get_ylim()
            assert low == 0.0 and high >= 1.0, name
        if name == "table2":
            assert any("[" in t.get_text() for t in plot.fig.axes[0].texts)  # intervals in the cells
        elif not plot.fraction_axes:
            assert plot.zero_axes or plot.signed_axes, name
            for ax in plot.zero_axes + plot.signed_axes:
                assert any(isinstance(c, ErrorbarContainer) for c in ax.containers), name
        for ax in plot.fig.axes:
            assert ax.has_data() or ax.images, name
        plt.close(plot.fig)


def test_quick_mode_warns_in_the_report_and_on_stderr(quick_run):
    import io

    from glrender.bench.run import warn_about_noise

    out, results = quick_run
    text = (out / "report.md").read_text()
    assert "> **Warning.** Quick mode" in _section(text, "## Summary")
    stream = io.StringIO()
    warn_about_noise(results, {"report": out / "report.md"}, stream)
    assert "warning: Quick mode" in stream.getvalue()
    for rec in results["records"]:
        if rec["status"] == "ok" and rec["study"] != "pyrender":
            lo, hi = rec["ms_median_ci"]
            assert lo <= rec["ms_median"] <= hi and len(rec["load_blocks"]) >= 1, rec["name"]


def test_median_interval_covers_the_median_and_narrows():
    from glrender.bench import spread

    rng = np.random.default_rng(3)
    few, many = rng.exponential(10.0, 9), rng.exponential(10.0, 900)
    lo_f, hi_f = spread.median_interval(few)
    lo_m, hi_m = spread.median_interval(many)
    assert lo_m <= 10.0 * np.log(2) <= hi_m  # the exponential's median
    assert hi_m - lo_m < (hi_f - lo_f) / 3


def test_noise_warnings_name_differences_within_their_spread():
    from glrender.bench import spread

    def row(label, ms, ci):
        return {"label": label, "status": "ok", "ms_median": ms, "ms_median_ci": ci}

    results = {
        "machine": {"cpu_count": 2},
        "records": [{"load_max": 1.5}, {"load_max": 2.5}],
        "savings": [
            {"switch": "a", "view": "default", "saving": 0.05, "interval": [-0.02, 0.1]},
            {"switch": "b", "view": "default", "saving": 0.30, "interval": [0.2, 0.4]},
        ],
        "table3": {"ours": {"bump": -0.27, "lights": 0.3}, "ours_ci": {"bump": [-0.5, 0.1], "lights": [0.2, 0.4]}},
        "studies": {"s": {"rows": [row("256", 3.0, [2.0, 4.0]), row("512", 3.5, [3.2, 3.8]), row("1024", 9, [8, 10])]}},
    }
    text = "\n".join(spread.noise_warnings(results))
    assert "saving of a " in text and "saving of b " not in text
    assert "`bump`" in text and "`lights`" not in text
    assert "256" in text and "1024" not in text
    assert "load average reached 2.5 on 2 cores" in text
    results["records"] = [{"load_max": 1.5}]
    assert "load average" not in "\n".join(spread.noise_warnings(results))


def test_crop_window_holds_the_differences():
    from glrender.bench import pictures

    weight = np.zeros((120, 160))
    weight[90:100, 130:150] = 1.0  # the only differences, near the lower right corner
    x, y, w, h = pictures.crop_window(weight)
    assert (w, h) == (64, 48)
    assert x <= 130 and x + w >= 150 and y <= 90 and y + h >= 100
    assert pictures.crop_window(np.zeros((120, 160)))[:2] == ((160 - 64) // 2, (120 - 48) // 2)


def test_shadow_error_image_colours_the_wrong_pixels():
    from glrender.bench import pictures

    ref_lit = np.zeros((4, 6), bool)
    ref_lit[:, :3] = True
    gl_lit = np.zeros((4, 6), bool)
    gl_lit[:, 1:4] = True
    valid = np.ones((4, 6), bool)
    off = np.ones((4, 6))
    frame, reference, error, weight = pictures.shadow_images(off * gl_lit, off, ref_lit, gl_lit, valid)
    assert (error[:, 0] == pictures.FALSE_SHADOW).all() and (error[:, 3] == pictures.FALSE_LIGHT).all()
    assert (weight > 0).sum() == 8 and (reference[:, :3] == 255).all() and (reference[:, 3:] == 0).all()


def test_peer_report_is_read_from_its_table(tmp_path):
    from glrender.bench.peer_report import read_peer_report

    (tmp_path / "REPORT.md").write_text(
        "# peers\n\nRun 2026 on a machine.\n\n## glrender FPS / peer FPS (higher is better)\n\ntext\n\n"
        "| configuration | glrender / VTK 9.7 | glrender / Panda3D 1.10 |\n|---|---|---|\n"
        "| 1 spot | **0.83** (0.82\u20130.85; 5/5) | **0.73** (0.71\u20130.79; 5/5) |\n"
        "| 5 points, volumes | - | **2.33** (2.25\u20132.43; 5/5) |\n\n## Frame times\n\n| a | b |\n|---|---|\n"
    )
    peers = read_peer_report(tmp_path)
    assert peers["peers"] == ["VTK 9.7", "Panda3D 1.10"]
    assert peers["rows"] == [
        {"config": "1 spot", "ratios": {"VTK 9.7": [0.83, 0.82, 0.85], "Panda3D 1.10": [0.73, 0.71, 0.79]}},
        {"config": "5 points, volumes", "ratios": {"Panda3D 1.10": [2.33, 2.25, 2.43]}},
    ]
    assert peers["image"] is None


def test_every_picture_the_committed_report_links_exists():
    """bench/RESULTS.md sits beside bench/results/: its links to the run's pictures are rewritten
    to point into that folder (bench/run.py), images and plain links alike."""
    results_md = Path(__file__).resolve().parent.parent / "bench" / "RESULTS.md"
    links = re.findall(r"\]\(([^)]+\.png)\)", results_md.read_text(encoding="utf-8"))
    assert links
    assert [link for link in links if not (results_md.parent / link).is_file()] == []


def test_shader_variants_edit_a_copy_and_refuse_an_edit_that_does_not_match_once(tmp_path):
    source = tmp_path / "shaders"
    (source / "include").mkdir(parents=True)
    (source / "a.frag").write_text("x = 1;\ny = 2;\ny = 2;\n")
    (source / "include" / "b.glsl").write_text("keep\n")
    tree = shader_edits.shader_tree(source, tmp_path / "variants", "one", [("a.frag", "x = 1;", "x = 3;")])
    assert (tree / "a.frag").read_text() == "x = 3;\ny = 2;\ny = 2;\n"
    assert (tree / "include" / "b.glsl").read_text() == "keep\n"
    assert (source / "a.frag").read_text().startswith("x = 1;")  # the source is untouched
    for old in ("y = 2;", "z = 0;"):  # twice, or not at all
        with pytest.raises(SystemExit, match="not found once"):
            shader_edits.shader_tree(source, tmp_path / "variants", f"bad{len(old)}{old[0]}", [("a.frag", old, "")])


def test_block_orders_rotate_and_alternate():
    orders = list(shader_edits.block_orders(["a", "b", "c"], 6))
    assert orders[:4] == [["a", "b", "c"], ["a", "c", "b"], ["c", "a", "b"], ["c", "b", "a"]]
    for position in range(3):  # over 2 x 3 blocks every name stands in every place twice
        assert sorted(order[position] for order in orders) == ["a", "a", "b", "b", "c", "c"]


def test_interleaved_times_pair_blocks_for_their_ratios():
    calls = []

    def timer(renderer, frames):
        calls.append(renderer)
        block = (len(calls) - 1) // 2
        return renderer * frames * (1 + block % 2)  # every other block slower, for both sides

    times = shader_edits.interleaved_times({"ref": 2.0, "half": 1.0}, timer, blocks=4, frames=3)
    assert len(calls) == 8 and len(times["ref"]) == len(times["half"]) == 4
    median, every = shader_edits.ratios_to(times, "ref")["half"]
    assert median == 0.5 and every == [0.5] * 4
