//! Disk faults (issue #15 item 3): a lab's node on a small tmpfs that fills up, and a store
//! file damaged while the node was down.
//!
//! A full disk makes redb's commit fail, and redb then refuses every later operation on that
//! open file. The node must not acknowledge what it cannot keep: it answers the submission
//! that hit the full disk with 507, stops with a message that says what to do, and exits
//! non-zero (systemd's `Restart=on-failure` starts it again). With space freed it starts, and
//! every record it acknowledged is there.
//!
//! A damaged store file is refused at start by name; `rb2 store check --salvage` keeps what
//! still verifies, and the node pulls the rest back from its peer: nothing acknowledged is
//! lost, and the lab signs nothing until its own feed is back, so it never forks it.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rb2::client::NodeApi;
use rb2_protocol::ids::RecordId;
use rb2_protocol::task::Task;
use rb2_store::db::{Store, StoreError, check_and_repair};
use rb2_store::lab::LabDir;
use rb2_tests::{federation, results};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

fn spawn_node(dir: &Path) -> Child {
    let _ = std::fs::remove_file(dir.join("node.admin"));
    Command::new(BIN)
        .args(["node", "--dir", dir.to_str().unwrap()])
        .env("RB2_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn node")
}

fn api(lab: &LabDir, child: &mut Child) -> Option<NodeApi> {
    let end = Instant::now() + Duration::from_secs(60);
    while Instant::now() < end {
        if let Ok(Some(api)) = NodeApi::find(lab) {
            return Some(api);
        }
        if child.try_wait().unwrap().is_some() {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the node did not open its admin surface");
}

/// Submits results file `n`: the acknowledged record ids, or the refusal's text.
fn submit(api: &NodeApi, n: u64) -> Result<Vec<RecordId>, String> {
    let r = results(Task::Pouring, &format!("m{}", n % 4), 0.5, n, "disk");
    let body = serde_json::to_vec(&r).unwrap();
    let reply = api
        .post("/api/submit", &body, "application/json")
        .map_err(|e| format!("{e:#}"))?;
    let v: serde_json::Value = serde_json::from_slice(&reply).map_err(|e| e.to_string())?;
    Ok(v["records"]
        .as_array()
        .ok_or_else(|| v.to_string())?
        .iter()
        .map(|r| r["id"].as_str().unwrap().parse().unwrap())
        .collect())
}

fn wait_exit(child: &mut Child, within: Duration) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + within;
    while Instant::now() < end {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    None
}

fn stderr_of(child: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

/// A tmpfs of `mib` MiB mounted at `at`, unmounted when dropped (also on a panic).
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(at: &Path, mib: u32) -> Tmpfs {
        std::fs::create_dir_all(at).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={mib}m"), "tmpfs"])
            .arg(at)
            .status()
            .unwrap()
            .success();
        assert!(ok, "mount a tmpfs at {}", at.display());
        Tmpfs(at.to_path_buf())
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// Fills the filesystem holding `dir` to within `leave` bytes of full.
fn fill(dir: &Path, leave: u64) -> PathBuf {
    let out = Command::new("df")
        .args(["--output=avail", "-B1"])
        .arg(dir)
        .output()
        .unwrap();
    let avail: u64 = String::from_utf8_lossy(&out.stdout)
        .lines()
        .nth(1)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let filler = dir.join("filler");
    let f = std::fs::File::create(&filler).unwrap();
    use std::io::Write;
    let mut w = std::io::BufWriter::new(f);
    let block = vec![0xabu8; 64 << 10];
    let mut left = avail.saturating_sub(leave);
    while left > 0 {
        let n = left.min(block.len() as u64) as usize;
        if w.write_all(&block[..n]).is_err() {
            break;
        }
        left -= n as u64;
    }
    let _ = w.flush();
    filler
}

#[test]
#[cfg_attr(
    rb2_no_mount,
    ignore = "needs root and mount(8) to put a store on a small tmpfs (tests/build.rs)"
)]
fn a_full_disk_stops_the_node_and_loses_nothing_it_acknowledged() {
    let tmp = tempfile::tempdir().unwrap();
    let made = federation(&tmp.path().join("made"), 1, 250);
    let disk = Tmpfs::mount(&tmp.path().join("disk"), 24);
    let lab = LabDir(disk.0.join("lab"));
    copy_dir(&made[0].0, &lab.0);

    let mut child = spawn_node(&lab.0);
    let node = api(&lab, &mut child).expect("the node starts");
    let mut acked: Vec<RecordId> = Vec::new();
    for n in 0..5 {
        acked.extend(submit(&node, n).expect("a submission on a disk with room"));
    }
    let filler = fill(&disk.0, 96 << 10);
    let mut refusal = None;
    for n in 5..2_000 {
        match submit(&node, n) {
            Ok(ids) => acked.extend(ids),
            Err(e) => {
                refusal = Some(e);
                break;
            }
        }
    }
    let refusal = refusal.expect("the disk filled up");
    let status = wait_exit(&mut child, Duration::from_secs(30)).expect("the node stops");
    let log = stderr_of(&mut child);
    assert!(
        !status.success(),
        "a node that stopped on a full disk exits non-zero"
    );
    assert!(
        log.contains("the store failed to write") && log.contains("free space"),
        "the node says why it stopped and what to do: {log}"
    );
    assert!(!log.contains("panicked"), "{log}");
    assert!(
        refusal.contains("507") || refusal.contains("POST"),
        "the submission that hit the full disk was refused: {refusal}"
    );

    // Still full: a restart refuses or stops by name, and never panics.
    let mut again = spawn_node(&lab.0);
    if let Some(node) = api(&lab, &mut again) {
        let _ = submit(&node, 9_999);
    }
    let _ = wait_exit(&mut again, Duration::from_secs(30));
    if again.try_wait().unwrap().is_none() {
        again.kill().unwrap();
        again.wait().unwrap();
    }
    let log = stderr_of(&mut again);
    assert!(!log.contains("panicked"), "{log}");

    // Space freed: the node starts, holds everything it acknowledged, and takes work again.
    std::fs::remove_file(&filler).unwrap();
    let mut child = spawn_node(&lab.0);
    let node = api(&lab, &mut child).expect("the node starts once the disk has room");
    acked.extend(submit(&node, 10_000).expect("a submission once the disk has room"));
    child.kill().unwrap();
    child.wait().unwrap();
    let store = Store::open(&lab.store()).unwrap();
    let held = store.id_index().unwrap();
    for id in &acked {
        assert!(held.contains_key(id), "acknowledged record {id:?} lost");
    }
    assert!(check_and_repair(&store).unwrap().invalid.is_empty());
    assert!(acked.len() > 5);
}

/// Flips bytes of the store file at seeded places until the integrity check refuses it.
fn damage(path: &Path) {
    use rand::{Rng, SeedableRng};
    let clean = std::fs::read(path).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(15_031);
    for _ in 0..200 {
        let mut bytes = clean.clone();
        let at = rng.gen_range(0..bytes.len());
        for b in bytes.iter_mut().skip(at).take(64) {
            *b ^= 0x5a;
        }
        std::fs::write(path, &bytes).unwrap();
        if matches!(Store::open(path), Err(StoreError::Damaged { .. })) {
            return;
        }
    }
    panic!("no seeded damage was caught by the integrity check");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_damaged_store_is_salvaged_and_the_lab_signs_only_once_its_feed_is_back() {
    use rb2_tests::{digest, eventually, start, submission};
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 200);
    let (a, b) = (start(&labs[0]).await, start(&labs[1]).await);
    let mut acked = Vec::new();
    for n in 0..4 {
        let bodies = submission(&a, &results(Task::Zipping, &format!("m{n}"), 0.5, n, "dmg"));
        acked.extend(a.author(bodies).await.unwrap().iter().map(|r| r.id()));
    }
    let held_by = |n: &rb2_node::daemon::NodeHandle, ids: &[RecordId]| {
        let index = n.shared.store.id_index().unwrap();
        ids.iter().all(|id| index.contains_key(id))
    };
    assert!(eventually(Duration::from_secs(30), || held_by(&b, &acked)).await);
    a.shutdown().await;
    b.shutdown().await;
    damage(&labs[0].store());

    // The node refuses the damaged file by name, and says what to do.
    let cfg = labs[0].load_config().unwrap();
    let refused = rb2_node::daemon::NodeHandle::start(&labs[0], &cfg).await;
    let why = refused
        .err()
        .expect("a damaged store is refused")
        .to_string();
    assert!(
        why.contains("damaged") && why.contains("--salvage"),
        "{why}"
    );

    let dir = labs[0].0.to_str().unwrap();
    let (ok, out, err) = rb2_tests::cli(BIN, &["store", "check", "--dir", dir, "--salvage"]).await;
    assert!(ok, "{out}{err}");
    assert!(
        out.contains("kept") && out.contains("moved the damaged store"),
        "{out}"
    );
    let aside = std::fs::read_dir(&labs[0].0)
        .unwrap()
        .filter_map(Result::ok)
        .any(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("store.redb.damaged-")
        });
    assert!(aside, "the damaged file is kept beside the new store");

    // Alone, the salvaged lab cannot know whether its peers hold more of its feed: it signs
    // nothing (a record at a seq its peer holds would fork its feed and freeze the lab).
    let a = start(&labs[0]).await;
    let lost = acked.iter().filter(|id| !held_by(&a, &[**id])).count();
    let bodies = submission(&a, &results(Task::Zipping, "m9", 0.5, 9, "dmg"));
    let Err(refusal) = a.author(bodies.clone()).await else {
        panic!("the salvaged lab signed before its own feed was confirmed");
    };
    assert!(
        matches!(
            refusal,
            rb2_node::error::NodeError::Lab(rb2_store::LabError::OwnFeedUnconfirmed)
        ),
        "{refusal}"
    );

    // Its peer back: the node pulls its own feed back, then signs after it, never over it.
    let b = start(&labs[1]).await;
    assert!(
        eventually(Duration::from_secs(30), || held_by(&a, &acked)).await,
        "the records lost with the damaged file ({lost} of {}) came back from the peer",
        acked.len()
    );
    assert!(
        eventually(Duration::from_secs(30), || !a
            .shared
            .store
            .own_feed_unconfirmed()
            .unwrap())
        .await,
        "a pull round confirmed the lab's own feed"
    );
    let new = a.author(bodies).await.expect("the lab signs again");
    assert!(held_by(&a, &acked));
    assert!(
        eventually(Duration::from_secs(30), || held_by(&b, &[new[0].id()])).await,
        "the new record reaches the peer"
    );
    assert!(
        a.shared.store.proofs().unwrap().is_empty(),
        "the lab's feed did not fork"
    );
    assert!(
        b.shared.store.proofs().unwrap().is_empty(),
        "the lab's feed did not fork"
    );
    assert!(eventually(Duration::from_secs(30), || digest(&a) == digest(&b)).await);
    a.shutdown().await;
    b.shutdown().await;
}
