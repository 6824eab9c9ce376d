//! devvfs nets: the burn modules (actor and critic MLPs, goal-conditioned nets, Q-networks, RND),
//! action distributions and checkpoints, shared so that actors infer with exactly what learners train.
//!
//! # Backend
//! CPU through burn's `flex` backend: [`inference_device`] for acting, [`training_device`]
//! (flex with autodiff) for learning. burn 0.22 tensors carry their backend in their device,
//! so nothing here has a backend type parameter; a GPU backend is a feature away. On flex, each
//! layer (`act(x @ W + b)`) is one fused operation with a hand-written backward and a
//! vectorised tanh ([`fused`]); other backends get the same layer from plain tensor ops.
//!
//! # Networks
//! [`Net`] is one function approximator: a base MLP over the observation, an optional goal MLP
//! over the goal vector (the last `goal.dim` input columns; thesis Table E.1: base [256], goal
//! [32]), concatenated, then a linear head. Actors, critics (with one value head, or two for
//! RND's intrinsic value), Q-networks (head = one output per action) and RND targets and
//! predictors (head = embedding) are all `Net`s. [`ActorCritic`] pairs an actor and a critic
//! with a categorical or diagonal-Gaussian (state-independent log-std) action distribution.
//! Initialisation is orthogonal (gain sqrt 2 hidden, 0.01 policy head, 1 value head) from a
//! seeded [`Rng`], so a seed fixes the weights.
//!
//! # Checkpoint tensor names
//! `model.safetensors` holds, in PyTorch layout (a Linear weight is `[out, in]`, so
//! `torch.nn.Linear(in, out).load_state_dict({"weight": W, "bias": b})` works; `y = x @ W.T + b`):
//!
//! | name | shape | meaning |
//! |---|---|---|
//! | `actor.base.{i}.weight` / `.bias` | `[h_i, h_{i-1}]` / `[h_i]` | hidden layer i over the observation (h_{-1} = obs dim) |
//! | `actor.goal.{i}.weight` / `.bias` | | hidden layer i of the goal branch (goal-conditioned only) |
//! | `actor.head.weight` / `.bias` | `[n or dim, width]` | logits (Discrete) or Gaussian means (Box) |
//! | `log_std` | `[dim]` | Gaussian log standard deviation (Box only) |
//! | `critic.*` | | the same structure; head has `value_heads` outputs |
//! | `obs_norm.mean`, `obs_norm.var`, `obs_norm.count` | F64 `[obs_dim]`, `[obs_dim]`, `[1]` | observation normalisation; the network sees `clip((x - mean) / sqrt(var + eps), ±clip)` (clip, eps in meta.json) |
//! | `optim.m.{param}`, `optim.v.{param}` | like `{param}` | Adam moments |
//!
//! Hidden layers apply the activation named in meta.json (`tanh` or `relu`); the goal branch's
//! output is concatenated after the base's (`[base, goal]`) before the head. In numpy:
//!
//! ```text
//! from safetensors.numpy import load_file
//! t = load_file("model.safetensors")
//! x = np.clip((obs - t["obs_norm.mean"]) / np.sqrt(t["obs_norm.var"] + 1e-8), -10, 10)
//! for i in range(n_hidden): x = np.tanh(x @ t[f"actor.base.{i}.weight"].T + t[f"actor.base.{i}.bias"])
//! logits = x @ t["actor.head.weight"].T + t["actor.head.bias"]
//! ```

pub mod activation;
pub mod checkpoint;
pub mod error;
#[cfg(any(test, feature = "fixtures"))]
pub mod fixtures;
pub mod fused;
pub mod init;
pub mod mlp;
pub mod normalize;
pub mod optim;
pub mod params;
pub mod policy;
pub mod rng;
pub mod safetensors;
pub mod torch_init;

pub use burn;
pub use checkpoint::Checkpoint;
pub use error::{NetsError, Result};
pub use devvfs_core::{Activation, ActionSpec, Actions, ActorCriticConfig, GoalConfig, NetConfig};
pub use mlp::Net;
pub use normalize::RunningMeanStd;
pub use optim::{Adam, AdamConfig};
pub use params::{param_grads, param_infos, param_values, set_param_values, ParamInfo};
pub use policy::{tensor_to_vec, ActOutput, ActionTensor, ActorCritic, Evaluated};
pub use rng::Rng;

use burn::tensor::Device;

/// The device actors infer on: flex (CPU), or the default wgpu device with the `wgpu` feature.
pub fn inference_device() -> Device {
    #[cfg(feature = "wgpu")]
    return Device::wgpu(burn::tensor::DeviceKind::DefaultDevice);
    #[cfg(not(feature = "wgpu"))]
    Device::flex()
}

/// The device learners train on: the inference device with autodiff.
pub fn training_device() -> Device {
    inference_device().autodiff()
}
