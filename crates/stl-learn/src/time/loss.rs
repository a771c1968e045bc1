//! The training losses: L1, the pairwise margin ranking loss "TRL", and a triangle term.

use burn::prelude::*;
use burn::tensor::activation::relu;

/// Mean absolute error between `pred` and `target` (both `[B, 1]`).
pub fn l1(pred: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    (pred - target).abs().mean()
}

/// `L_TRL`: the mean over in-batch pairs `(i, j)` with different targets of
/// `max(0, m - sign(t_i - t_j) (p_i - p_j))`; zero when no pair differs.
///
/// `target` is given as plain numbers since only its signs matter.
pub fn trl(pred: Tensor<2>, target: &[f32], margin: f64) -> Tensor<1> {
    let b = target.len();
    let device = pred.device();
    let mut sign = vec![0f32; b * b];
    for i in 0..b {
        for j in 0..b {
            sign[i * b + j] = (target[i] - target[j]).signum() * f32::from(target[i] != target[j]);
        }
    }
    let pairs: f32 = sign.iter().map(|s| s.abs()).sum();
    if pairs == 0.0 {
        return Tensor::zeros([1], &device);
    }
    let s = Tensor::<2>::from_data(TensorData::new(sign.clone(), [b, b]), &device);
    let mask = s.clone().abs();
    let p = pred.reshape([b, 1]);
    let diff = p.clone().repeat_dim(1, b) - p.reshape([1, b]).repeat_dim(0, b);
    let hinge = relu(s * diff * -1.0 + margin);
    (hinge * mask).sum() / pairs as f64
}

/// The triangle consistency term `mean relu(T(a,c) - T(a,b) - T(b,c))` over triples; the three
/// tensors are `[N, 1]` predictions of the legs `a->b`, `b->c` and `a->c`.
pub fn triangle(ab: Tensor<2>, bc: Tensor<2>, ac: Tensor<2>) -> Tensor<1> {
    relu(ac - ab - bc).mean()
}

/// The pinball (quantile) loss of `pred` (`[B, 1]`) as the `q`-quantile of `target` (`[B, 1]`):
/// the mean of `max(q (t - p), (q - 1) (t - p))`. Minimised in expectation by the q-quantile of
/// the target's distribution; at `q = 0.5` it is half the L1 loss.
pub fn pinball(pred: Tensor<2>, target: Tensor<2>, q: f64) -> Tensor<1> {
    let residual = target - pred;
    let above = relu(residual.clone()) * q;
    let below = relu(residual * -1.0) * (1.0 - q);
    (above + below).mean()
}
