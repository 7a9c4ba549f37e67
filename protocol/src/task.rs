//! The four RB2 task protocols as data (DESIGN §8), and the seeded instance sampler.
//!
//! A protocol fixes what a lab must run for its results to be comparable with everyone
//! else's: the train and test object sets, how many train and test positions, the metric and
//! its success threshold, the horizon, and the minimum number of test trials that counts as
//! an independent verification. It carries a version that every `EvalRun` cites, so a change
//! here never silently mixes incomparable results.
//!
//! Positions are fixed-point (micrometres, microradians) so they are exact, hashable and
//! identical on every peer. Training instances are the stratified grid O_tr × P_tr; test
//! instances use P_t *fresh* positions (never within `min_test_separation_um` of a training
//! position) with every test object and every train object.

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

/// The version of the protocol definitions in this file. Bump on any change below.
pub const PROTOCOL_VERSION: u32 = 1;

/// One of the four RB2 manipulation tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    Pouring,
    Scooping,
    Zipping,
    Insertion,
}

impl Task {
    pub const ALL: [Task; 4] = [
        Task::Pouring,
        Task::Scooping,
        Task::Zipping,
        Task::Insertion,
    ];

    /// Wire code of the task (one byte in an `EvalRun`).
    pub fn code(self) -> u8 {
        match self {
            Task::Pouring => 0,
            Task::Scooping => 1,
            Task::Zipping => 2,
            Task::Insertion => 3,
        }
    }

    pub fn from_code(code: u8) -> Option<Task> {
        Task::ALL.get(usize::from(code)).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Task::Pouring => "pouring",
            Task::Scooping => "scooping",
            Task::Zipping => "zipping",
            Task::Insertion => "insertion",
        }
    }

    /// The protocol definition for this task.
    pub fn protocol(self) -> TaskProtocol {
        TaskProtocol::of(self)
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Task {
    type Err = UnknownTask;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Task::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| UnknownTask(s.to_owned()))
    }
}

/// A task name that is not one of the four RB2 tasks.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown task {0:?}: expected one of pouring, scooping, zipping, insertion")]
pub struct UnknownTask(pub String);

/// Which half of the protocol an instance (or a trial) belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Test,
}

/// The index of the first trial that repeats an earlier one's instance (object, position,
/// split): the protocol runs each instance once per evaluation run.
pub fn first_repeated_instance(
    trials: impl IntoIterator<Item = (u16, u16, Split)>,
) -> Option<usize> {
    let mut seen = std::collections::BTreeSet::new();
    trials.into_iter().position(|t| !seen.insert(t))
}

impl Split {
    pub fn code(self) -> u8 {
        match self {
            Split::Train => 0,
            Split::Test => 1,
        }
    }
    pub fn from_code(code: u8) -> Option<Split> {
        match code {
            0 => Some(Split::Train),
            1 => Some(Split::Test),
            _ => None,
        }
    }
}

/// How a task's per-trial metric reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MetricKind {
    /// A fraction in [0, 1] (poured mass, scooped amount, zipped length).
    Fraction,
    /// 0 or 1 (block inserted or not).
    Binary,
}

/// The per-trial metric of a task: fixed-point parts per million of the normalised [0, 1]
/// value, and the threshold at or above which a trial counts as a success.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct MetricDef {
    pub name: &'static str,
    pub kind: MetricKind,
    pub success_threshold_ppm: u32,
}

impl MetricDef {
    /// How a person at a real robot reads the metric off at the end of a trial (the
    /// simulator measures the same quantity).
    pub fn definition(&self) -> &'static str {
        match self.name {
            "poured_fraction" => {
                "the mass poured into the target cup over the mass in the held cup (50 g of almonds), from 0 to 1"
            }
            "scooped_fraction" => {
                "the material scooped over the spoon's maximum, from 0 (empty) to 1 (a full spoon)"
            }
            "zipped_fraction" => {
                "the fraction of the zipper's length zipped at the end, from 0 to 1"
            }
            "inserted" => "1 if the block is inserted at the end, else 0",
            _ => "the task metric, from 0 to 1",
        }
    }

    /// The success threshold as a fraction.
    pub fn success_threshold(&self) -> f64 {
        f64::from(self.success_threshold_ppm) / f64::from(METRIC_SCALE)
    }
}

/// Parts per million of the normalised metric: 1_000_000 is a perfect trial.
pub const METRIC_SCALE: u32 = 1_000_000;

/// One object of a task's object set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObjectSpec {
    /// Index within the task (stable across protocol versions that keep the object).
    pub id: u16,
    /// Human-readable name, e.g. `cup-03` or `bowl-2/lentils`.
    pub name: String,
    /// Parametric family member the simulator builds (cup/bowl/lunchbox/block shape index).
    pub shape: u16,
    /// Granular material index (scooping only; 0 elsewhere).
    pub material: u16,
    pub split: Split,
}

/// Axis-aligned region of the table, in the robot base frame, where the task's object is
/// placed (micrometres), plus the yaw range (microradians).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Workspace {
    pub x_um: (i32, i32),
    pub y_um: (i32, i32),
    pub yaw_urad: (i32, i32),
}

/// A placement of the task's object on the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Position {
    /// Index within its split: train positions 0..P_tr, test positions 0..P_t.
    pub id: u16,
    pub split: Split,
    pub x_um: i32,
    pub y_um: i32,
    pub yaw_urad: i32,
}

impl Position {
    /// Position in metres and radians, for the simulator.
    pub fn metres(&self) -> (f64, f64, f64) {
        (
            f64::from(self.x_um) * 1e-6,
            f64::from(self.y_um) * 1e-6,
            f64::from(self.yaw_urad) * 1e-6,
        )
    }
}

/// One thing to run: an object at a position.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskInstance {
    pub task: Task,
    pub split: Split,
    pub object: ObjectSpec,
    pub position: Position,
}

/// A task protocol (DESIGN §8). Built from code, never parsed: `Task::protocol()`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TaskProtocol {
    pub task: Task,
    pub version: u32,
    pub train_objects: Vec<ObjectSpec>,
    pub test_objects: Vec<ObjectSpec>,
    /// P_tr: training positions per training object.
    pub train_positions: u16,
    /// P_t: fresh test positions.
    pub test_positions: u16,
    pub metric: MetricDef,
    pub control_hz: u32,
    /// Actions per episode (RB2: 30 Hz for 10 s = 299 actions after the first frame).
    pub horizon: u32,
    pub workspace: Workspace,
    /// A test position is never closer than this to any training position.
    pub min_test_separation_um: i32,
    /// Test trials a lab must report on this task for its runs to verify a method.
    pub min_test_trials: u32,
    /// A reduced test set declared by the federation's genesis (its first `n` instances in
    /// position-major order, see [`TaskProtocol::reduced`]); `None` is RB2's full test set.
    pub reduced_test_set: Option<u32>,
}

fn objects(
    prefix: &str,
    split: Split,
    shapes: std::ops::Range<u16>,
    first_id: u16,
) -> Vec<ObjectSpec> {
    shapes
        .enumerate()
        .map(|(i, shape)| ObjectSpec {
            id: first_id + i as u16,
            name: format!("{prefix}-{shape:02}"),
            shape,
            material: 0,
            split,
        })
        .collect()
}

/// Granular materials of the scooping task; index = `ObjectSpec::material`.
pub const SCOOPING_MATERIALS: [&str; 4] = ["lentils", "rice", "beans", "pasta"];

fn scooping_objects() -> (Vec<ObjectSpec>, Vec<ObjectSpec>) {
    // 7 bowls x 3 materials for training, 5 new bowls x 1 new material for testing.
    let mut train = Vec::new();
    for bowl in 0..7u16 {
        for material in 0..3u16 {
            train.push(ObjectSpec {
                id: train.len() as u16,
                name: format!(
                    "bowl-{bowl:02}/{}",
                    SCOOPING_MATERIALS[usize::from(material)]
                ),
                shape: bowl,
                material,
                split: Split::Train,
            });
        }
    }
    let first = train.len() as u16;
    let test = (0..5u16)
        .map(|i| ObjectSpec {
            id: first + i,
            name: format!("bowl-{:02}/{}", 7 + i, SCOOPING_MATERIALS[3]),
            shape: 7 + i,
            material: 3,
            split: Split::Test,
        })
        .collect();
    (train, test)
}

impl TaskProtocol {
    /// The RB2 protocol of `task` (version [`PROTOCOL_VERSION`]).
    pub fn of(task: Task) -> TaskProtocol {
        let fraction = |name, threshold| MetricDef {
            name,
            kind: MetricKind::Fraction,
            success_threshold_ppm: threshold,
        };
        let (train_objects, test_objects, p_tr, p_t, metric, workspace) = match task {
            Task::Pouring => (
                objects("cup", Split::Train, 0..9, 0),
                objects("cup", Split::Test, 9..15, 9),
                15,
                8,
                fraction("poured_fraction", 500_000),
                Workspace {
                    x_um: (450_000, 650_000),
                    y_um: (-150_000, 150_000),
                    yaw_urad: (0, 0),
                },
            ),
            Task::Scooping => {
                let (train, test) = scooping_objects();
                (
                    train,
                    test,
                    6,
                    5,
                    fraction("scooped_fraction", 500_000),
                    Workspace {
                        x_um: (450_000, 600_000),
                        y_um: (-120_000, 120_000),
                        yaw_urad: (0, 0),
                    },
                )
            }
            Task::Zipping => (
                objects("lunchbox", Split::Train, 0..6, 0),
                objects("lunchbox", Split::Test, 6..9, 6),
                10,
                5,
                fraction("zipped_fraction", 500_000),
                Workspace {
                    x_um: (450_000, 600_000),
                    y_um: (-100_000, 100_000),
                    yaw_urad: (-260_000, 260_000),
                },
            ),
            Task::Insertion => (
                objects("block", Split::Train, 0..9, 0),
                objects("block", Split::Test, 9..12, 9),
                7,
                5,
                MetricDef {
                    name: "inserted",
                    kind: MetricKind::Binary,
                    success_threshold_ppm: METRIC_SCALE,
                },
                Workspace {
                    x_um: (450_000, 600_000),
                    y_um: (-120_000, 120_000),
                    yaw_urad: (-520_000, 520_000),
                },
            ),
        };
        let test_trials = u32::from(p_t) * (train_objects.len() + test_objects.len()) as u32;
        TaskProtocol {
            task,
            version: PROTOCOL_VERSION,
            train_objects,
            test_objects,
            train_positions: p_tr,
            test_positions: p_t,
            metric,
            control_hz: 30,
            horizon: 299,
            workspace,
            min_test_separation_um: 10_000,
            // An independent re-run must cover at least half of the full test set.
            min_test_trials: test_trials.div_ceil(2),
            reduced_test_set: None,
        }
    }

    /// This protocol with its test set cut to `n` instances (a federation's reduced protocol,
    /// for demos and smoke runs): the first `n` of the test instances taken position by
    /// position — every object at the first test position (the held-out objects first), then
    /// every object at the second, … — so a small set still spans the objects. The
    /// verification minimum becomes half of `n`. `n` must be in `1..test_trials()`.
    pub fn reduced(mut self, n: u32) -> Result<TaskProtocol, String> {
        let full = self.full_test_trials();
        if n == 0 || n as usize >= full {
            return Err(format!(
                "a reduced {} test set has 1 to {} instances (the full set has {full}), not {n}",
                self.task,
                full - 1
            ));
        }
        self.reduced_test_set = Some(n);
        self.min_test_trials = n.div_ceil(2);
        Ok(self)
    }

    /// Every object of the protocol, train objects first.
    pub fn all_objects(&self) -> impl Iterator<Item = &ObjectSpec> {
        self.train_objects.iter().chain(self.test_objects.iter())
    }

    pub fn object(&self, id: u16) -> Option<&ObjectSpec> {
        self.all_objects().find(|o| o.id == id)
    }

    /// Number of test trials in one test pass: P_t × (O_t + O_tr), or the reduced set's size.
    pub fn test_trials(&self) -> usize {
        match self.reduced_test_set {
            Some(n) => n as usize,
            None => self.full_test_trials(),
        }
    }

    fn full_test_trials(&self) -> usize {
        usize::from(self.test_positions) * (self.train_objects.len() + self.test_objects.len())
    }

    /// The test set a lab runs under this protocol, in its canonical order: every test
    /// instance ([`TaskProtocol::instances`]), or the reduced set's instances position by
    /// position.
    pub fn test_set(&self, seed: u64) -> Vec<TaskInstance> {
        let all = self.instances(Split::Test, seed);
        let Some(n) = self.reduced_test_set else {
            return all;
        };
        let mut v = all;
        v.sort_by_key(|i| (i.position.id, self.object_rank(i.object.id)));
        v.truncate(n as usize);
        v
    }

    /// Whether (object, position) of a test trial is in this protocol's test set.
    pub fn in_test_set(&self, object: u16, position: u16) -> bool {
        let objects = self.train_objects.len() + self.test_objects.len();
        let Some(rank) = self.object_rank(object) else {
            return false;
        };
        if position >= self.test_positions {
            return false;
        }
        match self.reduced_test_set {
            None => true,
            Some(n) => usize::from(position) * objects + rank < n as usize,
        }
    }

    /// An object's place in the test order (test objects first, then train objects).
    fn object_rank(&self, object: u16) -> Option<usize> {
        self.test_objects
            .iter()
            .chain(self.train_objects.iter())
            .position(|o| o.id == object)
    }

    /// Training positions: one jittered point in each cell of a stratified grid over the
    /// workspace, so every region of the table is covered. Deterministic in `seed`.
    pub fn train_position_set(&self, seed: u64) -> Vec<Position> {
        let mut rng = sampler_rng(seed, self.task, Split::Train);
        let n = usize::from(self.train_positions);
        // Near-square grid: cols × rows >= n, strata filled row-major.
        let cols = (n as f64).sqrt().ceil() as usize;
        let rows = n.div_ceil(cols.max(1));
        let ws = self.workspace;
        (0..n)
            .map(|i| {
                let (r, c) = (i / cols, i % cols);
                let x = stratum(&mut rng, ws.x_um, r, rows);
                let y = stratum(&mut rng, ws.y_um, c, cols);
                Position {
                    id: i as u16,
                    split: Split::Train,
                    x_um: x,
                    y_um: y,
                    yaw_urad: uniform(&mut rng, ws.yaw_urad),
                }
            })
            .collect()
    }

    /// Test positions: P_t fresh uniform points, each at least `min_test_separation_um`
    /// from every training position of the same seed and from each other.
    pub fn test_position_set(&self, seed: u64) -> Vec<Position> {
        let train = self.train_position_set(seed);
        let mut rng = sampler_rng(seed, self.task, Split::Test);
        let ws = self.workspace;
        let min_sq = i64::from(self.min_test_separation_um).pow(2);
        let far = |p: (i32, i32), others: &[Position]| {
            others.iter().all(|o| {
                let dx = i64::from(p.0) - i64::from(o.x_um);
                let dy = i64::from(p.1) - i64::from(o.y_um);
                dx * dx + dy * dy >= min_sq
            })
        };
        let mut out: Vec<Position> = Vec::new();
        let mut tries = 0u32;
        while out.len() < usize::from(self.test_positions) {
            tries += 1;
            let p = (uniform(&mut rng, ws.x_um), uniform(&mut rng, ws.y_um));
            let yaw = uniform(&mut rng, ws.yaw_urad);
            // The workspace is far larger than the exclusion discs, so this terminates
            // quickly; the cap only guards against a protocol edited into an impossible one.
            if (far(p, &train) && far(p, &out)) || tries > 100_000 {
                out.push(Position {
                    id: out.len() as u16,
                    split: Split::Test,
                    x_um: p.0,
                    y_um: p.1,
                    yaw_urad: yaw,
                });
            }
        }
        out
    }

    /// The instances of one split, in canonical order (object, then position).
    ///
    /// Train: every training object at every training position (O_tr × P_tr).
    /// Test: every test object and every training object at every fresh test position
    /// (P_t × (O_t + O_tr)).
    pub fn instances(&self, split: Split, seed: u64) -> Vec<TaskInstance> {
        let (objects, positions): (Vec<&ObjectSpec>, Vec<Position>) = match split {
            Split::Train => (
                self.train_objects.iter().collect(),
                self.train_position_set(seed),
            ),
            Split::Test => (
                self.test_objects
                    .iter()
                    .chain(self.train_objects.iter())
                    .collect(),
                self.test_position_set(seed),
            ),
        };
        objects
            .into_iter()
            .flat_map(|o| {
                positions.iter().map(move |p| TaskInstance {
                    task: self.task,
                    split,
                    object: o.clone(),
                    position: *p,
                })
            })
            .collect()
    }
}

fn sampler_rng(seed: u64, task: Task, split: Split) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8] = task.code();
    key[9] = split.code();
    key[10..].copy_from_slice(b"rb2-instance-sampler\0\0");
    ChaCha8Rng::from_seed(key)
}

/// Uniform integer in the closed range, by rejection-free 64-bit scaling (bias < 2^-32).
fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (i32, i32)) -> i32 {
    if hi <= lo {
        return lo;
    }
    let span = (i64::from(hi) - i64::from(lo) + 1) as u64;
    let r = ((u128::from(rng.next_u64()) * u128::from(span)) >> 64) as i64;
    (i64::from(lo) + r) as i32
}

/// Uniform point inside stratum `i` of `n` equal strata of the range.
fn stratum(rng: &mut ChaCha8Rng, (lo, hi): (i32, i32), i: usize, n: usize) -> i32 {
    let width = (i64::from(hi) - i64::from(lo)) / n.max(1) as i64;
    let a = i64::from(lo) + width * i as i64;
    uniform(rng, (a as i32, (a + width) as i32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_and_position_counts_match_the_paper() {
        let expect = [
            (Task::Pouring, 9, 6, 15, 8),
            (Task::Scooping, 21, 5, 6, 5),
            (Task::Zipping, 6, 3, 10, 5),
            (Task::Insertion, 9, 3, 7, 5),
        ];
        for (task, o_tr, o_t, p_tr, p_t) in expect {
            let p = task.protocol();
            assert_eq!(p.train_objects.len(), o_tr, "{task}");
            assert_eq!(p.test_objects.len(), o_t, "{task}");
            assert_eq!(p.instances(Split::Train, 7).len(), o_tr * p_tr, "{task}");
            assert_eq!(
                p.instances(Split::Test, 7).len(),
                (o_tr + o_t) * p_t,
                "{task}"
            );
        }
    }

    #[test]
    fn a_reduced_test_set_spans_the_objects_before_repeating_a_position() {
        let p = Task::Pouring.protocol().reduced(20).unwrap();
        assert_eq!((p.test_trials(), p.min_test_trials), (20, 10));
        let set = p.test_set(3);
        assert_eq!(set.len(), 20);
        // 15 cups at the first test position (the 6 held-out cups first), then 5 at the second.
        assert!(set[..15].iter().all(|i| i.position.id == 0));
        assert!(set[..6].iter().all(|i| i.object.split == Split::Test));
        let objects: std::collections::BTreeSet<u16> =
            set[..15].iter().map(|i| i.object.id).collect();
        assert_eq!(objects.len(), 15);
        assert!(set[15..].iter().all(|i| i.position.id == 1));
        // The same instances as the full set's, at the same seeded positions.
        let full = Task::Pouring.protocol().instances(Split::Test, 3);
        assert!(set.iter().all(|i| full.contains(i)));
        // Membership agrees with the set, for every (object, position) of the full set.
        for i in &full {
            assert_eq!(
                p.in_test_set(i.object.id, i.position.id),
                set.contains(i),
                "{:?}",
                (i.object.id, i.position.id)
            );
        }
        assert!(!p.in_test_set(99, 0) && !p.in_test_set(0, 8));
        let whole = Task::Pouring.protocol();
        assert_eq!(whole.test_set(3), full);
        assert!(
            full.iter()
                .all(|i| whole.in_test_set(i.object.id, i.position.id))
        );
    }

    #[test]
    fn a_reduced_test_set_is_smaller_than_the_full_one_and_not_empty() {
        let p = Task::Zipping.protocol();
        assert_eq!(p.test_trials(), 45);
        assert!(p.clone().reduced(0).is_err());
        assert!(p.clone().reduced(45).is_err());
        assert!(p.clone().reduced(44).is_ok());
    }

    #[test]
    fn scooping_trains_on_seven_bowls_of_three_materials_and_tests_on_a_new_one() {
        let p = Task::Scooping.protocol();
        let bowls: std::collections::BTreeSet<u16> =
            p.train_objects.iter().map(|o| o.shape).collect();
        let materials: std::collections::BTreeSet<u16> =
            p.train_objects.iter().map(|o| o.material).collect();
        assert_eq!((bowls.len(), materials.len()), (7, 3));
        assert!(
            p.test_objects
                .iter()
                .all(|o| o.material == 3 && o.shape >= 7)
        );
    }

    #[test]
    fn object_ids_are_unique_and_dense() {
        for task in Task::ALL {
            let p = task.protocol();
            let ids: Vec<u16> = p.all_objects().map(|o| o.id).collect();
            assert_eq!(ids, (0..ids.len() as u16).collect::<Vec<_>>(), "{task}");
        }
    }

    #[test]
    fn sampler_is_deterministic_and_seed_dependent() {
        for task in Task::ALL {
            let p = task.protocol();
            assert_eq!(p.instances(Split::Test, 42), p.instances(Split::Test, 42));
            assert_ne!(p.train_position_set(1), p.train_position_set(2));
        }
    }

    #[test]
    fn test_positions_are_fresh_and_inside_the_workspace() {
        for task in Task::ALL {
            let p = task.protocol();
            for seed in 0..50 {
                let train = p.train_position_set(seed);
                let test = p.test_position_set(seed);
                assert_eq!(test.len(), usize::from(p.test_positions));
                for t in &test {
                    assert!(t.x_um >= p.workspace.x_um.0 && t.x_um <= p.workspace.x_um.1);
                    assert!(t.y_um >= p.workspace.y_um.0 && t.y_um <= p.workspace.y_um.1);
                    for tr in &train {
                        let d2 = (i64::from(t.x_um) - i64::from(tr.x_um)).pow(2)
                            + (i64::from(t.y_um) - i64::from(tr.y_um)).pow(2);
                        assert!(
                            d2 >= i64::from(p.min_test_separation_um).pow(2),
                            "{task} seed {seed}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn training_grid_is_stratified_over_the_workspace() {
        let p = Task::Pouring.protocol();
        let pos = p.train_position_set(3);
        let mid_x = (p.workspace.x_um.0 + p.workspace.x_um.1) / 2;
        let near = pos.iter().filter(|q| q.x_um < mid_x).count();
        // 15 strata on a 4-column grid: both halves of the table are covered.
        assert!(
            near >= 4 && pos.len() - near >= 4,
            "{near} of {}",
            pos.len()
        );
    }

    #[test]
    fn task_names_and_codes_round_trip() {
        for task in Task::ALL {
            assert_eq!(Task::from_code(task.code()), Some(task));
            assert_eq!(task.name().parse::<Task>(), Ok(task));
        }
        assert!(Task::from_code(4).is_none());
        assert!("folding".parse::<Task>().is_err());
    }
}
