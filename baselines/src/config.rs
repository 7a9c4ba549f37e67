//! Training configurations and the three presets.
//!
//! `rb2` is the paper's recipe (BASELINES.md): 120×160 images, the VGG16 block (64, 64,
//! pool, 128, 128, stride-2 128), 256 features, BC 100 epochs at batch 64 and lr 1e-3, pose
//! pre-training 100 epochs at batch 32 and lr 1e-4, NDP 5,000 epochs with 270 basis
//! functions, BC-LSTM hidden 256 on snippets of 10, MOReL 4 × (512, 512) models, κ 5,
//! horizon 10, 100 paths — a GPU job. `cpu` keeps every architecture but shrinks images,
//! channels and budgets so a lab trains the whole suite for one task on two cores in about
//! half an hour. `tiny` is for tests. The full config is serialised into every checkpoint
//! and its canonical JSON is the method's config hash.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::BaselineError;

/// A named starting point for [`TrainConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    Rb2,
    Cpu,
    Tiny,
}

impl FromStr for Preset {
    type Err = BaselineError;
    fn from_str(s: &str) -> Result<Preset, BaselineError> {
        match s {
            "rb2" => Ok(Preset::Rb2),
            "cpu" => Ok(Preset::Cpu),
            "tiny" => Ok(Preset::Tiny),
            _ => Err(BaselineError::UnknownPreset(s.to_owned())),
        }
    }
}

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Preset::Rb2 => "rb2",
            Preset::Cpu => "cpu",
            Preset::Tiny => "tiny",
        }
    }

    pub fn config(self) -> TrainConfig {
        match self {
            Preset::Rb2 => TrainConfig::rb2(),
            Preset::Cpu => TrainConfig::cpu(),
            Preset::Tiny => TrainConfig::tiny(),
        }
    }
}

/// The vision stack's shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// Network input size; recorded frames are resized to it with area averaging.
    pub height: i64,
    pub width: i64,
    /// Channels of the first two convs and of the last three (VGG16: 64 and 128).
    pub c1: i64,
    pub c2: i64,
}

impl EncoderConfig {
    /// Spatial-softmax features: (row, column) per channel.
    pub fn features(&self) -> i64 {
        2 * self.c2
    }
}

/// One optimisation stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageConfig {
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
}

/// Training-time image augmentation (RB2's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AugmentConfig {
    pub enabled: bool,
    /// Random resized crop area fraction range.
    pub crop_scale: (f64, f64),
    pub grayscale_p: f64,
    pub brightness: f64,
    pub contrast: f64,
    pub saturation: f64,
    pub hue: f64,
}

/// The DMP of NDP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DmpConfig {
    /// Basis functions N.
    pub basis: i64,
    pub a_z: f64,
    pub a_x: f64,
    pub tau: f64,
    /// Initial velocity (the authors' 0.05).
    pub dy0: f64,
    /// Orthogonal-init gain of the output layer.
    pub gain: f64,
}

/// MOReL's model, pessimism and planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MorelConfig {
    pub models: usize,
    pub hidden: i64,
    pub dynamics: StageConfig,
    pub reward: StageConfig,
    /// USAD threshold = max dataset discrepancy / pessimism.
    pub pessimism: f64,
    /// Reward of the step at which a model rollout halts (the HALT state), negated.
    pub halt_penalty: f64,
    /// Steps a rollout always runs before it may halt.
    pub min_rollout: usize,
    /// MPPI temperature κ, plan horizon, sampled paths, discount, noise std (normalised
    /// action units) and the noise filter coefficient.
    pub kappa: f64,
    pub horizon: usize,
    pub paths: usize,
    pub gamma: f64,
    pub noise_std: f64,
    pub filter: f64,
}

/// Everything a training run depends on besides the data and the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub preset: String,
    pub encoder: EncoderConfig,
    pub augment: AugmentConfig,
    pub pose: StageConfig,
    pub bc_closed: StageConfig,
    pub bc_open: StageConfig,
    pub ndp: StageConfig,
    pub bc_lstm: StageConfig,
    /// Hidden width of the BC heads (Linear(F, hidden) → Tanh → Linear(hidden, 7·H)).
    pub bc_hidden: i64,
    pub dmp: DmpConfig,
    pub lstm_hidden: i64,
    pub snippet: usize,
    /// BC-LSTM snippet start stride (1 = every start index, the paper's).
    pub snippet_stride: usize,
    pub morel: MorelConfig,
    /// libtorch intra-op threads (0: libtorch's default, every core).
    pub threads: i32,
    /// Write a checkpoint every this many epochs (and at the end).
    pub checkpoint_every: usize,
}

fn augment() -> AugmentConfig {
    AugmentConfig {
        enabled: true,
        crop_scale: (0.8, 1.0),
        grayscale_p: 0.05,
        brightness: 0.4,
        contrast: 0.3,
        saturation: 0.3,
        hue: 0.3,
    }
}

fn stage(epochs: usize, batch: usize, lr: f64) -> StageConfig {
    StageConfig { epochs, batch, lr }
}

impl TrainConfig {
    /// The paper's recipe.
    pub fn rb2() -> TrainConfig {
        TrainConfig {
            preset: "rb2".into(),
            encoder: EncoderConfig {
                height: 120,
                width: 160,
                c1: 64,
                c2: 128,
            },
            augment: augment(),
            pose: stage(100, 32, 1e-4),
            bc_closed: stage(100, 64, 1e-3),
            bc_open: stage(100, 64, 1e-3),
            ndp: stage(5000, 64, 1e-3),
            bc_lstm: stage(100, 64, 1e-3),
            bc_hidden: 256,
            dmp: DmpConfig {
                basis: 270,
                a_z: 15.0,
                a_x: 1.0,
                tau: 1.0,
                dy0: 0.05,
                gain: 5.0,
            },
            lstm_hidden: 256,
            snippet: 10,
            snippet_stride: 1,
            morel: MorelConfig {
                models: 4,
                hidden: 512,
                dynamics: stage(100, 256, 1e-3),
                reward: stage(50, 256, 1e-3),
                pessimism: 1.0,
                halt_penalty: 10.0,
                min_rollout: 4,
                kappa: 5.0,
                horizon: 10,
                paths: 100,
                gamma: 0.99,
                noise_std: 0.3,
                filter: 0.5,
            },
            threads: 0,
            checkpoint_every: 10,
        }
    }

    /// Two CPU cores, about half an hour for the whole suite of one task.
    pub fn cpu() -> TrainConfig {
        let mut c = TrainConfig::rb2();
        c.preset = "cpu".into();
        c.encoder = EncoderConfig {
            height: 48,
            width: 64,
            c1: 8,
            c2: 16,
        };
        c.pose = stage(10, 32, 1e-3);
        c.bc_closed = stage(3, 64, 1e-3);
        c.bc_open = stage(100, 16, 1e-3);
        c.ndp = stage(300, 16, 1e-3);
        c.bc_lstm = stage(2, 16, 1e-3);
        c.bc_hidden = 128;
        c.dmp.basis = 50;
        c.lstm_hidden = 64;
        c.snippet_stride = 10;
        // 64 keeps one MPPI step (100 paths × 10 steps × 4 models) near 5 ms on one core.
        c.morel.hidden = 64;
        c.morel.dynamics = stage(10, 256, 1e-3);
        c.morel.reward = stage(5, 256, 1e-3);
        // One intra-op thread: with two, OpenMP's spinning workers ran ~9× slower whenever
        // anything else used the second core (415 vs 48 samples/s of pose pre-training).
        c.threads = 1;
        c.checkpoint_every = 1;
        c
    }

    /// Tests: tiny images and nets, few epochs.
    pub fn tiny() -> TrainConfig {
        let mut c = TrainConfig::rb2();
        c.preset = "tiny".into();
        c.encoder = EncoderConfig {
            height: 24,
            width: 32,
            c1: 4,
            c2: 8,
        };
        c.pose = stage(20, 8, 3e-3);
        c.bc_closed = stage(4, 32, 3e-3);
        c.bc_open = stage(40, 4, 3e-3);
        c.ndp = stage(40, 4, 3e-3);
        c.bc_lstm = stage(4, 8, 3e-3);
        c.bc_hidden = 32;
        c.dmp.basis = 10;
        c.lstm_hidden = 16;
        c.snippet = 4;
        c.morel.models = 4;
        c.morel.hidden = 32;
        c.morel.dynamics = stage(20, 64, 3e-3);
        c.morel.reward = stage(10, 64, 3e-3);
        c.morel.paths = 16;
        c.morel.horizon = 4;
        c.morel.min_rollout = 2;
        // Test processes run side by side (nextest): one libtorch thread each, so OpenMP
        // workers never oversubscribe the cores.
        c.threads = 1;
        c.checkpoint_every = 2;
        c
    }

    /// The canonical JSON (field order fixed by the struct, floats round-trip exactly).
    pub fn canonical_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Checks the numbers make sense before anything is built.
    pub fn validate(&self) -> Result<(), BaselineError> {
        let e = &self.encoder;
        if e.height < 4 || e.width < 4 || e.c1 < 1 || e.c2 < 1 {
            return Err(BaselineError::Config(format!(
                "encoder {e:?} is too small (images at least 4×4)"
            )));
        }
        for (name, s) in [
            ("pose", &self.pose),
            ("bc_closed", &self.bc_closed),
            ("bc_open", &self.bc_open),
            ("ndp", &self.ndp),
            ("bc_lstm", &self.bc_lstm),
            ("morel.dynamics", &self.morel.dynamics),
            ("morel.reward", &self.morel.reward),
        ] {
            if s.batch == 0 || !(s.lr.is_finite() && s.lr > 0.0) {
                return Err(BaselineError::Config(format!("stage {name}: {s:?}")));
            }
        }
        if self.snippet == 0
            || self.snippet_stride == 0
            || self.dmp.basis < 1
            || self.morel.models < 2
        {
            return Err(BaselineError::Config(
                "snippet, basis functions and MOReL models (≥ 2) must be positive".into(),
            ));
        }
        if self.morel.horizon == 0 || self.morel.paths == 0 || self.checkpoint_every == 0 {
            return Err(BaselineError::Config(
                "MOReL horizon, paths and checkpoint_every must be positive".into(),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rb2_preset_is_the_papers_recipe() {
        let c = Preset::Rb2.config();
        assert_eq!((c.encoder.height, c.encoder.width), (120, 160));
        assert_eq!(c.encoder.features(), 256);
        assert_eq!((c.bc_closed.epochs, c.bc_closed.batch), (100, 64));
        assert_eq!((c.pose.epochs, c.pose.batch, c.pose.lr), (100, 32, 1e-4));
        assert_eq!((c.ndp.epochs, c.dmp.basis, c.dmp.a_z), (5000, 270, 15.0));
        assert_eq!((c.lstm_hidden, c.snippet), (256, 10));
        assert_eq!((c.morel.models, c.morel.hidden), (4, 512));
        assert_eq!(
            (c.morel.kappa, c.morel.horizon, c.morel.paths),
            (5.0, 10, 100)
        );
        for p in ["rb2", "cpu", "tiny"] {
            let c = p.parse::<Preset>().unwrap().config();
            c.validate().unwrap();
            let back: TrainConfig = serde_json::from_str(&c.canonical_json()).unwrap();
            assert_eq!(back, c);
        }
        assert!("big".parse::<Preset>().is_err());
    }
}
