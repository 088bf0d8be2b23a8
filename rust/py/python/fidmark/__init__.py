"""fidmark: automatic placement of facial motion-capture markers on 3D face scans.

The geometry runs in Rust; this package moves numpy arrays in and out of it without
per-element Python work, and raises :class:`FidmarkError` subclasses on bad input.
"""

from ._native import FidmarkError, FileError, Mesh, MeshError, Template, TemplateError, __version__, load
from ._native import OutOfMemoryError
from ._native import CleanupError, clean
from ._native import AlignError, align
from ._native import curvature
from ._native import Estimate, EstimateError, Points, estimate

__all__ = [
    "AlignError",
    "CleanupError",
    "Estimate",
    "EstimateError",
    "FidmarkError",
    "FileError",
    "Mesh",
    "MeshError",
    "OutOfMemoryError",
    "Points",
    "Template",
    "TemplateError",
    "__version__",
    "align",
    "clean",
    "curvature",
    "estimate",
    "load",
]
