"""The sidebar's settings, stored per scene as ``scene.fidmark`` (saved with the .blend).

No ``from __future__ import annotations`` here: Blender reads the property definitions from
the class annotations, which must stay objects, not strings.
"""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty

import fidmark

from . import templates


def marker_set_search(settings, _context, _edit_text):
    """The marker sets of the selected template, with their descriptions, for the search box."""
    try:
        template = templates.load_template(settings.template_path)
    except fidmark.FidmarkError:
        return []
    return [(s["name"], s["description"]) for s in template.marker_sets]


class FidmarkSettings(bpy.types.PropertyGroup):
    template_path: StringProperty(
        name="Template",
        description="Template file (.json) to estimate with; empty: fidmark's built-in template",
        subtype="FILE_PATH",
    )
    marker_set: StringProperty(
        name="Marker set",
        description="Which of the template's marker sets to place",
        default="mocap",
        search=marker_set_search,
    )
    output: EnumProperty(
        name="Output",
        description="What to make for each marker",
        items=[
            ("EMPTIES", "Empties", "One empty per marker, parented to the scan"),
            ("VERTEX_GROUPS", "Vertex groups", "One vertex group per marker on the scan"),
            ("BOTH", "Both", "Empties and vertex groups"),
        ],
        default="BOTH",
    )
    clean: BoolProperty(
        name="Clean up the scan",
        description="Let fidmark drop hair, ears, shoulders and spikes and fill holes first "
                    "(the scan itself is not changed)",
        default=True,
    )
    surface_fit: BoolProperty(
        name="Fit to the surface",
        description="Fit the template to the scan's surface between the fiducial points, so "
                    "that markers away from them (brows, jaw line, lips) follow the actor's "
                    "face; off, the fiducials alone place them",
        default=True,
    )
    keep_clean_copy: BoolProperty(
        name="Keep cleaned copy",
        description="Add the cleaned scan as a new object next to the markers",
        default=False,
    )
    marker_size: FloatProperty(
        name="Marker size",
        description="Display size of the empties, as a real size on the actor's face",
        default=0.004, min=0.0, soft_max=0.05, subtype="DISTANCE", unit="LENGTH",
    )
    falloff_radius: FloatProperty(
        name="Falloff radius",
        description="Vertex groups fade to zero over this real distance on the actor's face; "
                    "0: only the nearest vertex, at weight 1",
        default=0.0, min=0.0, soft_max=0.05, subtype="DISTANCE", unit="LENGTH",
    )


def register() -> None:
    bpy.utils.register_class(FidmarkSettings)
    bpy.types.Scene.fidmark = bpy.props.PointerProperty(type=FidmarkSettings)


def unregister() -> None:
    del bpy.types.Scene.fidmark
    bpy.utils.unregister_class(FidmarkSettings)
