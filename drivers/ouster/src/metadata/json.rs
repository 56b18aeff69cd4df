//! Typed, path-aware access to a JSON object: every lookup knows its full key path so a missing
//! or mistyped key is reported as `lidar_data_format.pixels_per_column`, not "missing field".

use serde_json::{Map, Value};

use super::MetadataError;

/// A JSON object together with the key path that led to it.
#[derive(Clone, Copy)]
pub(super) struct Obj<'a> {
    map: &'a Map<String, Value>,
    path: &'a str,
}

/// Owned key path of a child object, so `Obj` can borrow it.
pub(super) struct Section<'a> {
    map: &'a Map<String, Value>,
    path: String,
}

impl<'a> Section<'a> {
    pub(super) fn obj(&self) -> Obj<'_> {
        Obj {
            map: self.map,
            path: &self.path,
        }
    }
}

impl<'a> Obj<'a> {
    pub(super) fn root(map: &'a Map<String, Value>) -> Obj<'a> {
        Obj { map, path: "" }
    }

    pub(super) fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.to_string()
        } else {
            format!("{}.{k}", self.path)
        }
    }

    /// A present, non-null value.
    fn get(&self, k: &str) -> Option<&'a Value> {
        self.map.get(k).filter(|v| !v.is_null())
    }

    fn invalid(&self, k: &str, reason: impl Into<String>) -> MetadataError {
        MetadataError::Invalid {
            key: self.key(k),
            reason: reason.into(),
        }
    }

    pub(super) fn missing(&self, k: &str) -> MetadataError {
        MetadataError::Missing { key: self.key(k) }
    }

    fn opt<T>(
        &self,
        k: &str,
        what: &str,
        conv: impl Fn(&'a Value) -> Option<T>,
    ) -> Result<Option<T>, MetadataError> {
        match self.get(k) {
            None => Ok(None),
            Some(v) => conv(v)
                .map(Some)
                .ok_or_else(|| self.invalid(k, format!("expected {what}, found {v}"))),
        }
    }

    pub(super) fn section(&self, k: &str) -> Result<Option<Section<'a>>, MetadataError> {
        let path = self.key(k);
        self.opt(k, "an object", |v| v.as_object())
            .map(|m| m.map(|map| Section { map, path }))
    }

    pub(super) fn req_section(&self, k: &str) -> Result<Section<'a>, MetadataError> {
        self.section(k)?.ok_or_else(|| self.missing(k))
    }

    pub(super) fn f64(&self, k: &str) -> Result<Option<f64>, MetadataError> {
        self.opt(k, "a number", Value::as_f64)
    }

    pub(super) fn usize(&self, k: &str) -> Result<Option<usize>, MetadataError> {
        self.opt(k, "a non-negative integer", |v| {
            v.as_u64().and_then(|n| usize::try_from(n).ok())
        })
    }

    pub(super) fn req_usize(&self, k: &str) -> Result<usize, MetadataError> {
        self.usize(k)?.ok_or_else(|| self.missing(k))
    }

    pub(super) fn u32(&self, k: &str) -> Result<Option<u32>, MetadataError> {
        self.opt(k, "a 32-bit unsigned integer", |v| {
            v.as_u64().and_then(|n| u32::try_from(n).ok())
        })
    }

    pub(super) fn u16(&self, k: &str) -> Result<Option<u16>, MetadataError> {
        self.opt(k, "a 16-bit unsigned integer", |v| {
            v.as_u64().and_then(|n| u16::try_from(n).ok())
        })
    }

    pub(super) fn str(&self, k: &str) -> Result<Option<&'a str>, MetadataError> {
        self.opt(k, "a string", Value::as_str)
    }

    pub(super) fn req_str(&self, k: &str) -> Result<&'a str, MetadataError> {
        self.str(k)?.ok_or_else(|| self.missing(k))
    }

    pub(super) fn string(&self, k: &str) -> Result<String, MetadataError> {
        Ok(self.str(k)?.unwrap_or_default().to_string())
    }

    /// Serial numbers are strings in every metadata version; a number is accepted too.
    pub(super) fn serial(&self, k: &str) -> Result<u64, MetadataError> {
        let v = self.opt(k, "a serial number", |v| match v {
            Value::String(s) if s.is_empty() => Some(0),
            Value::String(s) => s.trim().parse().ok(),
            Value::Number(n) => n.as_u64(),
            _ => None,
        })?;
        Ok(v.unwrap_or(0))
    }

    pub(super) fn f64_vec(&self, k: &str) -> Result<Option<Vec<f64>>, MetadataError> {
        self.opt(k, "an array of numbers", |v| {
            v.as_array()?.iter().map(Value::as_f64).collect()
        })
    }

    pub(super) fn req_f64_vec(&self, k: &str) -> Result<Vec<f64>, MetadataError> {
        self.f64_vec(k)?.ok_or_else(|| self.missing(k))
    }

    pub(super) fn i32_vec(&self, k: &str) -> Result<Option<Vec<i32>>, MetadataError> {
        self.opt(k, "an array of integers", |v| {
            v.as_array()?
                .iter()
                .map(|e| e.as_i64().and_then(|n| i32::try_from(n).ok()))
                .collect()
        })
    }

    /// A row-major 4x4 matrix.
    pub(super) fn mat4(&self, k: &str) -> Result<Option<[f64; 16]>, MetadataError> {
        let v = self.f64_vec(k)?;
        v.map(|v| {
            <[f64; 16]>::try_from(v.as_slice())
                .map_err(|_| self.invalid(k, format!("expected 16 numbers, found {}", v.len())))
        })
        .transpose()
    }

    /// `[first, last]` of two u16.
    pub(super) fn u16_pair(&self, k: &str) -> Result<Option<(u16, u16)>, MetadataError> {
        self.opt(k, "a pair of column indices", |v| {
            let a = v.as_array()?;
            if a.len() != 2 {
                return None;
            }
            let x = u16::try_from(a[0].as_u64()?).ok()?;
            let y = u16::try_from(a[1].as_u64()?).ok()?;
            Some((x, y))
        })
    }

    /// A key whose value must be one of a closed set of names.
    pub(super) fn named<T>(
        &self,
        k: &str,
        from_name: impl Fn(&str) -> Option<T>,
    ) -> Result<Option<T>, MetadataError> {
        match self.str(k)? {
            None => Ok(None),
            Some(name) => from_name(name)
                .map(Some)
                .ok_or_else(|| MetadataError::UnknownProfile {
                    key: self.key(k),
                    value: name.to_string(),
                }),
        }
    }
}
