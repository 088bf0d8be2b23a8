"""Bad input gives a fidmark exception with a message a user understands, never a crash."""

import numpy as np
import pytest

import fidmark

SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float32)


@pytest.mark.parametrize(
    ("positions", "faces", "message"),
    [
        ([], [], "the mesh has no vertices"),
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), "the mesh has no vertices"),
        ([[0, 0, 0]], np.zeros((0, 3), dtype=int), "the mesh has no faces"),
        (SQUARE, [[0, 1, 4]], "polygon 0 refers to vertex 4 but the mesh has 4 vertices"),
        (SQUARE, [[0, 1, 2], [0, -1, 2]], "polygon 1 refers to vertex -1 but the mesh has 4 vertices"),
        (SQUARE, [[0, 1, 1]], "polygon 0 uses vertex 1 more than once"),
        (SQUARE, [[0, 1]], "polygon 0 has 2 corners; a face needs at least 3"),
        (np.zeros((4, 2)), [[0, 1, 2]], "positions must be an (N, 3) array of numbers, got shape (4, 2)"),
        (np.array([["a", "b", "c"]]), [[0, 0, 0]], "positions must be an (N, 3) array of numbers"),
        (SQUARE, [[0.5, 1, 2]], "faces must be an (M, k) array of integers, got shape (1, 3) of dtype kind 'f'"),
        (SQUARE, [0, 1, 2], "faces must be an (M, k) array of integers, got shape (3,)"),
    ],
)
def test_bad_arrays(positions, faces, message):
    with pytest.raises(fidmark.MeshError) as error:
        fidmark.Mesh(positions, faces)
    assert message in str(error.value)


@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")
def test_non_finite_coordinates_are_located():
    for bad in (np.nan, np.inf, 1e39):  # 1e39 overflows float32 to inf
        positions = SQUARE.astype(np.float64)
        positions[2, 1] = bad
        with pytest.raises(fidmark.MeshError, match="vertex 2 has a non-finite coordinate"):
            fidmark.Mesh(positions, [[0, 1, 2]])


def test_blender_style_mistakes():
    with pytest.raises(fidmark.MeshError, match="not both"):
        fidmark.Mesh(SQUARE, [[0, 1, 2]], loop_start=[0], corner_vert=[0, 1, 2])
    with pytest.raises(fidmark.MeshError, match="need both `loop_start` and `corner_vert`"):
        fidmark.Mesh(SQUARE, loop_start=[0])
    with pytest.raises(fidmark.MeshError, match="no faces given"):
        fidmark.Mesh(SQUARE)
    with pytest.raises(fidmark.MeshError, match="polygon 1 uses corners 3..6 but the mesh has only 4 corners"):
        fidmark.Mesh(SQUARE, loop_start=[0, 3], loop_total=[3, 3], corner_vert=[0, 1, 2, 3])
    with pytest.raises(fidmark.MeshError, match="loop_start must be non-negative, but entry 0 is -1"):
        fidmark.Mesh(SQUARE, loop_start=[-1], loop_total=[3], corner_vert=[0, 1, 2])
    with pytest.raises(fidmark.MeshError, match="UVs has 2 entries but 3 were expected"):
        fidmark.Mesh(SQUARE, [[0, 1, 2]], uvs=np.zeros((2, 2)))


def test_exception_hierarchy():
    assert issubclass(fidmark.MeshError, fidmark.FidmarkError)
    assert issubclass(fidmark.FileError, fidmark.FidmarkError)
    assert issubclass(fidmark.FidmarkError, Exception)


@pytest.mark.parametrize(
    ("name", "content", "error", "message"),
    [
        ("empty.obj", b"", fidmark.FileError, "empty.obj is empty"),
        ("empty.ply", b"", fidmark.FileError, "empty.ply is empty"),
        ("nan.obj", b"v 0 0 0\nv 0 nan 0\nv 0 1 0\nf 1 2 3\n", fidmark.MeshError, "vertex 1 has a non-finite"),
        ("range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", fidmark.MeshError, "refers to vertex 3"),
        ("one.obj", b"v 0 0 0\n", fidmark.MeshError, "the mesh has no faces"),
        ("syntax.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 zero\nf 1 2 3\n", fidmark.FileError, "line 3: 'zero' is not a number"),
        ("mesh.stl", b"solid x\n", fidmark.FileError, "unsupported file type"),
        (
            "cut.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
            b"property float y\nproperty float z\nelement face 1\n"
            b"property list uchar int vertex_indices\nend_header\n\0\0\0\0\0\0",
            fidmark.FileError,
            "ends early",
        ),
    ],
)
def test_bad_files(tmp_path, name, content, error, message):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(error) as caught:
        fidmark.load(path)
    assert message in str(caught.value)
    assert name in str(caught.value), "the message names the file"


def test_missing_file_and_unwritable_target(tmp_path):
    with pytest.raises(fidmark.FileError, match="cannot read"):
        fidmark.load(tmp_path / "absent.obj")
    mesh = fidmark.Mesh(SQUARE, [[0, 1, 2]])
    with pytest.raises(fidmark.FileError, match="cannot write"):
        mesh.save(tmp_path / "no" / "such" / "dir" / "mesh.ply")


@pytest.mark.parametrize("in_thread_pool", [False, True])
def test_rust_panic_becomes_fidmark_error(in_thread_pool):
    """A bug in Rust (a panic) must reach Python as a FidmarkError, which `except Exception`
    catches, and never as pyo3's PanicException (a BaseException), on the calling thread or
    on one of the worker threads the geometry runs on."""
    with pytest.raises(fidmark.FidmarkError) as caught:
        fidmark._native._panic_for_test(in_thread_pool=in_thread_pool)
    assert isinstance(caught.value, Exception)
    message = str(caught.value)
    assert message.startswith("internal error: deliberate panic")
    assert "please report" in message
    # The module still works after the panic.
    assert fidmark.Mesh(SQUARE, [[0, 1, 2]]).triangle_count == 1
