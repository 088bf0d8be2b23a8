//! No Rust panic crosses into Python. pyo3 would raise `pyo3_runtime.PanicException`, which
//! derives from `BaseException`: a user's `except Exception` misses it and Blender treats it
//! as fatal to the operator. Every call into fidmark-core goes through [`detach`] (GIL
//! released) or [`guarded`] (GIL held), which turn a panic into `fidmark.FidmarkError`
//! saying it is a bug to report.
//!
//! Panics on rayon's worker threads are resumed on the calling thread when the parallel call
//! returns, so they are caught here too. This needs unwinding: no profile may set
//! `panic = "abort"` (the test `test_rust_panic_becomes_fidmark_error` would then crash).

use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::marker::Ungil;
use pyo3::prelude::*;

use crate::FidmarkError;

/// Runs `f` with the GIL released, as `py.detach(f)`, a panic becoming a `FidmarkError`.
///
/// `py.detach(|| work())` becomes `guard::detach(py, || work())?`.
pub(crate) fn detach<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: Ungil + Send + FnOnce() -> T,
    T: Ungil + Send,
{
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(internal_error)
}

/// Runs `f` with the GIL held, a panic becoming a `FidmarkError`.
pub(crate) fn guarded<T>(f: impl FnOnce() -> T) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).map_err(internal_error)
}

/// The panic as an exception. The state it interrupted is dropped with it: every guarded
/// call works on its own copies and shares only immutable data (`Arc<Mesh>`, `Arc<Template>`),
/// so nothing the caller holds is left half-changed.
fn internal_error(payload: Box<dyn Any + Send>) -> PyErr {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into());
    FidmarkError::new_err(format!(
        "internal error: {message}; this is a bug in fidmark, please report it with the input \
         that caused it"
    ))
}

/// `fidmark._native._panic_for_test(in_thread_pool=False)`: panics inside the guard, on the
/// calling thread or on one of rayon's workers, so the tests can prove the conversion.
#[pyfunction]
#[pyo3(signature = (in_thread_pool=false))]
pub fn _panic_for_test(py: Python<'_>, in_thread_pool: bool) -> PyResult<()> {
    detach(py, move || {
        if in_thread_pool {
            rayon::join(
                || (),
                || panic!("deliberate panic on a worker thread (test hook)"),
            );
        } else {
            panic!("deliberate panic (test hook)");
        }
    })
}
