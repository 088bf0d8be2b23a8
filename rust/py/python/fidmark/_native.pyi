"""Type stubs of the Rust extension module."""

from os import PathLike
from collections.abc import Callable
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str

class FidmarkError(Exception):
    """Base class of every error fidmark raises."""

class MeshError(FidmarkError):
    """The arrays do not describe a mesh fidmark can use."""

class FileError(FidmarkError):
    """A mesh file could not be read or written."""

class OutOfMemoryError(FidmarkError):
    """The scan needs more memory than this process may have; raised before the work."""

class Mesh:
    """A checked mesh: polygons as given, plus their triangulation."""

    def __init__(
        self,
        positions: npt.ArrayLike,
        faces: npt.ArrayLike | None = None,
        *,
        loop_start: npt.ArrayLike | None = None,
        loop_total: npt.ArrayLike | None = None,
        corner_vert: npt.ArrayLike | None = None,
        uvs: npt.ArrayLike | None = None,
    ) -> None: ...
    @property
    def positions(self) -> npt.NDArray[np.float32]: ...
    @property
    def triangles(self) -> npt.NDArray[np.int32]: ...
    @property
    def triangle_corners(self) -> npt.NDArray[np.int32]: ...
    @property
    def triangle_polygon(self) -> npt.NDArray[np.int32]: ...
    @property
    def loop_start(self) -> npt.NDArray[np.int32]: ...
    @property
    def loop_total(self) -> npt.NDArray[np.int32]: ...
    @property
    def corner_vert(self) -> npt.NDArray[np.int32]: ...
    @property
    def uvs(self) -> npt.NDArray[np.float32] | None: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def face_count(self) -> int: ...
    @property
    def triangle_count(self) -> int: ...
    def info(self) -> dict[str, Any]: ...
    def save(self, path: str | PathLike[str], *, binary: bool = True) -> None: ...
    def __eq__(self, other: object) -> bool: ...

def load(path: str | PathLike[str]) -> Mesh: ...

class TemplateError(FidmarkError):
    """A template file is missing, damaged or not understood."""

class Template:
    """The neutral template: head mesh, fiducials and marker sets (template space, metres)."""

    @staticmethod
    def builtin() -> Template: ...
    @staticmethod
    def load(path: str | PathLike[str]) -> Template: ...
    @staticmethod
    def from_json(text: str) -> Template: ...
    def to_json(self) -> str: ...
    def save(self, path: str | PathLike[str]) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def provenance(self) -> dict[str, str]: ...
    @property
    def mesh(self) -> Mesh: ...
    @property
    def fiducials(self) -> list[dict[str, Any]]: ...
    @property
    def marker_sets(self) -> list[dict[str, Any]]: ...
    def with_markers(self, set_name: str, names: list[str], positions: npt.ArrayLike) -> Template: ...
    def __eq__(self, other: object) -> bool: ...

class CleanupError(FidmarkError):
    """A scan could not be cleaned (for example, nothing was left of it)."""

class CleanResult(TypedDict):
    mesh: Mesh
    report: dict[str, Any]
    normals: npt.NDArray[np.float32]
    vertex_map: npt.NDArray[np.int32]
    triangle_map: npt.NDArray[np.int32]
    vertex_origin: npt.NDArray[np.int32]
    triangle_origin: npt.NDArray[np.int32]

def clean(mesh: Mesh, **options: Any) -> CleanResult: ...

class AlignError(FidmarkError):
    """A scan could not be aligned to the template (too few points, no extent, bad region)."""

class AlignResult(TypedDict):
    success: bool
    confidence: float
    problems: list[str]
    rotation: list[float]
    scale: float
    translation: list[float]
    scan_to_template: npt.NDArray[np.float64]
    template_to_scan: npt.NDArray[np.float64]
    rms: float
    relative_rms: float
    overlap: float
    coverage: float
    distinctness: float
    iterations: int
    seeds: int

def align(
    scan: Mesh | npt.ArrayLike,
    template: Mesh | npt.ArrayLike,
    *,
    region: npt.ArrayLike | None = None,
    overlap: float | None = None,
    icosphere_level: int | None = None,
    seed: int | None = None,
) -> AlignResult: ...

class CurvatureResult(TypedDict):
    k1: npt.NDArray[np.float32]
    k2: npt.NDArray[np.float32]
    d1: npt.NDArray[np.float32]
    d2: npt.NDArray[np.float32]
    mean: npt.NDArray[np.float32]
    gaussian: npt.NDArray[np.float32]
    shape_index: npt.NDArray[np.float32]
    fitted: npt.NDArray[np.bool_]

def curvature(mesh: Mesh) -> CurvatureResult:
    """Per-vertex curvature by paraboloid fitting on the 2-ring (k1 >= k2, in 1 / mesh units).

    Positive where the surface bends away from the winding's normal: a sphere wound outward
    gives k1 = k2 = +1/r. Raises MeshError if no vertex could be fitted.
    """

class EstimateError(FidmarkError):
    """Markers could not be estimated on this scan (for instance: it does not look like a face)."""

class Points:
    """Named points on the scan (markers or fiducials), as parallel arrays."""

    @property
    def names(self) -> list[str]: ...
    @property
    def positions(self) -> npt.NDArray[np.float32]: ...
    @property
    def faces(self) -> npt.NDArray[np.int32]: ...
    @property
    def face_vertices(self) -> npt.NDArray[np.int32]: ...
    @property
    def barycentric(self) -> npt.NDArray[np.float32]: ...
    @property
    def vertices(self) -> npt.NDArray[np.int32]: ...
    @property
    def confidence(self) -> npt.NDArray[np.float32]: ...
    def to_list(self) -> list[dict[str, Any]]: ...
    def __len__(self) -> int: ...

class Estimate:
    """The result of :func:`estimate`."""

    @property
    def markers(self) -> Points: ...
    @property
    def fiducials(self) -> Points: ...
    @property
    def marker_set(self) -> str: ...
    @property
    def transform(self) -> dict[str, Any]: ...
    @property
    def checks(self) -> dict[str, Any]: ...
    @property
    def confidence(self) -> float: ...
    @property
    def off_scan(self) -> list[str]: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def cleanup(self) -> dict[str, Any] | None: ...
    @property
    def timings_ms(self) -> dict[str, float]: ...
    @property
    def clean_mesh(self) -> Mesh: ...
    def to_json(self) -> str: ...

def estimate(
    scan: Mesh | npt.ArrayLike,
    faces: npt.ArrayLike | None = None,
    *,
    template: Template | str | PathLike[str] | None = None,
    markers: str = "mocap",
    clean: bool = True,
    surface_fit: bool = True,
    progress: Callable[[str, float], object] | None = None,
) -> Estimate: ...

def _panic_for_test(in_thread_pool: bool = False) -> None:
    """Test hook: panics in Rust, which must surface as FidmarkError."""
