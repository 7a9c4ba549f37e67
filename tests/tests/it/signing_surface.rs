//! Hardening #13 item 6: the lab's signing API is not the public web. A web page a lab member
//! opens (a `text/plain` POST with `Origin: http://evil.example`, or the same through DNS
//! rebinding) cannot make the node sign; the public listener is read-only; the admin
//! surface is loopback only and needs the token of `LABDIR/node.admin`; and `rb2 submit`
//! reaches the node through it even when the lab has no `[http]` section.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};

use rb2_node::daemon::NodeHandle;
use rb2_protocol::task::Task;
use rb2_tests::{cli, federation, record_count, results, start};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

/// Sends one raw HTTP/1.1 request; returns the status code.
fn status(addr: SocketAddr, head: &str, body: &[u8]) -> u16 {
    let mut s = TcpStream::connect(addr).unwrap();
    let req = format!(
        "{head}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    s.write_all(req.as_bytes()).unwrap();
    s.write_all(body).unwrap();
    let mut answer = Vec::new();
    let _ = s.read_to_end(&mut answer);
    let text = String::from_utf8_lossy(&answer);
    text.split(' ').nth(1).unwrap_or("0").parse().unwrap()
}

fn own_records(n: &NodeHandle) -> u64 {
    let st = n.shared.state.lock().unwrap();
    st.ledger.feed(&n.shared.me).unwrap().next_seq()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_web_page_cannot_make_the_node_sign() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 1, 500);
    let node = start(&labs[0]).await;
    let public = node.http_addr().unwrap();
    let admin = rb2_store::admin::AdminFile::read(&labs[0])
        .unwrap()
        .unwrap();
    assert_eq!(&admin, node.admin());
    assert!(admin.addr.ip().is_loopback());
    let body = serde_json::to_vec(&results(Task::Pouring, "BC-Open", 0.7, 1, "c")).unwrap();
    let before = own_records(&node);

    // The CSRF-style POST of the issue, to the public listener: nothing is signed there.
    let csrf = format!(
        "POST /api/submit HTTP/1.1\r\nHost: {public}\r\nOrigin: http://evil.example\r\nContent-Type: text/plain"
    );
    let code = status(public, &csrf, &body);
    assert!(code == 404 || code == 405, "public submit answered {code}");
    let code = status(
        public,
        &format!(
            "POST /api/records HTTP/1.1\r\nHost: {public}\r\nContent-Type: application/octet-stream"
        ),
        b"x",
    );
    assert!(code == 404 || code == 405, "public records answered {code}");
    // The public surface still serves what it is for.
    assert_eq!(
        status(
            public,
            &format!("GET /api/board HTTP/1.1\r\nHost: {public}"),
            b""
        ),
        200
    );

    // The admin surface: each check on its own.
    let a = admin.addr;
    let token = format!("Authorization: Bearer {}", admin.token);
    let post = |extra: &str| format!("POST /api/submit HTTP/1.1\r\nHost: {a}\r\n{extra}");
    assert_eq!(
        status(a, &post("Content-Type: application/json"), &body),
        401,
        "no token"
    );
    assert_eq!(
        status(
            a,
            &post(&format!(
                "Authorization: Bearer {}\r\nContent-Type: application/json",
                "0".repeat(64)
            )),
            &body
        ),
        401,
        "wrong token"
    );
    assert_eq!(
        status(
            a,
            &post(&format!(
                "{token}\r\nOrigin: http://evil.example\r\nContent-Type: application/json"
            )),
            &body
        ),
        403,
        "a web page's origin"
    );
    assert_eq!(
        status(
            a,
            &format!(
                "POST /api/submit HTTP/1.1\r\nHost: evil.example:{}\r\n{token}\r\nContent-Type: application/json",
                a.port()
            ),
            &body
        ),
        403,
        "DNS rebinding (another Host)"
    );
    assert_eq!(
        status(
            a,
            &post(&format!("{token}\r\nContent-Type: text/plain")),
            &body
        ),
        415,
        "a simple (no-preflight) content type"
    );
    assert_eq!(own_records(&node), before, "something was signed");
    assert_eq!(
        status(
            a,
            &post(&format!("{token}\r\nContent-Type: application/json")),
            &body
        ),
        200
    );
    assert!(
        own_records(&node) > before,
        "the lab's own tool could not sign"
    );
    node.shutdown().await;
    assert!(
        !labs[0].admin().exists(),
        "the admin file outlived the node"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn rb2_submit_reaches_a_node_without_public_http() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 1, 500);
    let mut cfg = labs[0].load_config().unwrap();
    cfg.http.listen = None;
    labs[0].write_config(&cfg).unwrap();
    let node = start(&labs[0]).await;
    assert!(node.http_addr().is_none());
    let file = tmp.path().join("results.json");
    let r = results(Task::Pouring, "BC-Open", 0.7, 1, "c");
    std::fs::write(&file, serde_json::to_vec(&r).unwrap()).unwrap();
    let before = record_count(&node);
    let dir = labs[0].0.to_str().unwrap();
    let (ok, out, err) = cli(BIN, &["submit", "--dir", dir, file.to_str().unwrap()]).await;
    assert!(ok, "rb2 submit failed: {err}");
    assert!(!out.contains("not running"), "{out}");
    assert!(
        record_count(&node) > before,
        "the node did not sign it: {out}"
    );
    node.shutdown().await;

    // An admin surface anywhere but loopback is refused at start.
    cfg.admin.listen = "0.0.0.0:0".into();
    labs[0].write_config(&cfg).unwrap();
    let err = NodeHandle::start(&labs[0], &cfg).await.err().unwrap();
    assert!(err.to_string().contains("loopback"), "{err}");
}
