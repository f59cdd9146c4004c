//! Small helpers that walk a parsed YAML tree by hand, so every error can name the file, the
//! exact field path (`lanes[3].to`) and the problem in our own words.

use crate::error::MapError;
use serde_yaml::{Mapping, Value};

/// Parse YAML text into a tree; syntax errors keep serde_yaml's line/column.
pub(crate) fn parse(text: &str, origin: &str) -> Result<Value, MapError> {
    serde_yaml::from_str::<Value>(text).map_err(|e| MapError::Yaml {
        origin: origin.to_string(),
        message: e.to_string(),
    })
}

/// Join a parent path and a key: `""` + `resolution` → `resolution`, `lanes[3]` + `to` →
/// `lanes[3].to`.
pub(crate) fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A YAML mapping with string keys, and where it sits in the file.
pub(crate) struct Obj<'a> {
    pub origin: &'a str,
    pub path: String,
    map: &'a Mapping,
}

impl<'a> Obj<'a> {
    /// View `v` as a mapping; `what` describes the expected content for the error.
    pub fn new(v: &'a Value, origin: &'a str, path: String) -> Result<Self, MapError> {
        match v {
            Value::Mapping(map) => {
                for k in map.keys() {
                    if !matches!(k, Value::String(_)) {
                        return Err(MapError::field(
                            origin,
                            if path.is_empty() {
                                "(top level)".to_string()
                            } else {
                                path.clone()
                            },
                            format!("keys must be strings, got {}", describe(k)),
                        ));
                    }
                }
                Ok(Obj { origin, path, map })
            }
            other => Err(MapError::field(
                origin,
                if path.is_empty() {
                    "(top level)".to_string()
                } else {
                    path
                },
                format!(
                    "expected a mapping of `key: value` pairs, got {}",
                    describe(other)
                ),
            )),
        }
    }

    /// Reject keys outside `allowed` (serde's `deny_unknown_fields`, by hand).
    pub fn deny_unknown(&self, allowed: &[&str]) -> Result<(), MapError> {
        for k in self.map.keys() {
            if let Value::String(k) = k {
                if !allowed.contains(&k.as_str()) {
                    return Err(MapError::field(
                        self.origin,
                        join(&self.path, k),
                        format!("unknown field, expected one of: {}", allowed.join(", ")),
                    ));
                }
            }
        }
        Ok(())
    }

    pub fn get(&self, key: &str) -> Option<&'a Value> {
        self.map.get(key)
    }

    pub fn field(&self, key: &str) -> String {
        join(&self.path, key)
    }

    pub fn req(&self, key: &str) -> Result<&'a Value, MapError> {
        self.get(key)
            .ok_or_else(|| MapError::field(self.origin, self.field(key), "missing required field"))
    }

    pub fn f64(&self, key: &str) -> Result<f64, MapError> {
        as_f64(self.req(key)?, self.origin, &self.field(key))
    }

    pub fn str(&self, key: &str) -> Result<&'a str, MapError> {
        as_str(self.req(key)?, self.origin, &self.field(key))
    }

    pub fn opt_str(&self, key: &str) -> Result<Option<&'a str>, MapError> {
        self.get(key)
            .map(|v| as_str(v, self.origin, &self.field(key)))
            .transpose()
    }
}

/// A number (YAML int or float, `.nan`/`.inf` included: range checks come later).
pub(crate) fn as_f64(v: &Value, origin: &str, field: &str) -> Result<f64, MapError> {
    match v {
        Value::Number(n) => n
            .as_f64()
            .ok_or_else(|| MapError::field(origin, field, format!("must be a number, got {n}"))),
        other => Err(MapError::field(
            origin,
            field,
            format!("must be a number, got {}", describe(other)),
        )),
    }
}

pub(crate) fn as_str<'v>(v: &'v Value, origin: &str, field: &str) -> Result<&'v str, MapError> {
    match v {
        Value::String(s) => Ok(s.as_str()),
        Value::Number(n) => Err(MapError::field(
            origin,
            field,
            format!("must be a string, got the number {n} (quote it: \"{n}\")"),
        )),
        other => Err(MapError::field(
            origin,
            field,
            format!("must be a string, got {}", describe(other)),
        )),
    }
}

pub(crate) fn as_seq<'v>(v: &'v Value, origin: &str, field: &str) -> Result<&'v [Value], MapError> {
    match v {
        Value::Sequence(s) => Ok(s.as_slice()),
        other => Err(MapError::field(
            origin,
            field,
            format!("must be a list, got {}", describe(other)),
        )),
    }
}

/// A short description of a value for error messages (`the string "abc"`, `a list`).
pub(crate) fn describe(v: &Value) -> String {
    match v {
        Value::Null => "nothing (null)".to_string(),
        Value::Bool(b) => format!("the boolean {b}"),
        Value::Number(n) => format!("the number {n}"),
        Value::String(s) => {
            let mut s = s.clone();
            if s.chars().count() > 40 {
                s = s.chars().take(40).collect::<String>() + "…";
            }
            format!("the string {s:?}")
        }
        Value::Sequence(_) => "a list".to_string(),
        Value::Mapping(_) => "a mapping".to_string(),
        Value::Tagged(t) => format!("a value tagged {}", t.tag),
    }
}

/// Write a string as a YAML scalar that reads back as the same string: plain when that is
/// unambiguous (ids like `J1`, file names like `paper.pgm`), double-quoted with escapes
/// otherwise.
pub(crate) fn quote(s: &str) -> String {
    if is_plain_safe(s) {
        return s.to_string();
    }
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            ' '..='~' => out.push(c),
            c if (c as u32) <= 0xFFFF => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push_str(&format!("\\U{:08X}", c as u32)),
        }
    }
    out.push('"');
    out
}

fn is_plain_safe(s: &str) -> bool {
    let mut chars = s.chars();
    let Some(first) = chars.next() else {
        return false;
    };
    if !(first.is_ascii_alphabetic() || first == '_') {
        return false;
    }
    if !chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/')) {
        return false;
    }
    // Words some YAML readers (1.1 or 1.2 core schema) turn into booleans, nulls or numbers.
    let lower = s.to_ascii_lowercase();
    !matches!(
        lower.as_str(),
        "true" | "false" | "null" | "yes" | "no" | "on" | "off" | "y" | "n" | "inf" | "nan"
    )
}

/// Format an f64 so that YAML reads back the identical value (Rust's shortest round-trip
/// representation; always has a `.` or an exponent so it stays a float).
pub(crate) fn float(v: f64) -> String {
    format!("{v:?}")
}
