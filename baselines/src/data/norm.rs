//! Normalisation statistics, computed from the training data and stored with the
//! checkpoint (`norm.json`) so inference undoes exactly what training did.

use serde::{Deserialize, Serialize};

use super::image::{IMAGE_MEAN, IMAGE_STD};

/// Per-dimension mean and scale: `normalised = (x − mean) / scale`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Affine {
    pub mean: Vec<f64>,
    pub scale: Vec<f64>,
}

impl Affine {
    /// Mean and standard deviation of `rows` (a floor of 1e-3 keeps constant joints finite).
    pub fn std_of(rows: &[Vec<f64>]) -> Affine {
        Self::of(rows, |xs, m| {
            (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64).sqrt()
        })
    }

    /// Mean and mean absolute deviation of `rows` (MOReL's normalisation).
    pub fn mad_of(rows: &[Vec<f64>]) -> Affine {
        Self::of(rows, |xs, m| {
            xs.iter().map(|x| (x - m).abs()).sum::<f64>() / xs.len() as f64
        })
    }

    fn of(rows: &[Vec<f64>], spread: impl Fn(&[f64], f64) -> f64) -> Affine {
        let d = rows.first().map_or(0, Vec::len);
        let mut mean = vec![0.0; d];
        let mut scale = vec![1.0; d];
        if rows.is_empty() {
            return Affine { mean, scale };
        }
        for j in 0..d {
            let col: Vec<f64> = rows.iter().map(|r| r[j]).collect();
            let m = col.iter().sum::<f64>() / col.len() as f64;
            mean[j] = m;
            scale[j] = spread(&col, m).max(1e-3);
        }
        Affine { mean, scale }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(&self.mean)
            .zip(&self.scale)
            .map(|((x, m), s)| (x - m) / s)
            .collect()
    }

    pub fn invert(&self, y: &[f64]) -> Vec<f64> {
        y.iter()
            .zip(&self.mean)
            .zip(&self.scale)
            .map(|((y, m), s)| y * s + m)
            .collect()
    }
}

/// Everything normalised in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormStats {
    pub image_mean: [f64; 3],
    pub image_std: [f64; 3],
    /// Joint targets (per joint).
    pub action: Affine,
    /// Joint positions (per joint).
    pub joints: Affine,
    /// MOReL: state, normalised action and state-delta statistics, and the USAD threshold.
    pub morel: Option<MorelStats>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MorelStats {
    pub state: Affine,
    pub action: Affine,
    pub delta: Affine,
    /// Largest ensemble discrepancy over the dataset's transitions.
    pub max_discrepancy: f64,
    /// USAD threshold (max discrepancy / pessimism).
    pub threshold: f64,
}

impl NormStats {
    pub fn new(action: Affine, joints: Affine) -> NormStats {
        NormStats {
            image_mean: IMAGE_MEAN,
            image_std: IMAGE_STD,
            action,
            joints,
            morel: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_round_trips_and_uses_the_right_spread() {
        let rows = vec![vec![1.0, 5.0], vec![3.0, 5.0]];
        let a = Affine::std_of(&rows);
        assert_eq!(a.mean, vec![2.0, 5.0]);
        assert_eq!(a.scale, vec![1.0, 1e-3]);
        let m = Affine::mad_of(&[vec![0.0], vec![0.0], vec![4.0]]);
        // mean 4/3, |deviations| 4/3, 4/3, 8/3 → MAD 16/9.
        assert!((m.scale[0] - 16.0 / 9.0).abs() < 1e-12);
        let x = [2.5, 7.0];
        let back = a.invert(&a.apply(&x));
        assert!((back[0] - 2.5).abs() < 1e-12 && (back[1] - 7.0).abs() < 1e-9);
    }
}
