//! Building batches: images through augmentation and normalisation, actions normalised.

use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

use crate::config::AugmentConfig;
use crate::data::image::{augment, normalise, to_unit};
use crate::data::norm::Affine;

/// `u8` frames → normalised network input on `device`, augmented when `aug` is given.
pub fn images(
    frames: &Tensor,
    device: Device,
    aug: Option<(&AugmentConfig, &mut ChaCha8Rng)>,
) -> Tensor {
    let x = to_unit(frames, device);
    let x = match aug {
        Some((cfg, rng)) => augment(&x, cfg, rng),
        None => x,
    };
    normalise(&x)
}

/// Rows of 7 numbers → `f32 [rows, 7]` on `device`, normalised by `norm` if given.
pub fn rows(rows: &[[f64; 7]], norm: Option<&Affine>, device: Device) -> Tensor {
    let flat: Vec<f32> = rows
        .iter()
        .flat_map(|r| match norm {
            Some(n) => n.apply(r),
            None => r.to_vec(),
        })
        .map(|v| v as f32)
        .collect();
    Tensor::from_slice(&flat)
        .reshape([rows.len() as i64, 7])
        .to_kind(Kind::Float)
        .to_device(device)
}

/// Splits a permutation into batches of `size` (the last one may be smaller).
pub fn batches(perm: &[usize], size: usize) -> impl Iterator<Item = &[usize]> {
    perm.chunks(size.max(1))
}
