//! Test helpers over checkpoints (feature `fixtures`): hand-made networks written in the
//! exact format the learners save, for tests that need a known policy or critic.

use crate::checkpoint::Checkpoint;
use crate::safetensors::Values;

/// Replaces the named tensors' values (PyTorch layout) and checks that every network tensor
/// was set by hand (optimiser moments may stay as they are); panics naming the tensor.
pub fn set_weights(ck: &mut Checkpoint, weights: &[(&str, Vec<f32>)]) {
    for (name, v) in weights {
        let t = ck.tensors.iter_mut().find(|t| t.name == *name).unwrap_or_else(|| panic!("no tensor {name}"));
        assert_eq!(t.shape.iter().product::<usize>(), v.len(), "{name}");
        t.values = Values::F32(v.clone());
    }
    for t in &ck.tensors {
        if !t.name.starts_with("optim.") {
            assert!(weights.iter().any(|(n, _)| *n == t.name), "tensor {} not set by hand", t.name);
        }
    }
}
