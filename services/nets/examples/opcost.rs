use burn::tensor::{activation, Device, Tensor, TensorData};
use std::time::Instant;
fn main() {
    for ad in [false, true] {
        let dev = if ad { Device::flex().autodiff() } else { Device::flex() };
        let x = Tensor::<2>::from_data(TensorData::new(vec![0.1f32; 64 * 32], [64, 32]), &dev);
        let w = Tensor::<2>::from_data(TensorData::new(vec![0.1f32; 32 * 32], [32, 32]), &dev);
        let w = if ad { w.require_grad() } else { w };
        let b = Tensor::<1>::from_data(TensorData::new(vec![0.1f32; 32], [32]), &dev);
        let reps = 5000;
        macro_rules! bench { ($name:expr, $e:expr) => {{
            let t = Instant::now();
            for _ in 0..reps { let y = $e; std::hint::black_box(&y); }
            println!("ad={} {:<20} {:.2} us", ad, $name, t.elapsed().as_secs_f64() / reps as f64 * 1e6);
        }}}
        bench!("clone", x.clone());
        bench!("mul_scalar", x.clone().mul_scalar(2.0));
        bench!("sigmoid", activation::sigmoid(x.clone()));
        bench!("tanh", activation::tanh(x.clone()));
        bench!("matmul", x.clone().matmul(w.clone()));
        bench!("add bias", x.clone() + b.clone().unsqueeze_dim::<2>(0));
        bench!("exp", x.clone().exp());
        bench!("from_data", Tensor::<2>::from_data(TensorData::new(vec![0.1f32; 64 * 32], [64, 32]), &dev));
        bench!("mean", x.clone().mean());
        bench!("log_softmax", activation::log_softmax(x.clone(), 1));
        bench!("fwd+bwd matmul", { let y = x.clone().matmul(w.clone()); if ad { Some(y.sum().backward()) } else { None } });
        bench!("fwd+bwd mm+sig", { let y = activation::sigmoid(x.clone().matmul(w.clone())); if ad { Some(y.sum().backward()) } else { None } });
    }
}
