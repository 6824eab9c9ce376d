//! Gymnasium spaces as stored in checkpoint metadata (same JSON shape as devvfs-actor's
//! `Space`, with infinite bounds written as the strings "inf" / "-inf").

use serde::{Deserialize, Deserializer, Serialize, Serializer};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SpaceSpec {
    Discrete { n: u32 },
    Box {
        #[serde(serialize_with = "ser_bounds", deserialize_with = "de_bounds")]
        low: Vec<f32>,
        #[serde(serialize_with = "ser_bounds", deserialize_with = "de_bounds")]
        high: Vec<f32>,
    },
}

impl SpaceSpec {
    pub fn flat_dim(&self) -> usize {
        match self {
            SpaceSpec::Discrete { .. } => 1,
            SpaceSpec::Box { low, .. } => low.len(),
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Bound {
    Num(f32),
    Text(String),
}

fn ser_bounds<S: Serializer>(v: &[f32], s: S) -> Result<S::Ok, S::Error> {
    let b: Vec<Bound> = v
        .iter()
        .map(|&x| if x.is_finite() { Bound::Num(x) } else if x > 0.0 { Bound::Text("inf".into()) } else if x < 0.0 { Bound::Text("-inf".into()) } else { Bound::Text("nan".into()) })
        .collect();
    b.serialize(s)
}

fn de_bounds<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
    let b: Vec<Bound> = Vec::deserialize(d)?;
    b.into_iter()
        .map(|b| match b {
            Bound::Num(x) => Ok(x),
            Bound::Text(t) => match t.as_str() {
                "inf" | "+inf" | "Infinity" => Ok(f32::INFINITY),
                "-inf" | "-Infinity" => Ok(f32::NEG_INFINITY),
                other => Err(serde::de::Error::custom(format!("bound {other:?} is not a number, \"inf\" or \"-inf\""))),
            },
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn infinite_bounds_round_trip() {
        let s = SpaceSpec::Box { low: vec![-4.8, f32::NEG_INFINITY], high: vec![4.8, f32::INFINITY] };
        let j = serde_json::to_string(&s).unwrap();
        assert_eq!(j, r#"{"Box":{"low":[-4.8,"-inf"],"high":[4.8,"inf"]}}"#);
        assert_eq!(serde_json::from_str::<SpaceSpec>(&j).unwrap(), s);
    }
}
