//! Builders for board tests: a sample federation whose labs register methods and post
//! EvalRuns with chosen metrics, every record signed for real.

#![allow(dead_code)]

use rb2_protocol::author::{Author, CertRequest, key_from_seed};
use rb2_protocol::body::{Body, EvalRun, Genesis, MethodDescriptor, MethodRegister, Trial};
use rb2_protocol::ids::{Digest, LabId};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, T0, YEAR_MS};
use rb2_protocol::task::{Split, Task};
use rb2_ranker::board::{Board, BoardInput, MethodState, derive};

pub struct Fed {
    pub sample: SampleFederation,
    pub records: Vec<SignedRecord>,
    /// Author time of the next record (one clock for every lab, so "earlier" is clear).
    pub now: u64,
}

pub struct Lab {
    pub author: Author,
    pub id: LabId,
}

impl Fed {
    pub fn new() -> Fed {
        Fed {
            sample: SampleFederation::new(),
            records: Vec::new(),
            now: T0 + 10_000,
        }
    }

    /// A federation whose genesis is changed by `edit` first.
    pub fn with_genesis(edit: impl FnOnce(&mut Genesis)) -> Fed {
        Fed {
            sample: SampleFederation::with_genesis(edit),
            ..Fed::new()
        }
    }

    pub fn genesis(&self) -> &Genesis {
        &self.sample.genesis
    }

    fn tick(&mut self) -> u64 {
        self.now += 1000;
        self.now
    }

    /// A lab admitted at the federation's start (cert valid from T0).
    pub fn lab(&mut self, seed: u8, org: &str) -> Lab {
        let (author, cert) = self.sample.lab(seed, org);
        self.records.push(cert);
        Lab {
            id: author.lab(),
            author,
        }
    }

    /// A lab admitted now (cert valid from now, record written now), signed by `roots`.
    pub fn lab_admitted_now(&mut self, seed: u8, org: &str, roots: &[usize]) -> Lab {
        let t = self.tick();
        let key = key_from_seed(seed);
        let req = CertRequest {
            lab_key: PublicKey::from(&key),
            lab_name: format!("lab-{seed}"),
            org: org.to_owned(),
            robot: "Franka Emika Panda (test)".to_owned(),
            valid_from_ms: t,
            valid_until_ms: t + YEAR_MS,
        };
        let signers: Vec<_> = roots.iter().map(|i| &self.sample.roots[*i]).collect();
        let cert = req.admit(&self.sample.federation, &self.sample.genesis, &signers);
        let mut author = Author::new(self.sample.federation, key);
        let rec = author.append(Body::LabCert(cert), t).unwrap();
        self.records.push(rec);
        Lab {
            id: author.lab(),
            author,
        }
    }

    pub fn append(&mut self, lab: &mut Lab, body: Body) -> SignedRecord {
        let t = self.tick();
        let rec = lab.author.append(body, t).unwrap();
        self.records.push(rec.clone());
        rec
    }

    pub fn register(&mut self, lab: &mut Lab, name: &str) -> MethodDescriptor {
        let m = rb2_protocol::sample::method(name).method;
        self.append(
            lab,
            Body::MethodRegister(MethodRegister { method: m.clone() }),
        );
        m
    }

    /// An EvalRun of `method` on `task`: `n` test trials around `mean_ppm` (a fixed
    /// +-spread pattern) plus two training trials.
    pub fn run(
        &mut self,
        lab: &mut Lab,
        method: &MethodDescriptor,
        task: Task,
        n: usize,
        mean_ppm: u32,
    ) -> SignedRecord {
        let body = eval_body(method, task, "campaign-1", n, mean_ppm);
        self.append(lab, Body::EvalRun(body))
    }

    /// Runs every baseline and then each `(method, mean)` on `task` with `n` trials.
    pub fn campaign(
        &mut self,
        lab: &mut Lab,
        task: Task,
        n: usize,
        methods: &[(&MethodDescriptor, u32)],
    ) {
        for (m, mean) in methods {
            self.run(lab, m, task, n, *mean);
        }
    }

    pub fn input(&self) -> BoardInput {
        BoardInput {
            federation: self.sample.federation,
            genesis: self.sample.genesis.clone(),
            records: self.records.clone(),
            equivocators: Vec::new(),
            cut: Vec::new(),
        }
    }

    pub fn board(&self) -> Board {
        derive(&self.input()).expect("board derives")
    }
}

pub fn eval_body(
    method: &MethodDescriptor,
    task: Task,
    campaign: &str,
    n: usize,
    mean_ppm: u32,
) -> EvalRun {
    let spread: i64 = 40_000;
    let mut trials: Vec<Trial> = (0..n)
        .map(|i| {
            let v = i64::from(mean_ppm) + spread * ((i % 5) as i64 - 2) / 2;
            let metric_ppm = v.clamp(0, 1_000_000) as u32;
            // Each instance once, as the protocol runs them.
            Trial {
                object: (i / 5) as u16,
                position: (i % 5) as u16,
                split: Split::Test,
                metric_ppm,
                success: metric_ppm >= 500_000,
            }
        })
        .collect();
    trials.extend((0..2).map(|i| Trial {
        object: i,
        position: i,
        split: Split::Train,
        metric_ppm: 1_000_000,
        success: true,
    }));
    EvalRun {
        task,
        protocol_version: task.protocol().version,
        method: method.id(),
        campaign: campaign.to_owned(),
        setup_hash: Digest([9; 32]),
        params: Vec::new(),
        seed: 7,
        trials,
    }
}

/// The genesis baseline called `name`.
pub fn baseline(genesis: &Genesis, name: &str) -> MethodDescriptor {
    genesis
        .baselines
        .iter()
        .find(|b| b.name == name)
        .cloned()
        .expect("a baseline of that name")
}

/// Baselines with well separated means (BC-Open worst ... MOReL best).
pub fn baseline_means(genesis: &Genesis) -> Vec<(MethodDescriptor, u32)> {
    [
        ("BC-Open", 200_000),
        ("NDP", 300_000),
        ("BC-Closed", 400_000),
        ("BC-LSTM", 500_000),
        ("MOReL", 600_000),
    ]
    .iter()
    .map(|(n, v)| (baseline(genesis, n), *v))
    .collect()
}

pub fn state(board: &Board, m: &MethodDescriptor) -> MethodState {
    board.method(&m.id()).expect("method on the board").state
}

/// Labels of a task's ranked board, in board order.
pub fn ranked_labels(board: &Board, task: Task) -> Vec<String> {
    board
        .task(task)
        .and_then(|t| t.board.ranking.as_ref())
        .map(|r| r.entries.iter().map(|e| e.label.clone()).collect())
        .unwrap_or_default()
}

pub fn suggested_labels(board: &Board, task: Task) -> Vec<String> {
    board
        .task(task)
        .map(|t| t.board.suggested.iter().map(|s| s.label.clone()).collect())
        .unwrap_or_default()
}
