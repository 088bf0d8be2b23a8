"""Bad input gives a fidmark exception with a message a user understands, never a crash.

The bad scans, arrays, files and templates themselves are listed in bad_inputs.py and tried
by test_bad_inputs.py; here is what is not about one input: the exception classes, writing,
and a bug in Rust.
"""

import numpy as np
import pytest

import fidmark

SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float32)


def test_exception_hierarchy():
    assert issubclass(fidmark.MeshError, fidmark.FidmarkError)
    assert issubclass(fidmark.FileError, fidmark.FidmarkError)
    assert issubclass(fidmark.FidmarkError, Exception)


def test_unwritable_target(tmp_path):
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
