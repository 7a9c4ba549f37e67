//! `rb2 submit --dir LABDIR RESULTS.json`: sign a results file into the lab's feed.
//!
//! With the lab's node running, the file goes to its HTTP API (the daemon owns the store);
//! otherwise the records are appended to the store directly and reach peers when the node
//! next starts. Either way the file is validated first, and nothing is half-written: both
//! records of a submission commit in one transaction.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use crate::config::LabDir;
use crate::daemon::open_lab;

#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The lab directory.
    #[arg(long)]
    pub dir: PathBuf,
    /// The results file (`rb2 sim eval` writes one).
    pub results: PathBuf,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: SubmitArgs) -> anyhow::Result<()> {
    let bytes = std::fs::read(&args.results)
        .with_context(|| format!("reading {}", args.results.display()))?;
    let results = crate::submit::parse(&bytes)
        .with_context(|| format!("{} is not a valid results file", args.results.display()))?;
    let dir = LabDir(args.dir);
    let cfg = dir.load_config()?;
    let answer = match post_to_node(&cfg, "/api/submit", &bytes)? {
        Some(resp) => resp,
        None => {
            let (store, mut state) = open_lab(&dir)
                .context("the node is not running and its store cannot be opened")?
                .into_state();
            let bodies = crate::submit::bodies_for(&results, &state.ledger);
            let recs = state.author(&store, bodies)?;
            serde_json::json!({
                "records": recs.iter().map(|r| serde_json::json!({"id": r.id(), "seq": r.header().seq, "kind": r.kind()})).collect::<Vec<_>>(),
                "offline": true,
            })
        }
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&answer)?);
    } else {
        for r in answer["records"].as_array().into_iter().flatten() {
            println!(
                "signed {} seq {} id {}",
                r["kind"].as_str().unwrap_or("?"),
                r["seq"],
                r["id"].as_str().unwrap_or("?")
            );
        }
        if answer["offline"] == true {
            println!(
                "(the node is not running: the records are stored and will sync when it starts)"
            );
        }
    }
    Ok(())
}

/// POSTs `body` to the lab's running node. `None` when the node is not running (no HTTP
/// address configured, or nothing listening there); an error when it answered with one.
pub fn post_to_node(
    cfg: &crate::config::Config,
    path: &str,
    body: &[u8],
) -> anyhow::Result<Option<serde_json::Value>> {
    let Some(addr) = cfg.http.listen.as_deref() else {
        return Ok(None);
    };
    if std::net::TcpStream::connect(addr).is_err() {
        return Ok(None);
    }
    post_json(addr, path, body)
        .map(Some)
        .with_context(|| format!("the node at {addr} refused it"))
}

/// A minimal HTTP/1.1 POST to the lab's own node on loopback; returns the JSON answer.
pub fn post_json(addr: &str, path: &str, body: &[u8]) -> anyhow::Result<serde_json::Value> {
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let resp = request(addr, head.as_bytes(), body)?;
    Ok(serde_json::from_slice(&resp)?)
}

/// A minimal HTTP/1.1 GET to the lab's own node on loopback; returns the body.
pub fn http_get(addr: &str, path: &str) -> anyhow::Result<Vec<u8>> {
    let head = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    request(addr, head.as_bytes(), &[])
}

fn request(addr: &str, head: &[u8], body: &[u8]) -> anyhow::Result<Vec<u8>> {
    let mut s = std::net::TcpStream::connect(addr)?;
    s.set_read_timeout(Some(std::time::Duration::from_secs(60)))?;
    s.write_all(head)?;
    s.write_all(body)?;
    let mut resp = Vec::new();
    s.read_to_end(&mut resp)?;
    let split = resp
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .context("malformed HTTP answer")?;
    let head = String::from_utf8_lossy(&resp[..split]).to_string();
    let body = resp[split + 4..].to_vec();
    let status = head.split_whitespace().nth(1).unwrap_or("");
    if status != "200" {
        bail!(
            "node answered {status}: {}",
            String::from_utf8_lossy(&body).trim()
        );
    }
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        return dechunk(&body);
    }
    Ok(body)
}

/// Decodes a chunked HTTP/1.1 body.
fn dechunk(mut b: &[u8]) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    loop {
        let line_end = b
            .windows(2)
            .position(|w| w == b"\r\n")
            .context("malformed chunk")?;
        let size = usize::from_str_radix(String::from_utf8_lossy(&b[..line_end]).trim(), 16)?;
        b = &b[line_end + 2..];
        if size == 0 {
            return Ok(out);
        }
        out.extend_from_slice(b.get(..size).context("truncated chunk")?);
        b = b.get(size + 2..).unwrap_or(&[]);
    }
}
