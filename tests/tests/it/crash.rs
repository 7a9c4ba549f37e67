//! `kill -9` of the daemon during ingest loses no acknowledged record: a child process is
//! killed at seeded random moments while results are being submitted, and after each kill
//! the store holds every record whose submission was acknowledged, and checks clean.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rb2_protocol::ids::RecordId;
use rb2_protocol::task::Task;
use rb2_store::db::{Store, check_and_repair};
use rb2_store::ledger::Ledger;
use rb2_tests::{federation, results};

fn spawn_node(dir: &std::path::Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_rb2-under-test"))
        .args(["node", "--dir", dir.to_str().unwrap()])
        .env("RB2_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn node")
}

fn wait_http(addr: &str) -> bool {
    let end = Instant::now() + Duration::from_secs(30);
    while Instant::now() < end {
        if std::net::TcpStream::connect(addr).is_ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

#[test]
fn kill_nine_during_ingest_loses_no_acknowledged_record() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 1, 1000);
    let lab = &labs[0];
    let addr = lab.load_config().unwrap().http.listen.unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(20211);
    let mut acked: Vec<RecordId> = Vec::new();
    let mut round = 0u64;
    for _kill in 0..4 {
        let mut child = spawn_node(&lab.0);
        assert!(wait_http(&addr), "node did not start");
        let deadline = Instant::now() + Duration::from_millis(rng.gen_range(300..1500));
        // Submit concurrently from a thread while the main thread picks the kill moment.
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let admin = rb2_store::admin::AdminFile::read(lab).unwrap().unwrap();
        let (api, s2) = (rb2::client::NodeApi::new(&admin), stop.clone());
        let submitter = std::thread::spawn(move || {
            let mut ok = Vec::new();
            while !s2.load(std::sync::atomic::Ordering::Relaxed) {
                round += 1;
                let r = results(
                    Task::Scooping,
                    &format!("m{}", round % 3),
                    0.6,
                    round,
                    "crash",
                );
                let body = serde_json::to_vec(&r).unwrap();
                match api
                    .post("/api/submit", &body, "application/json")
                    .and_then(|b| Ok(serde_json::from_slice::<serde_json::Value>(&b)?))
                {
                    Ok(v) => ok.extend(
                        v["records"]
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|r| r["id"].as_str().unwrap().parse::<RecordId>().unwrap()),
                    ),
                    Err(_) => break, // the node died mid-request: not acknowledged
                }
            }
            (ok, round)
        });
        std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let (ok, r) = submitter.join().unwrap();
        round = r;
        acked.extend(ok);

        let store = Store::open(&lab.store()).unwrap();
        let stored = store.id_index().unwrap();
        for id in &acked {
            assert!(stored.contains_key(id), "acknowledged record {id:?} lost");
        }
        let report = check_and_repair(&store).unwrap();
        assert!(report.invalid.is_empty(), "{:?}", report.invalid);
        let genesis = store.genesis().unwrap().unwrap();
        Ledger::load(&store, &genesis).expect("store reloads after kill -9");
    }
    assert!(
        acked.len() > 10,
        "too few acknowledged submissions to mean anything: {}",
        acked.len()
    );
}
