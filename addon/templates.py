"""Templates in the add-on: which one the panel means, and editing its markers in the scene.

A template setting is a path; the empty string means fidmark's built-in template. Loaded
templates are cached by path, modification time and size, so the panel's marker-set search
and repeated estimates do not re-read the file.

Editing: ``edit_template`` brings the template mesh into the scene as an object (template
space: metres, Z up, face toward -Y) with one empty per marker of a set, all in their own
collection. The artist moves, duplicates, adds or deletes those empties; ``save_template``
reads every empty of the collection back (position relative to the template object, name
without the ``template:`` prefix that keeps them apart from a scan's result empties), lets
fidmark snap each one to the template surface, and writes the new template file.
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

import fidmark

from . import transfer

MARKER_PREFIX = "template:"
EDIT_COLLECTION = "fidmark template"
# Custom properties on the template object of an edit: where it came from and which set.
SOURCE_KEY = "fidmark_template"
SET_KEY = "fidmark_marker_set"

_cache: dict[tuple, fidmark.Template] = {}


def template_file(setting: str) -> Path | None:
    """The file a template setting names (Blender's '//' is the .blend's folder); None: built-in."""
    if not setting.strip():
        return None
    return Path(bpy.path.abspath(setting)).resolve()


def load_template(setting: str) -> fidmark.Template:
    """The template a setting names, cached until its file changes.

    Raises fidmark.TemplateError when the file is missing or invalid, worded as fidmark words it.
    """
    path = template_file(setting)
    if path is None:
        key: tuple = ("builtin",)
    else:
        try:
            stat = path.stat()
        except OSError as error:
            raise fidmark.TemplateError(f"cannot read template {path}: {error.strerror}") from None
        key = (str(path), stat.st_mtime_ns, stat.st_size)
    if key not in _cache:
        _cache.clear()  # one template at a time is what the panel shows; don't hoard old ones
        _cache[key] = fidmark.Template.builtin() if path is None else fidmark.Template.load(path)
    return _cache[key]


def marker_set_names(template: fidmark.Template) -> list[str]:
    return [marker_set["name"] for marker_set in template.marker_sets]


def marker_set(template: fidmark.Template, name: str) -> dict:
    """The template's marker set of that name; TemplateError naming the sets there are if none."""
    for candidate in template.marker_sets:
        if candidate["name"] == name:
            return candidate
    known = ", ".join(marker_set_names(template))
    raise fidmark.TemplateError(f"the template has no marker set {name!r} (it has: {known})")


# --- editing in the scene ---------------------------------------------------------------------


def edit_object(scene: bpy.types.Scene) -> bpy.types.Object | None:
    """The template object of the edit under way in this scene, if any."""
    for obj in scene.objects:
        if SET_KEY in obj and obj.type == "MESH":
            return obj
    return None


def edit_collection(template_obj: bpy.types.Object) -> bpy.types.Collection:
    return template_obj.users_collection[0]


def remove_edit(template_obj: bpy.types.Object) -> None:
    """Delete an edit: its collection, the empties in it and the template object and mesh."""
    collection = edit_collection(template_obj)
    mesh = template_obj.data
    for obj in list(collection.objects):
        bpy.data.objects.remove(obj)
    bpy.data.meshes.remove(mesh)
    bpy.data.collections.remove(collection)


def _add_marker_empty(template_obj, name: str, position, size: float) -> bpy.types.Object:
    empty = bpy.data.objects.new(MARKER_PREFIX + name, None)
    empty.empty_display_type = "SPHERE"
    empty.empty_display_size = size
    edit_collection(template_obj).objects.link(empty)
    empty.parent = template_obj
    empty.location = position
    return empty


def edit_template(scene, template: fidmark.Template, set_name: str, setting: str,
                  size: float) -> bpy.types.Object:
    """Put the template and one empty per marker of the set into the scene, replacing an edit
    already there. ``setting`` (the template's path, '' for built-in) is remembered for saving.
    """
    markers = marker_set(template, set_name)["markers"]
    previous = edit_object(scene)
    if previous is not None:
        remove_edit(previous)

    collection = bpy.data.collections.new(EDIT_COLLECTION)
    scene.collection.children.link(collection)
    mesh = transfer.to_blender(template.mesh, EDIT_COLLECTION)
    template_obj = bpy.data.objects.new(EDIT_COLLECTION, mesh)
    collection.objects.link(template_obj)
    template_obj[SOURCE_KEY] = setting
    template_obj[SET_KEY] = set_name
    for marker in markers:
        _add_marker_empty(template_obj, marker["name"], marker["position"], size)
    return template_obj


def add_marker(template_obj, name: str, world_location, size: float) -> bpy.types.Object:
    """A new marker empty at a world location (the 3D cursor), parented to the template."""
    local = template_obj.matrix_world.inverted() @ world_location
    return _add_marker_empty(template_obj, name, local, size)


def edited_markers(view_layer, template_obj) -> tuple[list[str], np.ndarray]:
    """Names and template-space positions of every marker empty of the edit.

    Positions are taken relative to the template object, so moving the whole template object
    moves nothing; names drop the ``template:`` prefix if they have it.
    """
    view_layer.update()  # matrix_world of empties the artist (or a script) just moved
    to_template = template_obj.matrix_world.inverted()
    empties = sorted((obj for obj in edit_collection(template_obj).objects if obj.type == "EMPTY"),
                     key=lambda obj: obj.name)
    names = [obj.name.removeprefix(MARKER_PREFIX) for obj in empties]
    positions = np.array([(to_template @ obj.matrix_world).translation for obj in empties],
                         dtype=np.float64).reshape(-1, 3)
    return names, positions


def save_template(view_layer, template_obj, path: Path) -> fidmark.Template:
    """Write the edited template to ``path`` and show the markers where fidmark snapped them.

    The edit then continues from the saved file. Raises fidmark.TemplateError for duplicate or
    empty names, fidmark.FileError when the file cannot be written.
    """
    names, positions = edited_markers(view_layer, template_obj)
    set_name = template_obj[SET_KEY]
    template = load_template(template_obj[SOURCE_KEY]).with_markers(set_name, names, positions)
    template.save(path)
    template_obj[SOURCE_KEY] = str(path)
    _show_snapped_positions(template_obj, marker_set(template, set_name)["markers"])
    return template


def _show_snapped_positions(template_obj, markers: list[dict]) -> None:
    """Move each marker empty onto the surface point fidmark stored for it."""
    snapped = {marker["name"]: marker["position"] for marker in markers}
    for obj in edit_collection(template_obj).objects:
        name = obj.name.removeprefix(MARKER_PREFIX)
        if obj.type == "EMPTY" and name in snapped:
            obj.parent = template_obj
            obj.matrix_parent_inverse = Matrix.Identity(4)
            obj.matrix_basis = Matrix.Translation(snapped[name])
