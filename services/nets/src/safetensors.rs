//! The safetensors format, written and read here (it is small): 8 bytes little-endian header
//! length N, N bytes of JSON `{name: {"dtype", "shape", "data_offsets": [begin, end]}, ...,
//! "__metadata__": {string: string}}`, then the little-endian tensor bytes. Files load with
//! `safetensors.numpy.load_file` / `safetensors.torch.load_file`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{NetsError, Result};

/// Tensor values of the dtypes we use.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I64(Vec<i64>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::F32(v) => v.len(),
            Values::F64(v) => v.len(),
            Values::I64(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn dtype(&self) -> &'static str {
        match self {
            Values::F32(_) => "F32",
            Values::F64(_) => "F64",
            Values::I64(_) => "I64",
        }
    }
}

/// One named tensor.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub values: Values,
}

impl NamedTensor {
    pub fn f32(name: impl Into<String>, shape: Vec<usize>, values: Vec<f32>) -> Self {
        NamedTensor { name: name.into(), shape, values: Values::F32(values) }
    }
    pub fn f64(name: impl Into<String>, shape: Vec<usize>, values: Vec<f64>) -> Self {
        NamedTensor { name: name.into(), shape, values: Values::F64(values) }
    }
}

#[derive(Serialize, Deserialize)]
struct Entry {
    dtype: String,
    shape: Vec<usize>,
    data_offsets: [usize; 2],
}

/// Serialises tensors (in the given order) and string metadata.
pub fn serialize(tensors: &[NamedTensor], metadata: &BTreeMap<String, String>) -> Result<Vec<u8>> {
    let mut header = serde_json::Map::new();
    if !metadata.is_empty() {
        header.insert("__metadata__".into(), serde_json::to_value(metadata).map_err(|e| NetsError::SafeTensors(e.to_string()))?);
    }
    let mut offset = 0usize;
    for t in tensors {
        if t.name == "__metadata__" || t.name.is_empty() {
            return Err(NetsError::SafeTensors(format!("invalid tensor name {:?}", t.name)));
        }
        if t.shape.iter().product::<usize>() != t.values.len() {
            return Err(NetsError::shape(format!("tensor {}", t.name), t.shape.iter().product::<usize>(), t.values.len()));
        }
        let bytes = t.values.len() * 8 / if matches!(t.values, Values::F32(_)) { 2 } else { 1 };
        let e = Entry { dtype: t.values.dtype().into(), shape: t.shape.clone(), data_offsets: [offset, offset + bytes] };
        if header.insert(t.name.clone(), serde_json::to_value(e).map_err(|e| NetsError::SafeTensors(e.to_string()))?).is_some() {
            return Err(NetsError::SafeTensors(format!("duplicate tensor name {:?}", t.name)));
        }
        offset += bytes;
    }
    let mut json = serde_json::to_vec(&header).map_err(|e| NetsError::SafeTensors(e.to_string()))?;
    while json.len() % 8 != 0 {
        json.push(b' ');
    }
    let mut out = Vec::with_capacity(8 + json.len() + offset);
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    for t in tensors {
        match &t.values {
            Values::F32(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Values::F64(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Values::I64(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
        }
    }
    Ok(out)
}

/// Parses a safetensors file: tensors sorted by data offset, and the metadata.
pub fn deserialize(bytes: &[u8]) -> Result<(Vec<NamedTensor>, BTreeMap<String, String>)> {
    let err = |m: String| NetsError::SafeTensors(m);
    if bytes.len() < 8 {
        return Err(err("file shorter than its 8-byte header length".into()));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let data_start = 8usize.checked_add(n).filter(|&e| e <= bytes.len()).ok_or_else(|| err(format!("header length {n} exceeds the file")))?;
    let header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..data_start]).map_err(|e| err(format!("header: {e}")))?;
    let data = &bytes[data_start..];
    let mut metadata = BTreeMap::new();
    let mut tensors = Vec::new();
    for (name, value) in header {
        if name == "__metadata__" {
            metadata = serde_json::from_value(value).map_err(|e| err(format!("__metadata__: {e}")))?;
            continue;
        }
        let e: Entry = serde_json::from_value(value).map_err(|e| err(format!("tensor {name}: {e}")))?;
        let [b, end] = e.data_offsets;
        if b > end || end > data.len() {
            return Err(err(format!("tensor {name}: offsets {b}..{end} outside the {} data bytes", data.len())));
        }
        let raw = &data[b..end];
        let numel = e.shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d)).ok_or_else(|| err(format!("tensor {name}: shape overflows")))?;
        let width = match e.dtype.as_str() {
            "F32" => 4,
            "F64" | "I64" => 8,
            other => return Err(err(format!("tensor {name}: unsupported dtype {other}"))),
        };
        if raw.len() != numel * width {
            return Err(err(format!("tensor {name}: {} bytes for shape {:?} of {}", raw.len(), e.shape, e.dtype)));
        }
        let values = match width {
            4 => Values::F32(raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4"))).collect()),
            _ if e.dtype == "F64" => Values::F64(raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8"))).collect()),
            _ => Values::I64(raw.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().expect("8"))).collect()),
        };
        tensors.push((b, NamedTensor { name, shape: e.shape, values }));
    }
    tensors.sort_by_key(|(b, _)| *b);
    Ok((tensors.into_iter().map(|(_, t)| t).collect(), metadata))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_garbage() {
        let ts = vec![
            NamedTensor::f32("a.weight", vec![2, 3], vec![1.0, -2.5, 3.0, f32::MIN_POSITIVE, 5.0, 6.0]),
            NamedTensor::f64("stats.mean", vec![2], vec![0.1, 1e300]),
            NamedTensor { name: "steps".into(), shape: vec![1], values: Values::I64(vec![-7]) },
        ];
        let mut md = BTreeMap::new();
        md.insert("format".to_string(), "devvfs".to_string());
        let bytes = serialize(&ts, &md).unwrap();
        let (back, md2) = deserialize(&bytes).unwrap();
        assert_eq!(back, ts);
        assert_eq!(md, md2);
        assert!(deserialize(&bytes[..bytes.len() - 1]).is_err());
        assert!(deserialize(&[1, 2, 3]).is_err());
        let mut bad = bytes.clone();
        bad[0] = 0xff;
        assert!(deserialize(&bad).is_err());
    }
}
