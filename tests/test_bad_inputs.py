"""Every bad input of bad_inputs.py against the Python API and against the ``fidmark`` command.

Each refusal is checked for its exact class (not a subclass, not a crash) and its message;
the command for a non-zero exit, the message as the last line on stderr, nothing on stdout
and no output file. The command is the workspace's debug build, built here if needed (the
Rust tests have already built it when ``make test`` runs this).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import fidmark
from bad_inputs import (ARRAY_CASES, BOM, FILE_CASES, GOOD, OTHER_PIECE, SAME_FACE,
                        SAME_MESH_ARRAYS, SAME_MESH_FILES, SCAN_CASES, TEMPLATE_CASES, TOO_BIG, Arrays, Refusal, ScanCase,
                        assert_same_markers_scaled, beside_a_copy, bumpy_grid, scaled)

REPO = Path(__file__).resolve().parents[1]
PROGRESS = re.compile(r"fidmark: [a-z]+\.\.\.$")


def ids(cases) -> list[str]:
    return [getattr(case, "id", None) or case.name for case in cases]


def refused(refusal: Refusal, call, *args, **kwargs) -> str:
    """Calls and checks the refusal: that exact fidmark exception, and its message."""
    error = getattr(fidmark, refusal.error)
    with pytest.raises(error) as caught:
        call(*args, **kwargs)
    assert type(caught.value) is error, f"{type(caught.value).__name__}: {caught.value}"
    message = str(caught.value)
    assert refusal.matches(message), message
    return message


@pytest.fixture(scope="module")
def scan_files(tmp_path_factory) -> dict[str, Path]:
    """Each scan case written once as its file (the million triangles are 49 MB of PLY)."""
    folder = tmp_path_factory.mktemp("scans")
    return {case.id: case.write(folder) for case in SCAN_CASES}


# --- the Python API -------------------------------------------------------------------------


@pytest.mark.parametrize("case", SCAN_CASES, ids=ids(SCAN_CASES))
def test_bad_scan_arrays(case: ScanCase):
    started = time.perf_counter()
    arrays = case.make().kwargs()
    if case.stage == "mesh":
        refused(case.refusal, fidmark.Mesh, **arrays)
    else:
        refused(case.refusal, fidmark.estimate, fidmark.Mesh(**arrays))
    # A million triangles took 0.5 s; minutes would be a design problem, not a slow machine.
    assert time.perf_counter() - started < 30


@pytest.mark.parametrize("case", SCAN_CASES, ids=ids(SCAN_CASES))
def test_bad_scan_files(case: ScanCase, scan_files):
    path = scan_files[case.id]
    if case.stage == "mesh":
        message = refused(case.refusal_of_file, fidmark.load, path)
        assert str(path) in message, "the message names the file"
    else:
        refused(case.refusal_of_file, fidmark.estimate, fidmark.load(path))


@pytest.mark.parametrize("case", FILE_CASES, ids=ids(FILE_CASES))
def test_bad_files(case, tmp_path):
    path = case.write(tmp_path)
    message = refused(case.refusal, fidmark.load, path)
    assert str(path) in message


@pytest.mark.parametrize("name", SAME_MESH_FILES)
def test_odd_but_valid_files_give_the_same_mesh(name, tmp_path):
    odd, plain = SAME_MESH_FILES[name]
    (tmp_path / name).write_bytes(odd)
    (tmp_path / f"plain-{name}").write_bytes(plain)
    assert fidmark.load(tmp_path / name) == fidmark.load(tmp_path / f"plain-{name}")


def test_a_template_with_a_byte_order_mark(tmp_path, builtin_json):
    path = tmp_path / "bom.json"
    path.write_bytes(BOM + builtin_json.encode())
    assert fidmark.Template.load(path).to_json() == builtin_json
    assert fidmark.Template.from_json("\ufeff" + builtin_json).to_json() == builtin_json


@pytest.mark.parametrize("case", ARRAY_CASES, ids=ids(ARRAY_CASES))
@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")  # numpy 2
def test_wrong_dtypes_and_shapes(case):
    refused(Refusal("MeshError", case.message), fidmark.Mesh, **case.kwargs())


@pytest.mark.parametrize("name", SAME_MESH_ARRAYS)
def test_other_dtypes_and_layouts_give_the_same_mesh(name):
    mesh = fidmark.Mesh(**SAME_MESH_ARRAYS[name]())
    assert mesh == fidmark.Mesh(**GOOD)
    np.testing.assert_array_equal(mesh.positions, GOOD["positions"])
    np.testing.assert_array_equal(mesh.triangles, GOOD["faces"])


@pytest.fixture(scope="module")
def builtin_json() -> str:
    return fidmark.Template.builtin().to_json()


@pytest.mark.parametrize("case", TEMPLATE_CASES, ids=ids(TEMPLATE_CASES))
def test_bad_templates(case, tmp_path, builtin_json):
    path = case.write(tmp_path, builtin_json)
    refused(case.refusal, fidmark.Template.load, path)
    if path.is_file() and not case.sparse_size:
        refused(case.refusal, fidmark.Template.from_json, path.read_text())


@pytest.fixture(scope="module")
def ict_too_big(ict_neutral_path) -> tuple[fidmark.Estimate, fidmark.Mesh]:
    """fidmark's estimate of the ICT neutral head (centimetres), and the head 1000x bigger."""
    face = fidmark.load(ict_neutral_path)
    big = scaled(Arrays.of_mesh(face), TOO_BIG)
    return fidmark.estimate(face), fidmark.Mesh(**big.kwargs())


def test_a_face_1000x_too_big_works(ict_too_big):
    """fidmark is unit-agnostic: a scan in units 1000x smaller is the same face, and gets the
    same markers in its own (bigger) numbers. The scale the alignment recovers says so."""
    small, big = ict_too_big
    found = fidmark.estimate(big)
    assert found.markers.names == small.markers.names
    assert_same_markers_scaled(small.markers.positions, found.markers.positions, TOO_BIG)
    # Within 0.3%: Trimmed ICP stops once the objective improves by less than its tolerance
    # (1e-3), and along scale the fit's valley is that flat. On this head the two runs end
    # 0.14% apart in scale at residuals 0.05% apart.
    ratio = small.transform["scale"] / found.transform["scale"]
    assert ratio == pytest.approx(TOO_BIG, rel=3e-3)


@pytest.fixture(scope="module", params=sorted(SAME_FACE))
def ict_same_face(request, ict_neutral_path) -> fidmark.Mesh:
    """The ICT neutral head changed in a way that leaves it the same face (SAME_FACE)."""
    face = fidmark.load(ict_neutral_path)
    return fidmark.Mesh(**SAME_FACE[request.param](Arrays.of_mesh(face)).kwargs())


def test_the_same_face_stored_otherwise_gets_the_same_markers(ict_too_big, ict_same_face):
    """Faces wound against their neighbours are turned to agree, and vertices at one position
    welded, by the cleanup."""
    face = ict_too_big[0]
    found = fidmark.estimate(ict_same_face)
    assert found.markers.names == face.markers.names
    assert_same_markers_scaled(face.markers.positions, found.markers.positions, 1.0)


@pytest.fixture(scope="module", params=sorted(OTHER_PIECE))
def ict_beside_a_copy(request, ict_neutral_path) -> tuple[fidmark.Mesh, np.ndarray, str]:
    """The ICT head beside a copy of itself or of its crown; the copy's offset, and the warning
    that must name it (OTHER_PIECE)."""
    share, warning = OTHER_PIECE[request.param]
    arrays, offset = beside_a_copy(Arrays.of_mesh(fidmark.load(ict_neutral_path)), share)
    return fidmark.Mesh(**arrays.kwargs()), offset, warning


def assert_on_one_of_the_faces(face: np.ndarray, found: np.ndarray, offset: np.ndarray) -> None:
    """The markers are the face's, or all of them the copy's (the face's moved by `offset`)."""
    on_copy = np.median(np.asarray(found)[:, 0]) > np.median(face[:, 0]) + offset[0] / 2
    assert_same_markers_scaled(face + (offset if on_copy else 0), found, 1.0)


def test_a_second_face_beside_the_face_is_warned_of(ict_too_big, ict_beside_a_copy):
    """Another piece that may be a face is neither dropped nor passed over without a word."""
    face = ict_too_big[0]
    scan, offset, warning = ict_beside_a_copy
    found = fidmark.estimate(scan)
    assert_on_one_of_the_faces(face.markers.positions, found.markers.positions, offset)
    assert len(found.warnings) == 1 and re.search(warning, found.warnings[0]), found.warnings
    assert json.loads(found.to_json())["warnings"] == found.warnings
    assert face.warnings == []


# A scan too large for the memory the process may have (here: 1 GB of address space, as
# `ulimit -v` sets): refused before the work with what it needs, and the interpreter goes on
# (an allocation failure ended it, and in Blender the artist's unsaved scene with it).
TOO_LARGE_FOR = 1000 << 20
TOO_LARGE_SCRIPT = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))
import numpy as np, fidmark
n = 1000  # a 1000 x 1000 grid: 2M triangles, which fit in the limit but their estimate not
x, y = np.meshgrid(np.arange(n, dtype=np.float32), np.arange(n, dtype=np.float32))
positions = np.stack([x.ravel(), y.ravel(), np.sin(x.ravel() / 7)], axis=1)
i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
faces = np.concatenate([np.stack([i, i + 1, i + n], 1), np.stack([i + 1, i + n + 1, i + n], 1)])
mesh = fidmark.Mesh(positions, faces.astype(np.int32))
mesh.save(sys.argv[1])
try:
    fidmark.estimate(mesh)
except fidmark.OutOfMemoryError as error:
    print("refused:", error)
print("the interpreter goes on")
"""


def run_under_the_limit(*args) -> subprocess.CompletedProcess:
    import resource

    def limited():
        resource.setrlimit(resource.RLIMIT_AS, (TOO_LARGE_FOR, TOO_LARGE_FOR))

    return subprocess.run(args, capture_output=True, text=True, timeout=600,
                          preexec_fn=limited)


@pytest.fixture(scope="module")
def too_large(tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    path = tmp_path_factory.mktemp("large") / "grid.ply"
    script = TOO_LARGE_SCRIPT.format(limit=TOO_LARGE_FOR)
    return subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True,
                          text=True, timeout=600), path


def test_a_scan_too_large_for_the_memory_is_refused_and_python_goes_on(too_large):
    run, _ = too_large
    assert run.returncode == 0, run.stderr
    assert re.search(r"refused: work on a scan of 1996002 triangles needs about \d+ MB of "
                     r"memory, and the process may have 1000 MB of address space", run.stdout)
    assert run.stdout.endswith("the interpreter goes on\n")


# --- the command line -----------------------------------------------------------------------


@pytest.fixture(scope="session")
def cli() -> Path:
    """The ``fidmark`` binary of this checkout (cargo builds it, or finds it up to date)."""
    run = subprocess.run(["cargo", "build", "--workspace", "--bins", "--quiet",
                          "--message-format=json"],
                         cwd=REPO, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    for line in run.stdout.splitlines():
        message = json.loads(line)
        if message.get("reason") == "compiler-artifact" and message.get("executable") \
                and message["target"]["name"] == "fidmark":
            return Path(message["executable"])
    raise AssertionError("cargo built no fidmark binary")


def refused_by_cli(cli: Path, refusal: Refusal, *args: str | Path) -> str:
    run = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 1, f"{args}: exit {run.returncode}\n{run.stderr}"
    assert run.stdout == "", run.stdout
    # Progress lines ("fidmark: cleanup...") may come first; the rest is the reason.
    reason = "\n".join(line for line in run.stderr.splitlines() if not PROGRESS.match(line))
    assert reason.startswith("fidmark: ") and refusal.matches(reason), run.stderr
    return reason


@pytest.mark.parametrize("case", SCAN_CASES, ids=ids(SCAN_CASES))
def test_cli_refuses_bad_scans(cli, case: ScanCase, scan_files, tmp_path):
    path = scan_files[case.id]
    out = {name: tmp_path / name for name in ("clean.ply", "markers.json", "markers.csv")}
    refusal = case.refusal_of_file
    commands = [["estimate", path, "--json", out["markers.json"], "--csv", out["markers.csv"]]]
    if case.stage == "mesh":  # every command that reads a scan refuses it the same way
        commands += [["info", path], ["clean", path, out["clean.ply"]]]
    for command in commands:
        reason = refused_by_cli(cli, refusal, *command)
        assert str(path) in reason, "the message names the file"
    assert sorted(tmp_path.iterdir()) == [], "nothing written, not even part of a file"


@pytest.mark.parametrize("case", FILE_CASES, ids=ids(FILE_CASES))
def test_cli_refuses_bad_files(cli, case, tmp_path):
    path = case.write(tmp_path)
    before = sorted(tmp_path.iterdir())
    for command in (["info", path], ["clean", path, tmp_path / "clean.ply"],
                    ["estimate", path, "--json", tmp_path / "markers.json"]):
        refused_by_cli(cli, case.refusal, *command)
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.parametrize("name", SAME_MESH_FILES)
def test_cli_reads_odd_but_valid_files(cli, name, tmp_path):
    odd, plain = SAME_MESH_FILES[name]
    (tmp_path / name).write_bytes(odd)
    (tmp_path / f"plain-{name}").write_bytes(plain)
    runs = [subprocess.run([str(cli), "info", str(tmp_path / f), "--json"], capture_output=True,
                           text=True, timeout=60) for f in (name, f"plain-{name}")]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr
    odd_info, plain_info = (json.loads(r.stdout) for r in runs)
    odd_info.pop("path", None), plain_info.pop("path", None)
    assert odd_info == plain_info


@pytest.fixture(scope="module")
def small_surface(tmp_path_factory) -> Path:
    """A valid scan for the template cases, read before the template is."""
    positions, triangles = bumpy_grid(12)
    path = tmp_path_factory.mktemp("surface") / "surface.obj"
    path.write_bytes(Arrays.of_triangles(positions, triangles).obj())
    return path


@pytest.mark.parametrize("case", TEMPLATE_CASES, ids=ids(TEMPLATE_CASES))
def test_cli_refuses_bad_templates(cli, case, tmp_path, builtin_json, small_surface):
    template = case.write(tmp_path, builtin_json)
    for command in (["template", "show", template],
                    ["estimate", small_surface, "--template", template,
                     "--json", tmp_path / "markers.json"],
                    ["align", small_surface, "--template", template]):
        refused_by_cli(cli, case.refusal, *command)
    assert not (tmp_path / "markers.json").exists()


def test_cli_refuses_outputs_it_must_not_write(cli, small_surface, tmp_path):
    """Outputs are checked before the work: over the scan it reads, two at one file, into a
    folder that does not exist, onto what is not a regular file."""
    import os

    scan = tmp_path / "scan.obj"
    scan.write_bytes(small_surface.read_bytes())
    before = scan.read_bytes()
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    (tmp_path / "folder.json").mkdir()
    cases = [
        (["estimate", scan, "--json", scan], r"--json .*scan\.obj: that is the scan being read"),
        (["estimate", scan, "--csv", tmp_path / ".." / tmp_path.name / "scan.obj"],
         r"that is the scan being read"),
        (["estimate", scan, "--json", tmp_path / "x", "--csv", tmp_path / "x"],
         r"--csv .*x and --json .*x name the same file"),
        (["estimate", scan, "--json", tmp_path / "missing" / "x.json"],
         r"the folder .*missing does not exist"),
        (["estimate", scan, "--json", fifo], r"pipe\.json: it exists and is not a regular file"),
        (["estimate", scan, "--json", tmp_path / "folder.json"], r"is not a regular file"),
        (["clean", scan, tmp_path / "missing" / "clean.obj"], r"the folder .*missing does not"),
        (["clean", scan, scan], r"output .*scan\.obj: that is the scan being read"),
        (["estimate", scan, "--json", "-", "--csv", "-"],
         r"--csv - and --json - both name standard output"),
    ]
    for command, message in cases:
        started = time.perf_counter()
        refused_by_cli(cli, Refusal("", message), *command)
        assert time.perf_counter() - started < 10, f"{command}: the work ran before the check"
    assert scan.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.json", "pipe.json", "scan.obj"]


def test_cli_writes_through_a_symbolic_link(cli, small_surface, tmp_path):
    target = tmp_path / "real.ply"
    link = tmp_path / "link.ply"
    link.symlink_to(target)
    run = subprocess.run([str(cli), "clean", str(small_surface), str(link)], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert link.is_symlink() and target.is_file()
    assert fidmark.load(link) == fidmark.load(target)


def test_cli_writes_json_to_standard_output_and_names_its_csv(cli, ict_neutral_path, tmp_path):
    """`--json -` is standard output (the reading for people goes to stderr then); the JSON
    names the CSV written with it by its SHA-256, and a partial CSV left by a killed run is
    removed."""
    import hashlib

    csv = tmp_path / "m.csv"
    stale = tmp_path / ".m.csv.4000000000.partial"  # no process has such a pid
    stale.write_text("left by a run that was killed")
    run = subprocess.run([str(cli), "estimate", str(ict_neutral_path), "--json", "-",
                          "--csv", str(csv)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert report["csv"] == {"file": "m.csv",
                             "sha256": hashlib.sha256(csv.read_bytes()).hexdigest()}
    assert "58 'mocap' markers" in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]


def test_saving_onto_what_is_not_a_file_is_refused_and_links_are_followed(tmp_path):
    """Python's writers (Mesh.save, Template.save) check their target as the CLI does."""
    mesh = fidmark.Mesh(**GOOD)
    (tmp_path / "folder.ply").mkdir()
    with pytest.raises(fidmark.FileError, match=r"folder\.ply: it exists and is not a regular"):
        mesh.save(tmp_path / "folder.ply")
    link = tmp_path / "link.ply"
    link.symlink_to("real.ply")
    mesh.save(link)
    assert link.is_symlink() and fidmark.load(tmp_path / "real.ply") == mesh
    template_link = tmp_path / "template.json"
    template_link.symlink_to("real-template.json")
    fidmark.Template.builtin().save(template_link)
    assert template_link.is_symlink() and (tmp_path / "real-template.json").is_file()


def test_cli_on_the_same_face_stored_otherwise(cli, ict_too_big, ict_same_face, tmp_path):
    path = tmp_path / "face.ply"
    ict_same_face.save(path)
    from_file = fidmark.estimate(fidmark.load(path))
    assert_same_markers_scaled(ict_too_big[0].markers.positions, from_file.markers.positions, 1.0)
    run = subprocess.run([str(cli), "estimate", str(path), "--json", str(tmp_path / "w.json")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    report = json.loads((tmp_path / "w.json").read_text())
    assert_same_markers_scaled(ict_too_big[0].markers.positions,
                               [m["position"] for m in report["markers"]], 1.0)


def test_cli_warns_of_a_second_face(cli, ict_too_big, ict_beside_a_copy, tmp_path):
    scan, offset, warning = ict_beside_a_copy
    path = tmp_path / "two.ply"
    scan.save(path)
    run = subprocess.run([str(cli), "estimate", str(path), "--json", str(tmp_path / "two.json")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    warned = [line for line in run.stderr.splitlines() if line.startswith("fidmark: warning: ")]
    assert len(warned) == 1 and str(path) in warned[0] and re.search(warning, warned[0]), \
        run.stderr
    report = json.loads((tmp_path / "two.json").read_text())
    assert len(report["warnings"]) == 1
    assert_on_one_of_the_faces(ict_too_big[0].markers.positions,
                               [m["position"] for m in report["markers"]], offset)


def test_cli_refuses_a_scan_too_large_for_the_memory(cli, too_large):
    _, path = too_large
    run = run_under_the_limit(str(cli), "estimate", str(path))
    assert run.returncode == 1, run.stderr
    assert re.search(r"grid\.ply: work on a scan of 1996002 triangles needs about \d+ MB",
                     run.stderr), run.stderr


def test_cli_on_a_face_1000x_too_big(cli, ict_too_big, tmp_path):
    small, big = ict_too_big
    path = tmp_path / "big.ply"
    big.save(path)
    run = subprocess.run([str(cli), "estimate", str(path), "--json", str(tmp_path / "big.json")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    report = json.loads((tmp_path / "big.json").read_text())
    assert [m["name"] for m in report["markers"]] == small.markers.names
    assert_same_markers_scaled(small.markers.positions,
                               [m["position"] for m in report["markers"]], TOO_BIG)
