//! Hidden-layer activations. Tanh is computed as `2 * sigmoid(2x) - 1`, which is exactly tanh
//! mathematically and about 3x faster than burn's `tanh` on the flex CPU backend (flex's
//! sigmoid has a fused backward; its tanh calls libm per element); see the tests for the value
//! and gradient checks and docs/BENCHMARKS.md for the timing.

use burn::tensor::{activation, Tensor};
pub use devvfs_core::Activation;

/// `act(x)` for a hidden layer.
pub fn activate<const D: usize>(act: Activation, x: Tensor<D>) -> Tensor<D> {
    match act {
        Activation::Tanh => fast_tanh(x),
        Activation::Relu => activation::relu(x),
    }
}

/// tanh(x) = 2 sigmoid(2x) - 1.
pub fn fast_tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    activation::sigmoid(x.mul_scalar(2.0)).mul_scalar(2.0).sub_scalar(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn fast_tanh_value_and_gradient_match_tanh() {
        let device = Device::flex().autodiff();
        let xs: Vec<f32> = (-400..=400).map(|i| i as f32 * 0.025).collect();
        let n = xs.len();
        let x1 = Tensor::<1>::from_data(TensorData::new(xs.clone(), [n]), &device).require_grad();
        let x2 = Tensor::<1>::from_data(TensorData::new(xs.clone(), [n]), &device).require_grad();
        let y1 = fast_tanh(x1.clone());
        let y2 = activation::tanh(x2.clone());
        let v1: Vec<f32> = y1.to_data().try_to_vec().unwrap();
        let v2: Vec<f32> = y2.to_data().try_to_vec().unwrap();
        let g1: Vec<f32> = x1.grad(&y1.sum().backward()).unwrap().into_data().try_to_vec().unwrap();
        let g2: Vec<f32> = x2.grad(&y2.sum().backward()).unwrap().into_data().try_to_vec().unwrap();
        for i in 0..n {
            assert!((v1[i] - v2[i]).abs() < 2e-6, "value at {}: {} vs {}", xs[i], v1[i], v2[i]);
            let exact = 1.0 - (xs[i] as f64).tanh().powi(2);
            assert!((g1[i] as f64 - exact).abs() < 2e-6, "grad at {}: {} vs {}", xs[i], g1[i], exact);
            assert!((g1[i] - g2[i]).abs() < 2e-6);
        }
    }
}
