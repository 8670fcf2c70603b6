"""The studies and the recommender: the quick study runs and writes its charts and tables, its
numbers say what the theory says, and ``recommend`` gives the answers known for simple scenes."""
from __future__ import annotations

import csv

import pytest

from pyraster import study
from pyraster.study import CostModel, ShadingScene, hidden, recommend, recommend_depth
from pyraster.study import depth as depth_study
from pyraster.study.recommender import DEPTH_CHOICES


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    return out, study.run(out, quick=True, log=lambda *a: None)


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_quick_study_writes_every_chart_and_table(quick):
    out, results = quick
    assert set(results) == set(study.STUDIES)
    for name, res in results.items():
        assert not any(n.startswith("failed") for n in res.notes), (name, res.notes)
        for ext in ("csv", "md", "png"):
            p = out / f"{name}.{ext}"
            assert p.is_file() and p.stat().st_size > 0, p
        md = (out / f"{name}.md").read_text()
        assert "python -m pyraster.study --quick" in md and "machine:" in md and "date:" in md
    assert "shading.png" in (out / "index.md").read_text()


def test_quick_study_numbers(quick):
    out, _ = quick
    sh = _rows(out / "shading.csv")
    err = {(r["method"], int(r["triangles"])): float(r["mean"]) for r in sh}
    assert err[("phong", 1280)] < err[("gouraud", 1280)] < err[("flat", 1280)]
    assert err[("phong", 1280)] < err[("phong", 80)] / 5
    assert any(r["pareto"] == "True" for r in sh)
    dp = _rows(out / "depth.csv")
    assert all(abs(float(r["measured"]) - float(r["exact"])) <= 0.02 for r in dp)
    assert all(float(r["measured"]) == 0.0 for r in dp if r["method"] == "reversed-Z")
    ip = _rows(out / "interpolation.csv")
    assert all(float(r["max_texels"]) < 1e-4 for r in ip if r["mode"] == "perspective")
    assert max(float(r["max_texels"]) for r in ip if r["mode"] == "affine") > 1.0
    fl = {r["filter"]: float(r["far_mean"]) for r in _rows(out / "filtering.csv")}
    assert fl["trilinear"] < fl["bilinear"] and fl["trilinear"] < fl["nearest"]
    hs = {(r["scene"], r["method"]): r for r in _rows(out / "hidden.csv")}
    for scene in ("cycle", "pierce"):  # no order of whole triangles is right; splitting is
        assert float(hs[(scene, "painter sort")]["wrong"]) > 0.01, scene
        assert float(hs[(scene, "painter exact")]["wrong"]) <= 1e-3, scene
        assert hs[(scene, "painter exact")]["cycles"] != "()", scene


def test_hidden_study_scenes_are_what_they_claim():
    pos, col = hidden.cycle_scene()  # three bars of two triangles, each bar its own colour
    assert pos.shape == (18, 3) and len({tuple(c) for c in col}) == 3


# ----------------------------------------------------------------------------------------------
# recommend: scenes where the answer is known

SCENE = ShadingScene(64, 64)
COUNTS = (80, 320, 1280, 5120)


@pytest.fixture(scope="module")
def cost():
    return CostModel.calibrate(SCENE, (80, 1280, 5120), repeat=2)


def test_loose_tolerance_needs_the_coarsest_mesh(cost):
    rec = recommend(SCENE, 0.05, triangle_counts=COUNTS, cost=cost)
    assert rec.met and rec.triangles == 80  # every method meets it at 80 triangles
    assert rec.predicted_error <= 0.05 and rec.predicted_ms > 0


def test_a_small_highlight_needs_phong(cost):
    # Gouraud cannot show a highlight a few pixels wide between vertices 1/10 of the sphere apart:
    # its highlight error stays above 0.1 up to 5120 triangles, Phong's falls below at 320.
    rec = recommend(SCENE, 0.1, metric="interior_max", triangle_counts=COUNTS, cost=cost)
    assert (rec.method, rec.triangles) == ("phong", 320), str(rec)
    gouraud = [c for c in rec.candidates if c["method"] == "gouraud"]
    assert len(gouraud) == len(COUNTS) and not any(c["meets"] for c in gouraud)


def test_the_cheapest_candidate_wins_under_the_cost_model():
    # tolerance met by flat and Gouraud at 5120 and Phong at 1280 (see the shading study)
    tri_bound = CostModel({"flat": 0.0, "gouraud": 0.0, "phong": 0.0},
                          {"flat": 1e-3, "gouraud": 1e-3, "phong": 1e-3})
    rec = recommend(SCENE, 0.003, triangle_counts=COUNTS, cost=tri_bound)
    assert (rec.method, rec.triangles) == ("phong", 1280)
    pixel_bound = CostModel({"flat": 1e-3, "gouraud": 2e-3, "phong": 1.0},
                            {"flat": 0.0, "gouraud": 0.0, "phong": 0.0})
    rec = recommend(SCENE, 0.003, triangle_counts=COUNTS, cost=pixel_bound)
    assert rec.method == "flat" and rec.predicted_error <= 0.003


def test_an_impossible_tolerance_is_reported_not_faked(cost):
    rec = recommend(SCENE, 1e-9, triangle_counts=(80, 320), cost=cost)
    assert not rec.met and rec.method is None
    assert "no candidate meets" in str(rec) and len(rec.candidates) == 6


def test_cost_model_fit_recovers_coefficients_and_keeps_them_non_negative():
    rows = [{"method": "phong", "fragments": f, "triangles": t, "ms": 2e-4 * f + 1e-5 * t}
            for f, t in ((1000, 80), (1100, 5000), (1050, 80000))]
    rows += [{"method": "flat", "fragments": 1000, "triangles": t, "ms": 3.0 - 1e-6 * t}
             for t in (80, 5000, 80000)]
    m = CostModel.fit(rows)
    assert m.per_fragment["phong"] == pytest.approx(2e-4) and m.per_triangle["phong"] == pytest.approx(1e-5)
    assert m.per_triangle["flat"] >= 0.0 and m.per_fragment["flat"] >= 0.0


@pytest.mark.parametrize("near,want", [(1.0, ("depth16", False)), (1e-2, ("depth24", False)),
                                       (1e-5, ("float32", True))])
def test_depth_recommendation_is_the_cheapest_that_measures_clean(near, want):
    """On the depth study's floors (0.01 apart, eye depths 11 to 24, far 100): the recommended
    set-up shows no z-fighting when rendered, and the next cheaper one does."""
    fmt, rev, risk = recommend_depth(near, 100.0, depth_study.SEPARATION, 11.0, 24.0)
    assert (fmt, rev) == want and risk == 0.0
    assert depth_study.measure(near, 100.0, fmt, rev, 48)["measured"] == 0.0
    choices = list(DEPTH_CHOICES)
    i = choices.index(want)
    if i > 0:
        cheaper = choices[i - 1]
        assert depth_study.measure(near, 100.0, cheaper[0], cheaper[1], 48)["measured"] > 0.5


def test_recommend_with_separation_chooses_a_depth_format_too(cost):
    rec = recommend(SCENE, 0.05, triangle_counts=COUNTS, cost=cost, near=1e-5, far=100.0,
                    separation=0.01)
    assert rec.depth_format == "float32" and rec.reversed_z
    rec = recommend(SCENE, 0.05, triangle_counts=COUNTS, cost=cost, near=1.0, far=100.0,
                    separation=0.01)
    assert rec.depth_format == "depth16"


def test_command_line_writes_the_named_study(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "pyraster.study", "--quick", "--only", "depth",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "depth: depth.csv, depth.md, depth.png" in p.stdout
    assert (tmp_path / "index.md").read_text().count("## ") == 1  # only what exists there
