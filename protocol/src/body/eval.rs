//! `EvalRun`: one campaign's trial results for one method on one task.
//!
//! Metrics are fixed-point parts per million of the normalised [0, 1] metric: signed
//! content holds no floats, so every peer reads exactly the same numbers.

use serde::Serialize;

use super::{Canonical, MAX_ITEMS, MAX_TEXT, MAX_TRIALS, get_digest, get_name};
use crate::codec::{DecodeError, Problem, Reader, Writer};
use crate::ids::{Digest, MethodId};
use crate::task::{METRIC_SCALE, Split, Task};

/// A system parameter of the run (camera, lighting, friction...): key and value as text.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct Param {
    pub key: String,
    pub value: String,
}

/// One trial: which object at which position, the split, the metric (ppm) and success.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Trial {
    pub object: u16,
    pub position: u16,
    pub split: Split,
    pub metric_ppm: u32,
    pub success: bool,
}

impl Trial {
    pub fn metric(&self) -> f64 {
        f64::from(self.metric_ppm) / f64::from(METRIC_SCALE)
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EvalRun {
    pub task: Task,
    /// The `TaskProtocol::version` the run followed.
    pub protocol_version: u32,
    pub method: MethodId,
    /// The lab's campaign (setup) identifier: runs in one campaign are ranked together.
    pub campaign: String,
    /// Hash of the full system-parameter description (e.g. a simulator lab profile).
    pub setup_hash: Digest,
    /// Strictly increasing by key.
    pub params: Vec<Param>,
    pub seed: u64,
    pub trials: Vec<Trial>,
}

impl EvalRun {
    pub fn test_trials(&self) -> impl Iterator<Item = &Trial> {
        self.trials.iter().filter(|t| t.split == Split::Test)
    }

    /// The first trial repeating an earlier trial's instance, if any (such a run does not
    /// count: the protocol runs each instance once per run).
    pub fn repeated_instance(&self) -> Option<&Trial> {
        let i = crate::task::first_repeated_instance(
            self.trials.iter().map(|t| (t.object, t.position, t.split)),
        )?;
        self.trials.get(i)
    }
}

impl Canonical for EvalRun {
    fn encode(&self, w: &mut Writer) {
        w.u8(self.task.code());
        w.u32(self.protocol_version);
        w.raw(self.method.as_bytes());
        w.str(&self.campaign);
        w.raw(self.setup_hash.as_bytes());
        w.seq(&self.params, |w, p| {
            w.str(&p.key);
            w.str(&p.value);
        });
        w.u64(self.seed);
        w.seq(&self.trials, |w, t| {
            w.u16(t.object);
            w.u16(t.position);
            w.u8(t.split.code());
            w.u32(t.metric_ppm);
            w.bool(t.success);
        });
    }

    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let at = r.offset();
        let code = r.u8("a task code")?;
        let task = Task::from_code(code).ok_or_else(|| {
            r.error_at(
                at,
                "a task code",
                Problem::Invalid(format!("unknown task code {code} (0..=3)")),
            )
        })?;
        let protocol_version = r.u32("the protocol version")?;
        let method = MethodId(r.array("the method id")?);
        let campaign = get_name(r, "the campaign")?;
        let setup_hash = get_digest(r, "the setup hash")?;
        let params = r.sorted_seq(
            MAX_ITEMS,
            8,
            "the system parameters (sorted by key)",
            |r| {
                Ok(Param {
                    key: get_name(r, "a parameter key")?,
                    value: r.string(MAX_TEXT, "a parameter value")?,
                })
            },
            |p| p.key.clone(),
        )?;
        let seed = r.u64("the seed")?;
        let trials = r.seq(MAX_TRIALS, 10, "the trials", |r| {
            let object = r.u16("a trial's object id")?;
            let position = r.u16("a trial's position id")?;
            let at = r.offset();
            let code = r.u8("a trial's split")?;
            let split = Split::from_code(code).ok_or_else(|| {
                r.error_at(
                    at,
                    "a trial's split",
                    Problem::Invalid(format!("split code {code} (0 train, 1 test)")),
                )
            })?;
            let at = r.offset();
            let metric_ppm = r.u32("a trial's metric (ppm)")?;
            if metric_ppm > METRIC_SCALE {
                return Err(r.error_at(
                    at,
                    "a trial's metric (ppm)",
                    Problem::Invalid(format!("{metric_ppm} (at most {METRIC_SCALE})")),
                ));
            }
            let success = r.bool("a trial's success flag")?;
            Ok(Trial {
                object,
                position,
                split,
                metric_ppm,
                success,
            })
        })?;
        Ok(EvalRun {
            task,
            protocol_version,
            method,
            campaign,
            setup_hash,
            params,
            seed,
            trials,
        })
    }
}
