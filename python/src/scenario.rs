//! `pac_cosim.Scenario`: a scenario file as the CLI reads it, with dotted overrides validated
//! by the same validator (and so refused with the same messages).

use std::path::{Path, PathBuf};

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::errors;

/// A loaded and validated scenario. Immutable: `with_` gives a new one.
#[pyclass(module = "pac_cosim", frozen, name = "Scenario")]
pub struct Scenario {
    /// The file its messages and reports name; files it refers to resolve from its directory.
    pub path: PathBuf,
    /// The text as given, and the overrides applied to it in order.
    text: String,
    overrides: Vec<(String, Option<toml::Value>)>,
    pub scenario: protocol::Scenario,
}

/// Where a scenario given as text is said to come from.
const TEXT_PATH: &str = "<toml>";

#[pymethods]
impl Scenario {
    /// Reads, parses and validates a scenario file (as `orchestrator run FILE` does).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Scenario> {
        let text = std::fs::read_to_string(&path).map_err(|source| {
            errors::scenario(protocol::ScenarioError::Read {
                file: path.clone(),
                source,
            })
        })?;
        py.detach(|| {
            errors::no_panic(errors::Kind::Scenario, || {
                Scenario::parse(path, text, Vec::new())
            })
        })
    }

    /// Parses and validates scenario text; `path` (default "<toml>") is what messages name
    /// and where the files it refers to are looked for.
    #[staticmethod]
    #[pyo3(signature = (text, path = None))]
    fn from_toml(py: Python<'_>, text: String, path: Option<PathBuf>) -> PyResult<Scenario> {
        let path = path.unwrap_or_else(|| PathBuf::from(TEXT_PATH));
        py.detach(|| {
            errors::no_panic(errors::Kind::Scenario, || {
                Scenario::parse(path, text, Vec::new())
            })
        })
    }

    /// A new scenario with dotted keys set: `{"observer.gamma": 10, "train.speed_kmh": 250}`.
    /// A value of None removes the key. Validated as a whole, as a file would be.
    fn with_(&self, py: Python<'_>, overrides: &Bound<'_, PyDict>) -> PyResult<Scenario> {
        let mut all = self.overrides.clone();
        for (key, value) in overrides.iter() {
            let key: String = key
                .extract()
                .map_err(|_| PyTypeError::new_err("override keys are dotted strings"))?;
            let value = if value.is_none() {
                None
            } else {
                Some(to_toml(&value).map_err(|message| {
                    PyTypeError::new_err(format!("override `{key}`: {message}"))
                })?)
            };
            all.push((key, value));
        }
        let (path, text) = (self.path.clone(), self.text.clone());
        py.detach(|| errors::no_panic(errors::Kind::Scenario, || Scenario::parse(path, text, all)))
    }

    /// The file the scenario was read from ("<toml>" for text).
    #[getter(path)]
    fn path_py(&self) -> PathBuf {
        self.path.clone()
    }

    /// The scenario as the run sees it, as TOML (what a recording stores).
    fn to_toml(&self) -> String {
        self.scenario.to_toml_string()
    }

    /// The overrides applied, in order, as (dotted key, value or None).
    #[getter]
    fn overrides<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items = self
            .overrides
            .iter()
            .map(|(k, v)| {
                let value = match v {
                    Some(v) => from_toml(py, v)?,
                    None => py.None().into_bound(py),
                };
                PyTuple::new(py, [k.into_pyobject(py)?.into_any(), value])
            })
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }

    /// Communication step h, s.
    #[getter]
    fn step(&self) -> f64 {
        self.scenario.simulation.step
    }

    /// Number of communication steps N (the run table has N + 1 rows).
    #[getter]
    fn steps(&self) -> u64 {
        self.scenario.steps()
    }

    fn __repr__(&self) -> String {
        let overrides: Vec<&str> = self.overrides.iter().map(|(k, _)| k.as_str()).collect();
        if overrides.is_empty() {
            format!("Scenario({:?})", self.path.display().to_string())
        } else {
            format!(
                "Scenario({:?}, overriding {})",
                self.path.display().to_string(),
                overrides.join(", ")
            )
        }
    }
}

impl Scenario {
    fn parse(
        path: PathBuf,
        text: String,
        overrides: Vec<(String, Option<toml::Value>)>,
    ) -> PyResult<Scenario> {
        let effective = if overrides.is_empty() {
            text.clone()
        } else {
            protocol::with_overrides(&text, &path, &overrides).map_err(errors::scenario)?
        };
        let scenario =
            protocol::Scenario::from_toml_in(&effective, &path).map_err(errors::scenario)?;
        Ok(Scenario {
            path,
            text,
            overrides,
            scenario,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// A Python value as TOML: bool, int, float, str, lists of those, dicts of those.
fn to_toml(value: &Bound<'_, PyAny>) -> Result<toml::Value, String> {
    if value.is_instance_of::<PyBool>() {
        return value
            .extract::<bool>()
            .map(toml::Value::Boolean)
            .map_err(|e| e.to_string());
    }
    if value.is_instance_of::<PyInt>() {
        return value
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|e| e.to_string());
    }
    if value.is_instance_of::<PyFloat>() {
        return value
            .extract::<f64>()
            .map(toml::Value::Float)
            .map_err(|e| e.to_string());
    }
    if value.is_instance_of::<PyString>() {
        return value
            .extract::<String>()
            .map(toml::Value::String)
            .map_err(|e| e.to_string());
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in dict.iter() {
            let k: String = k
                .extract()
                .map_err(|_| "table keys are strings".to_string())?;
            table.insert(k, to_toml(&v)?);
        }
        return Ok(toml::Value::Table(table));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items = value
            .try_iter()
            .map_err(|e| e.to_string())?
            .map(|item| to_toml(&item.map_err(|e| e.to_string())?))
            .collect::<Result<Vec<_>, _>>()?;
        return Ok(toml::Value::Array(items));
    }
    // numpy scalars and other numbers convert through float.
    if let Ok(f) = value.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(format!(
        "a {} is not a scenario value (bool, int, float, str, list, dict)",
        value
            .get_type()
            .name()
            .map_or("?".into(), |n| n.to_string())
    ))
}

/// A TOML value as Python.
fn from_toml<'py>(py: Python<'py>, value: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(items) => PyList::new(
            py,
            items
                .iter()
                .map(|v| from_toml(py, v))
                .collect::<PyResult<Vec<_>>>()?,
        )?
        .into_any(),
        toml::Value::Table(t) => {
            let dict = PyDict::new(py);
            for (k, v) in t {
                dict.set_item(k, from_toml(py, v)?)?;
            }
            dict.into_any()
        }
    })
}
