//! Multi-layer perceptrons: [`Net`] is one function approximator (a base MLP over the
//! observation, an optional goal MLP over a goal vector, concatenated, then a linear head). It
//! serves as actor, critic, Q-network, RND target or predictor alike.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use devvfs_core::NetConfig;

use crate::activation::Activation;
use crate::error::{NetsError, Result};
use crate::init::orthogonal;
use crate::rng::Rng;

/// One function approximator. Parameter names (as written to checkpoints, under the owner's
/// prefix): `base.{i}.weight`, `base.{i}.bias`, `goal.{i}.weight`, `goal.{i}.bias`,
/// `head.weight`, `head.bias`.
#[derive(Module, Debug)]
pub struct Net {
    pub base: Vec<Linear>,
    pub goal: Vec<Linear>,
    pub head: Linear,
    #[module(skip)]
    activation: Activation,
    #[module(skip)]
    obs_dim: usize,
    #[module(skip)]
    goal_dim: usize,
    #[module(skip)]
    input_dim: usize,
}

fn linear(d_in: usize, d_out: usize, gain: f64, rng: &mut Rng, device: &Device) -> Linear {
    // burn's Linear stores its weight as [d_in, d_out]; draw the PyTorch-layout [d_out, d_in]
    // orthogonal matrix and transpose, so the init matches torch.nn.init.orthogonal_.
    let w_out_in = orthogonal(d_out, d_in, gain, rng);
    let mut w = vec![0.0f32; d_in * d_out];
    for o in 0..d_out {
        for i in 0..d_in {
            w[i * d_out + o] = w_out_in[o * d_in + i];
        }
    }
    Linear {
        weight: Param::from_data(TensorData::new(w, [d_in, d_out]), device),
        bias: Some(Param::from_data(TensorData::new(vec![0.0f32; d_out], [d_out]), device)),
    }
}

/// `act(x @ W + b)`: one fused operation on the flex backend (see [`crate::fused`]).
fn layer(l: &Linear, x: Tensor<2>, act: Option<Activation>) -> Tensor<2> {
    match &l.bias {
        Some(b) => crate::fused::dense(x, l.weight.val(), b.val(), act),
        None => {
            let z = l.forward(x);
            match act {
                Some(a) => crate::activation::activate(a, z),
                None => z,
            }
        }
    }
}

fn stack(d_in: usize, hidden: &[usize], gain: f64, rng: &mut Rng, device: &Device) -> (Vec<Linear>, usize) {
    let mut layers = Vec::with_capacity(hidden.len());
    let mut d = d_in;
    for &h in hidden {
        layers.push(linear(d, h, gain, rng, device));
        d = h;
    }
    (layers, d)
}

impl Net {
    /// A freshly initialised network (orthogonal weights, zero biases) drawn from `rng`.
    pub fn new(config: &NetConfig, rng: &mut Rng, device: &Device) -> Result<Self> {
        config.validate("net")?;
        let gain = config.activation.hidden_gain();
        let obs_dim = config.obs_dim();
        let (base, mut width) = stack(obs_dim, &config.hidden, gain, rng, device);
        let (goal, goal_dim) = match &config.goal {
            Some(g) => {
                let (layers, w) = stack(g.dim, &g.hidden, gain, rng, device);
                width += w;
                (layers, g.dim)
            }
            None => (Vec::new(), 0),
        };
        let head = linear(width, config.output_dim, config.output_gain, rng, device);
        Ok(Net { base, goal, head, activation: config.activation, obs_dim, goal_dim, input_dim: config.input_dim })
    }

    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// `[batch, input_dim] -> [batch, output_dim]`. The caller checks the input width (see
    /// [`Net::check_input`]); burn panics on a mismatch.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let h = if self.goal_dim == 0 {
            self.run(&self.base, x)
        } else {
            let obs = x.clone().narrow(1, 0, self.obs_dim);
            let goal = x.narrow(1, self.obs_dim, self.goal_dim);
            Tensor::cat(vec![self.run(&self.base, obs), self.run(&self.goal, goal)], 1)
        };
        layer(&self.head, h, None)
    }

    fn run(&self, layers: &[Linear], mut x: Tensor<2>) -> Tensor<2> {
        for l in layers {
            x = layer(l, x, Some(self.activation));
        }
        x
    }

    pub fn check_input(&self, cols: usize) -> Result<()> {
        if cols == self.input_dim {
            Ok(())
        } else {
            Err(NetsError::shape("network input columns", self.input_dim, cols))
        }
    }
}
