//! `Genesis`: the record that founds a federation. Its id *is* the federation id.

use serde::Serialize;

use super::{Canonical, MAX_ITEMS, MAX_NAME, MethodDescriptor, get_key, get_name, put_key};
use crate::codec::{DecodeError, Problem, Reader, Writer, strictly_increasing};
use crate::keys::PublicKey;
use crate::task::{Task, TaskProtocol};

/// Federation root (k-of-n keys) and the algorithm parameters every peer must share.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Genesis {
    pub name: String,
    /// Root keys, strictly increasing by bytes.
    pub root_keys: Vec<PublicKey>,
    /// k: how many distinct root signatures a certificate, rotation or revocation needs.
    pub threshold: u8,
    /// Family-wise alpha of the local and global rankings, in parts per million (0.05 = 50_000).
    pub alpha_ppm: u32,
    /// Version of the ranking algorithm (board derivation) peers must run.
    pub ranking_version: u16,
    /// Methods registered by the federation itself (the five RB2 baselines); verified by fiat.
    /// Strictly increasing by method id.
    pub baselines: Vec<MethodDescriptor>,
    /// Tasks whose test set this federation cuts down (demos and smoke runs; empty for RB2's
    /// full protocol). Strictly increasing by task; encoded only when not empty, so every
    /// genesis without it keeps its bytes and its id.
    pub reduced_protocol: Vec<ReducedTestSet>,
    /// At most this many method registrations per lab and period count (the rest are listed
    /// as excluded). `None`: no cap. Encoded only when set (after `reduced_protocol`, which
    /// is then encoded even when empty), so every genesis without it keeps its bytes.
    pub registration_cap: Option<RegistrationCap>,
}

/// A cap on method registrations: `methods` per lab in each period of `period_ms`
/// milliseconds of author time (periods are fixed: `time_ms / period_ms`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RegistrationCap {
    pub methods: u32,
    pub period_ms: u64,
}

impl RegistrationCap {
    /// Checks what the decoder checks: at least one method in a period of at least a second.
    pub fn validate(&self) -> Result<(), String> {
        if self.methods == 0 {
            return Err("a registration cap of 0 methods (no lab could register one)".into());
        }
        if self.period_ms < 1000 {
            return Err(format!(
                "a registration period of {} ms (at least 1000)",
                self.period_ms
            ));
        }
        Ok(())
    }

    /// The period a registration authored at `time_ms` falls in.
    pub fn period_of(&self, time_ms: u64) -> u64 {
        time_ms / self.period_ms.max(1)
    }
}

/// `N/PERIOD`, as the command line spells a cap (`20/day`, `5/hour`, `100/7d`).
impl std::str::FromStr for RegistrationCap {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (n, period) = s.split_once('/').ok_or_else(|| {
            format!("a registration cap is N/PERIOD (20/day, 5/hour, 100/7d), not {s:?}")
        })?;
        let methods: u32 = n
            .trim()
            .parse()
            .map_err(|_| format!("{n:?} is not a number of methods"))?;
        let period = period.trim();
        let (count, unit) = match period.find(|c: char| !c.is_ascii_digit()) {
            Some(0) => ("1", period),
            Some(i) => period.split_at(i),
            None => {
                return Err(format!(
                    "{period:?} has no unit (s, min, hour, day, d, week, w)"
                ));
            }
        };
        let count: u64 = count
            .parse()
            .map_err(|_| format!("{count:?} is not a number of periods"))?;
        let unit_ms: u64 = match unit {
            "s" | "second" => 1000,
            "min" | "minute" => 60_000,
            "h" | "hour" => 3_600_000,
            "d" | "day" => 86_400_000,
            "w" | "week" => 7 * 86_400_000,
            other => {
                return Err(format!(
                    "unknown period unit {other:?} (s, min, hour, day, week)"
                ));
            }
        };
        let cap = RegistrationCap {
            methods,
            period_ms: count
                .checked_mul(unit_ms)
                .ok_or_else(|| format!("a period of {period:?} is too long"))?,
        };
        cap.validate()?;
        Ok(cap)
    }
}

/// A task's reduced test set: its first `test_instances` test instances taken position by
/// position (`TaskProtocol::reduced`), with a verification minimum of half of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ReducedTestSet {
    pub task: Task,
    pub test_instances: u32,
}

/// `TASK=N`, as the command line spells a reduced test set (`pouring=15`).
impl std::str::FromStr for ReducedTestSet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (task, n) = s
            .split_once('=')
            .ok_or_else(|| format!("a reduced test set is TASK=N (pouring=15), not {s:?}"))?;
        let task: Task = task.trim().parse().map_err(|e| format!("{e}"))?;
        let n: u32 = n
            .trim()
            .parse()
            .map_err(|_| format!("{n:?} is not a number of test instances"))?;
        task.protocol().reduced(n)?;
        Ok(ReducedTestSet {
            task,
            test_instances: n,
        })
    }
}

impl Genesis {
    /// Checks what the decoder checks, for builders of new federations.
    pub fn validate(&self) -> Result<(), String> {
        if self.root_keys.is_empty() || self.root_keys.len() > 255 {
            return Err(format!(
                "{} root keys (1 to 255 allowed)",
                self.root_keys.len()
            ));
        }
        if !strictly_increasing(&self.root_keys, |k| *k.as_bytes()) {
            return Err("root keys must be sorted and distinct".into());
        }
        if self.threshold == 0 || usize::from(self.threshold) > self.root_keys.len() {
            return Err(format!(
                "threshold {} of {} root keys",
                self.threshold,
                self.root_keys.len()
            ));
        }
        if self.alpha_ppm == 0 || self.alpha_ppm >= 1_000_000 {
            return Err(format!("alpha {} ppm (must be in (0, 1))", self.alpha_ppm));
        }
        if !strictly_increasing(&self.baselines, |m| m.id()) {
            return Err("baselines must be sorted by method id and distinct".into());
        }
        if !strictly_increasing(&self.reduced_protocol, |r| r.task) {
            return Err("reduced test sets must be sorted by task and distinct".into());
        }
        for r in &self.reduced_protocol {
            r.task.protocol().reduced(r.test_instances)?;
        }
        if let Some(cap) = &self.registration_cap {
            cap.validate()?;
        }
        super::check_name(&self.name)
    }

    /// Alpha as a float, for the ranker.
    pub fn alpha(&self) -> f64 {
        f64::from(self.alpha_ppm) / 1e6
    }

    /// The protocol of `task` in this federation: RB2's, or its declared reduced test set.
    pub fn protocol(&self, task: Task) -> TaskProtocol {
        let full = task.protocol();
        match self.reduced_protocol.iter().find(|r| r.task == task) {
            // Validated when decoded or built; an invalid entry cannot reach here, and the
            // full protocol is the conservative answer if one did.
            Some(r) => full.clone().reduced(r.test_instances).unwrap_or(full),
            None => full,
        }
    }

    /// Whether any task's test set is reduced (boards and pages say so).
    pub fn is_reduced(&self) -> bool {
        !self.reduced_protocol.is_empty()
    }
}

impl Canonical for Genesis {
    fn encode(&self, w: &mut Writer) {
        w.str(&self.name);
        w.seq(&self.root_keys, put_key);
        w.u8(self.threshold);
        w.u32(self.alpha_ppm);
        w.u16(self.ranking_version);
        w.seq(&self.baselines, |w, m| m.encode(w));
        if !self.reduced_protocol.is_empty() || self.registration_cap.is_some() {
            w.seq(&self.reduced_protocol, |w, r| {
                w.u8(r.task.code());
                w.u32(r.test_instances);
            });
        }
        if let Some(cap) = &self.registration_cap {
            w.u32(cap.methods);
            w.u64(cap.period_ms);
        }
    }

    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let name = get_name(r, "the federation name")?;
        let root_keys = r.sorted_seq(
            255,
            32,
            "the root keys",
            |r| get_key(r, "a root key"),
            |k| *k.as_bytes(),
        )?;
        let at = r.offset();
        let threshold = r.u8("the root threshold k")?;
        if root_keys.is_empty() || threshold == 0 || usize::from(threshold) > root_keys.len() {
            return Err(r.error_at(
                at,
                "the root threshold k",
                Problem::Invalid(format!(
                    "k = {threshold} with {} root keys (need 1 <= k <= n)",
                    root_keys.len()
                )),
            ));
        }
        let at = r.offset();
        let alpha_ppm = r.u32("alpha in ppm")?;
        if alpha_ppm == 0 || alpha_ppm >= 1_000_000 {
            return Err(r.error_at(
                at,
                "alpha in ppm",
                Problem::Invalid(format!("{alpha_ppm} (must be 1..999999)")),
            ));
        }
        let ranking_version = r.u16("the ranking algorithm version")?;
        let baselines = r.sorted_seq(
            MAX_ITEMS,
            4 + 96 + 2,
            "the baseline methods",
            MethodDescriptor::decode,
            |m| m.id(),
        )?;
        // An optional trailing field: absent is RB2's full protocol; present must be
        // non-empty, so each genesis has exactly one encoding.
        let reduced_protocol = if r.remaining() == 0 {
            Vec::new()
        } else {
            let at = r.offset();
            let v = r.sorted_seq(
                4,
                5,
                "the reduced test sets",
                |r| {
                    let at = r.offset();
                    let code = r.u8("a task code")?;
                    let task = Task::from_code(code).ok_or_else(|| {
                        r.error_at(at, "a task code", Problem::Invalid(format!("{code}")))
                    })?;
                    let at = r.offset();
                    let test_instances = r.u32("a reduced test set's size")?;
                    task.protocol().reduced(test_instances).map_err(|why| {
                        r.error_at(at, "a reduced test set's size", Problem::Invalid(why))
                    })?;
                    Ok(ReducedTestSet {
                        task,
                        test_instances,
                    })
                },
                |t| t.task,
            )?;
            if v.is_empty() && r.remaining() == 0 {
                return Err(r.error_at(
                    at,
                    "the reduced test sets",
                    Problem::Invalid("present but empty (omit the field instead)".into()),
                ));
            }
            v
        };
        // Another optional trailing field, after the reduced test sets (encoded, empty or
        // not, whenever a cap follows).
        let registration_cap = if r.remaining() == 0 {
            None
        } else {
            let at = r.offset();
            let cap = RegistrationCap {
                methods: r.u32("the registration cap's methods")?,
                period_ms: r.u64("the registration cap's period")?,
            };
            cap.validate()
                .map_err(|why| r.error_at(at, "the registration cap", Problem::Invalid(why)))?;
            Some(cap)
        };
        let _ = MAX_NAME;
        Ok(Genesis {
            name,
            root_keys,
            threshold,
            alpha_ppm,
            ranking_version,
            baselines,
            reduced_protocol,
            registration_cap,
        })
    }
}
