//! The core's declared spec in Python: settings parsed from and emitted to kwargs, and the
//! declaration tables (`SETTINGS`, `OBSERVATION`, `INFO`, `REWARD`) as lists of dicts.

use crate::to_py;
use a1posture_core::controller::SENSORS;
use a1posture_core::randomize::{EpisodeParams, EPISODE_INFO};
use a1posture_core::spec::ObsSegment;
use a1posture_core::spec::{Dtype, InfoField, Kind, Read, Setting, Settings, Value};
use a1posture_core::task::{all_settings, StepInfo, TaskConfig, INFO, OBSERVATION, PRIVILEGED, REWARD};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};

/// The Python value of `value` as `setting`'s kind wants it, or a `TypeError`/`ValueError`
/// saying what was expected and what arrived.
fn to_value(setting: &Setting, value: &Bound<'_, PyAny>) -> PyResult<Value> {
    let name = setting.name;
    let wrong_type = || {
        PyTypeError::new_err(format!(
            "{name}: expected {}, got {} {}",
            setting.kind.expected(),
            value.get_type().name().map(|n| n.to_string()).unwrap_or_default(),
            value.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    };
    match setting.kind {
        Kind::Float { .. } => Ok(Value::Float(number(value).ok_or_else(wrong_type)?)),
        Kind::Int { .. } => {
            if is_bool(value) || !value.hasattr("__index__")? {
                return Err(wrong_type());
            }
            match value.extract::<i64>() {
                Ok(i) => Ok(Value::Int(i)),
                // Too large for i64: out of every declared range.
                Err(_) => Err(PyValueError::new_err(format!(
                    "{name}: expected {}, got an integer of {} digits",
                    setting.kind.expected(),
                    value.str()?.to_string().trim_start_matches('-').len()
                ))),
            }
        }
        Kind::Bool => {
            if !is_bool(value) {
                return Err(wrong_type());
            }
            Ok(Value::Bool(value.is_truthy()?))
        }
        Kind::Choice(_) => {
            if !value.is_instance_of::<PyString>() {
                return Err(wrong_type());
            }
            Ok(Value::Str(value.extract()?))
        }
        Kind::Range { .. } => {
            if let Some(x) = number(value) {
                return Ok(Value::Range(x, x));
            }
            if value.is_instance_of::<PyString>() {
                return Err(wrong_type());
            }
            let items: Vec<Bound<'_, PyAny>> = match value.try_iter() {
                Ok(it) => it.collect::<PyResult<_>>().map_err(|_| wrong_type())?,
                Err(_) => return Err(wrong_type()),
            };
            match items.as_slice() {
                [lo, hi] => Ok(Value::Range(
                    number(lo).ok_or_else(wrong_type)?,
                    number(hi).ok_or_else(wrong_type)?,
                )),
                _ => Err(wrong_type()),
            }
        }
    }
}

/// A Python bool or numpy bool.
fn is_bool(value: &Bound<'_, PyAny>) -> bool {
    value.is_instance_of::<PyBool>() || value.get_type().name().is_ok_and(|n| n == "bool_")
}

/// `value` as a float if it is a number (a float, an int or anything with `__float__`, not a
/// bool).
fn number(value: &Bound<'_, PyAny>) -> Option<f64> {
    let numeric = value.is_instance_of::<PyFloat>()
        || value.is_instance_of::<PyInt>()
        || value.hasattr("__float__").unwrap_or(false);
    if is_bool(value) || !numeric {
        return None;
    }
    value.extract::<f64>().ok()
}

/// A [`Value`] as a Python object.
fn to_object<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Float(x) => PyFloat::new(py, *x).into_any(),
        Value::Int(i) => i.into_pyobject(py)?.into_any(),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Str(s) => PyString::new(py, s).into_any(),
        Value::Range(lo, hi) => pyo3::types::PyTuple::new(py, [*lo, *hi])?.into_any(),
    })
}

/// `(name, value)` pairs of `kwargs`, each checked against its declaration; an unknown key
/// is a `TypeError` in Python's own wording.
pub fn pairs(
    owner: &str,
    kwargs: Option<&Bound<'_, PyDict>>,
    allowed: &[&'static Setting],
) -> PyResult<Vec<(String, Value)>> {
    let Some(kwargs) = kwargs else {
        return Ok(Vec::new());
    };
    let mut out = Vec::with_capacity(kwargs.len());
    for (key, value) in kwargs.iter() {
        let key: String = key.extract()?;
        let Some(setting) = allowed.iter().find(|s| s.name == key) else {
            let names: Vec<&str> = allowed.iter().map(|s| s.name).collect();
            return Err(PyTypeError::new_err(format!(
                "{owner}() got an unexpected keyword argument '{key}'; allowed: {}",
                names.join(", ")
            )));
        };
        out.push((key, to_value(setting, &value)?));
    }
    Ok(out)
}

/// A task config from env kwargs.
pub fn task_config(owner: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<TaskConfig> {
    let pairs = pairs(owner, kwargs, &all_settings())?;
    TaskConfig::from_pairs(&pairs).map_err(to_py)
}

/// Every setting of `config` as a dict of env kwargs.
pub fn config_dict<'py, S: Settings>(py: Python<'py>, config: &S) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for s in S::settings() {
        d.set_item(s.name, to_object(py, &config.get(s.name).expect("declared"))?)?;
    }
    Ok(d)
}

/// The settings of `config` that differ from their defaults, as a dict of kwargs.
pub fn changed_settings<'py, S: Settings + Default>(
    py: Python<'py>,
    config: &S,
) -> PyResult<Bound<'py, PyDict>> {
    let (d, defaults) = (PyDict::new(py), S::default());
    for s in S::settings() {
        let v = config.get(s.name).expect("declared");
        if defaults.get(s.name) != Some(v.clone()) {
            d.set_item(s.name, to_object(py, &v)?)?;
        }
    }
    Ok(d)
}

/// The declarations of every setting, for `a1posture.spec`.
pub fn settings_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let defaults = TaskConfig::default();
    let rows = PyList::empty(py);
    for s in all_settings() {
        let d = PyDict::new(py);
        d.set_item("name", s.name)?;
        d.set_item("group", s.group.name())?;
        d.set_item(
            "default",
            to_object(py, &defaults.get(s.name).expect("declared"))?,
        )?;
        d.set_item("default_note", s.default_note)?;
        d.set_item("unit", s.unit)?;
        d.set_item("doc", s.doc.trim())?;
        d.set_item("expected", s.kind.expected())?;
        match s.kind {
            Kind::Float {
                min,
                max,
                min_exclusive,
            } => {
                d.set_item("type", "float")?;
                d.set_item("min", min)?;
                d.set_item("max", max)?;
                d.set_item("min_exclusive", min_exclusive)?;
            }
            Kind::Int { min, max } => {
                d.set_item("type", "int")?;
                d.set_item("min", min)?;
                d.set_item("max", max)?;
                d.set_item("min_exclusive", false)?;
            }
            Kind::Bool => d.set_item("type", "bool")?,
            Kind::Choice(names) => {
                d.set_item("type", "choice")?;
                d.set_item("choices", names.to_vec())?;
            }
            Kind::Range { min, max } => {
                d.set_item("type", "range")?;
                d.set_item("min", min)?;
                d.set_item("max", max)?;
                d.set_item("min_exclusive", false)?;
            }
        }
        rows.append(d)?;
    }
    Ok(rows)
}

/// The observation segments with their offsets.
pub fn observation_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    segment_table(py, OBSERVATION)
}

/// The privileged observation's segments with their offsets.
pub fn privileged_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    segment_table(py, PRIVILEGED)
}

/// The declared sensor record.
pub fn sensors_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let rows = PyList::empty(py);
    for s in SENSORS {
        let d = PyDict::new(py);
        d.set_item("name", s.name)?;
        d.set_item("size", s.size)?;
        d.set_item("unit", s.unit)?;
        d.set_item("frame", s.frame)?;
        d.set_item("required", s.required)?;
        d.set_item("doc", s.doc)?;
        rows.append(d)?;
    }
    Ok(rows)
}

fn segment_table<'py, C>(py: Python<'py>, segments: &[ObsSegment<C>]) -> PyResult<Bound<'py, PyList>> {
    let rows = PyList::empty(py);
    let mut start = 0;
    for seg in segments {
        let d = PyDict::new(py);
        d.set_item("name", seg.name)?;
        d.set_item("start", start)?;
        d.set_item("size", seg.size)?;
        d.set_item("unit", seg.unit)?;
        d.set_item("doc", seg.doc)?;
        d.set_item("noise", seg.noise)?;
        d.set_item("sensors", seg.sensors)?;
        rows.append(d)?;
        start += seg.size;
    }
    Ok(rows)
}

/// The info keys: the reward terms first, then [`INFO`].
pub fn info_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let rows = PyList::empty(py);
    for t in REWARD {
        let d = PyDict::new(py);
        d.set_item("name", format!("reward_{}", t.name))?;
        d.set_item("size", 1)?;
        d.set_item("dtype", Dtype::Float64.name())?;
        d.set_item("unit", "")?;
        d.set_item("doc", format!("unweighted reward term: {}", t.doc))?;
        rows.append(d)?;
    }
    for f in INFO {
        rows.append(info_row(py, f)?)?;
    }
    Ok(rows)
}

/// The reward terms with their weight settings.
pub fn reward_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let rows = PyList::empty(py);
    for t in REWARD {
        let d = PyDict::new(py);
        d.set_item("name", t.name)?;
        d.set_item("weight", t.weight)?;
        d.set_item("doc", t.doc)?;
        rows.append(d)?;
    }
    Ok(rows)
}

/// The info of the envs in `infos` as a dict of arrays with leading dimension N
/// (`squeeze`: one env, scalars as Python scalars and rows as 1-D arrays).
pub fn info_dict<'py>(py: Python<'py>, infos: &[StepInfo], squeeze: bool) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = infos.len();
    for (k, t) in REWARD.iter().enumerate() {
        let values: Vec<f64> = infos.iter().map(|i| i.reward_terms[k]).collect();
        let key = format!("reward_{}", t.name);
        if squeeze {
            d.set_item(key, values[0])?;
        } else {
            d.set_item(key, PyArray1::from_vec(py, values))?;
        }
    }
    for f in INFO {
        put_field(py, &d, f, infos, n, squeeze)?;
    }
    Ok(d)
}

fn put_field<'py, I>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    f: &InfoField<I>,
    infos: &[I],
    n: usize,
    squeeze: bool,
) -> PyResult<()> {
    macro_rules! put {
        ($read:expr) => {{
            let flat: Vec<_> = infos.iter().flat_map(|i| $read(i).iter().copied()).collect();
            if squeeze && f.size == 1 {
                d.set_item(f.name, flat[0])?;
            } else if squeeze || f.size == 1 {
                d.set_item(f.name, PyArray1::from_vec(py, flat))?;
            } else {
                d.set_item(f.name, PyArray1::from_vec(py, flat).reshape([n, f.size])?)?;
            }
        }};
    }
    match f.read {
        Read::Float(read) => put!(read),
        Read::Bool(read) => put!(read),
    }
    Ok(())
}

/// The keys of the reset info's episode values ([`EPISODE_INFO`]).
pub fn episode_info_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let rows = PyList::empty(py);
    for f in EPISODE_INFO {
        rows.append(info_row(py, f)?)?;
    }
    Ok(rows)
}

/// One info key's declaration as a dict.
fn info_row<'py, I>(py: Python<'py>, f: &InfoField<I>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", f.name)?;
    d.set_item("size", f.size)?;
    d.set_item("dtype", f.dtype().name())?;
    d.set_item("unit", f.unit)?;
    d.set_item("doc", f.doc)?;
    Ok(d)
}

/// The episode values of `params` as a dict of arrays with leading dimension N (`squeeze`:
/// one env, scalars as Python floats).
pub fn episode_dict<'py>(
    py: Python<'py>,
    params: &[EpisodeParams],
    squeeze: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for f in EPISODE_INFO {
        put_field(py, &d, f, params, params.len(), squeeze)?;
    }
    Ok(d)
}

/// Each randomisation preset's settings, `{name: {setting: value}}`.
pub fn presets_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    use a1posture_core::randomize::Preset;
    let out = PyDict::new(py);
    for (name, preset) in [("nominal", Preset::Nominal), ("robust", Preset::Robust)] {
        let d = PyDict::new(py);
        for (setting, v) in preset.settings() {
            d.set_item(*setting, to_object(py, &v.value())?)?;
        }
        out.set_item(name, d)?;
    }
    Ok(out)
}
