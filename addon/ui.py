"""The "fidmark" tab of the 3D View sidebar: settings, the estimate button, template editing."""

from __future__ import annotations

import textwrap

import bpy

from . import results, templates

# Characters of a warning per label line: what the sidebar shows at its default width.
WARNING_LINE = 38


class FIDMARK_PT_markers(bpy.types.Panel):
    bl_label = "Markers"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "fidmark"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.fidmark
        layout.use_property_split = True
        layout.use_property_decorate = False

        layout.prop(settings, "template_path")
        if not settings.template_path:
            layout.label(text="Built-in template", icon="INFO")
        layout.prop(settings, "marker_set")
        layout.prop(settings, "output")
        layout.prop(settings, "clean")
        layout.prop(settings, "surface_fit")
        layout.prop(settings, "keep_clean_copy")
        layout.prop(settings, "marker_size")
        row = layout.row()
        row.enabled = settings.output != "EMPTIES"
        row.prop(settings, "falloff_radius")

        layout.operator("fidmark.estimate_markers", icon="EMPTY_DATA")
        self.draw_last_result(layout, context.active_object)

    @staticmethod
    def draw_last_result(layout, obj) -> None:
        if obj is None or results.RESULT_KEY not in obj:
            return
        summary = obj[results.RESULT_KEY]
        box = layout.box()
        box.label(text=f"{summary['markers']} markers ({summary['marker_set']})")
        box.label(text=f"confidence {summary['confidence']:.2f}")
        off_scan = list(summary.get("off_scan", []))
        if off_scan:
            box.label(text=f"{len(off_scan)} off the scan:", icon="ERROR")
            for name in off_scan:
                box.label(text=f"  {name}")
        for warning in summary.get("warnings", []):
            # A label does not wrap: the sentence goes over as many as the sidebar needs.
            for number, line in enumerate(textwrap.wrap(warning, WARNING_LINE)):
                box.label(text=line, icon="ERROR" if number == 0 else "BLANK1")
        box.operator("fidmark.clear_markers", icon="X")


class FIDMARK_PT_template(bpy.types.Panel):
    bl_label = "Template"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "fidmark"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        editing = templates.edit_object(context.scene)
        layout.operator("fidmark.edit_template", icon="OUTLINER_OB_EMPTY")
        if editing is None:
            return
        layout.label(text=f"Editing set {editing[templates.SET_KEY]!r}: move, duplicate or")
        layout.label(text="delete its empties, then save")
        layout.operator("fidmark.add_template_marker", icon="ADD")
        layout.operator("fidmark.save_template", icon="FILE_TICK")


CLASSES = (FIDMARK_PT_markers, FIDMARK_PT_template)
