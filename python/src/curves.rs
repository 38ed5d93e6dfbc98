//! A run's curves as columns for a pyarrow Table, read by the library (`Curves::read`: the
//! curves.csv, curves.csv.gz or curves.parquet the run holds) and handed over as the bytes of
//! Arrow's buffers: no text between the file and the table.
//!
//! `curves_columns` is the one place here that knows the curves' columns: the world's own
//! (`measures::IDS`), then the library's table of measures (`measures::kept`: each column's
//! name and value), then the sweep axes.

use crate::to_py;
use cumulearn::run_dir::measures::{self, IDS};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::path::PathBuf;

/// One column: its name, its Arrow type (`"int64"`, `"float64"` or `"dictionary"`: int32
/// codes into a list of strings), its values' bytes (native order), and its validity bitmap
/// (Arrow's, least significant bit first; `None`: no nulls) or, for a dictionary, the strings.
type Column = (String, &'static str, Py<PyBytes>, PyObject);

/// The curves of the run in `run_dir` as (rows, columns), the rows in the order of the file
/// (block by block, each block's worlds in order), the columns in the file's order: world,
/// condition, seed, trial, the measures of the groups the file carries, the sweep axes.
#[pyfunction]
pub fn curves_columns(py: Python<'_>, run_dir: PathBuf) -> PyResult<(usize, Vec<Column>)> {
    let curves = py.allow_threads(|| cumulearn::run_dir::RunDir::read(&run_dir).curves()).map_err(to_py)?;
    let rows = curves.rows();
    let n = rows.len();
    let bytes = |v: Vec<u8>| PyBytes::new(py, &v).unbind();
    let ints = |f: &dyn Fn(&cumulearn::run_dir::Row) -> i64| -> Vec<u8> {
        rows.iter().flat_map(|r| f(r).to_ne_bytes()).collect()
    };
    let none = || py.None();
    let mut out: Vec<Column> = Vec::new();
    out.push((IDS[0].into(), "int64", bytes(ints(&|r| r.world as i64)), none()));
    // The conditions as a dictionary: codes into the names in order of first appearance.
    let mut names: Vec<&'static str> = Vec::new();
    let mut codes: Vec<u8> = Vec::with_capacity(4 * n);
    for r in &rows {
        let name = r.condition.name();
        let code = names.iter().position(|&c| c == name).unwrap_or_else(|| {
            names.push(name);
            names.len() - 1
        });
        codes.extend((code as i32).to_ne_bytes());
    }
    out.push((IDS[1].into(), "dictionary", bytes(codes), names.into_pyobject(py)?.into_any().unbind()));
    out.push((IDS[2].into(), "int64", bytes(ints(&|r| r.seed as i64)), none()));
    out.push((IDS[3].into(), "int64", bytes(ints(&|r| r.trial as i64)), none()));
    for m in measures::kept(curves.kept) {
        let values: Vec<Option<f64>> = rows.iter().map(|r| (m.get)(&r.block)).collect();
        let data: Vec<u8> = values.iter().flat_map(|v| v.unwrap_or(0.0).to_ne_bytes()).collect();
        let validity = if values.iter().all(Option::is_some) {
            none()
        } else {
            let mut bits = vec![0u8; n.div_ceil(8)];
            for (i, v) in values.iter().enumerate() {
                if v.is_some() {
                    bits[i / 8] |= 1 << (i % 8);
                }
            }
            bytes(bits).into_any()
        };
        out.push((m.name.to_string(), "float64", bytes(data), validity));
    }
    for (k, axis) in curves.axes.iter().enumerate() {
        let data: Vec<u8> = rows.iter().flat_map(|r| r.axes[k].to_ne_bytes()).collect();
        out.push((axis.clone(), "float64", bytes(data), none()));
    }
    Ok((n, out))
}
