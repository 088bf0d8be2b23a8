"""The "Estimate markers" button on real scans: an ICT FaceKit actor and james.

Scans are imported with Blender's own importer, so they arrive rotated (Y up in the file,
Z up in Blender) by their object transform; the tests move, turn and scale them further. The
markers must land where fidmark's estimate of the same mesh says, in the object's space.
"""

from __future__ import annotations

import json
import math

import bpy
import numpy as np
import pytest
from mathutils import Euler, Matrix, Vector

import fidmark

SCANS = ["ict_actor", "james"]


@pytest.fixture
def james(scan_from_file, james_obj):
    return scan_from_file(james_obj)


@pytest.fixture(params=SCANS)
def scan(request):
    return request.getfixturevalue(request.param)


def place_oddly(obj) -> None:
    """Move, turn and scale the object on top of the importer's own rotation."""
    obj.matrix_world = (Matrix.Translation((0.7, -1.2, 0.4))
                        @ Euler((0.2, -0.4, 0.9)).to_matrix().to_4x4()
                        @ Matrix.Diagonal((0.013, 0.013, 0.013, 1.0))
                        @ obj.matrix_world)


def own_estimate(addon, scan, markers: str = "mocap") -> fidmark.Estimate:
    """fidmark's estimate of the very arrays the add-on reads from the scan."""
    return fidmark.estimate(addon.transfer.to_fidmark(scan.data), markers=markers)


def marker_empties(addon, scan) -> dict[str, bpy.types.Object]:
    collection = addon.results.result_collection(scan)
    return {o[addon.results.MARKER_KEY]: o for o in collection.objects if o.type == "EMPTY"}


def world_of(obj, local: np.ndarray) -> np.ndarray:
    return np.array([obj.matrix_world @ Vector(p) for p in local])


def face_size(obj) -> float:
    """Bounding-box diagonal of the object in world units, the scale for tolerances."""
    corners = np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box])
    return float(np.linalg.norm(corners.max(axis=0) - corners.min(axis=0)))


def group_members(scan, name: str) -> dict[int, float]:
    index = scan.vertex_groups[name].index
    return {v.index: g.weight for v in scan.data.vertices for g in v.groups if g.group == index}


def scene_state() -> dict:
    """Everything an operator could leave behind: objects, transforms, parents, collections,
    vertex groups and custom properties."""
    bpy.context.view_layer.update()
    return {
        "objects": {o.name: (o.type, o.parent and o.parent.name, tuple(map(tuple, o.matrix_world)),
                             sorted(g.name for g in o.vertex_groups), sorted(o.keys()))
                    for o in bpy.data.objects},
        "collections": sorted(c.name for c in bpy.data.collections),
        "meshes": sorted(m.name for m in bpy.data.meshes),
    }


def test_markers_land_where_the_estimate_says_in_the_objects_space(addon, scan):
    place_oddly(scan)
    expected = own_estimate(addon, scan).markers
    bpy.ops.fidmark.estimate_markers()

    empties = marker_empties(addon, scan)
    names = [m["name"] for m in fidmark.Template.builtin().marker_sets[0]["markers"]]
    assert sorted(empties) == sorted(names) == sorted(expected.names)
    assert all(empties[name].name == name for name in names)  # nothing else claims the names
    tolerance = 1e-4 * face_size(scan)
    bpy.context.view_layer.update()
    world = np.array([empties[name].matrix_world.translation for name in expected.names])
    assert np.abs(world - world_of(scan, expected.positions)).max() < tolerance

    for i, name in enumerate(expected.names):
        empty = empties[name]
        assert empty.parent is scan
        if expected.faces[i] >= 0:
            assert empty.parent_type == "VERTEX_3"
            assert tuple(empty.parent_vertices) == tuple(expected.face_vertices[i])
        assert group_members(scan, name) == {int(expected.vertices[i]): 1.0}

    summary = scan["fidmark"]
    assert (summary["marker_set"], summary["markers"]) == ("mocap", len(names))
    assert sorted(summary["vertex_groups"]) == sorted(names)

    # The empties are the scan's children: they go where it goes.
    scan.matrix_world = Matrix.Rotation(math.radians(120), 4, "Y") @ scan.matrix_world
    bpy.context.view_layer.update()
    world = np.array([empties[name].matrix_world.translation for name in expected.names])
    assert np.abs(world - world_of(scan, expected.positions)).max() < tolerance


def test_marker_size_is_a_real_size_on_the_face(addon, james):
    bpy.context.scene.fidmark.marker_size = 0.005
    bpy.ops.fidmark.estimate_markers()
    empty = next(iter(marker_empties(addon, james).values()))
    # james is in millimetres (and the importer does not scale him): 5 mm is about 5 units
    assert 3.0 < empty.empty_display_size < 8.0


def test_markers_follow_the_face_when_a_shape_key_moves_it(addon, james):
    bpy.ops.fidmark.estimate_markers()
    empties = marker_empties(addon, james)
    bpy.context.view_layer.update()
    before = {n: np.array(e.matrix_world.translation) for n, e in empties.items()}

    james.shape_key_add(name="Basis")
    key = james.shape_key_add(name="lean")
    shift = Vector((4.0, -2.0, 3.0))  # scan units (mm), in the object's space
    rest = np.empty(len(key.data) * 3, dtype=np.float32)
    key.data.foreach_get("co", rest)
    key.data.foreach_set("co", (rest.reshape(-1, 3) + np.array(shift, dtype=np.float32)).ravel())
    key.value = 1.0

    moved = np.array(james.matrix_world.to_3x3() @ shift)
    bpy.context.view_layer.update()
    for name, empty in empties.items():
        if empty.parent_type == "VERTEX_3":
            assert np.allclose(empty.matrix_world.translation, before[name] + moved, atol=1e-3)


def test_ibug68_lands_near_the_true_landmarks_of_an_ict_actor(addon, ict_actor, neutral_obj):
    settings = bpy.context.scene.fidmark
    settings.marker_set, settings.output = "ibug68", "EMPTIES"
    bpy.ops.fidmark.estimate_markers()

    landmarks = json.loads((neutral_obj.parent / "meta.json").read_text())["landmarks_multipie68"]
    local = addon.transfer.vertex_positions(ict_actor.data)[landmarks]
    empties = marker_empties(addon, ict_actor)
    bpy.context.view_layer.update()
    to_local = ict_actor.matrix_world.inverted()
    found = np.array([to_local @ empties[f"ibug_{i:02d}"].matrix_world.translation
                      for i in range(68)])
    error_cm = np.linalg.norm(found - local, axis=1)  # the ICT mesh is in centimetres
    well_defined = [30, 36, 39, 42, 45, 48, 54]  # nose tip, eye corners, mouth corners
    assert error_cm[well_defined].mean() < 0.5
    assert error_cm[17:].mean() < 1.0


def test_running_again_replaces_the_previous_result(addon, james):
    bpy.ops.fidmark.estimate_markers()
    settings = bpy.context.scene.fidmark
    settings.marker_set, settings.output, settings.keep_clean_copy = "ibug68", "EMPTIES", True
    bpy.ops.fidmark.estimate_markers()

    fidmark_collections = [c for c in bpy.data.collections if "fidmark_scan" in c]
    assert len(fidmark_collections) == 1
    empties = [o for o in bpy.data.objects if o.type == "EMPTY"]
    assert sorted(o.name for o in empties) == [f"ibug_{i:02d}" for i in range(68)]
    assert len(james.vertex_groups) == 0  # the first run's groups are gone
    copies = [o for o in fidmark_collections[0].objects if o.type == "MESH"]
    assert [o.name for o in copies] == ["james (clean)"]
    assert copies[0].parent is james
    assert len(copies[0].data.vertices) == own_estimate(addon, james).clean_mesh.vertex_count

    bpy.ops.fidmark.clear_markers()
    assert [o.name for o in bpy.data.objects] == ["james"]
    assert "fidmark" not in james


def test_the_sidebar_switch_for_the_surface_fit_reaches_the_estimate(addon, james):
    settings = bpy.context.scene.fidmark
    settings.marker_set, settings.output = "ibug68", "EMPTIES"

    def world_markers() -> dict[str, np.ndarray]:
        assert bpy.ops.fidmark.estimate_markers() == {"FINISHED"}
        return {name: np.array(o.matrix_world.translation)
                for name, o in marker_empties(addon, james).items()}

    fitted = world_markers()
    settings.surface_fit = False
    alone = world_markers()
    moved = {name: float(np.linalg.norm(fitted[name] - alone[name])) for name in fitted}
    scale = face_size(james)
    assert np.median([moved[f"ibug_{i:02d}"] for i in range(17)]) > 0.005 * scale  # jaw line
    assert moved["ibug_30"] < 0.002 * scale  # the nose tip is its fiducial's either way


def test_undo_takes_the_whole_result_back(addon, james):
    before = scene_state()
    bpy.ops.ed.undo_push(message="before fidmark")
    bpy.ops.fidmark.estimate_markers("EXEC_DEFAULT", True)  # True: push an undo step, as the UI
    assert scene_state() != before
    bpy.ops.ed.undo()
    assert scene_state() == before
    assert "fidmark" not in bpy.data.objects["james"]


def add_cube():
    bpy.ops.mesh.primitive_cube_add()


def add_monkey():
    bpy.ops.mesh.primitive_monkey_add()


def add_empty_mesh():
    obj = bpy.data.objects.new("nothing", bpy.data.meshes.new("nothing"))
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj


def add_camera():
    bpy.ops.object.camera_add()


@pytest.mark.parametrize("make, message", [
    (add_cube, r"Cube: .*alignment needs at least"),  # 8 vertices: too few to align
    (add_monkey, r"Suzanne: this does not look like a face"),
    (add_empty_mesh, r"nothing: the mesh has no vertices"),
    (add_camera, r"the active object must be a mesh"),
], ids=["cube", "monkey", "empty-mesh", "camera"])
def test_a_failing_input_reports_and_leaves_the_scene_alone(addon, make, message):
    make()
    before = scene_state()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.fidmark.estimate_markers()
    assert scene_state() == before


def test_a_failing_rerun_keeps_the_previous_result(addon, james):
    bpy.ops.fidmark.estimate_markers()
    before = scene_state()
    bpy.context.scene.fidmark.marker_set = "no such set"
    with pytest.raises(RuntimeError, match="no such set"):
        bpy.ops.fidmark.estimate_markers()
    bpy.context.scene.fidmark.marker_set = "mocap"
    assert scene_state() == before


def test_a_saved_file_reopens_with_its_markers(addon, james, tmp_path):
    place_oddly(james)
    bpy.ops.fidmark.estimate_markers()
    bpy.context.view_layer.update()
    saved = {n: tuple(e.matrix_world.translation) for n, e in marker_empties(addon, james).items()}
    path = tmp_path / "markers.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))

    bpy.ops.wm.open_mainfile(filepath=str(path))
    james = bpy.data.objects["james"]
    empties = marker_empties(addon, james)
    bpy.context.view_layer.update()
    assert {n: tuple(e.matrix_world.translation) for n, e in empties.items()} == saved
    assert all(e.parent is james for e in empties.values())
    assert sorted(g.name for g in james.vertex_groups) == sorted(saved)
    assert james["fidmark"]["markers"] == len(saved)
