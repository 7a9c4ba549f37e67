//! The vision stack every policy shares: VGG16's first block shape (conv 3×3 → c1, ReLU,
//! c1 → c1, ReLU, max-pool 2, c1 → c2, ReLU, c2 → c2, ReLU), a stride-2 conv c2 → c2 without
//! ReLU, then a spatial softmax per channel giving expected (row, column) coordinates on
//! [−1, 1]: 2·c2 features, rows first. Randomly initialised (no ImageNet download); the pose
//! pre-training is what makes its features mean "where things are".

use tch::{Tensor, nn};

use crate::config::EncoderConfig;

/// The conv stack + spatial softmax.
#[derive(Debug)]
pub struct Encoder {
    convs: [nn::Conv2D; 5],
    features: i64,
}

impl Encoder {
    pub fn new(p: &nn::Path, cfg: &EncoderConfig) -> Encoder {
        let same = nn::ConvConfig {
            padding: 1,
            ..Default::default()
        };
        let down = nn::ConvConfig {
            padding: 1,
            stride: 2,
            ..Default::default()
        };
        Encoder {
            convs: [
                nn::conv2d(p / "conv1", 3, cfg.c1, 3, same),
                nn::conv2d(p / "conv2", cfg.c1, cfg.c1, 3, same),
                nn::conv2d(p / "conv3", cfg.c1, cfg.c2, 3, same),
                nn::conv2d(p / "conv4", cfg.c2, cfg.c2, 3, same),
                nn::conv2d(p / "down", cfg.c2, cfg.c2, 3, down),
            ],
            features: cfg.features(),
        }
    }

    pub fn features(&self) -> i64 {
        self.features
    }

    /// `[B, 3, H, W]` normalised images → `[B, 2·c2]` features.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let [c1, c2, c3, c4, down] = &self.convs;
        let x = x.apply(c1).relu().apply(c2).relu().max_pool2d_default(2);
        let x = x.apply(c3).relu().apply(c4).relu().apply(down);
        spatial_softmax(&x)
    }
}

/// Softmax over each channel's map (temperature 1) and the expected coordinates on
/// `linspace(−1, 1)`: `[B, C, H, W]` → `[B, 2C]`, the C row coordinates, then the C column
/// coordinates.
pub fn spatial_softmax(x: &Tensor) -> Tensor {
    let (b, c, h, w) = x.size4().unwrap_or((0, 0, 0, 0));
    let kind = x.kind();
    let p = x
        .reshape([b, c, h * w])
        .softmax(-1, kind)
        .reshape([b, c, h, w]);
    let rows = Tensor::linspace(-1.0, 1.0, h, (kind, x.device())).reshape([1, 1, h, 1]);
    let cols = Tensor::linspace(-1.0, 1.0, w, (kind, x.device())).reshape([1, 1, 1, w]);
    let dims: &[i64] = &[2, 3];
    let ey = (&p * rows).sum_dim_intlist(dims, false, kind);
    let ex = (&p * cols).sum_dim_intlist(dims, false, kind);
    Tensor::cat(&[ey, ex], 1)
}

/// The feature map size for an input of `h × w` (after the pool and the stride-2 conv).
pub fn map_size(h: i64, w: i64) -> (i64, i64) {
    let (h, w) = (h / 2, w / 2);
    ((h + 1) / 2, (w + 1) / 2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Kind;

    #[test]
    fn a_one_hot_map_gives_that_pixels_coordinates() {
        let (h, w) = (5i64, 7i64);
        let x = Tensor::full([1, 2, h, w], -1e4, (Kind::Double, tch::Device::Cpu));
        // Channel 0 hot at (row 1, col 5); channel 1 at (row 4, col 0).
        let _ = x.get(0).get(0).get(1).get(5).fill_(0.0);
        let _ = x.get(0).get(1).get(4).get(0).fill_(0.0);
        let f = spatial_softmax(&x);
        let v: Vec<f64> = Vec::try_from(f.reshape([-1])).unwrap();
        // linspace(−1, 1, n)[i] = −1 + 2i/(n − 1), computed here independently.
        let at = |i: f64, n: i64| -1.0 + 2.0 * i / (n - 1) as f64;
        let want = [at(1.0, h), at(4.0, h), at(5.0, w), at(0.0, w)];
        for (a, b) in v.iter().zip(want) {
            assert!((a - b).abs() < 1e-9, "{v:?} vs {want:?}");
        }
    }

    #[test]
    fn the_rb2_input_gives_a_30_by_40_map_and_256_features() {
        assert_eq!(map_size(120, 160), (30, 40));
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let cfg = EncoderConfig {
            height: 24,
            width: 32,
            c1: 2,
            c2: 3,
        };
        let e = Encoder::new(&vs.root(), &cfg);
        let y = e.forward(&Tensor::zeros(
            [2, 3, 24, 32],
            (Kind::Float, tch::Device::Cpu),
        ));
        assert_eq!(y.size(), vec![2, 6]);
        assert_eq!(e.features(), 6);
    }
}
