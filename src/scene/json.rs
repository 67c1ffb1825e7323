//! Small readers for the raw `serde_json::Value` of a glTF file: every lookup checks the type
//! and answers `Err(problem)` instead of panicking, so callers can wrap it in a [`LoadError`]
//! naming the element.
//!
//! [`LoadError`]: super::LoadError

use glam::DVec3;
use serde_json::Value;

/// `value[key]` when `value` is an object and the key is present.
pub(crate) fn field<'a>(value: &'a Value, key: &str) -> Option<&'a Value> {
    value.as_object().and_then(|o| o.get(key))
}

/// Follows a path of object keys.
pub(crate) fn path<'a>(value: &'a Value, keys: &[&str]) -> Option<&'a Value> {
    let mut v = value;
    for k in keys {
        v = field(v, k)?;
    }
    Some(v)
}

/// `value[key]` as an array, `None` when absent; an error when present but not an array.
pub(crate) fn array<'a>(value: &'a Value, key: &str) -> Result<Option<&'a Vec<Value>>, String> {
    match field(value, key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Array(a)) => Ok(Some(a)),
        Some(_) => Err(format!("`{key}` is not an array")),
    }
}

/// A finite number, or `default` when absent.
pub(crate) fn number(value: &Value, key: &str, default: f64) -> Result<f64, String> {
    match field(value, key) {
        None => Ok(default),
        Some(v) => match v.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            Some(x) => Err(format!("`{key}` is not finite ({x})")),
            None => Err(format!("`{key}` is not a number ({})", short(v))),
        },
    }
}

/// An optional finite number.
pub(crate) fn opt_number(value: &Value, key: &str) -> Result<Option<f64>, String> {
    match field(value, key) {
        None => Ok(None),
        Some(_) => number(value, key, 0.0).map(Some),
    }
}

/// An array of three finite numbers, or `default` when absent.
pub(crate) fn vec3(value: &Value, key: &str, default: DVec3) -> Result<DVec3, String> {
    let Some(v) = field(value, key) else {
        return Ok(default);
    };
    let bad = || format!("`{key}` is not an array of 3 numbers ({})", short(v));
    let a = v.as_array().ok_or_else(bad)?;
    if a.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().filter(|x| x.is_finite()).ok_or_else(bad)?;
    }
    Ok(DVec3::from_array(out))
}

/// An optional string.
pub(crate) fn string<'a>(value: &'a Value, key: &str) -> Result<Option<&'a str>, String> {
    match field(value, key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::String(s)) => Ok(Some(s)),
        Some(v) => Err(format!("`{key}` is not a string ({})", short(v))),
    }
}

/// A required non-negative integer index.
pub(crate) fn index(value: &Value, key: &str) -> Result<usize, String> {
    match field(value, key) {
        None => Err(format!("`{key}` is missing")),
        Some(v) => v
            .as_u64()
            .and_then(|i| usize::try_from(i).ok())
            .ok_or_else(|| format!("`{key}` is not a non-negative integer ({})", short(v))),
    }
}

/// A value shortened for an error message.
pub(crate) fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 40 {
        let mut t: String = s.chars().take(40).collect();
        t.push('…');
        t
    } else {
        s
    }
}
