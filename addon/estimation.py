"""One estimate for one Blender mesh object, shared by the operator and the headless command.

``run`` reads the mesh and lets fidmark estimate before ``apply_estimate`` writes anything, so
when fidmark refuses a scan (it raises) the scene is exactly as it was. Sizes the artist gives
(marker display size, vertex-group falloff) are real sizes on the actor's face, in metres; the
estimate's similarity transform turns them into the scan's own units, whatever those are.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import bpy
import numpy as np

import fidmark

from . import results, templates, transfer

@dataclass(frozen=True)
class Options:
    template: str = ""            # template file; "" is the built-in template
    marker_set: str = "mocap"
    output: str = "BOTH"          # "EMPTIES", "VERTEX_GROUPS" or "BOTH"
    clean: bool = True
    surface_fit: bool = True
    keep_clean_copy: bool = False
    marker_size: float = 0.004    # empty display size, metres on the face
    falloff_radius: float = 0.0   # vertex-group falloff, metres on the face; 0: nearest vertex

    @classmethod
    def from_settings(cls, settings) -> Options:
        """The options the sidebar shows (the scene's ``fidmark`` settings)."""
        return cls(
            template=settings.template_path,
            marker_set=settings.marker_set,
            output=settings.output,
            clean=settings.clean,
            surface_fit=settings.surface_fit,
            keep_clean_copy=settings.keep_clean_copy,
            marker_size=settings.marker_size,
            falloff_radius=settings.falloff_radius,
        )


@dataclass
class Summary:
    scan: str
    markers: int
    confidence: float              # of the result (alignment and self-checks), 0..1
    weakest: tuple[str, float]     # the marker fidmark is least sure of, and its confidence
    seconds: dict[str, float] = field(default_factory=dict)  # read, estimate, build
    off_scan: list[str] = field(default_factory=list)  # markers the scan has no surface for
    warnings: list[str] = field(default_factory=list)  # e.g. another piece that may be a face

    def message(self) -> str:
        name, value = self.weakest
        timing = f" in {sum(self.seconds.values()):.1f} s" if self.seconds else ""
        off = f"; off the scan: {', '.join(self.off_scan)}" if self.off_scan else ""
        return (f"{self.markers} markers on {self.scan}{timing} "
                f"(confidence {self.confidence:.2f}, lowest marker {name} {value:.2f}{off})")


def estimate_mesh(mesh: fidmark.Mesh, options: Options, progress=None) -> fidmark.Estimate:
    """fidmark's estimate for a scan's mesh, with the options' template and marker set.

    Raises a fidmark.FidmarkError subclass when the mesh, the template or the face is no good.
    """
    template = templates.load_template(options.template)
    # fidmark.estimate raises ValueError for an unknown set (a programming error in Python);
    # in Blender it is the artist's setting, refused with the sets there are like other input.
    templates.marker_set(template, options.marker_set)
    return fidmark.estimate(mesh, template=template, markers=options.marker_set,
                            clean=options.clean, surface_fit=options.surface_fit,
                            progress=progress)


def scan_units_per_metre(estimate: fidmark.Estimate) -> float:
    """How long one metre of template face is in the scan's units (the similarity's scale)."""
    template_to_scan = np.asarray(estimate.transform["template_to_scan"], dtype=np.float64)
    return float(np.cbrt(abs(np.linalg.det(template_to_scan.reshape(4, 4)[:3, :3]))))


def apply_estimate(view_layer, scan: bpy.types.Object, estimate: fidmark.Estimate,
                   options: Options) -> Summary:
    """Replace the scan's previous result with this estimate's empties and/or vertex groups."""
    markers = estimate.markers
    units = scan_units_per_metre(estimate)
    results.remove_result(scan)

    wants_empties = options.output in ("EMPTIES", "BOTH")
    if wants_empties or options.keep_clean_copy:
        collection = results.new_result_collection(scan)
    if wants_empties:
        results.add_marker_empties(view_layer, scan, collection, markers.names,
                                   markers.positions, markers.face_vertices, markers.confidence,
                                   options.marker_size * units)
    groups: list[str] = []
    if options.output in ("VERTEX_GROUPS", "BOTH"):
        groups = results.add_marker_vertex_groups(scan, markers.names, markers.positions,
                                                  markers.vertices, options.falloff_radius * units)
    if options.keep_clean_copy:
        results.add_clean_copy(scan, collection, estimate.clean_mesh)

    confidence = float(estimate.confidence)
    off_scan = list(estimate.off_scan)
    warnings = list(estimate.warnings)
    scan[results.RESULT_KEY] = {
        "template": options.template or "built-in",
        "marker_set": options.marker_set,
        "markers": len(markers),
        "confidence": confidence,
        "off_scan": off_scan,
        "warnings": warnings,
        "vertex_groups": groups,
    }
    return Summary(scan.name, len(markers), confidence, weakest_marker(markers),
                   off_scan=off_scan, warnings=warnings)


def weakest_marker(markers) -> tuple[str, float]:
    """The marker with the lowest confidence (a set may be empty: then nothing is weak)."""
    if len(markers) == 0:
        return "-", 1.0
    i = int(np.argmin(markers.confidence))
    return markers.names[i], float(markers.confidence[i])


def run(view_layer, scan: bpy.types.Object, options: Options, progress=None) -> Summary:
    """Estimate the markers of the scan's mesh as stored (not deformed by modifiers or shape
    keys) and put them in the scene; the summary times reading, estimating and building."""
    started = time.perf_counter()
    mesh = transfer.to_fidmark(scan.data)
    read = time.perf_counter()
    estimate = estimate_mesh(mesh, options, progress)
    estimated = time.perf_counter()
    summary = apply_estimate(view_layer, scan, estimate, options)
    summary.seconds = {
        "read": read - started,
        "estimate": estimated - read,
        "build": time.perf_counter() - estimated,
    }
    return summary
