//! PyTorch's default `nn.Linear` initialisation (weights and biases uniform in
//! ±1/sqrt(fan_in), i.e. `kaiming_uniform_(a=sqrt(5))`), which Stable-Baselines3's and
//! CleanRL's DQN Q-networks use, as an alternative to the orthogonal init `Net::new` draws.

use crate::error::{NetsError, Result};
use crate::params::ParamInfo;
use crate::rng::Rng;

/// Fresh values for parameters named and shaped as [`crate::param_infos`] reports them (burn
/// layout: a Linear weight `{layer}.weight` is `[fan_in, fan_out]`, its bias `{layer}.bias`
/// `[fan_out]`), each uniform in ±1/sqrt(fan_in) of its layer, drawn in visiting order.
pub fn torch_default_values(infos: &[ParamInfo], rng: &mut Rng) -> Result<Vec<Vec<f32>>> {
    infos
        .iter()
        .map(|info| {
            let fan_in = if let Some(layer) = info.name.strip_suffix("bias") {
                let weight = format!("{layer}weight");
                infos
                    .iter()
                    .find(|i| i.name == weight && i.shape.len() == 2)
                    .map(|w| w.shape[0])
                    .ok_or_else(|| NetsError::Checkpoint(format!("no 2-D weight {weight} for bias {}", info.name)))?
            } else if info.shape.len() == 2 {
                info.shape[0]
            } else {
                return Err(NetsError::Checkpoint(format!("parameter {} ({:?}) is neither a Linear weight nor a bias", info.name, info.shape)));
            };
            let bound = 1.0 / (fan_in.max(1) as f64).sqrt();
            Ok((0..info.numel()).map(|_| (bound * (2.0 * rng.uniform() - 1.0)) as f32).collect())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{param_infos, Activation, Net, NetConfig};

    #[test]
    fn bounds_follow_each_layers_fan_in() {
        let net = Net::new(&NetConfig::mlp(4, &[64], Activation::Relu, 2, 1.0), &mut Rng::new(0), &crate::inference_device()).unwrap();
        let infos = param_infos(&net);
        let values = torch_default_values(&infos, &mut Rng::new(1)).unwrap();
        for (info, v) in infos.iter().zip(&values) {
            let fan_in = if info.name.starts_with("base.0") { 4.0 } else { 64.0 };
            let bound = 1.0 / f64::sqrt(fan_in) as f32;
            assert_eq!(v.len(), info.numel());
            assert!(v.iter().all(|x| x.abs() <= bound), "{}", info.name);
            let max = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            assert!(max > 0.5 * bound, "{}: {max} vs {bound}", info.name);
        }
    }
}
