//! The `rb2` commands' HTTP client for the lab's own node (`rb2 submit`, `rb2 publish`,
//! `rb2 export` while the node runs), on ureq: no hand-written HTTP framing or chunked
//! decoding here.

use std::time::Duration;

use anyhow::{Context, bail};
use rb2_store::lab::Config;

/// Longest answer accepted from the node (an export of a large federation).
const MAX_ANSWER: u64 = 4 << 30;

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(120)))
        .build()
        .into()
}

/// The base URL of the lab's node, when its config names an HTTP address that answers.
pub fn node_url(cfg: &Config) -> Option<String> {
    let addr = cfg.http.listen.as_deref()?;
    std::net::TcpStream::connect(addr).ok()?;
    Some(format!("http://{addr}"))
}

/// POSTs `body` to the lab's running node. `None` when the node is not running (no HTTP
/// address configured, or nothing listening there); an error when it answered with one.
pub fn post_to_node(
    cfg: &Config,
    path: &str,
    body: &[u8],
) -> anyhow::Result<Option<serde_json::Value>> {
    let Some(base) = node_url(cfg) else {
        return Ok(None);
    };
    let answer =
        post(&base, path, body).with_context(|| format!("the node at {base} refused it"))?;
    Ok(Some(
        serde_json::from_slice(&answer).context("the node's answer is not JSON")?,
    ))
}

/// `POST base+path` with a JSON body; the answer's body when the status is 200.
pub fn post(base: &str, path: &str, body: &[u8]) -> anyhow::Result<Vec<u8>> {
    let resp = agent()
        .post(format!("{base}{path}"))
        .header("Content-Type", "application/json")
        .send(body)
        .with_context(|| format!("POST {base}{path}"))?;
    read(resp)
}

/// `GET base+path`; the answer's body when the status is 200.
pub fn get(base: &str, path: &str) -> anyhow::Result<Vec<u8>> {
    let resp = agent()
        .get(format!("{base}{path}"))
        .call()
        .with_context(|| format!("GET {base}{path}"))?;
    read(resp)
}

fn read(mut resp: ureq::http::Response<ureq::Body>) -> anyhow::Result<Vec<u8>> {
    let status = resp.status();
    let body = resp
        .body_mut()
        .with_config()
        .limit(MAX_ANSWER)
        .read_to_vec()
        .context("reading the node's answer")?;
    if status != ureq::http::StatusCode::OK {
        bail!(
            "the node answered {}: {}",
            status.as_u16(),
            String::from_utf8_lossy(&body).trim()
        );
    }
    Ok(body)
}
