//! `cumulearn.Config`: the embedded paper's config, a TOML file or a dict layered over it, then
//! `set`s, exactly as `--config FILE --set KEY=VALUE` layer them (`Config::layered`). Every
//! change is layered and validated at once, so a bad key or value raises `ValueError` with
//! the CLI's message before any work, and leaves the config as it was.

use crate::to_py;
use cumulearn::experiment::config::Config;
use pyo3::exceptions::{PyKeyError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;

/// Where a dict given to `Config` is said to come from in messages.
const DICT_ORIGIN: &str = "the dict given to Config";

#[pyclass(module = "cumulearn", name = "Config", eq)]
#[derive(Clone, PartialEq)]
pub struct PyConfig {
    /// The layer over the paper's config: (TOML text, where it came from), as `--config`.
    file: Option<(String, String)>,
    /// The `set`s after it, in order, as `--set`s.
    sets: Vec<(String, toml::Value)>,
    /// The layers resolved and validated.
    pub config: Config,
}

impl PyConfig {
    /// A config file's text layered over the paper's, as `--config` (a run's config.toml).
    pub(crate) fn from_file_text(text: String, origin: String) -> PyResult<PyConfig> {
        PyConfig::layered(Some((text, origin)), Vec::new())
    }

    fn layered(file: Option<(String, String)>, sets: Vec<(String, toml::Value)>) -> PyResult<PyConfig> {
        let config = Config::layered(file.as_ref().map(|(t, o)| (t.as_str(), o.as_str())), &sets).map_err(to_py)?;
        Ok(PyConfig { file, sets, config })
    }
}

#[pymethods]
impl PyConfig {
    /// A config: the paper's, with `values` layered over it as a `--config` file would be.
    /// `values` is nested (`{"run": {"trials": 1000}}`) or dotted (`{"run.trials": 1000}`).
    #[new]
    #[pyo3(signature = (values=None))]
    fn new(values: Option<&Bound<'_, PyDict>>) -> PyResult<PyConfig> {
        let file = match values {
            Some(d) if !d.is_empty() => {
                let toml::Value::Table(table) = to_toml(d.as_any(), "")? else { unreachable!("a dict is a table") };
                let text = toml::to_string(&table).map_err(|e| PyTypeError::new_err(format!("{DICT_ORIGIN}: {e}")))?;
                Some((text, DICT_ORIGIN.to_string()))
            }
            _ => None,
        };
        PyConfig::layered(file, Vec::new())
    }

    /// The paper's experiment (the embedded configs/paper.toml).
    #[staticmethod]
    fn paper() -> PyResult<PyConfig> {
        PyConfig::layered(None, Vec::new())
    }

    /// A TOML file layered over the paper's config, as `--config PATH`.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<PyConfig> {
        let text = std::fs::read_to_string(&path)
            .map_err(|source| to_py(cumulearn::Error::Read { path: path.clone(), source }))?;
        PyConfig::layered(Some((text, path.display().to_string())), Vec::new())
    }

    /// A config from TOML text (`origin` names it in messages).
    #[staticmethod]
    #[pyo3(signature = (text, origin="the TOML text given to Config"))]
    fn from_toml_str(text: String, origin: &str) -> PyResult<PyConfig> {
        PyConfig::layered(Some((text, origin.to_string())), Vec::new())
    }

    /// Sets one key, as `--set KEY=VALUE`: `set("learning.Re", 10)`. A bad key or value
    /// raises `ValueError` and leaves the config unchanged.
    fn set(&mut self, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut sets = self.sets.clone();
        sets.push((key.to_string(), to_toml(value, key)?));
        *self = PyConfig::layered(self.file.clone(), sets)?;
        Ok(())
    }

    /// Sets every key of `values` (dotted keys), in order; all or none.
    fn update(&mut self, values: &Bound<'_, PyDict>) -> PyResult<()> {
        let mut sets = self.sets.clone();
        for (k, v) in values.iter() {
            let key: String = k.extract()?;
            sets.push((key.clone(), to_toml(&v, &key)?));
        }
        *self = PyConfig::layered(self.file.clone(), sets)?;
        Ok(())
    }

    /// A copy, to change without changing this one.
    fn copy(&self) -> PyConfig {
        self.clone()
    }

    /// The value at a dotted key of the resolved config (`config["learning.Re"]`).
    fn __getitem__(&self, py: Python<'_>, key: &str) -> PyResult<PyObject> {
        let tree = toml::Value::try_from(&self.config).expect("a config serializes");
        let mut cur = &tree;
        for part in key.split('.') {
            cur = cur.get(part).ok_or_else(|| PyKeyError::new_err(format!("no config key `{key}`")))?;
        }
        to_py_value(py, cur)
    }

    /// The resolved config as nested dicts.
    fn to_dict(&self, py: Python<'_>) -> PyResult<PyObject> {
        to_py_value(py, &toml::Value::try_from(&self.config).expect("a config serializes"))
    }

    /// The resolved config as TOML: what a run writes to its config.toml (before a sampled
    /// sweep draws its points).
    fn to_toml(&self) -> String {
        self.config.to_toml()
    }

    /// How many worlds the config's batch has (points x conditions x seeds), counted
    /// without drawing a sampled sweep's points.
    #[getter]
    fn worlds(&self) -> u64 {
        self.config.sweep.count() * self.config.run.conditions.len() as u64 * self.config.run.seeds as u64
    }

    fn __repr__(&self) -> String {
        let r = &self.config.run;
        let sets: Vec<String> = self.sets.iter().map(|(k, v)| format!("{k}={v}")).collect();
        format!(
            "Config({} over the paper's{}; {} worlds, {} trials)",
            self.file.as_ref().map_or("nothing", |(_, o)| o.as_str()),
            if sets.is_empty() { String::new() } else { format!(", set {}", sets.join(", ")) },
            self.worlds(),
            r.trials
        )
    }
}

/// A Python value as the TOML value a config file would hold (`key` names it in errors).
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let bad = |what: &str| {
        PyTypeError::new_err(format!(
            "config key `{key}`: {what} is not a config value (a bool, int, float, str, list or dict)"
        ))
    };
    if v.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(v.extract()?))
    } else if v.is_instance_of::<PyInt>() {
        Ok(toml::Value::Integer(v.extract().map_err(|_| bad("an integer this large"))?))
    } else if v.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(v.extract()?))
    } else if v.is_instance_of::<PyString>() {
        Ok(toml::Value::String(v.extract()?))
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: PyResult<Vec<toml::Value>> = v.try_iter()?.map(|x| to_toml(&x?, key)).collect();
        Ok(toml::Value::Array(items?))
    } else if let Ok(d) = v.downcast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| bad("a dict with a key that is not a str"))?;
            let inner = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
            t.insert(k, to_toml(&x, &inner)?);
        }
        Ok(toml::Value::Table(t))
    } else {
        Err(bad(&format!("a {}", v.get_type().name()?)))
    }
}

/// A TOML value as the Python value it reads as.
fn to_py_value(py: Python<'_>, v: &toml::Value) -> PyResult<PyObject> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any().unbind(),
        toml::Value::Array(a) => {
            let items: PyResult<Vec<PyObject>> = a.iter().map(|x| to_py_value(py, x)).collect();
            PyList::new(py, items?)?.into_any().unbind()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, to_py_value(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}
