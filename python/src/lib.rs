//! `ecodrive._ecodrive`: the Rust half of the Python package. A thin layer over
//! `ecodrive-core` (the same `agent::Env`, world, camera, rules, reward and baselines that
//! `ecodrive eval` and the page run): [`batch::Batch`] steps n environments in Rust, with
//! the GIL released, and hands back one flat buffer per field; `run_baselines` runs IDM and
//! GBTPA through the evaluation protocol. The Gymnasium classes are Python
//! (`python/ecodrive/`), since a PyO3 class cannot subclass `gymnasium.Env`.

mod baselines;
mod batch;
mod config;

use ecodrive_core::Error;
use ecodrive_core::agent::STACK;
use ecodrive_core::camera::{HEIGHT, INPUT_SIZE, WIDTH};
use ecodrive_core::ego::sensors::OBS_LEN;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// A core error as a Python exception: misuse of an episode (a step after its end) is a
/// RuntimeError; everything else comes from a value the caller passed (ValueError).
fn py_err(e: Error) -> PyErr {
    py_err_at(e, None)
}

/// [`py_err`] naming the environment of a batch it happened in.
fn py_err_at(e: Error, env: Option<usize>) -> PyErr {
    let msg = match env {
        Some(k) => format!("env {k}: {e}"),
        None => e.to_string(),
    };
    match e {
        Error::Env(_) => PyRuntimeError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

#[pymodule]
fn _ecodrive(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<batch::Batch>()?;
    m.add_function(wrap_pyfunction!(baselines::run_baselines, m)?)?;
    m.add("INFO_KEYS", batch::INFO_KEYS.to_vec())?;
    m.add("STACK", STACK)?;
    m.add("OBS_LEN", OBS_LEN)?;
    m.add("IMAGE_SHAPE", (3 * STACK, INPUT_SIZE, INPUT_SIZE))?;
    m.add("FRAME_SHAPE", (HEIGHT, WIDTH, 3))?;
    m.add("ACTIONS", ecodrive_core::agent::ACTION_COUNT)?;
    Ok(())
}
