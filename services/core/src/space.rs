//! A Gymnasium space: what environments declare, checkpoints store and recordings carry. In
//! JSON (`{"Box": {"low": [...], "high": [...]}}` or `{"Discrete": {"n": 4}}`) infinite bounds
//! are the strings `"inf"` / `"-inf"`, so a space reads back exactly.

use serde::{de, Deserialize, Deserializer, Serialize};

/// A Gymnasium space.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Space {
    /// `Discrete(n)`: the integers 0..n.
    Discrete { n: u32 },
    /// `Box(low, high)` of one dimension; bounds may be infinite.
    Box {
        #[serde(with = "crate::json::f32s")]
        low: Vec<f32>,
        #[serde(with = "crate::json::f32s")]
        high: Vec<f32>,
    },
}

impl Space {
    /// A Box with the same bounds on every coordinate.
    pub fn uniform_box(dim: usize, low: f32, high: f32) -> Space {
        Space::Box { low: vec![low; dim], high: vec![high; dim] }
    }

    /// Number of f32 values an element of this space takes (1 for Discrete).
    pub fn flat_dim(&self) -> usize {
        match self {
            Space::Discrete { .. } => 1,
            Space::Box { low, .. } => low.len(),
        }
    }
}

impl<'de> Deserialize<'de> for Space {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Space, D::Error> {
        #[derive(Deserialize)]
        enum Raw {
            Discrete {
                n: u32,
            },
            Box {
                #[serde(with = "crate::json::f32s")]
                low: Vec<f32>,
                #[serde(with = "crate::json::f32s")]
                high: Vec<f32>,
            },
        }
        Ok(match Raw::deserialize(d)? {
            Raw::Discrete { n } => Space::Discrete { n },
            Raw::Box { low, high } => {
                if low.len() != high.len() {
                    return Err(de::Error::custom("a Box space's low and high differ in length"));
                }
                Space::Box { low, high }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn infinite_bounds_round_trip() {
        let s = Space::Box { low: vec![-4.8, f32::NEG_INFINITY], high: vec![4.8, f32::INFINITY] };
        let j = serde_json::to_string(&s).unwrap();
        assert_eq!(j, r#"{"Box":{"low":[-4.8,"-inf"],"high":[4.8,"inf"]}}"#);
        assert_eq!(serde_json::from_str::<Space>(&j).unwrap(), s);
        assert!(serde_json::from_str::<Space>(r#"{"Box":{"low":[1],"high":[1,2]}}"#).is_err());
    }
}
