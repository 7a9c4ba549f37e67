//! The feature statistics LeRobot keeps (`meta/stats.json` and the `stats/...` columns of
//! `meta/episodes`): min, max, mean, std, count and the quantiles q01, q10, q50, q90, q99, per
//! dimension; images per channel in [0, 1], shaped (3, 1, 1).
//!
//! Computed exactly over every frame (lerobot itself subsamples images and approximates
//! quantiles with histograms): the standard deviation is the population one, quantiles are
//! linear interpolation between order statistics (numpy's default), and image quantiles come
//! from exact 256-bin histograms of the u8 channels.

use serde_json::{Value, json};

use super::LeRobotError;
use super::table::Column;

/// The quantiles LeRobot names `q01` … `q99`.
const QUANTILES: [(&str, f64); 5] = [
    ("q01", 0.01),
    ("q10", 0.10),
    ("q50", 0.50),
    ("q90", 0.90),
    ("q99", 0.99),
];

/// Statistics of one feature: `shape` is `[dim]` or `[3, 1, 1]` for an image.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureStats {
    pub shape: Vec<usize>,
    /// Integer features keep integer min and max.
    pub integer: bool,
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    pub quantiles: [Vec<f64>; 5],
    pub count: u64,
}

/// Per-frame values of a vector (or scalar) feature, row-major.
#[derive(Debug, Clone)]
pub struct VectorAcc {
    pub dim: usize,
    pub integer: bool,
    pub values: Vec<f64>,
}

impl VectorAcc {
    pub fn new(dim: usize, integer: bool) -> VectorAcc {
        VectorAcc {
            dim,
            integer,
            values: Vec::new(),
        }
    }

    pub fn push(&mut self, row: &[f64]) {
        self.values.extend_from_slice(row);
    }

    pub fn extend(&mut self, other: &VectorAcc) {
        self.values.extend_from_slice(&other.values);
    }

    pub fn stats(&self) -> FeatureStats {
        let dim = self.dim.max(1);
        let n = self.values.len() / dim;
        let mut out = FeatureStats {
            shape: vec![dim],
            integer: self.integer,
            min: Vec::new(),
            max: Vec::new(),
            mean: Vec::new(),
            std: Vec::new(),
            quantiles: Default::default(),
            count: n as u64,
        };
        for d in 0..dim {
            let mut col: Vec<f64> = self.values.iter().skip(d).step_by(dim).copied().collect();
            col.sort_by(f64::total_cmp);
            let mean = col.iter().sum::<f64>() / n.max(1) as f64;
            let var = col.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n.max(1) as f64;
            out.min.push(col.first().copied().unwrap_or(0.0));
            out.max.push(col.last().copied().unwrap_or(0.0));
            out.mean.push(mean);
            out.std.push(var.sqrt());
            for (q, (_, p)) in out.quantiles.iter_mut().zip(QUANTILES) {
                q.push(quantile_sorted(&col, p));
            }
        }
        out
    }
}

/// numpy's default (linear) quantile of sorted values.
fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    let Some(last) = sorted.len().checked_sub(1) else {
        return 0.0;
    };
    let pos = p * last as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(last);
    let frac = pos - lo as f64;
    let a = sorted.get(lo).copied().unwrap_or(0.0);
    let b = sorted.get(hi).copied().unwrap_or(a);
    a + (b - a) * frac
}

/// Per-channel histograms of RGB8 pixels.
#[derive(Debug, Clone)]
pub struct ImageAcc {
    hist: [[u64; 256]; 3],
    frames: u64,
}

impl Default for ImageAcc {
    fn default() -> Self {
        ImageAcc {
            hist: [[0; 256]; 3],
            frames: 0,
        }
    }
}

impl ImageAcc {
    /// One RGB8 frame (`h × w × 3` bytes).
    pub fn push(&mut self, rgb: &[u8]) {
        for px in rgb.chunks_exact(3) {
            for (h, &v) in self.hist.iter_mut().zip(px) {
                if let Some(c) = h.get_mut(usize::from(v)) {
                    *c += 1;
                }
            }
        }
        self.frames += 1;
    }

    pub fn extend(&mut self, other: &ImageAcc) {
        for (a, b) in self.hist.iter_mut().zip(&other.hist) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        self.frames += other.frames;
    }

    pub fn stats(&self) -> FeatureStats {
        let mut out = FeatureStats {
            shape: vec![3, 1, 1],
            integer: false,
            min: Vec::new(),
            max: Vec::new(),
            mean: Vec::new(),
            std: Vec::new(),
            quantiles: Default::default(),
            count: self.frames,
        };
        for h in &self.hist {
            let n: u64 = h.iter().sum();
            let nf = n.max(1) as f64;
            let value = |v: usize| v as f64 / 255.0;
            let mean = h
                .iter()
                .enumerate()
                .map(|(v, &c)| value(v) * c as f64)
                .sum::<f64>()
                / nf;
            let var = h
                .iter()
                .enumerate()
                .map(|(v, &c)| (value(v) - mean).powi(2) * c as f64)
                .sum::<f64>()
                / nf;
            let first = h.iter().position(|&c| c > 0).unwrap_or(0);
            let last = h.iter().rposition(|&c| c > 0).unwrap_or(0);
            out.min.push(value(first));
            out.max.push(value(last));
            out.mean.push(mean);
            out.std.push(var.sqrt());
            // The k-th order statistic (0-based) from the histogram.
            let order = |k: u64| -> f64 {
                let mut seen = 0u64;
                for (v, &c) in h.iter().enumerate() {
                    seen += c;
                    if seen > k {
                        return value(v);
                    }
                }
                value(last)
            };
            for (q, (_, p)) in out.quantiles.iter_mut().zip(QUANTILES) {
                let pos = p * n.saturating_sub(1) as f64;
                let lo = pos.floor() as u64;
                let a = order(lo);
                let b = order((lo + 1).min(n.saturating_sub(1)));
                q.push(a + (b - a) * (pos - lo as f64));
            }
        }
        out
    }
}

impl FeatureStats {
    /// Values nested to `shape` as JSON (an image's `[[[r]], [[g]], [[b]]]`).
    fn nest(&self, values: &[f64], integer: bool) -> Value {
        let leaf = |x: f64| {
            if integer { json!(x as i64) } else { json!(x) }
        };
        if self.shape.len() == 3 {
            Value::Array(values.iter().map(|&x| json!([[leaf(x)]])).collect())
        } else {
            Value::Array(values.iter().map(|&x| leaf(x)).collect())
        }
    }

    /// The feature's entry in `meta/stats.json`.
    pub fn to_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        m.insert("min".into(), self.nest(&self.min, self.integer));
        m.insert("max".into(), self.nest(&self.max, self.integer));
        m.insert("mean".into(), self.nest(&self.mean, false));
        m.insert("std".into(), self.nest(&self.std, false));
        m.insert("count".into(), json!([self.count]));
        for (q, (name, _)) in self.quantiles.iter().zip(QUANTILES) {
            m.insert(name.into(), self.nest(q, false));
        }
        Value::Object(m)
    }
}

/// The `stats/<feature>/<stat>` columns of `meta/episodes` for one feature, over the
/// episodes' `stats` (one per row), in lerobot's column order.
pub fn episode_columns(feature: &str, stats: &[FeatureStats]) -> Result<Vec<Column>, LeRobotError> {
    let Some(first) = stats.first() else {
        return Ok(Vec::new());
    };
    let shape = first.shape.clone();
    let name = |s: &str| format!("stats/{feature}/{s}");
    let floats = |f: &dyn Fn(&FeatureStats) -> &Vec<f64>| -> Vec<f64> {
        stats.iter().flat_map(|s| f(s).iter().copied()).collect()
    };
    let ints = |f: &dyn Fn(&FeatureStats) -> &Vec<f64>| -> Vec<i64> {
        stats
            .iter()
            .flat_map(|s| f(s).iter().map(|&x| x as i64))
            .collect()
    };
    let width = shape.iter().product();
    let mut cols = Vec::new();
    for (stat, get) in [
        (
            "min",
            (|s: &FeatureStats| &s.min) as fn(&FeatureStats) -> &Vec<f64>,
        ),
        ("max", |s: &FeatureStats| &s.max),
    ] {
        cols.push(if first.integer {
            Column::list_i64(&name(stat), width, ints(&get))?
        } else {
            Column::list_f64(&name(stat), &shape, floats(&get))?
        });
    }
    cols.push(Column::list_f64(
        &name("mean"),
        &shape,
        floats(&|s| &s.mean),
    )?);
    cols.push(Column::list_f64(&name("std"), &shape, floats(&|s| &s.std))?);
    cols.push(Column::list_i64(
        &name("count"),
        1,
        stats.iter().map(|s| s.count as i64).collect(),
    )?);
    for (i, (q, _)) in QUANTILES.iter().enumerate() {
        let values: Vec<f64> = stats
            .iter()
            .flat_map(|s| s.quantiles.get(i).into_iter().flatten().copied())
            .collect();
        cols.push(Column::list_f64(&name(q), &shape, values)?);
    }
    Ok(cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_statistics_match_numpy_definitions() {
        let mut acc = VectorAcc::new(2, false);
        for t in 0..5 {
            acc.push(&[t as f64, 10.0]);
        }
        let s = acc.stats();
        assert_eq!(s.count, 5);
        assert_eq!((s.min[0], s.max[0], s.mean[0]), (0.0, 4.0, 2.0));
        assert!((s.std[0] - 2f64.sqrt()).abs() < 1e-15);
        // np.quantile([0, 1, 2, 3, 4], 0.1) == 0.4
        assert!((s.quantiles[1][0] - 0.4).abs() < 1e-12);
        assert_eq!(s.std[1], 0.0);
    }

    #[test]
    fn image_histogram_quantiles_are_order_statistics() {
        let mut acc = ImageAcc::default();
        for v in [0u8, 51, 102, 153, 204] {
            acc.push(&[v, v, 255]);
        }
        let s = acc.stats();
        assert_eq!(s.count, 5);
        assert_eq!(s.shape, [3, 1, 1]);
        assert!((s.mean[0] - 0.4).abs() < 1e-12);
        assert!((s.quantiles[2][0] - 0.4).abs() < 1e-12);
        assert!((s.quantiles[1][0] - 0.08).abs() < 1e-12);
        assert_eq!((s.min[2], s.max[2], s.std[2]), (1.0, 1.0, 0.0));
        let j = s.to_json();
        assert_eq!(j["mean"].as_array().unwrap().len(), 3);
        assert_eq!(j["count"], json!([5]));
    }
}
