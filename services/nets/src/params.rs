//! Reading and writing a burn module's float parameters as plain named `f32` vectors (in the
//! module's visiting order, names as dotted field paths like `actor.head.weight`), and
//! reading their gradients. This is what the optimiser, the checkpoints and the weight
//! broadcast to actors work on.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Device, Gradients, Tensor, TensorData};

use crate::error::{NetsError, Result};

pub use devvfs_core::ParamInfo;

#[derive(Default)]
struct Collect<'g> {
    path: Vec<String>,
    infos: Vec<ParamInfo>,
    values: Vec<Vec<f32>>,
    grads: Option<&'g Gradients>,
    grad_values: Vec<Option<Vec<f32>>>,
    want_values: bool,
    error: Option<String>,
}

fn to_vec<const D: usize>(t: Tensor<D>) -> std::result::Result<Vec<f32>, String> {
    crate::policy::tensor_to_vec(t).map_err(|e| e.to_string())
}

impl ModuleVisitor for Collect<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val();
        self.infos.push(ParamInfo { name: self.path.join("."), shape: value.dims().to_vec() });
        if let Some(grads) = self.grads {
            let g = value.grad(grads).map(to_vec).transpose();
            match g {
                Ok(g) => self.grad_values.push(g),
                Err(e) => {
                    self.error.get_or_insert(e);
                    self.grad_values.push(None);
                }
            }
        }
        if self.want_values {
            match to_vec(value) {
                Ok(v) => self.values.push(v),
                Err(e) => {
                    self.error.get_or_insert(e);
                    self.values.push(Vec::new());
                }
            }
        }
    }
}

/// Names and shapes of a module's float parameters.
pub fn param_infos<M: Module>(module: &M) -> Vec<ParamInfo> {
    let mut c = Collect::default();
    module.visit(&mut c);
    c.infos
}

/// Names, shapes and values of a module's float parameters.
pub fn param_values<M: Module>(module: &M) -> Result<(Vec<ParamInfo>, Vec<Vec<f32>>)> {
    let mut c = Collect { want_values: true, ..Default::default() };
    module.visit(&mut c);
    match c.error {
        Some(e) => Err(NetsError::Backend(e)),
        None => Ok((c.infos, c.values)),
    }
}

/// Gradients of a module's float parameters after `loss.backward()`; `None` for a parameter
/// the loss does not depend on.
pub fn param_grads<M: Module>(module: &M, grads: &Gradients) -> Result<Vec<Option<Vec<f32>>>> {
    let mut c = Collect { grads: Some(grads), ..Default::default() };
    module.visit(&mut c);
    match c.error {
        Some(e) => Err(NetsError::Backend(e)),
        None => Ok(c.grad_values),
    }
}

struct Assign<'a> {
    values: &'a [Vec<f32>],
    index: usize,
    device: Device,
}

impl ModuleMapper for Assign<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let i = self.index;
        self.index += 1;
        let device = self.device.clone();
        let values = self.values;
        param.map(|old| {
            let shape = old.dims();
            let t = Tensor::<D>::from_data(TensorData::new(values[i].clone(), shape), &device);
            if device.is_autodiff() {
                t.require_grad()
            } else {
                t
            }
        })
    }
}

/// Replaces a module's float parameters with `values` (visiting order, burn layout), keeping
/// the parameter ids. Parameters live on `device` afterwards (an autodiff device for training).
pub fn set_param_values<M: Module>(module: M, values: &[Vec<f32>], device: &Device) -> Result<M> {
    let infos = param_infos(&module);
    if infos.len() != values.len() {
        return Err(NetsError::shape("parameter list", infos.len(), values.len()));
    }
    for (info, v) in infos.iter().zip(values) {
        if info.numel() != v.len() {
            return Err(NetsError::shape(format!("parameter {}", info.name), info.numel(), v.len()));
        }
    }
    let mut m = Assign { values, index: 0, device: device.clone() };
    Ok(module.map(&mut m))
}
