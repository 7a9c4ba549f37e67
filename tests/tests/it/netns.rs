//! A federation across hosts (issue #14 item 4): every node and the router are `rb2`
//! processes, each in its own Linux network namespace (`rb2_tests::netns::Star`: one veth
//! per lab to the router's namespace, private addresses, nothing reachable outside), every
//! Zenoh link mutual TLS with certificates of the federation's link CA made by
//! `deploy/tls/*.sh` for the node's own address.
//!
//! - `three_labs_behind_a_router_…`: three labs whose `rb2.toml` connects only to the
//!   router's `tls/` endpoint converge on one board digest; one lab's link is cut, both
//!   sides submit, and after the link heals all three converge on one digest holding every
//!   submission; a fourth lab, admitted to the federation but holding a link certificate of
//!   another CA, never receives a record and none of its records reach the others.
//! - `labs_that_know_each_other_…`: labs configured with each other's endpoints as well as
//!   the router's keep syncing, directly, while the router is down.
//!
//! Where namespaces are unavailable (not root, no `ip`, `ip netns add` refused) both are
//! compiled as ignored with the reason (`tests/build.rs`) and reported skipped.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use rb2_protocol::task::Task;
use rb2_store::lab::{LabDir, TlsSection};
use rb2_tests::netns::{Proc, Star};
use rb2_tests::pki::{openssl_available, pki_with_sans};
use rb2_tests::{federation, results};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");
const ZENOH_PORT: u16 = 7447;

fn tls_endpoint(addr: &str) -> String {
    format!("tls/{addr}:{ZENOH_PORT}")
}

/// A lab of the star: its directory and the HTTP port it serves inside its namespace.
struct Lab {
    dir: LabDir,
    port: u16,
}

fn lab(dir: LabDir) -> Lab {
    let listen = dir.load_config().unwrap().http.listen.unwrap();
    let port = listen.rsplit(':').next().unwrap().parse().unwrap();
    Lab { dir, port }
}

/// Checks that the test can run at all; a failure here is a failure, never a pass: where
/// namespaces are missing, `tests/build.rs` has already marked the test ignored.
fn preflight() {
    if let Some(why) = rb2_tests::netns::unavailable() {
        panic!("network namespaces were available at build time but are not now: {why}");
    }
    assert!(openssl_available(), "openssl is needed for deploy/tls/*.sh");
}

fn ip_sans(addrs: &[String]) -> Vec<String> {
    addrs.iter().map(|a| format!("IP:{a}")).collect()
}

/// The federation's link CA and certificates for the router (every address of its
/// namespace) and labs `1..=labs` (their own address), in that order.
fn federation_certs(star: &Star, dir: &Path, labs: usize) -> Vec<TlsSection> {
    let names: Vec<String> = (1..=labs).map(|i| format!("lab{i}")).collect();
    let mut nodes = vec![("router", ip_sans(&star.router_addrs()))];
    for (i, n) in names.iter().enumerate() {
        nodes.push((n.as_str(), ip_sans(&[Star::lab_addr(i + 1)])));
    }
    pki_with_sans(&dir.join("pki"), "fed", &nodes)
}

/// Starts `rb2 router` in the router namespace, listening on each of its own addresses
/// (never on all interfaces; multicast scouting is off in `router_config`).
fn start_router(star: &mut Star, tls: &TlsSection, log: &Path) -> Proc {
    let mut args: Vec<String> = vec!["router".into()];
    for addr in star.router_addrs() {
        args.push("--listen".into());
        args.push(tls_endpoint(&addr));
    }
    for (flag, path) in [
        ("--tls-ca", &tls.ca),
        ("--tls-cert", &tls.certificate),
        ("--tls-key", &tls.key),
    ] {
        args.push(flag.into());
        args.push(path.to_str().unwrap().into());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    star.spawn(None, BIN, &args, log)
}

/// Starts lab `i`'s node (`rb2 node --dir`) in its namespace, once its HTTP port answers.
fn start_node(star: &mut Star, i: usize, lab: &Lab) -> Proc {
    let log = lab.dir.0.join("node.log");
    let p = star.spawn(
        Some(i),
        BIN,
        &["node", "--dir", lab.dir.0.to_str().unwrap()],
        &log,
    );
    assert!(
        star.wait_http(i, lab.port, Duration::from_secs(60)),
        "lab {i}'s node did not start: {}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    p
}

/// Submits a results file on lab `i` with `rb2 submit` run in its namespace (through its
/// running node's signing surface); returns how many records it signed.
fn submit(star: &Star, i: usize, lab: &Lab, method: &str, seed: u64) -> u64 {
    let r = results(Task::Pouring, method, 0.6, seed, &format!("lab{i}-{seed}"));
    let file = lab.dir.0.join(format!("results-{seed}.json"));
    std::fs::write(&file, serde_json::to_vec(&r).unwrap()).unwrap();
    let out = star
        .command(Some(i), BIN)
        .args(["--json", "submit", "--dir"])
        .arg(&lab.dir.0)
        .arg(&file)
        .env("RB2_LOG", "warn")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rb2 submit on lab {i}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.get("offline").is_none(), "lab {i}'s node was not running");
    let n = v["records"].as_array().unwrap().len() as u64;
    assert!(n > 0);
    n
}

/// Lab `i`'s record count and board digest, as its node serves them (`None` when it does
/// not answer).
fn state(star: &Star, i: usize, lab: &Lab) -> Option<(u64, String)> {
    let records = star.http_json(i, lab.port, "/healthz")?["records"].as_u64()?;
    let board = star.http_json(i, lab.port, "/api/board")?;
    Some((records, board["digest"].as_str()?.to_owned()))
}

/// Waits until every lab of `which` holds `records` records and they all serve one board
/// digest; returns it. Panics, with what each lab had, at the deadline.
fn converge(star: &Star, labs: &[Lab], which: &[usize], records: u64, what: &str) -> String {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let states: Vec<_> = which
            .iter()
            .map(|&i| state(star, i, &labs[i - 1]))
            .collect();
        let first = states[0].clone();
        if let Some((n, d)) = &first
            && *n == records
            && !d.is_empty()
            && states.iter().all(|s| s == &first)
        {
            return d.clone();
        }
        assert!(
            Instant::now() < end,
            "{what}: labs {which:?} did not converge on {records} records and one digest: {states:?}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Lab `i`'s record count, waiting for it to answer (as long as `converge` and `start_node`
/// wait: in a full suite on two cores a node can be slow to answer for a while).
fn records(star: &Star, i: usize, lab: &Lab) -> u64 {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some((n, _)) = state(star, i, lab) {
            return n;
        }
        assert!(Instant::now() < end, "lab {i} does not answer");
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[cfg_attr(
    rb2_no_netns,
    ignore = "network namespaces unavailable at build time (needs root, iproute2's ip, and `ip netns add` to succeed)"
)]
#[cfg_attr(
    all(not(rb2_no_netns), rb2_no_openssl),
    ignore = "no openssl found at build time (deploy/tls/*.sh need it)"
)]
#[test]
fn three_labs_behind_a_router_converge_across_a_cut_link_and_a_foreign_ca_is_shut_out() {
    preflight();
    let tmp = tempfile::tempdir().unwrap();
    let mut star = Star::new("cut", 4);
    // Lab 4 is admitted to the federation (its LabCert is valid) but its link certificate
    // comes from another CA.
    let labs: Vec<Lab> = federation(&tmp.path().join("fed"), 4, 300)
        .into_iter()
        .map(lab)
        .collect();
    let certs = federation_certs(&star, tmp.path(), 3);
    let foreign = pki_with_sans(
        &tmp.path().join("pki"),
        "other",
        &[("lab4", ip_sans(&[Star::lab_addr(4)]))],
    );
    for (i, l) in labs.iter().enumerate() {
        let mut cfg = l.dir.load_config().unwrap();
        cfg.zenoh.connect = vec![tls_endpoint(&Star::router_side(i + 1))];
        if i < 3 {
            cfg.zenoh.mode = "client".into();
            cfg.zenoh.listen.clear();
            cfg.zenoh.tls = Some(certs[i + 1].clone());
        } else {
            // In peer mode, so that its node starts without any link and can be asked what
            // it holds: a client-mode node waits for its router before it starts at all
            // (zenoh opens a client session only once a router link is up).
            cfg.zenoh.mode = "peer".into();
            cfg.zenoh.listen = vec![tls_endpoint(&Star::lab_addr(4))];
            cfg.zenoh.tls = Some(foreign[0].clone());
        }
        l.dir.write_config(&cfg).unwrap();
    }
    start_router(&mut star, &certs[0], &tmp.path().join("router.log"));
    for (i, l) in labs.iter().enumerate() {
        start_node(&mut star, i + 1, l);
    }
    // A node's store starts with its own certificate only (it appends it on first start).
    let own = records(&star, 4, &labs[3]);
    assert_eq!(own, 1);
    let intruder = submit(&star, 4, &labs[3], "BC-Open", 40);

    // (a) Through the router only: each lab's certificate and lab 1's results.
    let first = submit(&star, 1, &labs[0], "BC-Open", 1);
    let base = 3 + first;
    let d1 = converge(&star, &labs, &[1, 2, 3], base, "through the router");

    // (b) Lab 3's link is cut; both sides submit.
    star.cut(3);
    let west = submit(&star, 1, &labs[0], "BC-Closed", 2);
    let east = submit(&star, 3, &labs[2], "BC-LSTM", 3);
    converge(
        &star,
        &labs,
        &[1, 2],
        base + west,
        "lab 1 and 2 during the cut",
    );
    // Longer than Zenoh's link lease (10 s), so lab 3's session to the router expires and
    // must be opened again after the heal, and long enough for many sync rounds (300 ms):
    // had the cut let anything through, the sides would have exchanged their submissions.
    std::thread::sleep(Duration::from_secs(12));
    for (i, want) in [(1, base + west), (2, base + west), (3, base + east)] {
        assert_eq!(
            records(&star, i, &labs[i - 1]),
            want,
            "lab {i} received records across the cut link"
        );
    }
    star.heal(3);
    let healed = converge(
        &star,
        &labs,
        &[1, 2, 3],
        base + west + east,
        "after the link healed",
    );
    assert_ne!(
        healed, d1,
        "the board did not change with the new submissions"
    );

    // (c) The foreign-CA lab got nothing, and gave nothing: the three labs' counts above
    // are exact, so none of its records reached them.
    assert_eq!(
        records(&star, 4, &labs[3]),
        own + intruder,
        "a lab with another CA's link certificate received records"
    );
}

#[cfg_attr(
    rb2_no_netns,
    ignore = "network namespaces unavailable at build time (needs root, iproute2's ip, and `ip netns add` to succeed)"
)]
#[cfg_attr(
    all(not(rb2_no_netns), rb2_no_openssl),
    ignore = "no openssl found at build time (deploy/tls/*.sh need it)"
)]
#[test]
fn labs_that_know_each_other_keep_syncing_while_the_router_is_down() {
    preflight();
    let tmp = tempfile::tempdir().unwrap();
    let mut star = Star::new("down", 3);
    let labs: Vec<Lab> = federation(&tmp.path().join("fed"), 3, 300)
        .into_iter()
        .map(lab)
        .collect();
    let certs = federation_certs(&star, tmp.path(), 3);
    for (i, l) in labs.iter().enumerate() {
        let mut cfg = l.dir.load_config().unwrap();
        cfg.zenoh.mode = "peer".into();
        cfg.zenoh.listen = vec![tls_endpoint(&Star::lab_addr(i + 1))];
        cfg.zenoh.connect = std::iter::once(tls_endpoint(&Star::router_side(i + 1)))
            .chain(
                (1..=3)
                    .filter(|&j| j != i + 1)
                    .map(|j| tls_endpoint(&Star::lab_addr(j))),
            )
            .collect();
        cfg.zenoh.tls = Some(certs[i + 1].clone());
        l.dir.write_config(&cfg).unwrap();
    }
    let router = start_router(&mut star, &certs[0], &tmp.path().join("router.log"));
    for (i, l) in labs.iter().enumerate() {
        start_node(&mut star, i + 1, l);
    }
    let first = submit(&star, 1, &labs[0], "BC-Open", 1);
    let base = 3 + first;
    let d1 = converge(&star, &labs, &[1, 2, 3], base, "with the router up");

    star.stop(router);
    assert!(!star.running(router));
    let two = submit(&star, 2, &labs[1], "BC-Closed", 2);
    let three = submit(&star, 3, &labs[2], "BC-LSTM", 3);
    let d2 = converge(
        &star,
        &labs,
        &[1, 2, 3],
        base + two + three,
        "with the router down",
    );
    assert_ne!(d1, d2, "the board did not change with the new submissions");
}
