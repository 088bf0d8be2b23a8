"""The extension as a user gets it: one zip, installed and enabled, and that is all it needs."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import textwrap
import tomllib
import zipfile
from pathlib import Path

import bpy
import pytest

import fidmark

REPO = Path(__file__).resolve().parents[1]
PYTHON_FILES = {"__init__.py", "__main__.py", "batch.py", "estimation.py", "operators.py", "properties.py",
                "results.py", "templates.py", "transfer.py", "ui.py"}


def read_manifest(zip_path: Path) -> dict:
    with zipfile.ZipFile(zip_path) as archive:
        return tomllib.loads(archive.read("blender_manifest.toml").decode())


def test_zip_holds_the_addon_its_wheel_and_licence(addon_zip):
    with zipfile.ZipFile(addon_zip) as archive:
        names = set(archive.namelist())
        licence = archive.read("LICENSE").decode()
    wheels = {name for name in names if name.startswith("wheels/")}
    assert PYTHON_FILES <= names
    assert {"blender_manifest.toml", "LICENSE", "NOTICE.md"} <= names
    assert len(wheels) == 1
    assert not [name for name in names if "__pycache__" in name or name.endswith(".pyc")]
    assert licence == (REPO / "LICENSE").read_text()
    assert addon_zip.name == f"fidmark-{fidmark.__version__}.zip"

    manifest = read_manifest(addon_zip)
    assert manifest["wheels"] == [f"./{wheels.pop()}"]
    assert manifest["wheels"][0].endswith("-abi3-manylinux_2_28_x86_64.whl")
    assert manifest["id"] == "fidmark" and manifest["type"] == "add-on"
    assert manifest["version"] == fidmark.__version__
    assert manifest["license"] == ["SPDX:MIT"] and licence.startswith("MIT License")
    assert manifest["platforms"] == ["linux-x64"]
    assert manifest["blender_version_min"] == "4.2.0"


def test_the_source_manifest_leaves_the_wheel_to_the_build():
    source = tomllib.loads((REPO / "addon" / "blender_manifest.toml").read_text())
    assert "wheels" not in source


INSTALL_ALONE = textwrap.dedent("""
    import sys
    try:
        import fidmark
        sys.exit(f"fidmark importable before the extension is installed: {fidmark.__file__}")
    except ImportError:
        pass
    import bpy
    bpy.ops.extensions.package_install_files(
        filepath=sys.argv[1], repo="user_default", enable_on_install=True)
    import fidmark
    print("fidmark from", fidmark.__file__)
    print("template", fidmark.Template.builtin().name)
    print("operator", bpy.ops.fidmark.estimate_markers.idname())
    print("panel", hasattr(bpy.types, "FIDMARK_PT_markers"))
""")


def test_installing_the_zip_is_all_blender_needs(addon_zip, tmp_path):
    """In a Python that has bpy and numpy but no fidmark, the zip's own wheel is what runs."""
    site = tmp_path / "site"
    site.mkdir()
    installed = Path(sysconfig.get_paths()["purelib"])  # where pip put bpy, numpy and fidmark
    for name in ("bpy", "numpy", "numpy.libs"):
        if (installed / name).exists():
            (site / name).symlink_to(installed / name)
    env = {**os.environ, "PYTHONPATH": str(site),
           "BLENDER_USER_RESOURCES": str(tmp_path / "blender")}
    run = subprocess.run([sys.executable, "-S", "-c", INSTALL_ALONE, str(addon_zip)],
                         capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    bundled = tmp_path / "blender" / "extensions" / ".local" / "lib" / "python3.11"
    assert f"fidmark from {bundled}" in run.stdout
    assert "template makehuman-neutral" in run.stdout
    assert "operator FIDMARK_OT_estimate_markers" in run.stdout
    assert "panel True" in run.stdout


def test_enabled_addon_has_its_tab_operators_settings_and_command(addon):
    for panel in ("FIDMARK_PT_markers", "FIDMARK_PT_template"):
        cls = getattr(bpy.types, panel)
        assert (cls.bl_space_type, cls.bl_region_type, cls.bl_category) == ("VIEW_3D", "UI",
                                                                           "fidmark")
    for operator in ("estimate_markers", "clear_markers", "edit_template",
                     "add_template_marker", "save_template"):
        assert getattr(bpy.ops.fidmark, operator).idname()
    estimate = bpy.types.FIDMARK_OT_estimate_markers
    assert estimate.bl_options == {"REGISTER", "UNDO"}

    settings = bpy.context.scene.fidmark
    assert (settings.template_path, settings.marker_set, settings.output) == ("", "mocap", "BOTH")
    assert settings.clean and settings.surface_fit and not settings.keep_clean_copy
    assert addon._cli_command is not None  # `blender --command fidmark`


def test_marker_set_search_offers_the_template_sets(addon):
    settings = bpy.context.scene.fidmark
    search = addon.properties.marker_set_search
    offered = dict(search(settings, bpy.context, ""))
    assert {"mocap", "ibug68"} <= offered.keys()
    settings.template_path = "/nonexistent/template.json"
    assert search(settings, bpy.context, "") == []


def test_disabling_removes_everything_it_registered(addon, installed_addon):
    bpy.ops.preferences.addon_disable(module=installed_addon)
    assert not hasattr(bpy.types, "FIDMARK_PT_markers")
    assert not hasattr(bpy.types, "FIDMARK_OT_estimate_markers")
    assert not hasattr(bpy.types.Scene, "fidmark")
    assert addon._cli_command is None
    bpy.ops.preferences.addon_enable(module=installed_addon)
    assert hasattr(bpy.context.scene, "fidmark")


def test_operators_refuse_without_a_mesh(addon):
    assert not bpy.ops.fidmark.estimate_markers.poll()
    with pytest.raises(RuntimeError, match="the active object must be a mesh"):
        bpy.ops.fidmark.estimate_markers()
    assert not bpy.ops.fidmark.save_template.poll()
    assert not bpy.ops.fidmark.clear_markers.poll()
