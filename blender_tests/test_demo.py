"""The demo script runs the whole pipeline headless: estimate, .blend, JSON and a render."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import re
from pathlib import Path

import bpy
import numpy as np
import pytest
from mathutils import Vector

from addon import results

REPO = Path(__file__).resolve().parents[1]
SIZE = 128  # small and few samples, so it stays quick; still a few pixels per marker
ESTIMATE_KEYS = {
    "confidence", "markers", "off_scan", "fiducials", "transform", "checks", "cleanup", "warnings",
    "timings_ms",
}


@pytest.fixture(scope="module")
def demo():
    spec = importlib.util.spec_from_file_location("fidmark_demo", REPO / "demo" / "demo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def demo_out(demo, tmp_path_factory):
    """The demo run once for james with the default (mocap) markers: its output directory and
    what it printed."""
    scan = demo.DEFAULT_SCAN  # james, placed by the setup script
    if not scan.is_file():
        pytest.skip(f"menpo3d james scan not found at {scan} (run the setup script)")
    out = tmp_path_factory.mktemp("demo") / "demo"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = demo.main(["--scan", str(scan), "--out", str(out),
                            "--samples", "4", "--size", str(SIZE)])
    assert status == 0, printed.getvalue()
    return out, printed.getvalue()


def test_demo_writes_blend_markers_and_render(demo_out):
    out, printed = demo_out
    for name in ("scan.blend", "markers.json", "render.png"):
        assert (out / name).is_file(), name
        assert str(out / name) in printed
    assert not (out / "scan.blend1").exists()
    assert re.search(r"placed 58 mocap markers \(confidence (0\.\d\d|1\.00), ", printed), printed
    assert "estimate stages (ms): cleanup" in printed


def test_markers_json_is_the_estimate(demo_out):
    out, _ = demo_out
    estimate = json.loads((out / "markers.json").read_text())
    assert set(estimate) == ESTIMATE_KEYS
    assert len(estimate["markers"]) == 58
    assert len({m["name"] for m in estimate["markers"]}) == 58
    for marker in estimate["markers"]:
        assert {"name", "position", "face", "face_vertices", "vertex", "confidence"} <= set(marker)
    assert estimate["transform"]["success"] is True
    assert 0.0 < estimate["transform"]["confidence"] <= 1.0
    assert {"cleanup", "align", "fiducials", "markers", "total"} <= set(estimate["timings_ms"])


def test_blend_holds_the_scan_with_its_marker_empties_and_vertex_groups(demo, demo_out):
    out, _ = demo_out
    estimate = json.loads((out / "markers.json").read_text())
    names = [m["name"] for m in estimate["markers"]]

    bpy.ops.wm.open_mainfile(filepath=str(out / "scan.blend"))
    bpy.context.view_layer.update()
    scan = bpy.data.objects["james"]
    assert scan.type == "MESH"
    assert (len(scan.data.vertices), len(scan.data.polygons)) == (6393, 12228)
    assert bpy.context.scene.camera is not None
    assert any(img.packed_file is not None for img in bpy.data.images)  # texture travels along
    assert demo.RENDER_COLLECTION not in bpy.data.collections  # spheres were for the render

    collection = results.result_collection(scan)
    assert collection is not None
    empties = [o for o in collection.objects if o.type == "EMPTY"]
    assert sorted(e[results.MARKER_KEY] for e in empties) == sorted(names)
    assert len([o for o in bpy.data.objects if o.type == "EMPTY"]) == 58
    by_name = {e[results.MARKER_KEY]: e for e in empties}
    size = np.linalg.norm(np.ptp([m["position"] for m in estimate["markers"]], axis=0))
    for marker in estimate["markers"]:
        empty = by_name[marker["name"]]
        assert empty.name == marker["name"]
        assert empty.parent == scan
        on_triangle = min(marker["face_vertices"]) >= 0
        assert empty.parent_type == ("VERTEX_3" if on_triangle else "OBJECT")
        expected = scan.matrix_world @ Vector(marker["position"])
        assert (empty.matrix_world.translation - expected).length < 1e-4 * size, marker["name"]

    summary = scan[results.RESULT_KEY]
    assert summary["markers"] == 58 and summary["marker_set"] == "mocap"
    assert list(summary["vertex_groups"]) == names
    assert [g.name for g in scan.vertex_groups] == names
    for marker in estimate["markers"][:5]:
        group = scan.vertex_groups[marker["name"]]
        assert group.weight(marker["vertex"]) == 1.0


def test_render_is_a_picture_of_the_face_with_the_markers(demo, demo_out):
    out, _ = demo_out
    path = out / "render.png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = bpy.data.images.load(str(path))
    assert tuple(image.size) == (SIZE, SIZE)
    pixels = np.empty(SIZE * SIZE * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    rgb = pixels.reshape(SIZE, SIZE, 4)[..., :3]

    background = rgb[0, 0]
    differs = np.abs(rgb - background).max(axis=-1) > 0.15
    assert 0.15 < differs.mean() < 0.95  # the face fills much of the frame, not all of it
    assert rgb[differs].std() > 0.05     # and it is not one flat colour
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    rows, columns = np.nonzero((g > r + 0.15) & (g > b + 0.15))  # nothing on a face is this green
    assert len(rows) > 150                # 58 spheres, a few pixels each at this size
    assert np.ptp(rows) > SIZE / 3 and np.ptp(columns) > SIZE / 3  # all over the face


def test_demo_takes_either_marker_set(demo):
    assert demo.parse_args([]).markers == "mocap"
    assert demo.parse_args(["--markers", "ibug68"]).markers == "ibug68"
    with pytest.raises(SystemExit):
        demo.parse_args(["--markers", "nope"])


def test_demo_reports_a_missing_scan(demo, tmp_path, capsys):
    assert demo.main(["--scan", str(tmp_path / "nope.obj"), "--out", str(tmp_path / "o")]) == 2
    assert "no scan at" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_demo_refuses_parallel_up_and_front(demo, james_obj, tmp_path, capsys):
    out = tmp_path / "o"
    assert demo.main(["--scan", str(james_obj), "--out", str(out),
                      "--up=+y", "--front=-y"]) == 2
    assert "parallel" in capsys.readouterr().err
    assert not out.exists()
