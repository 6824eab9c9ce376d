//! JSON number helpers for recordings and for simulator states in checkpoints: finite floats
//! are JSON numbers (f32 in its shortest round-trip form, f64 exactly), non-finite ones the
//! strings `"NaN"`, `"inf"`, `"-inf"`, so that every value reads back bit for bit (JSON has no NaN).

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;

fn non_finite(x: f64) -> &'static str {
    if x.is_nan() {
        "NaN"
    } else if x > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

fn parse_non_finite<E: de::Error>(s: &str) -> Result<f64, E> {
    match s {
        "NaN" | "nan" => Ok(f64::NAN),
        "inf" | "Infinity" => Ok(f64::INFINITY),
        "-inf" | "-Infinity" => Ok(f64::NEG_INFINITY),
        _ => Err(E::custom(format!("{s:?} is not a number"))),
    }
}

struct NumVisitor;
impl Visitor<'_> for NumVisitor {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number or \"NaN\" / \"inf\" / \"-inf\"")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        parse_non_finite(v)
    }
}

/// An f64 that survives JSON.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct J64(pub f64);
/// An f32 that survives JSON (written in its shortest form).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct J32(pub f32);

impl Serialize for J64 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            s.serialize_f64(self.0)
        } else {
            s.serialize_str(non_finite(self.0))
        }
    }
}
impl<'de> Deserialize<'de> for J64 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NumVisitor).map(J64)
    }
}
impl Serialize for J32 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            s.serialize_f32(self.0)
        } else {
            s.serialize_str(non_finite(self.0 as f64))
        }
    }
}
impl<'de> Deserialize<'de> for J32 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // A shortest-form f32 parsed as the nearest f64, then rounded to f32, is the f32.
        d.deserialize_any(NumVisitor).map(|x| J32(x as f32))
    }
}

pub mod f64s {
    use super::*;
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&x| J64(x)))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<J64>::deserialize(d)?.into_iter().map(|x| x.0).collect())
    }
}

pub mod f32s {
    use super::*;
    pub fn serialize<S: Serializer>(v: &[f32], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&x| J32(x)))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
        Ok(Vec::<J32>::deserialize(d)?.into_iter().map(|x| x.0).collect())
    }
}

pub mod f64_one {
    use super::*;
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        J64(*v).serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(J64::deserialize(d)?.0)
    }
}

pub mod f64_map {
    use super::*;
    pub fn serialize<S: Serializer>(v: &BTreeMap<String, f64>, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(v.iter().map(|(k, &x)| (k, J64(x))))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
        Ok(BTreeMap::<String, J64>::deserialize(d)?.into_iter().map(|(k, x)| (k, x.0)).collect())
    }
}
