//! Frames to network input: `u8` HWC RGB → float CHW in [0, 1], resized with area averaging
//! to the preset's size, RB2's training augmentations, and the fixed normalisation.
//!
//! Augmentations (training only), per sample: a random resized crop (area fraction
//! `crop_scale`, aspect ratio 3/4–4/3, resized back to the input size, bilinear), grayscale
//! with probability `grayscale_p`, and colour jitter — brightness, contrast and saturation
//! factors uniform in 1 ± the setting, hue rotated by up to ±`hue`·π in the YIQ chroma plane
//! (a linear stand-in for torchvision's HSV hue shift that is differentiable and cheap).
//! Random numbers come from a seeded ChaCha stream, not from libtorch's generator.

use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

use super::shuffle::unit;
use crate::config::AugmentConfig;

/// ImageNet mean and std (RB2 normalises with these fixed values).
pub const IMAGE_MEAN: [f64; 3] = [0.485, 0.456, 0.406];
pub const IMAGE_STD: [f64; 3] = [0.229, 0.224, 0.225];

/// `n` frames of `h × w × 3` bytes → `u8 [n, 3, h, w]`.
pub fn frames_u8(rgb: &[u8], n: i64, h: i64, w: i64) -> Tensor {
    Tensor::from_slice(rgb)
        .reshape([n, h, w, 3])
        .permute([0, 3, 1, 2])
        .contiguous()
}

/// Resizes float `[B, 3, h, w]` to `(height, width)`: area averaging when shrinking (the
/// recorder's "resize with area averaging"), bilinear otherwise.
pub fn resize(x: &Tensor, height: i64, width: i64) -> Tensor {
    let s = x.size();
    let (h, w) = (s[2], s[3]);
    if (h, w) == (height, width) {
        x.shallow_clone()
    } else if height <= h && width <= w {
        x.adaptive_avg_pool2d([height, width])
    } else {
        x.upsample_bilinear2d([height, width], false, None, None)
    }
}

/// `u8 [n, 3, h, w]` → `u8 [n, 3, height, width]` (done once at load time).
pub fn resize_u8(frames: &Tensor, height: i64, width: i64) -> Tensor {
    let s = frames.size();
    if (s[2], s[3]) == (height, width) {
        return frames.shallow_clone();
    }
    let f = frames.to_kind(Kind::Float);
    resize(&f, height, width)
        .round()
        .clamp(0.0, 255.0)
        .to_kind(Kind::Uint8)
}

/// `u8` frames → float in [0, 1] on `device`.
pub fn to_unit(frames: &Tensor, device: Device) -> Tensor {
    frames.to_device(device).to_kind(Kind::Float) / 255.0
}

/// Fixed mean/std normalisation of `[B, 3, H, W]` in [0, 1].
pub fn normalise(x: &Tensor) -> Tensor {
    let d = (Kind::Float, x.device());
    let m = Tensor::from_slice(&IMAGE_MEAN)
        .to_kind(Kind::Float)
        .to_device(d.1)
        .reshape([1, 3, 1, 1]);
    let s = Tensor::from_slice(&IMAGE_STD)
        .to_kind(Kind::Float)
        .to_device(d.1)
        .reshape([1, 3, 1, 1]);
    (x - m) / s
}

/// One observation image (RGB bytes) → normalised `[1, 3, height, width]` on `device`.
pub fn observation(rgb: &[u8], h: u32, w: u32, height: i64, width: i64, device: Device) -> Tensor {
    let f = to_unit(&frames_u8(rgb, 1, i64::from(h), i64::from(w)), device);
    normalise(&resize(&f, height, width))
}

fn grey(x: &Tensor) -> Tensor {
    // ITU-R 601 luma, as torchvision's rgb_to_grayscale.
    let r = x.narrow(1, 0, 1);
    let g = x.narrow(1, 1, 1);
    let b = x.narrow(1, 2, 1);
    r * 0.299 + g * 0.587 + b * 0.114
}

/// RB2's training augmentation of float `[B, 3, H, W]` in [0, 1] (output in [0, 1]).
pub fn augment(x: &Tensor, cfg: &AugmentConfig, rng: &mut ChaCha8Rng) -> Tensor {
    if !cfg.enabled {
        return x.shallow_clone();
    }
    let s = x.size();
    let (b, h, w) = (s[0], s[2], s[3]);
    let mut out = Vec::with_capacity(b as usize);
    for i in 0..b {
        let img = x.narrow(0, i, 1);
        // Random resized crop.
        let area = cfg.crop_scale.0 + (cfg.crop_scale.1 - cfg.crop_scale.0) * unit(rng);
        let ratio =
            ((3.0f64 / 4.0).ln() + ((4.0f64 / 3.0).ln() - (3.0f64 / 4.0).ln()) * unit(rng)).exp();
        let cw = ((area * (h * w) as f64 * ratio).sqrt().round() as i64).clamp(1, w);
        let ch = ((area * (h * w) as f64 / ratio).sqrt().round() as i64).clamp(1, h);
        let top = ((h - ch) as f64 * unit(rng)).floor() as i64;
        let left = ((w - cw) as f64 * unit(rng)).floor() as i64;
        let mut img = img
            .narrow(2, top, ch)
            .narrow(3, left, cw)
            .upsample_bilinear2d([h, w], false, None, None);
        // Colour jitter.
        let jitter = |k: f64, r: &mut ChaCha8Rng| 1.0 + k * (2.0 * unit(r) - 1.0);
        let bf = jitter(cfg.brightness, rng);
        img = (img * bf).clamp(0.0, 1.0);
        let cf = jitter(cfg.contrast, rng);
        let mean = grey(&img).mean(Kind::Float);
        img = ((img - &mean) * cf + &mean).clamp(0.0, 1.0);
        let sf = jitter(cfg.saturation, rng);
        let g = grey(&img);
        img = ((&img - &g) * sf + &g).clamp(0.0, 1.0);
        let angle = cfg.hue * std::f64::consts::PI * (2.0 * unit(rng) - 1.0);
        img = hue_rotate(&img, angle).clamp(0.0, 1.0);
        if unit(rng) < cfg.grayscale_p {
            img = grey(&img).repeat([1, 3, 1, 1]);
        }
        out.push(img);
    }
    Tensor::cat(&out, 0)
}

/// Rotates the chroma of `[1, 3, H, W]` by `angle` in YIQ space.
fn hue_rotate(x: &Tensor, angle: f64) -> Tensor {
    let to_yiq = [
        [0.299, 0.587, 0.114],
        [0.596, -0.274, -0.322],
        [0.211, -0.523, 0.312],
    ];
    let to_rgb = [
        [1.0, 0.956, 0.621],
        [1.0, -0.272, -0.647],
        [1.0, -1.106, 1.703],
    ];
    let (c, s) = (angle.cos(), angle.sin());
    let rot = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]];
    let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| {
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        m
    };
    let m = mul(to_rgb, mul(rot, to_yiq));
    let flat: Vec<f32> = m.iter().flatten().map(|v| *v as f32).collect();
    let m = Tensor::from_slice(&flat)
        .to_device(x.device())
        .reshape([3, 3]);
    let s = x.size();
    m.matmul(&x.reshape([3, -1])).reshape(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::shuffle;

    #[test]
    fn area_resize_averages_and_augmentation_keeps_range_and_shape() {
        // A 2×2 checker of 0 and 255 averages to 127.5 in a 1×1 resize.
        let f = frames_u8(&[0, 0, 0, 255, 255, 255, 255, 255, 255, 0, 0, 0], 1, 2, 2);
        let r = resize(&f.to_kind(Kind::Float), 1, 1);
        assert!((r.double_value(&[0, 0, 0, 0]) - 127.5).abs() < 1e-4);
        let x = Tensor::rand([3, 3, 12, 16], (Kind::Float, Device::Cpu));
        let cfg = crate::config::TrainConfig::tiny().augment;
        let a = augment(&x, &cfg, &mut shuffle::rng(1, 0, 0));
        assert_eq!(a.size(), x.size());
        assert!(a.min().double_value(&[]) >= 0.0 && a.max().double_value(&[]) <= 1.0);
        assert!(
            (a - &x).abs().mean(Kind::Float).double_value(&[]) > 1e-3,
            "it changes"
        );
        // Zero hue rotation is the identity (the YIQ matrices are inverses to 3 decimals).
        let h = hue_rotate(&x.narrow(0, 0, 1), 0.0);
        assert!((h - x.narrow(0, 0, 1)).abs().max().double_value(&[]) < 5e-3);
    }
}
