//! Fused dense layers for the flex CPU backend: `act(x @ w + b)` as one backend operation with
//! a hand-written backward, through burn's backend-extension mechanism.
//!
//! Why: at the thesis's network sizes (hidden widths 16-256, minibatch 64) a PPO gradient step
//! costs burn's per-operation overhead (allocation, autodiff graph bookkeeping) far more than
//! arithmetic, and flex's `sigmoid`/`tanh` call libm per element (about 10 ns an element). A
//! hidden layer written with tensor ops is 6 autodiff nodes (matmul, bias add, and tanh as
//! `2 sigmoid(2x) - 1`); fused it is one, and tanh is a vectorisable rational/exp formula
//! ([`tanh_f32`]) accurate to 2e-7 absolute with the exact-in-f32 gradient `1 - y²`.
//!
//! [`dense`] picks the fused path for flex tensors (with or without autodiff) and falls back to
//! plain tensor ops on any other backend, so a GPU backend still works unchanged.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::ops::FloatTensorOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::flex::FlexTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Dispatch, DispatchTensorKind, Flex};
use burn::tensor::{activation, DType, Tensor, TensorData};

use crate::activation::Activation;

/// The activation code passed through the extension (extension arguments must be plain values).
const ACT_NONE: u8 = 0;
const ACT_TANH: u8 = 1;
const ACT_RELU: u8 = 2;

fn act_code(act: Option<Activation>) -> u8 {
    match act {
        None => ACT_NONE,
        Some(Activation::Tanh) => ACT_TANH,
        Some(Activation::Relu) => ACT_RELU,
    }
}

/// The backend extension: one fused dense layer.
#[backend_extension(Flex, Autodiff)]
pub trait DenseBackend: Backend {
    /// `act(x @ w + b)` for `x: [n, d_in]`, `w: [d_in, d_out]`, `b: [d_out]`; `act` is 0
    /// (identity), 1 (tanh) or 2 (relu).
    fn fused_dense(x: FloatTensor<Self>, w: FloatTensor<Self>, b: FloatTensor<Self>, act: u8) -> FloatTensor<Self>;
}

/// `act(x @ w + b)`, one operation on flex (one autodiff node), plain tensor ops elsewhere.
/// `act = None` is a linear layer.
pub fn dense(x: Tensor<2>, w: Tensor<2>, b: Tensor<1>, act: Option<Activation>) -> Tensor<2> {
    if is_flex_f32(&x) && is_flex_f32(&w) && is_flex_f32(&b) {
        let out = <Dispatch as DenseBackend>::fused_dense(x.into_dispatch(), w.into_dispatch(), b.into_dispatch(), act_code(act));
        return Tensor::from_dispatch(out);
    }
    let z = x.matmul(w) + b.unsqueeze_dim::<2>(0);
    match act {
        None => z,
        Some(Activation::Tanh) => crate::activation::fast_tanh(z),
        Some(Activation::Relu) => activation::relu(z),
    }
}

fn is_flex_f32<const D: usize>(t: &Tensor<D>) -> bool {
    if t.dtype() != DType::F32 {
        return false;
    }
    // `into_dispatch` consumes; a clone is an Arc bump.
    let d = t.clone().into_dispatch();
    match &d.kind {
        DispatchTensorKind::Flex(_) => true,
        DispatchTensorKind::Autodiff(inner) => matches!(**inner, DispatchTensorKind::Flex(_)),
        #[allow(unreachable_patterns)]
        _ => false,
    }
}

// ---------------------------------------------------------------------------------------------
// Element kernels (plain loops over slices; they vectorise).

/// tanh in f32 without libm, branch-free so that loops over slices vectorise: for |x| < 0.625
/// Cephes' odd polynomial, above it `1 - 2 / (exp(2|x|) + 1)` with a Cephes-style `exp`
/// (range reduction by a magic-number round, degree-6 polynomial, exponent by bit shift);
/// saturates to ±1 beyond |x| = 9 (tanh(9) = 1 - 3e-8). Absolute error below 2e-7 (test).
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    let a = x.abs().min(9.0);
    // Small-argument polynomial (Cephes tanhf).
    let s = a * a;
    let p = ((((-5.704_988_7e-3 * s + 2.063_908_9e-2) * s - 5.373_971_6e-2) * s + 1.333_144_2e-1) * s - 3.333_328_2e-1) * s * a + a;
    // exp(2a), 2a in [0, 18].
    let v = 2.0 * a;
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer
    let n = (v * LOG2E + MAGIC) - MAGIC;
    let r = v - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let r2 = r * r;
    let e = (((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r + 1.666_666_5e-1) * r + 5.000_000_1e-1) * r2 + r + 1.0;
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    let big = 1.0 - 2.0 / (e * scale + 1.0);
    let t = if a < 0.625 { p } else { big };
    if x.is_nan() {
        x
    } else {
        t.copysign(x)
    }
}

fn bias_act(z: &mut [f32], b: &[f32], act: u8) {
    let d = b.len();
    for row in z.chunks_exact_mut(d) {
        match act {
            ACT_TANH => row.iter_mut().zip(b).for_each(|(v, &bb)| *v = tanh_f32(*v + bb)),
            ACT_RELU => row.iter_mut().zip(b).for_each(|(v, &bb)| {
                // NaN propagates (as flex's relu; `max` would map it to 0).
                let z = *v + bb;
                *v = if z.is_nan() || z > 0.0 { z } else { 0.0 };
            }),
            _ => row.iter_mut().zip(b).for_each(|(v, &bb)| *v += bb),
        }
    }
}

fn f32s(t: &FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    match t.as_slice::<f32>() {
        Some(s) => std::borrow::Cow::Borrowed(s),
        None => std::borrow::Cow::Owned(t.to_contiguous().as_slice::<f32>().expect("contiguous f32").to_vec()),
    }
}

fn from_vec(v: Vec<f32>, shape: [usize; 2]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(v, shape))
}

fn dims2(t: &FlexTensor) -> [usize; 2] {
    let s = t.layout().shape();
    [s[0], s[1]]
}

/// The flex forward: gemm, then bias and activation in one pass over the output.
fn flex_dense(x: FlexTensor, w: FlexTensor, b: &FlexTensor, act: u8) -> FlexTensor {
    let [n, _] = dims2(&x);
    let [_, d_out] = dims2(&w);
    let z = Flex::float_matmul(x, w);
    let mut z = match z.as_slice::<f32>() {
        Some(s) if z.is_unique() && s.len() == n * d_out => z,
        _ => from_vec(f32s(&z).into_owned(), [n, d_out]),
    };
    let bias = f32s(b);
    bias_act(z.try_storage_mut::<f32>().expect("unique"), &bias, act);
    z
}

impl DenseBackend for Flex {
    fn fused_dense(x: FloatTensor<Self>, w: FloatTensor<Self>, b: FloatTensor<Self>, act: u8) -> FloatTensor<Self> {
        flex_dense(x, w, &b, act)
    }
}

#[derive(Debug)]
struct DenseBackward;

/// What the backward needs: the input and weight (for the weight and input gradients) and the
/// output (the activation's derivative is a function of it).
#[derive(Clone, Debug)]
struct DenseState {
    x: FlexTensor,
    w: FlexTensor,
    y: FlexTensor,
    act: u8,
}

impl Backward<Flex, 3> for DenseBackward {
    type State = DenseState;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let DenseState { x, w, y, act } = ops.state;
        let g = grads.consume::<Flex>(&ops.node);
        let [n, d_out] = dims2(&y);
        // dz = g * act'(z), with act' written in terms of the output.
        let dz = {
            let gs = f32s(&g);
            match act {
                ACT_TANH => {
                    let ys = f32s(&y);
                    from_vec(gs.iter().zip(ys.iter()).map(|(&g, &y)| g * (1.0 - y * y)).collect(), [n, d_out])
                }
                ACT_RELU => {
                    let ys = f32s(&y);
                    from_vec(gs.iter().zip(ys.iter()).map(|(&g, &y)| if y.is_nan() || y > 0.0 { g } else { 0.0 }).collect(), [n, d_out])
                }
                _ => from_vec(gs.into_owned(), [n, d_out]),
            }
        };
        let [px, pw, pb] = ops.parents;
        if let Some(node) = pb {
            let dzs = f32s(&dz);
            let mut db = vec![0.0f32; d_out];
            for row in dzs.chunks_exact(d_out) {
                db.iter_mut().zip(row).for_each(|(a, &v)| *a += v);
            }
            grads.register::<Flex>(node.id, FlexTensor::from_data(TensorData::new(db, [d_out])));
        }
        if let Some(node) = pw {
            grads.register::<Flex>(node.id, Flex::float_matmul(Flex::float_transpose(x), dz.clone()));
        }
        if let Some(node) = px {
            grads.register::<Flex>(node.id, Flex::float_matmul(dz, Flex::float_transpose(w)));
        }
    }
}

impl<C: CheckpointStrategy> DenseBackend for Autodiff<Flex, C> {
    fn fused_dense(x: FloatTensor<Self>, w: FloatTensor<Self>, b: FloatTensor<Self>, act: u8) -> FloatTensor<Self> {
        match DenseBackward.prepare::<C>([x.node(), w.node(), b.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (xp, wp, bp) = (x.into_primitive(), w.into_primitive(), b.into_primitive());
                let y = flex_dense(xp.clone(), wp.clone(), &bp, act);
                prep.finish(DenseState { x: xp, w: wp, y: y.clone(), act }, y)
            }
            OpsKind::UnTracked(prep) => {
                let y = flex_dense(x.into_primitive(), w.into_primitive(), &b.into_primitive(), act);
                prep.finish(y)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    #[test]
    fn tanh_f32_is_accurate() {
        let mut worst = 0.0f64;
        let mut i = -12_000_000i64;
        while i <= 12_000_000 {
            let x = i as f32 * 1e-6;
            let e = (tanh_f32(x) as f64 - (x as f64).tanh()).abs();
            worst = worst.max(e);
            i += 7;
        }
        assert!(worst < 2e-7, "max abs error {worst}");
        for x in [0.0f32, -0.0, 1e-30, -1e-30, 20.0, -20.0, 1e30, -1e30, f32::INFINITY, f32::NEG_INFINITY] {
            assert!((tanh_f32(x) as f64 - (x as f64).tanh()).abs() < 2e-7, "{x}");
        }
        assert!(tanh_f32(f32::NAN).is_nan());
        // Odd, monotone.
        let mut prev = -1.0f32;
        for k in -2000..=2000 {
            let x = k as f32 * 0.005;
            let y = tanh_f32(x);
            assert_eq!(y, -tanh_f32(-x));
            assert!(y >= prev, "not monotone at {x}");
            prev = y;
        }
    }

    fn composite(x: Tensor<2>, w: Tensor<2>, b: Tensor<1>, act: Option<Activation>) -> Tensor<2> {
        let z = x.matmul(w) + b.unsqueeze_dim::<2>(0);
        match act {
            None => z,
            Some(Activation::Tanh) => activation::tanh(z),
            Some(Activation::Relu) => activation::relu(z),
        }
    }

    fn vals<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn fused_dense_matches_tensor_ops_in_value_and_gradient() {
        let device = Device::flex().autodiff();
        let (n, di, dout) = (5, 7, 6);
        let f = |k: usize, s: f32| (0..k).map(|i| (i as f32 * 0.731 + s).sin() * 1.7).collect::<Vec<f32>>();
        for act in [None, Some(Activation::Tanh), Some(Activation::Relu)] {
            let mk = || {
                (
                    Tensor::<2>::from_data(TensorData::new(f(n * di, 0.1), [n, di]), &device).require_grad(),
                    Tensor::<2>::from_data(TensorData::new(f(di * dout, 0.7), [di, dout]), &device).require_grad(),
                    Tensor::<1>::from_data(TensorData::new(f(dout, 1.3), [dout]), &device).require_grad(),
                )
            };
            let (x1, w1, b1) = mk();
            let (x2, w2, b2) = mk();
            // A non-uniform upstream gradient.
            let up = Tensor::<2>::from_data(TensorData::new(f(n * dout, 2.9), [n, dout]), &device);
            let y1 = dense(x1.clone(), w1.clone(), b1.clone(), act);
            let y2 = composite(x2.clone(), w2.clone(), b2.clone(), act);
            for (a, b) in vals(y1.clone()).iter().zip(vals(y2.clone())) {
                assert!((a - b).abs() < 1e-6, "{act:?}: {a} vs {b}");
            }
            let g1 = (y1 * up.clone()).sum().backward();
            let g2 = (y2 * up).sum().backward();
            let close = |a: Vec<f32>, b: Vec<f32>, what: &str| {
                assert_eq!(a.len(), b.len());
                for (u, v) in a.iter().zip(&b) {
                    assert!((u - v).abs() < 1e-5, "{act:?} {what}: {u} vs {v}");
                }
            };
            close(vals(x1.grad(&g1).unwrap()), vals(x2.grad(&g2).unwrap()), "dx");
            close(vals(w1.grad(&g1).unwrap()), vals(w2.grad(&g2).unwrap()), "dw");
            close(vals(b1.grad(&g1).unwrap()), vals(b2.grad(&g2).unwrap()), "db");
        }
        // NaN propagates through every activation (the learners' divergence checks rely on it).
        for act in [None, Some(Activation::Tanh), Some(Activation::Relu)] {
            let mut xv = f(n * di, 0.1);
            xv[0] = f32::NAN;
            let x = Tensor::<2>::from_data(TensorData::new(xv, [n, di]), &device);
            let w = Tensor::<2>::from_data(TensorData::new(f(di * dout, 0.7), [di, dout]), &device);
            let b = Tensor::<1>::from_data(TensorData::new(f(dout, 1.3), [dout]), &device);
            assert!(vals(dense(x, w, b, act))[..dout].iter().all(|v| v.is_nan()), "{act:?}");
        }
        // Without autodiff, and with an untracked input (the observation batch).
        let dev = Device::flex();
        let x = Tensor::<2>::from_data(TensorData::new(f(n * di, 0.1), [n, di]), &dev);
        let w = Tensor::<2>::from_data(TensorData::new(f(di * dout, 0.7), [di, dout]), &dev);
        let b = Tensor::<1>::from_data(TensorData::new(f(dout, 1.3), [dout]), &dev);
        let a = vals(dense(x.clone(), w.clone(), b.clone(), Some(Activation::Tanh)));
        let c = vals(composite(x, w, b, Some(Activation::Tanh)));
        for (u, v) in a.iter().zip(&c) {
            assert!((u - v).abs() < 1e-6);
        }
    }
}
