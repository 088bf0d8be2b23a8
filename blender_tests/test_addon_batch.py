"""The headless command: many scans in, a .blend and a JSON file out for each."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
JSON_KEYS = {
    "scan", "blend", "confidence", "markers", "off_scan", "fiducials", "transform", "checks",
    "cleanup", "warnings", "timings_ms",
}


@pytest.fixture
def bad_scan(tmp_path) -> Path:
    path = tmp_path / "broken.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")  # a face that names a missing vertex
    return path


def check_outputs(out: Path, scan: Path, markers: int = 58) -> None:
    report = json.loads((out / f"{scan.stem}.json").read_text())
    assert JSON_KEYS <= report.keys()
    assert report["scan"] == str(scan)
    blend = out / f"{scan.stem}.blend"
    assert report["blend"] == {"file": blend.name,
                               "sha256": hashlib.sha256(blend.read_bytes()).hexdigest()}
    assert len(report["markers"]) == markers

    bpy.ops.wm.open_mainfile(filepath=str(out / f"{scan.stem}.blend"))
    obj = bpy.data.objects[scan.stem]
    empties = [o for o in bpy.data.objects if o.type == "EMPTY"]
    assert len(empties) == markers and all(e.parent is obj for e in empties)
    assert sorted(e.name for e in empties) == sorted(m["name"] for m in report["markers"])
    assert len(obj.vertex_groups) == markers


def test_batch_over_three_scans_survives_a_bad_one(addon, neutral_obj, james_obj, bad_scan,
                                                    tmp_path, capsys):
    out = tmp_path / "out"
    status = addon.batch.command([str(neutral_obj), str(bad_scan), str(james_obj),
                                  "--out", str(out)])
    printed = capsys.readouterr()
    assert status == 1
    assert "[3/3]" in printed.out
    assert "2 of 3 scans done" in printed.out
    assert str(bad_scan) in printed.err and "vertex" in printed.err
    assert sorted(p.name for p in out.iterdir()) == ["james.blend", "james.json",
                                                     "neutral.blend", "neutral.json"]
    check_outputs(out, neutral_obj)
    check_outputs(out, james_obj)


def test_batch_options_reach_the_estimate(addon, james_obj, tmp_path):
    out = tmp_path / "out"
    assert addon.batch.command([str(james_obj), "--out", str(out), "--markers", "ibug68",
                                "--output", "empties"]) == 0
    report = json.loads((out / "james.json").read_text())
    assert [m["name"] for m in report["markers"]] == [f"ibug_{i:02d}" for i in range(68)]
    bpy.ops.wm.open_mainfile(filepath=str(out / "james.blend"))
    assert len(bpy.data.objects["james"].vertex_groups) == 0


def test_batch_without_the_surface_fit_moves_the_markers_off_the_fiducials_only(addon, james_obj,
                                                                             tmp_path):
    def markers(*extra: str) -> dict[str, np.ndarray]:
        out = tmp_path / ("alone" if extra else "fitted")
        assert addon.batch.command([str(james_obj), "--out", str(out), "--markers", "ibug68",
                                    "--output", "empties", *extra]) == 0
        report = json.loads((out / "james.json").read_text())
        return {m["name"]: np.array(m["position"]) for m in report["markers"]}

    fitted, alone = markers(), markers("--no-surface-fit")
    moved = {name: float(np.linalg.norm(fitted[name] - alone[name])) for name in fitted}
    assert np.median([moved[f"ibug_{i:02d}"] for i in range(17)]) > 1.0  # jaw line, mm
    assert moved["ibug_30"] < 0.5  # the nose tip is its fiducial's either way


def test_bad_arguments_are_exit_status_2(addon, james_obj, tmp_path, capsys):
    twin = tmp_path / "james.obj"
    twin.write_bytes(james_obj.read_bytes())
    assert addon.batch.command([str(james_obj), str(twin), "--out", str(tmp_path)]) == 2
    assert "same name" in capsys.readouterr().err
    assert addon.batch.command([str(james_obj)]) == 2  # no --out
    assert not list(tmp_path.glob("*.blend"))


def test_the_same_command_runs_with_python_dash_m(james_obj, tmp_path):
    """From the repository, with the bpy module and no Blender install: python -m addon."""
    out = tmp_path / "out"
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "blender")}
    run = subprocess.run([sys.executable, "-m", "addon", str(james_obj), "--out", str(out)],
                         cwd=REPO, capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "1 of 1 scans done" in run.stdout
    assert (out / "james.blend").is_file() and (out / "james.json").is_file()


def test_an_interrupted_batch_leaves_finished_scans_whole_and_no_partial_files(
        addon, neutral_obj, james_obj, tmp_path, monkeypatch):
    """Ctrl-C during the second scan's JSON write: the first scan's outputs are complete, the
    second's JSON is absent (not cut short) and no temporary file is left behind."""
    out = tmp_path / "out"
    real_replace = os.replace
    calls = []

    def interrupted_second_time(source, target):
        calls.append(target)
        if len(calls) == 2:
            raise KeyboardInterrupt
        real_replace(source, target)

    monkeypatch.setattr(addon.batch.os, "replace", interrupted_second_time)
    with pytest.raises(KeyboardInterrupt):
        addon.batch.command([str(neutral_obj), str(james_obj), "--out", str(out)])
    monkeypatch.undo()
    assert sorted(p.name for p in out.iterdir()) == ["james.blend", "neutral.blend", "neutral.json"]
    check_outputs(out, neutral_obj)


def test_atomic_write_keeps_the_previous_file_when_it_fails(addon, tmp_path, monkeypatch):
    target = tmp_path / "scan.json"
    target.write_text("previous\n")
    monkeypatch.setattr(addon.batch.os, "replace", lambda *_: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError, match="disk full"):
        addon.batch.write_text_atomically(target, "new\n")
    assert target.read_text() == "previous\n"
    assert [p.name for p in tmp_path.iterdir()] == ["scan.json"]


def test_outputs_land_through_links_never_on_what_is_not_a_file(addon, james_obj, tmp_path,
                                                                capsys):
    """A link at an output is followed (its target written, the link kept); a folder where
    the JSON goes fails that scan with the reason; --out naming a file is a bad argument; a
    partial file a killed batch left is removed."""
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "kept.json").write_text("old\n")
    (out / "james.json").symlink_to(tmp_path / "kept.json")
    # Partial files are written beside the link's target; no process has this pid.
    stale = tmp_path / ".kept.json.4000000000.partial"
    stale.write_text("left by a killed batch")
    assert addon.batch.command([str(james_obj), "--out", str(out)]) == 0
    assert (out / "james.json").is_symlink()
    assert json.loads((tmp_path / "kept.json").read_text())["scan"] == str(james_obj)
    assert not stale.exists()

    (out / "james.json").unlink()
    (out / "james.json").mkdir()
    assert addon.batch.command([str(james_obj), "--out", str(out)]) == 1
    assert "james.json: it exists and is not a regular file" in capsys.readouterr().err

    assert addon.batch.command([str(james_obj), "--out", str(tmp_path / "kept.json")]) == 2
    assert "it exists and is not a folder" in capsys.readouterr().err
