//! The campaign file: which methods run on which test instances, in which order.
//!
//! The order is a seeded random permutation of every (method, instance) pair, so methods are
//! interleaved across the run and a day's drift (lighting, wear, a warming motor) cannot
//! favour the method that happened to go last. Every method sees each instance with the same
//! simulator seed (common random numbers), so differences between methods are the methods'.

// Parses a file the user controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use rb2_protocol::results::MethodIdentity;
use rb2_protocol::task::{PROTOCOL_VERSION, Task, TaskProtocol};
use serde::{Deserialize, Serialize};

/// Version of the campaign file format.
pub const CAMPAIGN_FORMAT_VERSION: u32 = 1;

/// Largest campaign file read (a plan of every test instance × dozens of methods is well
/// under 1 MB; the limit stops a mistyped path such as a device or a dataset from being read
/// whole).
pub const MAX_PLAN_BYTES: u64 = 16 << 20;

/// One method of a campaign: its label, how to load it, and what it is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedMethod {
    pub name: String,
    pub version: String,
    /// The `--policy` form that loads it (`expert`, `ckpt:DIR`, `torchscript:FILE`, …).
    pub policy: String,
    /// Its identity when planned; `run` refuses a policy that has changed since.
    pub identity: MethodIdentity,
}

/// One trial to run: a method on a test instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Slot {
    /// Index into [`CampaignPlan::methods`].
    pub method: usize,
    /// Index into the campaign's test set (`TaskProtocol::test_set(seed)`).
    pub instance: usize,
}

/// A whole campaign, as written by `rb2 campaign plan`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignPlan {
    pub format_version: u32,
    pub protocol_version: u32,
    pub task: Task,
    /// The campaign id: the EvalRuns of one campaign are ranked together.
    pub campaign: String,
    /// Where trials run: `sim` (the bundled simulator under `profile`).
    pub backend: String,
    pub profile: String,
    /// Seed of the instance sampler, the episode seeds and the schedule.
    pub seed: u64,
    /// Camera image size (width, height) the policies see.
    pub image: (u32, u32),
    pub methods: Vec<PlannedMethod>,
    /// The federation's reduced test set on this task (`Genesis::reduced_protocol`); absent
    /// under RB2's full protocol.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reduced_test_set: Option<u32>,
    /// How many of the test set's instances run (all of them for a real campaign).
    pub instances: usize,
    /// The order trials run in: every (method, instance) pair exactly once.
    pub schedule: Vec<Slot>,
}

/// Why a campaign file cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("campaign file is not valid JSON of the expected shape: {0}")]
    Json(String),
    #[error("campaign format version {0} is not supported (expected {CAMPAIGN_FORMAT_VERSION})")]
    Version(u32),
    #[error("the campaign was planned under protocol version {found}, this build runs {expected}")]
    ProtocolVersion { found: u32, expected: u32 },
    #[error("a campaign needs at least one method")]
    NoMethods,
    #[error("two methods are both called {0:?}")]
    DuplicateMethod(String),
    #[error("{instances} test instances requested; the {task} protocol has {available}")]
    Instances {
        task: Task,
        instances: usize,
        available: usize,
    },
    #[error("the schedule is not every (method, instance) pair exactly once: {0}")]
    Schedule(String),
    #[error("the campaign's reduced test set is invalid: {0}")]
    Reduced(String),
}

impl CampaignPlan {
    /// A plan running `methods` on the first `instances` instances (all when None) of
    /// `protocol`'s test set (the federation's: `Genesis::protocol`), in a seeded
    /// interleaved order.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        protocol: &TaskProtocol,
        campaign: &str,
        profile: &str,
        seed: u64,
        image: (u32, u32),
        methods: Vec<PlannedMethod>,
        instances: Option<usize>,
    ) -> Result<CampaignPlan, PlanError> {
        let task = protocol.task;
        let available = protocol.test_trials();
        let instances = instances.unwrap_or(available);
        let mut schedule: Vec<Slot> = (0..methods.len())
            .flat_map(|method| (0..instances).map(move |instance| Slot { method, instance }))
            .collect();
        shuffle(&mut schedule, seed);
        let plan = CampaignPlan {
            format_version: CAMPAIGN_FORMAT_VERSION,
            protocol_version: PROTOCOL_VERSION,
            task,
            campaign: campaign.to_owned(),
            backend: "sim".to_owned(),
            profile: profile.to_owned(),
            seed,
            image,
            methods,
            reduced_test_set: protocol.reduced_test_set,
            instances,
            schedule,
        };
        plan.validate()?;
        Ok(plan)
    }

    pub fn from_json(bytes: &[u8]) -> Result<CampaignPlan, PlanError> {
        let plan: CampaignPlan =
            serde_json::from_slice(bytes).map_err(|e| PlanError::Json(e.to_string()))?;
        plan.validate()?;
        Ok(plan)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks versions, methods and that the schedule covers every pair exactly once.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.format_version != CAMPAIGN_FORMAT_VERSION {
            return Err(PlanError::Version(self.format_version));
        }
        if self.protocol_version != PROTOCOL_VERSION {
            return Err(PlanError::ProtocolVersion {
                found: self.protocol_version,
                expected: PROTOCOL_VERSION,
            });
        }
        if self.methods.is_empty() {
            return Err(PlanError::NoMethods);
        }
        let mut names = std::collections::BTreeSet::new();
        for m in &self.methods {
            if !names.insert(m.name.as_str()) {
                return Err(PlanError::DuplicateMethod(m.name.clone()));
            }
        }
        let available = self.protocol()?.test_trials();
        if self.instances == 0 || self.instances > available {
            return Err(PlanError::Instances {
                task: self.task,
                instances: self.instances,
                available,
            });
        }
        let expected = self.methods.len() * self.instances;
        if self.schedule.len() != expected {
            return Err(PlanError::Schedule(format!(
                "{} slots for {expected} pairs",
                self.schedule.len()
            )));
        }
        let mut seen = std::collections::BTreeSet::new();
        for (k, s) in self.schedule.iter().enumerate() {
            if s.method >= self.methods.len() || s.instance >= self.instances {
                return Err(PlanError::Schedule(format!("slot {k} is out of range")));
            }
            if !seen.insert((s.method, s.instance)) {
                return Err(PlanError::Schedule(format!("slot {k} repeats a pair")));
            }
        }
        Ok(())
    }

    /// The protocol the campaign runs under: RB2's, or the federation's reduced test set.
    pub fn protocol(&self) -> Result<TaskProtocol, PlanError> {
        let full = self.task.protocol();
        match self.reduced_test_set {
            None => Ok(full),
            Some(n) => full.reduced(n).map_err(PlanError::Reduced),
        }
    }

    /// The test instances this campaign runs, in instance-index order.
    pub fn test_instances(&self) -> Vec<rb2_protocol::task::TaskInstance> {
        let mut v = self
            .protocol()
            .map(|p| p.test_set(self.seed))
            .unwrap_or_default();
        v.truncate(self.instances);
        v
    }
}

/// Fisher–Yates with ChaCha8: the same permutation on every machine and build.
fn shuffle<T>(v: &mut [T], seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5ca1_ab1e_c0ff_ee00);
    for i in (1..v.len()).rev() {
        // Multiply-shift: an index in 0..=i with negligible bias for any i < 2^32.
        let j = ((u128::from(rng.next_u64()) * (i as u128 + 1)) >> 64) as usize;
        v.swap(i, j);
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use rb2_protocol::ids::Digest;

    fn method(name: &str) -> PlannedMethod {
        PlannedMethod {
            name: name.into(),
            version: "1".into(),
            policy: "expert".into(),
            identity: MethodIdentity {
                code_hash: Digest([1; 32]),
                config_hash: Digest([2; 32]),
                weights_hash: Digest([3; 32]),
            },
        }
    }

    #[test]
    fn the_schedule_is_an_interleaved_permutation_of_every_pair() {
        let methods = vec![method("a"), method("b"), method("c")];
        let plan = CampaignPlan::new(
            &Task::Zipping.protocol(),
            "c1",
            "lab-a",
            7,
            (32, 24),
            methods,
            None,
        )
        .unwrap();
        let n = Task::Zipping.protocol().test_trials();
        assert_eq!(plan.schedule.len(), 3 * n);
        let mut pairs: Vec<(usize, usize)> = plan
            .schedule
            .iter()
            .map(|s| (s.method, s.instance))
            .collect();
        pairs.sort_unstable();
        let all: Vec<(usize, usize)> = (0..3).flat_map(|m| (0..n).map(move |i| (m, i))).collect();
        assert_eq!(pairs, all, "every (method, instance) pair exactly once");
        // Interleaved: no method runs all its trials in one block. In the first third of
        // the run each method appears (a blocked order would show only one).
        let first: std::collections::BTreeSet<usize> =
            plan.schedule[..n].iter().map(|s| s.method).collect();
        assert_eq!(first.len(), 3);
        // Seeded: the same seed gives the same order, another seed another one.
        let again = CampaignPlan::new(
            &Task::Zipping.protocol(),
            "c1",
            "lab-a",
            7,
            (32, 24),
            plan.methods.clone(),
            None,
        )
        .unwrap();
        assert_eq!(again.schedule, plan.schedule);
        let other = CampaignPlan::new(
            &Task::Zipping.protocol(),
            "c1",
            "lab-a",
            8,
            (32, 24),
            plan.methods.clone(),
            None,
        )
        .unwrap();
        assert_ne!(other.schedule, plan.schedule);
        assert_eq!(
            CampaignPlan::from_json(plan.to_json().as_bytes()).unwrap(),
            plan
        );
    }

    #[test]
    fn a_campaign_under_a_reduced_protocol_runs_exactly_its_test_set() {
        let reduced = Task::Pouring.protocol().reduced(7).unwrap();
        let plan = CampaignPlan::new(
            &reduced,
            "c1",
            "lab-a",
            5,
            (32, 24),
            vec![method("a"), method("b")],
            None,
        )
        .unwrap();
        assert_eq!((plan.instances, plan.schedule.len()), (7, 14));
        assert_eq!(plan.test_instances(), reduced.test_set(5));
        let back = CampaignPlan::from_json(plan.to_json().as_bytes()).unwrap();
        assert_eq!(back.test_instances(), reduced.test_set(5));
        // More instances than the federation's set: refused.
        let too_many = CampaignPlan::new(
            &reduced,
            "c1",
            "lab-a",
            5,
            (32, 24),
            vec![method("a")],
            Some(8),
        );
        assert!(matches!(
            too_many,
            Err(PlanError::Instances { available: 7, .. })
        ));
    }

    #[test]
    fn bad_plans_are_refused_with_a_reason() {
        let plan = CampaignPlan::new(
            &Task::Pouring.protocol(),
            "c1",
            "lab-a",
            1,
            (32, 24),
            vec![method("a"), method("b")],
            Some(3),
        )
        .unwrap();
        let mut dup = plan.clone();
        dup.schedule[1] = dup.schedule[0];
        assert!(matches!(dup.validate(), Err(PlanError::Schedule(_))));
        let mut short = plan.clone();
        short.schedule.pop();
        assert!(matches!(short.validate(), Err(PlanError::Schedule(_))));
        let mut same = plan.clone();
        same.methods[1].name = "a".into();
        assert!(matches!(
            same.validate(),
            Err(PlanError::DuplicateMethod(_))
        ));
        assert!(matches!(
            CampaignPlan::new(
                &Task::Pouring.protocol(),
                "c",
                "lab-a",
                1,
                (32, 24),
                vec![method("a")],
                Some(10_000)
            ),
            Err(PlanError::Instances { .. })
        ));
        assert!(matches!(
            CampaignPlan::from_json(b"{\"task\": 1}"),
            Err(PlanError::Json(_))
        ));
    }
}
