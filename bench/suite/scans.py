"""The suite's inputs: one deterministic synthetic raw face scan per size.

Each is the accuracy benchmark's scanner (bench/accuracy/synth.py: an ICT FaceKit actor
resampled by two depth cameras, 0.15 mm noise, floating islands, spikes, punched holes, 1%
duplicate triangles, a random pose and unit) with its sample spacing set for the wanted
triangle count. The count goes as 1 / spacing^2, so one scan at the scanner's default 1.2 mm
calibrates it. The actor, expression and pose are the same at every size; only the sampling
changes.

Per size, a folder holds:
- raw.ply: the scan as the scanner made it (input of cleanup and of the whole estimate);
- clean.ply: `fidmark.clean`'s output (input of registration and curvature, which want a
  clean surface; libigl refuses non-manifold meshes);
- scan.json: counts, spacing, unit and the reference scan -> template transform: the
  similarity that best maps the actor's 68 true landmarks onto the neutral template's (the
  actor's own identity and smile keep any transform from matching all of them exactly).
Everything is written once, untimed, and every tool reads the same files.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import benchpath  # noqa: F401  (makes synth importable)
import fidmark
import synth

SEED, ACTOR, EXPRESSION = 0, 0, "mild_smile"
SIZES = {"50k": 50_000, "200k": 200_000, "1m": 1_000_000, "2m": 2_000_000}


def parse_size(text: str) -> tuple[str, int]:
    """'200k' -> ('200k', 200000), '1.5m' -> ('1.5m', 1500000), '5000' -> ('5000', 5000)."""
    label = text.strip().lower()
    factor = {"k": 1_000, "m": 1_000_000}.get(label[-1:], 1)
    number = label[:-1] if factor > 1 else label
    return label, int(round(float(number) * factor))


@dataclass
class ScanInfo:
    label: str
    target_triangles: int
    spacing_mm: float
    raw_vertices: int
    raw_triangles: int
    clean_vertices: int
    clean_triangles: int
    clean_mean_edge: float  # in scan units
    units_per_cm: float
    reference_scan_to_template: list[list[float]]  # 4x4, scan -> ICT centimetres
    make_seconds: float

    @classmethod
    def read(cls, folder: Path) -> ScanInfo:
        return cls(**json.loads((folder / "scan.json").read_text()))


class ScanMaker:
    """Makes the scans of the suite; the ICT FaceKit and the calibration are loaded once."""

    def __init__(self) -> None:
        self.kit = synth.FaceKit.load()
        self.base = synth.Scanner()
        calibration = self.make(self.base)
        self.base_triangles = len(calibration.triangles)

    def make(self, scanner: synth.Scanner):
        return synth.make_scan(self.kit, SEED, ACTOR, EXPRESSION, scanner=scanner)

    def spacing_for(self, triangles: int) -> float:
        """The sample spacing (cm) whose scan has about `triangles` triangles."""
        return self.base.spacing * math.sqrt(self.base_triangles / triangles)

    @staticmethod
    def previous(folder: Path) -> ScanInfo | None:
        """What an earlier run left in `folder`, if it is complete and of this version."""
        try:
            info = ScanInfo.read(folder)
        except (OSError, ValueError, TypeError):
            return None
        return info if (folder / "raw.ply").exists() and (folder / "clean.ply").exists() else None

    def prepare(self, folder: Path, label: str, triangles: int) -> ScanInfo:
        """Writes the scan of about `triangles` triangles into `folder`, unless a previous
        run already did with the same spacing."""
        spacing = self.spacing_for(triangles)
        previous = self.previous(folder)
        if previous and math.isclose(previous.spacing_mm, 10 * spacing, rel_tol=1e-9):
            return previous
        folder.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        scan = self.make(synth.Scanner(spacing=spacing))
        raw = fidmark.Mesh(scan.positions, scan.triangles)
        raw.save(folder / "raw.ply")
        clean = fidmark.clean(raw)["mesh"]
        clean.save(folder / "clean.ply")
        info = ScanInfo(
            label=label,
            target_triangles=triangles,
            spacing_mm=10 * spacing,
            raw_vertices=raw.vertex_count,
            raw_triangles=raw.triangle_count,
            clean_vertices=clean.vertex_count,
            clean_triangles=clean.triangle_count,
            clean_mean_edge=mean_edge_length(clean.positions, clean.triangles),
            units_per_cm=float(np.cbrt(np.linalg.det(scan.details["pose"][:3, :3]))),
            reference_scan_to_template=similarity(scan.truth, self.kit.neutral[self.kit.landmarks]).tolist(),
            make_seconds=time.perf_counter() - started,
        )
        (folder / "scan.json").write_text(json.dumps(asdict(info), indent=1))
        return info


def similarity(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The 4x4 rotation, uniform scale and translation that best maps `source` points onto
    `target` in the least-squares sense (Umeyama 1991)."""
    source_centre, target_centre = source.mean(axis=0), target.mean(axis=0)
    a, b = source - source_centre, target - target_centre
    u, singular, vt = np.linalg.svd(b.T @ a / len(a))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ flip @ vt
    scale = np.trace(np.diag(singular) @ flip) / (a**2).sum(axis=1).mean()
    m = np.eye(4)
    m[:3, :3] = scale * rotation
    m[:3, 3] = target_centre - scale * rotation @ source_centre
    return m


def mean_edge_length(positions: np.ndarray, triangles: np.ndarray) -> float:
    """Mean length of the triangles' sides (inner edges counted twice; close enough to set a
    neighbourhood radius)."""
    p = positions.astype(np.float64)
    sides = [np.linalg.norm(p[triangles[:, k]] - p[triangles[:, (k + 1) % 3]], axis=1) for k in range(3)]
    return float(np.mean(sides))
