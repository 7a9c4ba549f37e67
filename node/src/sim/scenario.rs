//! One seed's fault schedule: how many nodes, how lossy the network is, when each node
//! signs, when groups of nodes are cut off and healed, when nodes crash and come back, and
//! (in about half the seeds) an admitted lab that equivocates.

use rb2_protocol::author::Author;
use rb2_protocol::body::{Body, EvalRun, Genesis, MethodDescriptor, MethodRegister, Trial};
use rb2_protocol::ids::{Digest, LabId};
use rb2_protocol::record::SignedRecord;
use rb2_protocol::task::{Split, Task};

use super::Federation;
use super::net::{Faults, Net};
use super::rng::Rng;

/// How long faults go on (virtual ms); the last heal is at its end.
pub const FAULT_PHASE_MS: u64 = 60_000;

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// Node `node` signs `bodies` records.
    Author {
        node: usize,
        bodies: usize,
    },
    Crash(usize),
    /// Node comes back from its redb file (if it is down).
    Restart(usize),
    /// Each node's group; only nodes of one group reach each other.
    Partition(Vec<u8>),
    Heal,
    Equivocate(EquivocatorStep),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EquivocatorStep {
    /// Pushes its certificate to every node.
    Cert,
    /// Signs and pushes one ordinary record.
    Honest,
    /// Signs two different records at its next seq, each pushed to a part of the nodes.
    Fork,
}

#[derive(Debug, Clone)]
pub struct Scenario {
    pub nodes: usize,
    pub equivocator: bool,
    pub faults: Faults,
    pub interval_ms: u64,
    /// Steps in time order (virtual ms since the start).
    pub steps: Vec<(u64, Step)>,
}

impl Scenario {
    pub fn draw(rng: &mut Rng) -> Scenario {
        let nodes = rng.range(3, 5) as usize;
        let equivocator = rng.chance(500);
        let faults = Faults {
            drop: rng.range(0, 300),
            duplicate: rng.range(0, 200),
            max_delay_ms: rng.range(0, 3000),
            truncate: rng.range(0, 300),
        };
        let interval_ms = rng.range(500, 2000);
        let mut steps = Vec::new();
        let t = |rng: &mut Rng| rng.below(FAULT_PHASE_MS - 5_000);
        for node in 0..nodes {
            for _ in 0..rng.range(1, 3) {
                let bodies = rng.range(1, 2) as usize;
                steps.push((t(rng), Step::Author { node, bodies }));
            }
        }
        for _ in 0..rng.range(0, 3) {
            let at = t(rng);
            let groups = (0..nodes).map(|_| rng.below(2) as u8).collect();
            steps.push((at, Step::Partition(groups)));
            steps.push((at + rng.range(2_000, 20_000), Step::Heal));
        }
        for _ in 0..rng.range(0, 3) {
            let at = t(rng);
            let node = rng.below(nodes as u64) as usize;
            steps.push((at, Step::Crash(node)));
            // One crash in four stays down until the last heal.
            if !rng.chance(250) {
                steps.push((at + rng.range(500, 20_000), Step::Restart(node)));
            }
        }
        if equivocator {
            use EquivocatorStep::*;
            steps.push((rng.below(5_000), Step::Equivocate(Cert)));
            steps.push((rng.range(5_000, 20_000), Step::Equivocate(Honest)));
            steps.push((rng.range(20_000, 50_000), Step::Equivocate(Fork)));
        }
        // Stable: steps drawn for one instant keep their order.
        steps.sort_by_key(|s| s.0);
        steps.retain(|s| s.0 < FAULT_PHASE_MS);
        Scenario {
            nodes,
            equivocator,
            faults,
            interval_ms,
            steps,
        }
    }
}

/// 32 bytes named by `what` (stand-ins for hashes; only their distinctness matters here).
fn digest(what: &str) -> Digest {
    let mut rng = Rng::new(what.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    }));
    let mut d = [0u8; 32];
    for c in d.chunks_mut(8) {
        c.copy_from_slice(&rng.next_u64().to_le_bytes());
    }
    Digest(d)
}

fn register(name: &str) -> Body {
    let d = |w: &str| digest(&format!("{name}/{w}"));
    Body::MethodRegister(MethodRegister {
        method: MethodDescriptor {
            name: name.to_owned(),
            version: "1.0.0".to_owned(),
            code_hash: d("code"),
            config_hash: d("config"),
            weights_hash: d("weights"),
        },
    })
}

/// A pouring run of `method` over the full test set, metrics from a fixed pattern.
fn eval_run(method: &MethodDescriptor, campaign: &str, seed: u64) -> Body {
    let protocol = Task::Pouring.protocol();
    let trials = protocol
        .instances(Split::Test, seed)
        .iter()
        .enumerate()
        .map(|(i, inst)| {
            let metric_ppm = ((i as u64 * 7_919 + seed * 104_729) % 1_000_001) as u32;
            Trial {
                object: inst.object.id,
                position: inst.position.id,
                split: Split::Test,
                metric_ppm,
                success: metric_ppm >= 500_000,
            }
        })
        .collect();
    Body::EvalRun(EvalRun {
        task: Task::Pouring,
        protocol_version: protocol.version,
        method: method.id(),
        campaign: campaign.to_owned(),
        setup_hash: digest(campaign),
        params: Vec::new(),
        seed,
        trials,
    })
}

/// Node `node`'s next `n` bodies, its `k`-th onwards: a registration now and then, runs of
/// the genesis baselines otherwise.
pub fn bodies(genesis: &Genesis, node: usize, k: u64, n: usize) -> Vec<Body> {
    (k..k + n as u64)
        .map(|i| {
            let base = genesis
                .baselines
                .get((node + i as usize) % genesis.baselines.len().max(1));
            match base {
                Some(m) if i % 3 != 2 => eval_run(m, &format!("sim-c{node}"), i),
                _ => register(&format!("sim-{node}-{i}")),
            }
        })
        .collect()
}

/// An admitted lab without a node: pushes its records itself, then forks its feed.
pub struct Equivocator {
    author: Author,
    cert: SignedRecord,
    head: rb2_protocol::ids::RecordId,
    nodes: usize,
    /// `(lab, seq)` of the fork once pushed.
    pub fork: Option<(LabId, u64)>,
}

impl Equivocator {
    /// The equivocator is the federation's lab after the `nodes` nodes', if it has one.
    pub fn new(fed: &Federation, nodes: usize) -> Option<Equivocator> {
        let (key, cert) = fed.labs.get(nodes)?;
        let author = Author::resume(
            fed.genesis_record.federation(),
            cert.header().lab,
            key.clone(),
            Some((0, cert.id())),
        );
        Some(Equivocator {
            author,
            cert: cert.clone(),
            head: cert.id(),
            nodes,
            fork: None,
        })
    }

    pub fn lab(&self) -> LabId {
        self.author.lab()
    }

    fn push_all(&self, net: &Net, rec: &SignedRecord) {
        for to in 0..self.nodes {
            net.push(None, to, rec.bytes().to_vec(), false);
        }
    }

    pub fn step(&mut self, step: EquivocatorStep, net: &Net, rng: &mut Rng) {
        let now = net.now_ms();
        match step {
            EquivocatorStep::Cert => self.push_all(net, &self.cert.clone()),
            EquivocatorStep::Honest => {
                if let Ok(r) = self.author.append(register("sim-equivocator"), now) {
                    self.head = r.id();
                    self.push_all(net, &r);
                }
            }
            EquivocatorStep::Fork => {
                let seq = self.author.next_seq();
                let prev = self.head;
                let (Ok(a), Ok(b)) = (
                    self.author.sign_at(seq, prev, register("sim-fork-a"), now),
                    self.author.sign_at(seq, prev, register("sim-fork-b"), now),
                ) else {
                    return;
                };
                // Node 0 gets one side, node 1 the other, the rest at random.
                for to in 0..self.nodes {
                    let side = match to {
                        0 => false,
                        1 => true,
                        _ => rng.below(2) == 1,
                    };
                    net.push(
                        None,
                        to,
                        if side {
                            b.bytes().to_vec()
                        } else {
                            a.bytes().to_vec()
                        },
                        false,
                    );
                }
                self.fork = Some((self.lab(), seq));
            }
        }
    }
}
