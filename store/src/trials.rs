//! The trials of a signed log as one flat table, one row per trial: what researchers load
//! into pandas or R (`rb2 export trials`). Every EvalRun in the log is listed, counted on the
//! board or not; the columns name the lab and org from its certificate and the method from
//! its registration (or the genesis), so a row reads without the rest of the log.

use std::collections::BTreeMap;

use rb2_protocol::body::{Body, MethodDescriptor};
use rb2_protocol::export::Export;
use rb2_protocol::ids::{LabId, MethodId};
use rb2_protocol::task::Split;
use serde::Serialize;

/// One trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialRow {
    pub lab: String,
    pub lab_id: String,
    pub org: String,
    pub task: String,
    pub protocol_version: u32,
    pub campaign: String,
    pub method: String,
    pub method_version: String,
    pub method_id: String,
    pub code_hash: String,
    pub config_hash: String,
    /// The weights that ran (the EvalRun's `weights_hash` param; empty if it has none).
    pub weights_hash: String,
    pub split: String,
    pub object: u16,
    pub position: u16,
    pub metric: f64,
    pub success: bool,
    /// The EvalRun record the trial is in.
    pub record_id: String,
    pub seq: u64,
}

/// Every trial of every EvalRun in `export`, in record order (lab id, then seq).
pub fn trial_rows(export: &Export) -> Vec<TrialRow> {
    let mut methods: BTreeMap<MethodId, MethodDescriptor> = BTreeMap::new();
    if let Body::Genesis(g) = export.genesis.body() {
        for m in &g.baselines {
            methods.insert(m.id(), m.clone());
        }
    }
    let mut labs: BTreeMap<LabId, (String, String)> = BTreeMap::new();
    for r in &export.records {
        match r.body() {
            Body::MethodRegister(m) => {
                methods
                    .entry(m.method.id())
                    .or_insert_with(|| m.method.clone());
            }
            Body::LabCert(c) => {
                labs.entry(r.header().lab)
                    .or_insert_with(|| (c.lab_name.clone(), c.org.clone()));
            }
            _ => {}
        }
    }
    let mut records: Vec<_> = export.records.iter().collect();
    records.sort_by_key(|r| (r.header().lab, r.header().seq));
    let mut rows = Vec::new();
    for r in records {
        let Body::EvalRun(run) = r.body() else {
            continue;
        };
        let lab = r.header().lab;
        let (lab_name, org) = labs.get(&lab).cloned().unwrap_or_default();
        let m = methods.get(&run.method);
        let weights = run
            .params
            .iter()
            .find(|p| p.key == "weights_hash")
            .map(|p| p.value.clone())
            .unwrap_or_default();
        for t in &run.trials {
            rows.push(TrialRow {
                lab: lab_name.clone(),
                lab_id: lab.to_hex(),
                org: org.clone(),
                task: run.task.name().to_owned(),
                protocol_version: run.protocol_version,
                campaign: run.campaign.clone(),
                method: m.map(|m| m.name.clone()).unwrap_or_default(),
                method_version: m.map(|m| m.version.clone()).unwrap_or_default(),
                method_id: run.method.to_hex(),
                code_hash: m.map(|m| m.code_hash.to_hex()).unwrap_or_default(),
                config_hash: m.map(|m| m.config_hash.to_hex()).unwrap_or_default(),
                weights_hash: weights.clone(),
                split: match t.split {
                    Split::Train => "train",
                    Split::Test => "test",
                }
                .to_owned(),
                object: t.object,
                position: t.position,
                metric: t.metric(),
                success: t.success,
                record_id: r.id().to_hex(),
                seq: r.header().seq,
            });
        }
    }
    rows
}
