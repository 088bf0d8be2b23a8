"""The add-on's operators: estimate markers, clear them, and edit / save the template.

Each operator reports what it did, or an error saying what was wrong; a failing operator
returns CANCELLED before it has changed anything, so the scene stays as it was.

No ``from __future__ import annotations``: Blender reads operator properties from the class
annotations.
"""

from pathlib import Path

import bpy
from bpy.props import StringProperty

import fidmark

from . import estimation, results, templates


def _active_mesh_or_explain(cls, context) -> bool:
    obj = context.active_object
    if obj is None or obj.type != "MESH":
        cls.poll_message_set("Select the face scan: the active object must be a mesh")
        return False
    if context.mode != "OBJECT":
        cls.poll_message_set("Switch to Object Mode first")
        return False
    return True


def select_only(view_layer, obj) -> None:
    """Make ``obj`` the active and only selected object.

    The view layer's object list is only brought up to date with the collections when the
    view layer updates, so after objects were added or removed it updates first.
    """
    view_layer.update()
    for other in view_layer.objects:
        other.select_set(other == obj)
    view_layer.objects.active = obj


class FIDMARK_OT_estimate_markers(bpy.types.Operator):
    bl_idname = "fidmark.estimate_markers"
    bl_label = "Estimate markers"
    bl_description = ("Place the template's markers on the active face scan, replacing the "
                      "markers placed on it before")
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _active_mesh_or_explain(cls, context)

    def execute(self, context):
        scan = context.active_object
        options = estimation.Options.from_settings(context.scene.fidmark)
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            summary = estimation.run(context.view_layer, scan, options,
                                     progress=lambda _stage, fraction: wm.progress_update(fraction))
        except fidmark.FidmarkError as error:
            self.report({"ERROR"}, f"{scan.name}: {error}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        self.report({"INFO"}, summary.message())
        for warning in summary.warnings:
            self.report({"WARNING"}, f"{scan.name}: {warning}")
        return {"FINISHED"}


class FIDMARK_OT_clear_markers(bpy.types.Operator):
    bl_idname = "fidmark.clear_markers"
    bl_label = "Clear markers"
    bl_description = "Remove the empties and vertex groups fidmark placed on the active scan"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _active_mesh_or_explain(cls, context):
            return False
        if results.RESULT_KEY not in context.active_object:
            cls.poll_message_set("fidmark has placed no markers on the active object")
            return False
        return True

    def execute(self, context):
        results.remove_result(context.active_object)
        return {"FINISHED"}


class FIDMARK_OT_edit_template(bpy.types.Operator):
    bl_idname = "fidmark.edit_template"
    bl_label = "Edit template"
    bl_description = ("Bring the template face and the markers of the selected set into the "
                      "scene, to move, add or delete markers")
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        settings = context.scene.fidmark
        try:
            template = templates.load_template(settings.template_path)
            template_obj = templates.edit_template(context.scene, template, settings.marker_set,
                                                   settings.template_path, settings.marker_size)
        except fidmark.FidmarkError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        select_only(context.view_layer, template_obj)
        self.report({"INFO"}, f"editing marker set {settings.marker_set!r} of the template")
        return {"FINISHED"}


def _edit_or_explain(cls, context) -> bool:
    if templates.edit_object(context.scene) is None:
        cls.poll_message_set("Press \"Edit template\" first")
        return False
    return context.mode == "OBJECT"


class FIDMARK_OT_add_template_marker(bpy.types.Operator):
    bl_idname = "fidmark.add_template_marker"
    bl_label = "Add marker"
    bl_description = "Add a marker to the template being edited, at the 3D cursor"
    bl_options = {"REGISTER", "UNDO"}

    name: StringProperty(name="Name", default="NEW_MARKER")

    @classmethod
    def poll(cls, context):
        return _edit_or_explain(cls, context)

    def execute(self, context):
        template_obj = templates.edit_object(context.scene)
        empty = templates.add_marker(template_obj, self.name, context.scene.cursor.location,
                                     context.scene.fidmark.marker_size)
        select_only(context.view_layer, empty)
        return {"FINISHED"}


class FIDMARK_OT_save_template(bpy.types.Operator):
    bl_idname = "fidmark.save_template"
    bl_label = "Save template"
    bl_description = ("Write the edited template to a file (markers snapped to its surface) "
                      "and estimate with it from now on")
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _edit_or_explain(cls, context)

    def invoke(self, context, _event):
        if not self.filepath:
            self.filepath = bpy.path.ensure_ext(bpy.path.abspath("//fidmark-template"), ".json")
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        path = Path(bpy.path.abspath(self.filepath))
        template_obj = templates.edit_object(context.scene)
        try:
            template = templates.save_template(context.view_layer, template_obj, path)
        except fidmark.FidmarkError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        context.scene.fidmark.template_path = str(path)
        count = len(templates.marker_set(template, template_obj[templates.SET_KEY])["markers"])
        self.report({"INFO"}, f"saved {path} ({count} markers in the set)")
        return {"FINISHED"}


CLASSES = (
    FIDMARK_OT_estimate_markers,
    FIDMARK_OT_clear_markers,
    FIDMARK_OT_edit_template,
    FIDMARK_OT_add_template_marker,
    FIDMARK_OT_save_template,
)
