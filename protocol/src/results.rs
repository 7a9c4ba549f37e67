//! The results file of one evaluation run: what `rb2 sim eval` writes and `rb2 submit` reads.
//!
//! One file = one run of one method on one task under one lab profile: every trial's object
//! id (`ObjectSpec::id`), position id (`Position::id` within its split), split, normalised
//! metric in [0, 1] and success flag. The JSON shape is fixed here so the node can sign it
//! into an `EvalRun` without knowing anything about the simulator:
//!
//! ```json
//! {"task": "pouring", "protocol_version": 1,
//!  "method": {"name": "expert", "version": "0.1.0",
//!             "code_hash": "…64 hex…", "config_hash": "…", "weights_hash": "…"},
//!  "campaign": "sim-lab-a", "profile": "lab-a", "seed": 7,
//!  "trials": [{"object": 3, "position": 0, "split": "test", "metric": 0.8123, "success": true}]}
//! ```
//!
//! The metric is a float here because it is a measurement; the submitter converts it to
//! parts per million ([`TrialResult::metric_ppm`]) before anything is signed, so no float
//! ever reaches a record. [`EvalResults::validate`] checks a file against the task protocol
//! so a malformed or mismatched file is rejected with a reason instead of being signed.
//!
//! The method's three hashes ([`MethodIdentity`], DESIGN §9) say what actually ran, not
//! what it is called: the code (implementation version and preset, or a TorchScript file),
//! the training configuration, and the weights. Whoever runs a policy fills them from the
//! policy itself (`rb2_robot::policy::Policy::identity`); `rb2 submit` signs them, so a
//! verifying re-run is "the same method" only when its code and config hashes match.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use crate::ids::Digest;
use crate::task::{METRIC_SCALE, PROTOCOL_VERSION, Split, Task};
use serde::{Deserialize, Serialize};

/// What ran, as three BLAKE3 digests (DESIGN §9): code = the implementation's version and
/// preset (or an external module's file), config = the training configuration, weights = the
/// trained parameters. A verifier re-runs the same code and config with weights of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodIdentity {
    pub code_hash: Digest,
    pub config_hash: Digest,
    pub weights_hash: Digest,
}

impl MethodIdentity {
    /// The weights hash of a method that has none (a scripted policy): BLAKE3 of no bytes.
    pub fn no_weights() -> Digest {
        Digest(*blake3::hash(b"").as_bytes())
    }
}

/// The method that produced a results file: its name and version (labels a person chose)
/// and the hashes of what actually ran.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodInfo {
    pub name: String,
    pub version: String,
    pub code_hash: Digest,
    pub config_hash: Digest,
    pub weights_hash: Digest,
}

impl MethodInfo {
    pub fn new(name: &str, version: &str, identity: MethodIdentity) -> MethodInfo {
        MethodInfo {
            name: name.to_owned(),
            version: version.to_owned(),
            code_hash: identity.code_hash,
            config_hash: identity.config_hash,
            weights_hash: identity.weights_hash,
        }
    }

    pub fn identity(&self) -> MethodIdentity {
        MethodIdentity {
            code_hash: self.code_hash,
            config_hash: self.config_hash,
            weights_hash: self.weights_hash,
        }
    }
}

/// One trial: an object at a position, and how it went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialResult {
    /// `ObjectSpec::id` within the task.
    pub object: u16,
    /// `Position::id` within `split`.
    pub position: u16,
    pub split: Split,
    /// Normalised metric in [0, 1].
    pub metric: f64,
    pub success: bool,
}

impl TrialResult {
    /// The metric as fixed-point parts per million, rounded to nearest, clamped to [0, 1e6].
    pub fn metric_ppm(&self) -> u32 {
        metric_to_ppm(self.metric)
    }
}

/// Convert a [0, 1] metric to parts per million (non-finite values map to 0).
pub fn metric_to_ppm(metric: f64) -> u32 {
    if !metric.is_finite() {
        return 0;
    }
    let scaled = (metric.clamp(0.0, 1.0) * f64::from(METRIC_SCALE)).round();
    scaled as u32
}

/// A whole results file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalResults {
    pub task: Task,
    pub protocol_version: u32,
    pub method: MethodInfo,
    /// The lab's setup/campaign id: trials of one campaign are ranked together.
    pub campaign: String,
    /// The lab profile (system parameters) the trials ran under.
    pub profile: String,
    /// The seed of the instance sampler (and of the simulator's randomness).
    pub seed: u64,
    pub trials: Vec<TrialResult>,
}

/// Why a results file was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResultsError {
    #[error("results file is not valid JSON of the expected shape: {0}")]
    Json(String),
    #[error("protocol version {found} does not match this build's {expected}")]
    ProtocolVersion { found: u32, expected: u32 },
    #[error("trial {index}: object {object} is not an object of the {task} protocol")]
    UnknownObject {
        index: usize,
        object: u16,
        task: Task,
    },
    #[error("trial {index}: object {object} is a test object but the trial is marked train")]
    SplitMismatch { index: usize, object: u16 },
    #[error(
        "trial {index}: position {position} is out of range for the {split:?} split (< {count})"
    )]
    PositionOutOfRange {
        index: usize,
        position: u16,
        split: Split,
        count: u16,
    },
    #[error("trial {index}: metric {metric} is not a finite number in [0, 1]")]
    BadMetric { index: usize, metric: f64 },
    #[error(
        "trial {index}: success flag {success} contradicts metric {metric} (threshold {threshold})"
    )]
    SuccessMismatch {
        index: usize,
        metric: f64,
        success: bool,
        threshold: f64,
    },
    #[error(
        "trial {index}: object {object} at position {position} ({split:?}) was already run in this file; the protocol runs each instance once"
    )]
    RepeatedInstance {
        index: usize,
        object: u16,
        position: u16,
        split: Split,
    },
    #[error("the method name is empty")]
    EmptyMethod,
    #[error("the results file has no trials")]
    NoTrials,
}

impl EvalResults {
    /// Parse a results file strictly (unknown fields are rejected) and validate it.
    pub fn from_json(bytes: &[u8]) -> Result<EvalResults, ResultsError> {
        let results: EvalResults =
            serde_json::from_slice(bytes).map_err(|e| ResultsError::Json(e.to_string()))?;
        results.validate()?;
        Ok(results)
    }

    /// Pretty JSON, the form written to disk.
    pub fn to_json(&self) -> String {
        // Serialising plain structs of strings and numbers cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Check every trial against the task protocol.
    pub fn validate(&self) -> Result<(), ResultsError> {
        if self.protocol_version != PROTOCOL_VERSION {
            return Err(ResultsError::ProtocolVersion {
                found: self.protocol_version,
                expected: PROTOCOL_VERSION,
            });
        }
        if self.method.name.trim().is_empty() {
            return Err(ResultsError::EmptyMethod);
        }
        if self.trials.is_empty() {
            return Err(ResultsError::NoTrials);
        }
        if let Some(index) = crate::task::first_repeated_instance(
            self.trials.iter().map(|t| (t.object, t.position, t.split)),
        ) && let Some(t) = self.trials.get(index)
        {
            return Err(ResultsError::RepeatedInstance {
                index,
                object: t.object,
                position: t.position,
                split: t.split,
            });
        }
        let protocol = self.task.protocol();
        let threshold = f64::from(protocol.metric.success_threshold_ppm) / f64::from(METRIC_SCALE);
        for (index, t) in self.trials.iter().enumerate() {
            let object = protocol
                .object(t.object)
                .ok_or(ResultsError::UnknownObject {
                    index,
                    object: t.object,
                    task: self.task,
                })?;
            if object.split == Split::Test && t.split == Split::Train {
                return Err(ResultsError::SplitMismatch {
                    index,
                    object: t.object,
                });
            }
            let count = match t.split {
                Split::Train => protocol.train_positions,
                Split::Test => protocol.test_positions,
            };
            if t.position >= count {
                return Err(ResultsError::PositionOutOfRange {
                    index,
                    position: t.position,
                    split: t.split,
                    count,
                });
            }
            if !t.metric.is_finite() || !(0.0..=1.0).contains(&t.metric) {
                return Err(ResultsError::BadMetric {
                    index,
                    metric: t.metric,
                });
            }
            let expect = t.metric_ppm() >= protocol.metric.success_threshold_ppm;
            if expect != t.success {
                return Err(ResultsError::SuccessMismatch {
                    index,
                    metric: t.metric,
                    success: t.success,
                    threshold,
                });
            }
        }
        Ok(())
    }

    /// Mean metric over the trials (0 for none).
    pub fn mean_metric(&self) -> f64 {
        if self.trials.is_empty() {
            return 0.0;
        }
        self.trials.iter().map(|t| t.metric).sum::<f64>() / self.trials.len() as f64
    }

    /// Fraction of successful trials (0 for none).
    pub fn success_rate(&self) -> f64 {
        if self.trials.is_empty() {
            return 0.0;
        }
        self.trials.iter().filter(|t| t.success).count() as f64 / self.trials.len() as f64
    }
}

/// Whether `metric` counts as a success under `task`'s protocol threshold.
pub fn is_success(task: Task, metric: f64) -> bool {
    metric_to_ppm(metric) >= task.protocol().metric.success_threshold_ppm
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    fn sample() -> EvalResults {
        EvalResults {
            task: Task::Pouring,
            protocol_version: PROTOCOL_VERSION,
            method: MethodInfo::new(
                "expert",
                "0.1.0",
                MethodIdentity {
                    code_hash: Digest([1; 32]),
                    config_hash: Digest([2; 32]),
                    weights_hash: MethodIdentity::no_weights(),
                },
            ),
            campaign: "sim".into(),
            profile: "lab-a".into(),
            seed: 7,
            trials: vec![
                TrialResult {
                    object: 3,
                    position: 0,
                    split: Split::Test,
                    metric: 0.8123,
                    success: true,
                },
                TrialResult {
                    object: 10,
                    position: 7,
                    split: Split::Test,
                    metric: 0.1,
                    success: false,
                },
            ],
        }
    }

    #[test]
    fn round_trips_through_the_documented_json_shape() {
        let r = sample();
        let json = r.to_json();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["task"], "pouring");
        assert_eq!(v["method"]["name"], "expert");
        assert_eq!(v["method"]["code_hash"], "01".repeat(32));
        // BLAKE3 of the empty input, from the BLAKE3 reference test vectors.
        assert_eq!(
            v["method"]["weights_hash"],
            "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
        );
        assert_eq!(v["trials"][0]["split"], "test");
        assert_eq!(v["trials"][0]["metric"], 0.8123);
        assert_eq!(EvalResults::from_json(json.as_bytes()).unwrap(), r);
    }

    #[test]
    fn metric_converts_to_ppm_with_rounding_and_clamping() {
        assert_eq!(metric_to_ppm(0.8123), 812_300);
        assert_eq!(metric_to_ppm(1.0), 1_000_000);
        assert_eq!(metric_to_ppm(0.000_000_4), 0);
        assert_eq!(metric_to_ppm(0.000_000_6), 1);
        assert_eq!(metric_to_ppm(f64::NAN), 0);
        assert_eq!(metric_to_ppm(7.0), 1_000_000);
    }

    #[test]
    fn rejects_bad_files_with_a_reason() {
        let mut r = sample();
        r.trials[0].object = 99;
        assert!(matches!(
            r.validate(),
            Err(ResultsError::UnknownObject { object: 99, .. })
        ));
        let mut r = sample();
        r.trials[1].position = 8;
        assert!(matches!(
            r.validate(),
            Err(ResultsError::PositionOutOfRange { count: 8, .. })
        ));
        let mut r = sample();
        r.trials[0].metric = 1.5;
        assert!(matches!(r.validate(), Err(ResultsError::BadMetric { .. })));
        let mut r = sample();
        r.trials[1].success = true;
        assert!(matches!(
            r.validate(),
            Err(ResultsError::SuccessMismatch { .. })
        ));
        let mut r = sample();
        r.trials[1].split = Split::Train;
        assert!(matches!(
            r.validate(),
            Err(ResultsError::SplitMismatch { object: 10, .. })
        ));
        let mut r = sample();
        r.trials.push(r.trials[0].clone());
        assert!(matches!(
            r.validate(),
            Err(ResultsError::RepeatedInstance {
                index: 2,
                object: 3,
                ..
            })
        ));
        let mut r = sample();
        r.protocol_version = 99;
        assert!(matches!(
            r.validate(),
            Err(ResultsError::ProtocolVersion { .. })
        ));
        assert!(matches!(
            EvalResults::from_json(b"{\"task\": \"folding\"}"),
            Err(ResultsError::Json(_))
        ));
        let with_extra = sample().to_json().replacen('{', "{\"extra\": 1,", 1);
        assert!(EvalResults::from_json(with_extra.as_bytes()).is_err());
        // A file that does not say what ran is refused, naming the missing hash.
        let mut v: serde_json::Value = serde_json::from_str(&sample().to_json()).unwrap();
        v["method"].as_object_mut().unwrap().remove("config_hash");
        let err = EvalResults::from_json(v.to_string().as_bytes()).unwrap_err();
        assert!(err.to_string().contains("config_hash"), "{err}");
        v["method"]["config_hash"] = "not hex".into();
        assert!(EvalResults::from_json(v.to_string().as_bytes()).is_err());
    }

    #[test]
    fn summary_statistics() {
        let r = sample();
        assert!((r.mean_metric() - 0.45615).abs() < 1e-12);
        assert!((r.success_rate() - 0.5).abs() < 1e-12);
        assert!(is_success(Task::Insertion, 1.0));
        assert!(!is_success(Task::Insertion, 0.999));
    }
}
