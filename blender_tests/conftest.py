"""Fixtures for tests that run inside the real Blender (the ``bpy`` module from PyPI).

Run with ``.venv/bin/python -m pytest blender_tests``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

# Blender keeps preferences and installed extensions under its user resources folder. Point it
# at a throwaway one (before bpy is imported: Blender reads this once, at startup), so the
# tests install the add-on like a user would without touching anyone's own Blender setup.
USER_RESOURCES = Path(tempfile.mkdtemp(prefix="fidmark-blender-tests-"))
os.environ["BLENDER_USER_RESOURCES"] = str(USER_RESOURCES)

bpy = pytest.importorskip("bpy", reason="blender_tests need the bpy module (pip install bpy)")

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
# The helpers live next to the tests (bridge.py) and use the add-on's sources (addon/); the
# bad-input cases are shared with the Python API's tests (tests/bad_inputs.py). Make all of
# them importable however pytest is run.
for path in (HERE, REPO, REPO / "tests"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))
WHEELS = REPO / "target" / "wheels"
ADDON_MODULE = "bl_ext.user_default.fidmark"  # the extension, installed in the default repo


def pytest_unconfigure(config):
    shutil.rmtree(USER_RESOURCES, ignore_errors=True)

NEUTRAL_OBJ = REPO.parent / "shared" / "data" / "ict-facekit" / "neutral.obj"
JAMES_OBJ = REPO / ".cache" / "data" / "menpo3d" / "james.obj"


@pytest.fixture(autouse=True)
def empty_scene():
    """Every test starts from Blender's factory settings with an empty scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene


@pytest.fixture
def neutral_obj() -> Path:
    """ICT FaceKit neutral head (quads + triangles, UVs, cm), shared outside the repository."""
    if not NEUTRAL_OBJ.is_file():
        pytest.skip(f"ICT FaceKit neutral mesh not found at {NEUTRAL_OBJ}")
    return NEUTRAL_OBJ


@pytest.fixture
def james_obj() -> Path:
    """The menpo3d 'james' scan (triangles, UVs, mm), placed by the setup script."""
    if not JAMES_OBJ.is_file():
        pytest.skip(f"menpo3d james scan not found at {JAMES_OBJ} (run the setup script)")
    return JAMES_OBJ


@pytest.fixture(scope="session")
def addon_zip(tmp_path_factory) -> Path:
    """The extension zip, built from this checkout by scripts/build_addon.sh (once a session)."""
    if not list(WHEELS.glob("fidmark-*-abi3-manylinux_2_28_x86_64.whl")):
        pytest.skip(f"no fidmark wheel in {WHEELS} (run scripts/build_wheel.sh)")
    out = tmp_path_factory.mktemp("addon")
    run = subprocess.run([str(REPO / "scripts" / "build_addon.sh"), str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    return Path(run.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def installed_addon(addon_zip) -> str:
    """The zip installed by Blender's own extension installer; the add-on's module name."""
    bpy.ops.extensions.package_install_files(filepath=str(addon_zip), repo="user_default",
                                             enable_on_install=True)
    assert ADDON_MODULE in sys.modules
    return ADDON_MODULE


@pytest.fixture
def addon(installed_addon, empty_scene):
    """The installed add-on, enabled in the empty scene; its package (sub-modules loaded).

    Factory settings (the empty scene) switch add-ons off, so this enables it again, as a
    user's preferences would at startup.
    """
    bpy.ops.preferences.addon_enable(module=installed_addon)
    return sys.modules[installed_addon]


@pytest.fixture
def scan_from_file(addon):
    """Import a scan the way an artist does (Blender's OBJ / PLY importer); it comes in as the
    active object, rotated from the file's Y-up to Blender's Z-up by its object transform."""

    def load(path: Path) -> bpy.types.Object:
        importer = bpy.ops.wm.obj_import if path.suffix.lower() == ".obj" else bpy.ops.wm.ply_import
        importer(filepath=str(path))
        scan = bpy.context.selected_objects[0]
        bpy.context.view_layer.objects.active = scan
        return scan

    return load


@pytest.fixture
def ict_actor(scan_from_file, neutral_obj) -> bpy.types.Object:
    """A synthetic ICT FaceKit actor: the neutral head plus a seeded mix of identity modes."""
    scan = scan_from_file(neutral_obj)
    modes = np.load(neutral_obj.parent / "identity_modes.npy", mmap_mode="r")
    weights = np.random.default_rng(7).normal(size=20).astype(np.float32)
    offsets = np.tensordot(weights, modes[:20], axes=1)
    positions = np.empty(len(scan.data.vertices) * 3, dtype=np.float32)
    scan.data.attributes["position"].data.foreach_get("vector", positions)
    positions += offsets.ravel()
    scan.data.attributes["position"].data.foreach_set("vector", positions)
    scan.data.update()
    scan.name = "ict_actor"
    return scan
