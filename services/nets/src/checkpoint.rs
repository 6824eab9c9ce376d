//! Checkpoints: a directory with `model.safetensors` (every float array: weights, optimiser
//! moments, normalisation statistics; names in the crate docs) and `meta.json` (everything
//! else: spaces, network config, algorithm config and state, counters, seeds). Both are
//! written to temporary files and renamed, so a crash never leaves half a checkpoint.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{NetsError, Result};
use crate::normalize::RunningMeanStd;
use crate::optim::Adam;
use crate::params::ParamInfo;
use crate::safetensors::{deserialize, serialize, NamedTensor, Values};

pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const META_FILE: &str = "meta.json";
/// Bumped when the layout of a checkpoint changes.
pub const FORMAT_VERSION: u32 = 1;

/// burn layout -> PyTorch layout: 2-D parameters (Linear weights, burn `[in, out]`) are
/// transposed to `[out, in]`.
fn to_torch(info: &ParamInfo, values: &[f32]) -> (Vec<usize>, Vec<f32>) {
    if info.shape.len() == 2 {
        let (r, c) = (info.shape[0], info.shape[1]);
        let mut t = vec![0.0f32; r * c];
        for i in 0..r {
            for j in 0..c {
                t[j * r + i] = values[i * c + j];
            }
        }
        (vec![c, r], t)
    } else {
        (info.shape.clone(), values.to_vec())
    }
}

fn from_torch(info: &ParamInfo, t: &NamedTensor) -> Result<Vec<f32>> {
    let want: Vec<usize> = if info.shape.len() == 2 { vec![info.shape[1], info.shape[0]] } else { info.shape.clone() };
    if t.shape != want {
        return Err(NetsError::Checkpoint(format!("tensor {} has shape {:?}, the network needs {:?}", t.name, t.shape, want)));
    }
    let Values::F32(v) = &t.values else {
        return Err(NetsError::Checkpoint(format!("tensor {} is not F32", t.name)));
    };
    if info.shape.len() == 2 {
        let (r, c) = (info.shape[0], info.shape[1]);
        let mut out = vec![0.0f32; r * c];
        for i in 0..r {
            for j in 0..c {
                out[i * c + j] = v[j * r + i];
            }
        }
        Ok(out)
    } else {
        Ok(v.clone())
    }
}

/// Parameters as named tensors in PyTorch layout, each name prefixed by `prefix`.
pub fn export_params(prefix: &str, infos: &[ParamInfo], values: &[Vec<f32>]) -> Vec<NamedTensor> {
    infos
        .iter()
        .zip(values)
        .map(|(info, v)| {
            let (shape, data) = to_torch(info, v);
            NamedTensor::f32(format!("{prefix}{}", info.name), shape, data)
        })
        .collect()
}

#[derive(Clone, Debug, Default)]
pub struct Checkpoint {
    pub tensors: Vec<NamedTensor>,
    pub meta: serde_json::Value,
}

impl Checkpoint {
    pub fn tensor(&self, name: &str) -> Result<&NamedTensor> {
        self.tensors.iter().find(|t| t.name == name).ok_or_else(|| NetsError::Checkpoint(format!("tensor {name} is missing")))
    }

    /// Parameters named `prefix + info.name`, back in burn layout.
    pub fn import_params(&self, prefix: &str, infos: &[ParamInfo]) -> Result<Vec<Vec<f32>>> {
        infos.iter().map(|info| from_torch(info, self.tensor(&format!("{prefix}{}", info.name))?)).collect()
    }

    /// Adds an optimiser's moments as `{prefix}m.{name}` and `{prefix}v.{name}`.
    pub fn add_adam(&mut self, prefix: &str, infos: &[ParamInfo], adam: &Adam) {
        self.tensors.extend(export_params(&format!("{prefix}m."), infos, &adam.m));
        self.tensors.extend(export_params(&format!("{prefix}v."), infos, &adam.v));
    }

    /// Restores moments written by [`Checkpoint::add_adam`] into `adam` (its step count and
    /// config come from the metadata).
    pub fn load_adam(&self, prefix: &str, infos: &[ParamInfo], adam: &mut Adam) -> Result<()> {
        adam.m = self.import_params(&format!("{prefix}m."), infos)?;
        adam.v = self.import_params(&format!("{prefix}v."), infos)?;
        Ok(())
    }

    /// Adds normalisation statistics as `{prefix}mean`, `{prefix}var`, `{prefix}count` (F64).
    pub fn add_normalizer(&mut self, prefix: &str, n: &RunningMeanStd) {
        let d = n.dim();
        self.tensors.push(NamedTensor::f64(format!("{prefix}mean"), vec![d], n.mean.clone()));
        self.tensors.push(NamedTensor::f64(format!("{prefix}var"), vec![d], n.var.clone()));
        self.tensors.push(NamedTensor::f64(format!("{prefix}count"), vec![1], vec![n.count]));
    }

    /// Restores statistics written by [`Checkpoint::add_normalizer`] into `n` (which carries
    /// clip and eps from the metadata).
    pub fn load_normalizer(&self, prefix: &str, n: &mut RunningMeanStd) -> Result<()> {
        let get = |name: &str, len: usize| -> Result<Vec<f64>> {
            let t = self.tensor(&format!("{prefix}{name}"))?;
            match &t.values {
                Values::F64(v) if v.len() == len => Ok(v.clone()),
                _ => Err(NetsError::Checkpoint(format!("tensor {prefix}{name} must be F64 of {len} values"))),
            }
        };
        let d = n.dim();
        n.mean = get("mean", d)?;
        n.var = get("var", d)?;
        n.count = get("count", 1)?[0];
        Ok(())
    }

    /// Writes `dir/model.safetensors` and `dir/meta.json` (creating `dir`).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| NetsError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut md = BTreeMap::new();
        md.insert("format".to_string(), "devvfs".to_string());
        md.insert("format_version".to_string(), FORMAT_VERSION.to_string());
        let bytes = serialize(&self.tensors, &md)?;
        let json = serde_json::to_vec_pretty(&self.meta).map_err(|source| NetsError::Json { path: dir.join(META_FILE), source })?;
        for (name, data) in [(WEIGHTS_FILE, &bytes), (META_FILE, &json)] {
            let path = dir.join(name);
            let tmp: PathBuf = dir.join(format!(".{name}.tmp"));
            std::fs::write(&tmp, data).map_err(io(&tmp))?;
            std::fs::rename(&tmp, &path).map_err(io(&path))?;
        }
        Ok(())
    }

    pub fn load(dir: &Path) -> Result<Self> {
        let wpath = dir.join(WEIGHTS_FILE);
        let bytes = std::fs::read(&wpath).map_err(|source| NetsError::Io { path: wpath.clone(), source })?;
        let (tensors, _) = deserialize(&bytes)?;
        let mpath = dir.join(META_FILE);
        let json = std::fs::read(&mpath).map_err(|source| NetsError::Io { path: mpath.clone(), source })?;
        let meta = serde_json::from_slice(&json).map_err(|source| NetsError::Json { path: mpath, source })?;
        Ok(Checkpoint { tensors, meta })
    }
}
