"""Every bad input of tests/bad_inputs.py against the add-on: the Estimate markers operator and
the headless command.

The operator must return CANCELLED with an ERROR report (bpy.ops raises it as a RuntimeError
saying "Error: ...", never a Python traceback), and leave everything as it was: objects,
meshes and their vertex positions, collections, vertex groups, custom properties, and the undo
history (no step of its own, the artist's steps still undo and redo). The headless command
must fail that scan with its message, write the others, and exit with status 1.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

import bad_inputs
import fidmark
from bad_inputs import FILE_CASES, SCAN_CASES, SCANS, TEMPLATE_CASES, TOO_BIG, Arrays, ScanCase

REPO = Path(__file__).resolve().parents[1]

IN_BLENDER = [case for case in SCAN_CASES if case.in_blender]


def scan_object(arrays: Arrays, name: str) -> bpy.types.Object:
    """The arrays as a mesh object, stored as given: Blender does not check a mesh it is
    handed through foreach_set, which is how a NaN or a polygon repeating a vertex can be in
    an artist's scene (some importers and scripts do the same)."""
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(arrays.positions))
    mesh.loops.add(len(arrays.corner_vert))
    mesh.polygons.add(len(arrays.loop_start))
    if len(arrays.positions):
        mesh.attributes["position"].data.foreach_set("vector", arrays.positions.ravel())
    if len(arrays.corner_vert):
        mesh.attributes[".corner_vert"].data.foreach_set(
            "value", arrays.corner_vert.astype(np.int32))
        mesh.polygons.foreach_set("loop_start", arrays.loop_start.astype(np.int32))
    mesh.update(calc_edges=True)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def mesh_digest(mesh: bpy.types.Mesh) -> str:
    """Every vertex position and corner of the mesh, bit for bit (NaN equals NaN here)."""
    digest = hashlib.sha256()
    for attribute in ("position", ".corner_vert"):
        if attribute in mesh.attributes:
            data = mesh.attributes[attribute].data
            field, dtype, width = (("vector", np.float32, 3) if attribute == "position"
                                   else ("value", np.int32, 1))
            values = np.empty(len(data) * width, dtype=dtype)
            data.foreach_get(field, values)
            digest.update(values.tobytes())
    return digest.hexdigest()


def scene_state() -> dict:
    """Everything a failed estimate could have touched."""
    bpy.context.view_layer.update()
    return {
        "objects": {o.name: (o.type, o.parent and o.parent.name, tuple(map(tuple, o.matrix_world)),
                             o.data and o.data.name, sorted(g.name for g in o.vertex_groups),
                             sorted(o.keys()), sorted(c.name for c in o.users_collection))
                    for o in bpy.data.objects},
        "collections": {c.name: sorted(o.name for o in c.objects) for c in bpy.data.collections},
        "meshes": {m.name: (len(m.vertices), len(m.polygons), mesh_digest(m))
                   for m in bpy.data.meshes},
        "active": bpy.context.view_layer.objects.active.name,
    }


def the_artists_scene(scan: bpy.types.Object) -> None:
    """Things of the artist's own that a failing estimate must leave alone: a vertex group on
    the scan, a custom property, a camera in a collection of its own."""
    scan.vertex_groups.new(name="artist's group")
    scan["take"] = 3
    bpy.ops.object.camera_add()
    camera = bpy.context.object
    shots = bpy.data.collections.new("shots")
    bpy.context.scene.collection.children.link(shots)
    shots.objects.link(camera)
    bpy.context.scene.collection.objects.unlink(camera)
    bpy.context.view_layer.objects.active = scan


def estimate_is_refused(message: str) -> None:
    """Run the operator as the button does (with an undo step if it finishes) and check the
    refusal: an ERROR report with the message, not a traceback."""
    with pytest.raises(RuntimeError) as caught:
        bpy.ops.fidmark.estimate_markers("EXEC_DEFAULT", True)
    text = str(caught.value)
    assert text.startswith("Error: ") and "Traceback" not in text, text
    assert re.search(message, text), text


def assert_undo_history_intact(moved: dict, before_move: dict) -> None:
    """The refused estimate added no undo step: one undo takes back the artist's own last step
    (moving the scan), and redo brings it back."""
    bpy.ops.ed.undo()
    assert scene_state() == before_move
    bpy.ops.ed.redo()
    assert scene_state() == moved


def refuse_in_a_scene(scan: bpy.types.Object, message: str) -> None:
    """The artist's scene around the scan, two undo steps of theirs, then the refused estimate
    on the scan: it must leave the scene and the history as they were."""
    the_artists_scene(scan)
    bpy.ops.ed.undo_push(message="the artist's scene")
    before_move = scene_state()
    scan.location.x += 0.25
    bpy.ops.ed.undo_push(message="move the scan")
    moved = scene_state()

    estimate_is_refused(message)
    assert scene_state() == moved
    assert_undo_history_intact(moved, before_move)


@pytest.mark.parametrize("case", IN_BLENDER, ids=[case.id for case in IN_BLENDER])
def test_the_operator_refuses_a_bad_scan_and_changes_nothing(addon, case: ScanCase):
    scan = scan_object(case.make(), case.id)
    refuse_in_a_scene(scan, rf"{case.id}: {case.refusal.message}")


@pytest.fixture
def builtin_json() -> str:
    return fidmark.Template.builtin().to_json()


@pytest.mark.parametrize("case", TEMPLATE_CASES, ids=[case.id for case in TEMPLATE_CASES])
def test_the_operator_refuses_a_bad_template_and_changes_nothing(addon, case, tmp_path,
                                                                 builtin_json):
    bpy.ops.mesh.primitive_monkey_add()  # any mesh: the template is refused before the scan
    bpy.context.scene.fidmark.template_path = str(case.write(tmp_path, builtin_json))
    refuse_in_a_scene(bpy.context.object, case.refusal.message)


def test_the_operator_refuses_an_unknown_marker_set_and_changes_nothing(addon):
    """Used to end in a Python traceback: fidmark.estimate raises ValueError for it."""
    bpy.ops.mesh.primitive_monkey_add()
    bpy.context.scene.fidmark.marker_set = "nope"
    refuse_in_a_scene(bpy.context.object, r"no marker set 'nope' \(it has: mocap, ibug68\)")


def assert_empties_at(addon, scan, expected, factor: float) -> dict:
    """The operator's empties on `scan` are the `expected` markers (fidmark.Points), `factor`
    times further out in the scan's own coordinates; returns them by name."""
    empties = {e.name: e for e in addon.results.result_collection(scan).objects
               if e.type == "EMPTY"}
    assert sorted(empties) == sorted(expected.names)
    bpy.context.view_layer.update()
    to_local = scan.matrix_world.inverted()
    local = np.array([to_local @ empties[n].matrix_world.translation for n in expected.names])
    bad_inputs.assert_same_markers_scaled(expected.positions, local, factor)
    return empties


def test_the_operator_on_a_face_1000x_too_big(addon, scan_from_file, neutral_obj):
    """Not bad input: the markers land where they do on the face in its own units, 1000x
    further out, and the empties are 1000x bigger (their size is a size on the face)."""
    scan = scan_from_file(neutral_obj)
    face = addon.transfer.to_fidmark(scan.data)
    big = bad_inputs.scaled(Arrays.of_mesh(face), TOO_BIG)
    scan.data.attributes["position"].data.foreach_set("vector", big.positions.ravel())
    scan.data.update()
    bpy.context.scene.fidmark.marker_size = 0.004
    bpy.ops.fidmark.estimate_markers()

    empties = assert_empties_at(addon, scan, fidmark.estimate(face).markers, TOO_BIG)
    # 4 mm on a face in 10 µm units (ICT is in centimetres): about 400 units.
    assert 300 < next(iter(empties.values())).empty_display_size < 500


def test_the_operator_on_a_face_wound_every_which_way(addon, scan_from_file, neutral_obj):
    """Not bad input either: a third of the scan's faces turned round in Blender (as merged
    scans come, their normals pointing in) get the markers the scan gets as it was."""
    import bmesh

    scan = scan_from_file(neutral_obj)
    expected = fidmark.estimate(addon.transfer.to_fidmark(scan.data)).markers
    mesh = bmesh.new()
    mesh.from_mesh(scan.data)
    picks = np.random.default_rng(3).random(len(mesh.faces)) < 1 / 3
    bmesh.ops.reverse_faces(mesh, faces=[f for f, p in zip(mesh.faces, picks) if p])
    mesh.to_mesh(scan.data)
    mesh.free()
    scan.data.update()
    bpy.ops.fidmark.estimate_markers()
    assert_empties_at(addon, scan, expected, 1.0)


def test_the_operator_on_a_face_as_a_triangle_soup(addon, scan_from_file, neutral_obj,
                                                    tmp_path):
    """An STL-style soup, imported as it is: the cleanup welds it back into the face."""
    face = fidmark.load(neutral_obj)
    path = tmp_path / "soup.obj"
    fidmark.Mesh(**bad_inputs.face_as_triangle_soup(Arrays.of_mesh(face)).kwargs()).save(path)
    scan = scan_from_file(path)
    assert len(scan.data.vertices) == 3 * face.triangle_count
    bpy.ops.fidmark.estimate_markers()
    assert_empties_at(addon, scan, fidmark.estimate(face).markers, 1.0)


def test_the_operator_on_polygons_repeating_a_vertex(addon, neutral_obj):
    """Quads written `a b b c` and zero-area triangles `a a b` in the artist's mesh (Blender
    keeps them as handed over): the markers the face gets without them."""
    face = fidmark.load(neutral_obj)
    scan_object(bad_inputs.with_repeated_vertices(Arrays.of_mesh(face)), "repeats")
    assert bpy.ops.fidmark.estimate_markers() == {"FINISHED"}
    assert_empties_at(addon, bpy.context.object, fidmark.estimate(face).markers, 1.0)


def test_the_operator_on_nan_vertices_no_face_uses(addon, neutral_obj):
    face = fidmark.load(neutral_obj)
    scan_object(bad_inputs.with_nan_vertices_no_face_uses(Arrays.of_mesh(face)), "nan-padded")
    assert bpy.ops.fidmark.estimate_markers() == {"FINISHED"}
    assert_empties_at(addon, bpy.context.object, fidmark.estimate(face).markers, 1.0)


@pytest.mark.parametrize("kind", sorted(bad_inputs.OTHER_PIECE))
def test_the_operator_warns_of_a_second_face(addon, neutral_obj, kind):
    """The markers go on one face, and the result says (in the sidebar's summary, which the
    operator's warning report repeats) how large the other piece is."""
    face = fidmark.load(neutral_obj)
    share, warning = bad_inputs.OTHER_PIECE[kind]
    arrays, _ = bad_inputs.beside_a_copy(Arrays.of_mesh(face), share)
    scan = scan_object(arrays, kind)
    assert bpy.ops.fidmark.estimate_markers() == {"FINISHED"}
    warnings = list(scan[addon.results.RESULT_KEY]["warnings"])
    assert len(warnings) == 1 and re.search(warning, warnings[0]), warnings
    empties = [e for e in addon.results.result_collection(scan).objects if e.type == "EMPTY"]
    assert len(empties) == len(fidmark.estimate(face).markers)


# --- the headless command -------------------------------------------------------------------


@pytest.fixture
def too_big_scan(neutral_obj, tmp_path) -> tuple[Path, fidmark.Mesh]:
    face = fidmark.load(neutral_obj)
    big = bad_inputs.scaled(Arrays.of_mesh(face), TOO_BIG)
    path = tmp_path / "scans" / "face-1000x.ply"
    path.parent.mkdir()
    fidmark.Mesh(**big.kwargs()).save(path)
    return path, face


def test_the_headless_command_fails_each_bad_scan_and_finishes_the_rest(
        addon, too_big_scan, tmp_path, capsys):
    """One batch of every bad scan and bad file, with one good scan in the middle (the face
    1000x too big, which is not bad): each bad one fails with its message, the good one is
    written, and the exit status says that some failed."""
    good, face = too_big_scan
    folder = good.parent
    bad = {case.write(folder): case.refusal_of_file for case in SCAN_CASES}
    bad |= {case.write(folder): case.refusal for case in FILE_CASES}
    scans = list(bad)
    scans.insert(len(scans) // 2, good)
    out = tmp_path / "out"

    status = addon.batch.command([*map(str, scans), "--out", str(out)])
    printed = capsys.readouterr()
    assert status == 1
    assert f"[{len(scans)}/{len(scans)}]" in printed.out
    assert f"1 of {len(scans)} scans done" in printed.out
    summary = printed.err.split("\n  failed: ")[-len(bad):]  # the summary's lines, in order
    for (path, refusal), line in zip(bad.items(), summary):
        assert str(path) in line and refusal.matches(line), line
    assert "Traceback" not in printed.err

    assert sorted(p.name for p in out.iterdir()) == ["face-1000x.blend", "face-1000x.json"]
    report = json.loads((out / "face-1000x.json").read_text())
    expected = fidmark.estimate(face).markers
    assert [m["name"] for m in report["markers"]] == expected.names
    bad_inputs.assert_same_markers_scaled(expected.positions,
                                          [m["position"] for m in report["markers"]], TOO_BIG)


@pytest.mark.parametrize("kind", sorted(bad_inputs.SAME_FACE))
def test_the_headless_command_on_the_same_face_stored_otherwise(addon, neutral_obj, tmp_path,
                                                                 kind):
    face = fidmark.load(neutral_obj)
    stored = bad_inputs.SAME_FACE[kind](Arrays.of_mesh(face))
    path = tmp_path / f"{kind}.ply"
    fidmark.Mesh(**stored.kwargs()).save(path)
    assert addon.batch.command([str(path), "--out", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / f"{kind}.json").read_text())
    expected = fidmark.estimate(face).markers
    assert [m["name"] for m in report["markers"]] == expected.names
    bad_inputs.assert_same_markers_scaled(expected.positions,
                                          [m["position"] for m in report["markers"]], 1.0)


def test_the_headless_command_warns_of_a_second_face(addon, neutral_obj, tmp_path, capsys):
    face = fidmark.load(neutral_obj)
    share, warning = bad_inputs.OTHER_PIECE["a-second-face"]
    arrays, _ = bad_inputs.beside_a_copy(Arrays.of_mesh(face), share)
    path = tmp_path / "two.ply"
    fidmark.Mesh(**arrays.kwargs()).save(path)
    assert addon.batch.command([str(path), "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out
    summary = printed.split("scans done")[-1]
    assert re.search(r"warning: two\.ply: .*" + warning, summary), printed
    report = json.loads((tmp_path / "out" / "two.json").read_text())
    assert len(report["warnings"]) == 1


def test_python_dash_m_exits_with_the_status(tmp_path):
    """The same from a shell, ``python -m addon``: status 1 for a scan that failed, 2 for a bad
    argument, and the reasons on stderr."""
    scan = SCANS["nan"].write(tmp_path)
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "blender")}
    for extra, status, reason in (
            ([], 1, rf"failed: {re.escape(str(scan))}: vertex 2 has a non-finite coordinate"),
            (["--markers", "nope"], 2, r"error: the template has no marker set 'nope'")):
        run = subprocess.run([sys.executable, "-m", "addon", str(scan), "--out",
                              str(tmp_path / "out"), *extra],
                             cwd=REPO, capture_output=True, text=True, timeout=300, env=env)
        assert run.returncode == status, run.stdout + run.stderr
        assert re.search(reason, run.stderr) and "Traceback" not in run.stderr, run.stderr
    assert not any((tmp_path / "out").glob("*")), "nothing written"


@pytest.mark.parametrize("case", TEMPLATE_CASES, ids=[case.id for case in TEMPLATE_CASES])
def test_the_headless_command_refuses_a_bad_template_before_any_scan(
        addon, case, tmp_path, builtin_json, capsys):
    """A bad --template would fail every scan the same way: it is a bad argument, said once
    (exit status 2), and nothing is read or written."""
    scan = tmp_path / "any.obj"
    scan.write_bytes(b"not even read")
    out = tmp_path / "out"
    template = case.write(tmp_path, builtin_json)
    status = addon.batch.command([str(scan), "--out", str(out), "--template", str(template)])
    printed = capsys.readouterr()
    assert status == 2
    assert case.refusal.matches(printed.err), printed.err
    assert "[1/1]" not in printed.out and not out.exists()


def test_the_headless_command_refuses_an_unknown_marker_set_before_any_scan(
        addon, tmp_path, capsys):
    scan = tmp_path / "any.obj"
    scan.write_bytes(b"not even read")
    status = addon.batch.command([str(scan), "--out", str(tmp_path / "out"), "--markers", "nope"])
    assert status == 2
    assert "no marker set 'nope' (it has: mocap, ibug68)" in capsys.readouterr().err
