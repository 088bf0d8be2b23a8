"""fidmark demo: markers estimated on a face scan in Blender, saved and rendered headless.

    .venv/bin/python demo/demo.py [--scan PATH] [--out DIR] [--markers mocap|ibug68]

The whole pipeline on one scan (by default james, from the menpo3d sdist, placed by the setup
script): fidmark reads the scan and says what it is; the scan becomes a Blender mesh object;
the add-on's own code (``addon/``: transfer, estimation, results, imported from this checkout)
estimates the markers and places them as the sidebar button does, one empty per marker
parented to the scan and one vertex group per marker; the scan is turned upright (the face
toward Blender's front view, as the alignment to the template says) and textured with the image
beside it; a camera and lights frame the face. Written into the output directory:

- ``scan.blend``    the scene: scan, marker empties, vertex groups, camera and lights;
- ``markers.json``  fidmark's estimate (``Estimate.to_json()``: markers, fiducials,
                    transform, cleanup, timings_ms), in the scan's own coordinates;
- ``render.png``    Cycles on the CPU: the face with a small sphere on every marker.

Empties do not render, so the spheres are added after scan.blend is saved, for the render
only: the .blend holds exactly what the add-on makes.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import bpy
import bmesh  # Blender's own module: importable once bpy is
import numpy as np
from mathutils import Matrix, Vector

import fidmark

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:  # the add-on's sources, as the package `addon`
    sys.path.insert(0, str(REPO))

from addon import estimation, results, transfer  # noqa: E402

DEFAULT_SCAN = REPO / ".cache" / "data" / "menpo3d" / "james.obj"
DEFAULT_OUT = REPO / "out" / "demo"
TEXTURE_SUFFIXES = (".jpg", ".jpeg", ".png")
MARKER_SETS = ("mocap", "ibug68")
SPHERE_RADIUS = 0.003  # metres on the face: a 6 mm marker
SPHERE_COLOUR = (0.0, 0.9, 0.2)
RENDER_COLLECTION = "render markers"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scan", type=Path, default=DEFAULT_SCAN, help="OBJ or PLY face scan")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory")
    parser.add_argument("--markers", default="mocap", choices=MARKER_SETS,
                        help="the template's marker set to place (default: mocap)")
    parser.add_argument("--samples", type=int, default=24, help="Cycles samples per pixel")
    parser.add_argument("--size", type=int, default=640, help="render width and height (px)")
    axes = ["+x", "-x", "+y", "-y", "+z", "-z"]
    parser.add_argument("--up", default="auto", choices=["auto", *axes],
                        help="the scan's up axis (default: from the alignment to the template)")
    parser.add_argument("--front", default="auto", choices=["auto", *axes],
                        help="the way the face looks (default: from the alignment)")
    return parser.parse_args(argv)


# --- fidmark side -----------------------------------------------------------------------------


def describe(info: dict) -> str:
    """fidmark's info() as a few lines a person can read."""
    lo, hi = np.array(info["bbox_min"]), np.array(info["bbox_max"])
    size = hi - lo
    fmt = lambda v: "(" + ", ".join(f"{x:.1f}" for x in v) + ")"  # noqa: E731
    return "\n".join([
        f"  vertices        {info['vertices']:,}",
        f"  faces           {info['faces']:,} ({info['triangles']:,} triangles, "
        f"{info['corners']:,} corners)",
        f"  UVs             {'yes' if info['has_uvs'] else 'no'}",
        f"  components      {info['components']} "
        f"(largest: {info['largest_component']:,} triangles)",
        f"  boundary loops  {info['boundary_loops']}",
        f"  non-manifold    {info['non_manifold_edges']} edges, "
        f"{info['non_manifold_vertices']} vertices",
        f"  bounding box    {fmt(lo)} .. {fmt(hi)}",
        f"  size            {size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f} (scan units)",
    ])


def axis_vector(name: str) -> Vector:
    v = Vector((0.0, 0.0, 0.0))
    v["xyz".index(name[1])] = 1.0 if name[0] == "+" else -1.0
    return v


def scan_axes(estimate: fidmark.Estimate, up_arg: str, front_arg: str) -> tuple[Vector, Vector]:
    """The scan's up and front directions (its own coordinates, unit, square to each other).

    "auto" takes them from the alignment: the template is Z up with the face toward -Y, so the
    scan's up and front are the template's +Z and -Y carried into the scan by its rotation.
    Raises ValueError for an up and a front that are parallel.
    """
    template_to_scan = np.asarray(estimate.transform["template_to_scan"], dtype=np.float64)
    rotation = template_to_scan[:3, :3] / estimation.scan_units_per_metre(estimate)
    up = Vector(rotation[:, 2]) if up_arg == "auto" else axis_vector(up_arg)
    front = Vector(-rotation[:, 1]) if front_arg == "auto" else axis_vector(front_arg)
    if abs(front.normalized().dot(up.normalized())) > 0.99:
        raise ValueError(f"--front {front_arg} and --up {up_arg} are parallel")
    if front_arg == "auto" and up_arg != "auto":  # what was given is kept as given
        front = front - front.dot(up) * up
    else:
        up = up - up.dot(front.normalized()) * front.normalized()
    return up.normalized(), front.normalized()


def upright(up: Vector, front: Vector) -> Matrix:
    """The rotation that stands the scan up in Blender: up to +Z, the face toward -Y (what the
    front view looks at), the actor's left to +X. For a Y-up scan looking along +Z this is
    Blender's own OBJ importer's rotation (90 degrees about X)."""
    return Matrix((up.cross(front), -front, up)).to_4x4()


# --- Blender side -----------------------------------------------------------------------------


def reset_scene() -> bpy.types.Scene:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def find_texture(scan: Path) -> Path | None:
    """An image with the scan's name beside it (james.obj -> james.jpg), if any."""
    for suffix in TEXTURE_SUFFIXES:
        candidate = scan.with_suffix(suffix)
        if candidate.is_file():
            return candidate
    return None


def scan_material(texture: Path | None) -> bpy.types.Material:
    """Principled BSDF, with the texture as base colour when there is one."""
    material = bpy.data.materials.new("scan")  # Blender 5: comes with a node tree
    nodes, links = material.node_tree.nodes, material.node_tree.links
    bsdf = nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = 0.6
    if texture is None:
        bsdf.inputs["Base Color"].default_value = (0.8, 0.65, 0.55, 1.0)
        return material
    image = bpy.data.images.load(str(texture))
    image.pack()  # the .blend stays usable when moved
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.location = (-400, 300)
    links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    return material


def add_scan(scene: bpy.types.Scene, fm: fidmark.Mesh, name: str) -> bpy.types.Object:
    """The scan as a mesh object (the add-on's transfer.to_blender), active and selected."""
    obj = bpy.data.objects.new(name, transfer.to_blender(fm, name))
    scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def look_rotation(forward: Vector, up: Vector) -> Matrix:
    """Rotation of a camera or light that looks along `forward` with `up` on screen up."""
    back = -forward.normalized()
    right = up.cross(back).normalized()
    true_up = back.cross(right)
    return Matrix((right, true_up, back)).transposed()


def place(obj: bpy.types.Object, position: Vector, forward: Vector, up: Vector) -> None:
    obj.matrix_world = Matrix.Translation(position) @ look_rotation(forward, up).to_4x4()


def add_camera(scene, points: np.ndarray, front: Vector, up: Vector, margin: float):
    """A portrait-lens camera on the front axis that sees every point, with a margin."""
    right = up.cross(front).normalized()
    axes = np.array([right, up, front])  # rows: screen x, screen y, towards the camera
    local = points.astype(np.float64) @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    middle = (lo + hi) / 2
    half_size = margin * max(hi[0] - lo[0], hi[1] - lo[1]) / 2

    data = bpy.data.cameras.new("camera")
    data.lens = 85.0
    data.sensor_fit = "HORIZONTAL"  # square render: same field of view both ways
    distance = half_size * data.lens / (0.5 * data.sensor_width) + (hi[2] - middle[2])
    data.clip_start = distance * 0.01
    data.clip_end = distance * 10.0
    camera = bpy.data.objects.new("camera", data)
    scene.collection.objects.link(camera)
    target = Vector(axes.T @ middle)
    place(camera, target + front * distance, -front, up)
    scene.camera = camera
    return camera


def add_lights(scene, front: Vector, up: Vector) -> None:
    """Key from above-left, fill from the right, both suns (independent of the scan's units)."""
    right = up.cross(front).normalized()
    for name, direction, energy in [
        ("key", front + 0.6 * up - 0.7 * right, 3.0),
        ("fill", front + 0.1 * up + 0.9 * right, 1.0),
    ]:
        data = bpy.data.lights.new(name, type="SUN")
        data.energy = energy
        data.angle = math.radians(10.0)
        light = bpy.data.objects.new(name, data)
        scene.collection.objects.link(light)
        place(light, Vector((0.0, 0.0, 0.0)), -direction.normalized(), up)
    world = bpy.data.worlds.new("world")  # Blender 5: comes with a node tree
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.05, 0.05, 0.06, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    scene.world = world


def setup_render(scene, samples: int, size: int, path: Path) -> None:
    import _cycles  # Blender's own module; tells whether OpenImageDenoise was built in

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = True
    scene.cycles.use_denoising = bool(getattr(_cycles, "with_openimagedenoise", False))
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = str(path)


def marker_empties(scan: bpy.types.Object) -> list[bpy.types.Object]:
    collection = results.result_collection(scan)
    if collection is None:
        return []
    return [obj for obj in collection.objects if results.MARKER_KEY in obj]


def add_render_markers(scene, empties: list[bpy.types.Object], radius: float) -> None:
    """A small coloured sphere where each empty is (world space), in its own collection.

    One sphere mesh shared by all; added after the .blend is saved, so it is not in it."""
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=16, v_segments=8, radius=radius)
    mesh = bpy.data.meshes.new("render marker")
    bm.to_mesh(mesh)
    bm.free()
    mesh.shade_smooth()
    material = bpy.data.materials.new("render marker")
    bsdf = material.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*SPHERE_COLOUR, 1.0)
    bsdf.inputs["Emission Color"].default_value = (*SPHERE_COLOUR, 1.0)
    bsdf.inputs["Emission Strength"].default_value = 0.4
    bsdf.inputs["Roughness"].default_value = 0.3
    mesh.materials.append(material)

    collection = bpy.data.collections.new(RENDER_COLLECTION)
    scene.collection.children.link(collection)
    for empty in empties:
        sphere = bpy.data.objects.new(f"render {empty[results.MARKER_KEY]}", mesh)
        sphere.location = empty.matrix_world.translation
        collection.objects.link(sphere)


# --- the demo ---------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    scan_path, out = args.scan.resolve(), args.out.resolve()
    if not scan_path.is_file():
        print(f"error: no scan at {scan_path} (run the setup script, or pass --scan)",
              file=sys.stderr)
        return 2
    if "auto" not in (args.up, args.front) and args.up[1] == args.front[1]:
        print(f"error: --front {args.front} and --up {args.up} are parallel", file=sys.stderr)
        return 2
    seconds: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(stage: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        seconds[stage] = now - clock
        clock = now

    try:
        fm = fidmark.load(scan_path)
    except fidmark.FidmarkError as error:
        print(f"error: fidmark could not read {scan_path}: {error}", file=sys.stderr)
        return 1
    print(f"scan {scan_path}\n{describe(fm.info())}")
    lap("read")

    # The scan in Blender, estimated and marked up as the add-on's "Estimate markers" does:
    # fidmark reads the object's own mesh, then empties and vertex groups go onto the object.
    scene = reset_scene()
    scan = add_scan(scene, fm, scan_path.stem)
    options = estimation.Options(marker_set=args.markers)
    lap("scene")
    try:
        estimate = estimation.estimate_mesh(transfer.to_fidmark(scan.data), options)
        up, front = scan_axes(estimate, args.up, args.front)
    except (fidmark.FidmarkError, ValueError) as error:
        print(f"error: {scan_path}: {error}", file=sys.stderr)
        return 1
    lap("estimate")
    scan.matrix_world = upright(up, front)  # rotation only: the scan keeps its units
    summary = estimation.apply_estimate(bpy.context.view_layer, scan, estimate, options)
    lap("place")

    texture = find_texture(scan_path)
    print(f"  texture         {texture if texture else 'none'}")
    scan.data.materials.append(scan_material(texture))
    scan.data.shade_smooth()
    world_front, world_up = Vector((0.0, -1.0, 0.0)), Vector((0.0, 0.0, 1.0))
    bpy.context.view_layer.update()
    empties = marker_empties(scan)
    marker_points = np.array([e.matrix_world.translation for e in empties])
    add_camera(scene, marker_points, world_front, world_up, margin=1.6)
    add_lights(scene, world_front, world_up)
    paths = {"blend": out / "scan.blend", "json": out / "markers.json",
             "render": out / "render.png"}
    setup_render(scene, args.samples, args.size, paths["render"])

    out.mkdir(parents=True, exist_ok=True)
    paths["blend"].unlink(missing_ok=True)  # else Blender keeps the old one as scan.blend1
    bpy.ops.wm.save_as_mainfile(filepath=str(paths["blend"]), check_existing=False)
    paths["json"].write_text(estimate.to_json() + "\n")
    lap("save")

    add_render_markers(scene, empties, SPHERE_RADIUS * estimation.scan_units_per_metre(estimate))
    bpy.ops.render.render(write_still=True)
    lap("render")

    transform = estimate.transform
    stages = ", ".join(f"{name} {ms:.0f}" for name, ms in estimate.timings_ms.items()
                       if name != "total")
    print(f"placed {summary.markers} {args.markers} markers "
          f"(confidence {summary.confidence:.2f}, "
          f"lowest marker {summary.weakest[0]} {summary.weakest[1]:.2f}"
          f"{'' if transform['success'] else ', alignment NOT successful'})")
    for problem in transform["problems"] + estimate.checks["problems"]:
        print(f"  problem: {problem}")
    if summary.off_scan:
        print(f"  off the scan: {', '.join(summary.off_scan)}")
    groups = scan[results.RESULT_KEY]["vertex_groups"]
    print(f"  {len(empties)} empties and {len(groups)} vertex groups on {scan.name!r}")
    print(f"  estimate stages (ms): {stages}")
    print("seconds: " + ", ".join(f"{stage} {s:.1f}" for stage, s in seconds.items())
          + f"; {sum(seconds.values()):.1f} in all")
    for path in paths.values():
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
