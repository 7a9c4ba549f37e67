//! The lab's signing surface: `POST /api/submit` (a results file, signed into the lab's feed),
//! `POST /api/records` (signed records handed over, `rb2 publish`) and `POST /api/campaigns`
//! (a campaign for the node to run and sign as it finishes), plus `GET /api/export` and
//! `GET /api/campaigns` for the lab's own tools, on a listener of their own.
//!
//! Why apart from the public web (`http`): anything that can make the node sign is the lab's
//! key. The listener is loopback only (the node refuses any other address) and every request
//! must carry the token of `LABDIR/node.admin` (`rb2_store::admin`), name this listener as
//! its `Host` (a DNS-rebinding page names its own), come from no web page (no `Origin` or
//! `Sec-Fetch-Site`, which browsers add) and declare the content type its route takes (a
//! form or `text/plain` POST, the kind a page may send without asking, is refused).

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, header};
use axum::routing::{get, post};
use rb2_store::admin::AdminFile;
use tokio::net::TcpListener;
use tokio::sync::watch;

use crate::daemon::Shared;

/// What the admin routes share: the node and the admin file that opens them.
pub struct Admin {
    pub shared: Arc<Shared>,
    pub file: AdminFile,
}

type Refusal = (StatusCode, String);
type ApiResult = Result<Json<serde_json::Value>, Refusal>;

pub async fn serve(
    admin: Arc<Admin>,
    listener: TcpListener,
    mut stop: watch::Receiver<bool>,
    limits: crate::http::Limits,
) {
    let app = axum::Router::new()
        .route("/api/submit", post(submit))
        .route("/api/records", post(records))
        .route("/api/export", get(export))
        .route("/api/campaigns", get(campaigns).post(start_campaign))
        .route("/api/keys", get(keys))
        .route("/api/status", get(status))
        .with_state(admin);
    let served = crate::http::serve_limited(
        listener,
        app,
        async move {
            let _ = stop.changed().await;
        },
        limits,
    );
    if let Err(e) = served.await {
        tracing::error!(error = %e, "admin HTTP server stopped");
    }
}

fn header_str<'a>(headers: &'a HeaderMap, name: &header::HeaderName) -> Option<&'a str> {
    headers.get(name).and_then(|v| v.to_str().ok())
}

/// The checks every admin request passes; `content_type` is what a POST route takes.
pub fn guard(
    file: &AdminFile,
    headers: &HeaderMap,
    content_type: Option<&str>,
) -> Result<(), Refusal> {
    let forbidden = |why: String| Err((StatusCode::FORBIDDEN, why));
    let port = file.addr.port();
    let host = header_str(headers, &header::HOST).unwrap_or("");
    let ours = [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("[::1]:{port}"),
    ];
    if !ours.iter().any(|h| h == host) {
        return forbidden(format!(
            "Host {host:?} is not this node's admin address (127.0.0.1:{port})"
        ));
    }
    if let Some(origin) = header_str(headers, &header::ORIGIN) {
        return forbidden(format!(
            "a request from a web page (Origin {origin:?}) is refused"
        ));
    }
    if headers.contains_key("sec-fetch-site") {
        return forbidden("a request from a browser (Sec-Fetch-Site) is refused".into());
    }
    let presented = header_str(headers, &header::AUTHORIZATION)
        .and_then(|v| v.strip_prefix("Bearer "))
        .unwrap_or("");
    if !file.accepts(presented) {
        return Err((
            StatusCode::UNAUTHORIZED,
            "missing or wrong admin token (the node writes it to LABDIR/node.admin)".into(),
        ));
    }
    if let Some(wanted) = content_type {
        let got = header_str(headers, &header::CONTENT_TYPE).unwrap_or("");
        let media = got.split(';').next().unwrap_or("").trim();
        if !media.eq_ignore_ascii_case(wanted) {
            return Err((
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                format!("this route takes {wanted}, not {got:?}"),
            ));
        }
    }
    Ok(())
}

fn internal(e: impl std::fmt::Display) -> Refusal {
    (StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}"))
}

/// Why signing failed, as the status a client can act on: 503 while the lab's own feed is
/// unconfirmed (try again later), 507 when the disk is full (the node stops: see
/// `daemon::fatal`), 500 otherwise.
fn signing_refusal(e: crate::error::NodeError) -> Refusal {
    use rb2_store::LabError;
    match &e {
        crate::error::NodeError::Lab(LabError::OwnFeedUnconfirmed) => {
            (StatusCode::SERVICE_UNAVAILABLE, e.to_string())
        }
        _ if e.disk_failed() => (StatusCode::INSUFFICIENT_STORAGE, e.to_string()),
        _ => internal(e),
    }
}

async fn submit(
    State(admin): State<Arc<Admin>>,
    headers: HeaderMap,
    body: axum::body::Bytes,
) -> ApiResult {
    guard(&admin.file, &headers, Some("application/json"))?;
    let shared = &admin.shared;
    let results =
        rb2_store::submit::parse(&body).map_err(|e| (StatusCode::BAD_REQUEST, format!("{e:#}")))?;
    let bodies = {
        let st = shared
            .state
            .lock()
            .map_err(|_| internal("state poisoned"))?;
        // A file that is not the method it names is the submitter's mistake: 422, named.
        rb2_store::submit::bodies_for(&results, &st.ledger)
            .map_err(|e| (StatusCode::UNPROCESSABLE_ENTITY, e.to_string()))?
    };
    let recs = crate::daemon::author_and_publish(shared, bodies)
        .await
        .map_err(signing_refusal)?;
    Ok(Json(serde_json::json!({
        "records": recs.iter().map(|r| serde_json::json!({"id": r.id(), "seq": r.header().seq, "kind": r.kind()})).collect::<Vec<_>>(),
    })))
}

/// One signed record (its canonical bytes) for the ingest pipeline, then the live push.
async fn records(
    State(admin): State<Arc<Admin>>,
    headers: HeaderMap,
    body: axum::body::Bytes,
) -> ApiResult {
    guard(&admin.file, &headers, Some("application/octet-stream"))?;
    let report = crate::daemon::ingest_and_publish(&admin.shared, vec![body.to_vec()])
        .await
        .map_err(internal)?;
    Ok(Json(report.to_json()))
}

async fn export(State(admin): State<Arc<Admin>>, headers: HeaderMap) -> Result<Vec<u8>, Refusal> {
    guard(&admin.file, &headers, None)?;
    crate::http::export_bytes(&admin.shared).await
}

/// `GET /api/keys`: `{lab id: key in force}` for every feed this node holds: what
/// `rb2 leaderboard` checks each peer's signed board reply against.
async fn keys(State(admin): State<Arc<Admin>>, headers: HeaderMap) -> ApiResult {
    guard(&admin.file, &headers, None)?;
    let st = admin.shared.state.lock().map_err(|_| {
        (
            StatusCode::INTERNAL_SERVER_ERROR,
            "state poisoned".to_string(),
        )
    })?;
    let keys: serde_json::Map<String, serde_json::Value> = crate::query::lab_keys(&st.ledger)
        .into_iter()
        .map(|(lab, key)| (lab.to_hex(), hex::encode(key.as_bytes()).into()))
        .collect();
    Ok(Json(serde_json::Value::Object(keys)))
}

/// `GET /api/status`: peers, feeds with their lag, the board and the last rejections
/// (`ops::Status`), what `rb2 status` prints.
async fn status(State(admin): State<Arc<Admin>>, headers: HeaderMap) -> ApiResult {
    guard(&admin.file, &headers, None)?;
    let s = crate::ops::status(&admin.shared)
        .await
        .map_err(|e| (StatusCode::SERVICE_UNAVAILABLE, e.to_string()))?;
    Ok(Json(serde_json::to_value(s).map_err(internal)?))
}

/// `GET /api/campaigns`: the progress of every campaign handed to this node.
async fn campaigns(State(admin): State<Arc<Admin>>, headers: HeaderMap) -> ApiResult {
    guard(&admin.file, &headers, None)?;
    Ok(Json(serde_json::json!({
        "campaigns": admin.shared.campaigns.list(),
    })))
}

/// `POST /api/campaigns` with `{"file": PATH}`: the node runs the campaign file (absolute,
/// or relative to the node's working directory) and signs each method's EvalRun as it
/// finishes. 501 when this node has no campaign runner; 422 for a file that is not a
/// campaign or one already running.
async fn start_campaign(
    State(admin): State<Arc<Admin>>,
    headers: HeaderMap,
    body: axum::body::Bytes,
) -> ApiResult {
    guard(&admin.file, &headers, Some("application/json"))?;
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Start {
        file: std::path::PathBuf,
    }
    let start: Start = serde_json::from_slice(&body).map_err(|e| {
        (
            StatusCode::BAD_REQUEST,
            format!("expected {{\"file\": PATH}}: {e}"),
        )
    })?;
    let shared = admin.shared.clone();
    let file = start.file.clone();
    let started =
        tokio::task::spawn_blocking(move || crate::campaigns::Campaigns::start(&shared, file))
            .await
            .map_err(internal)?;
    match started {
        Ok(()) => Ok(Json(serde_json::json!({"started": start.file}))),
        Err(why) if why.contains("without the simulator") => {
            Err((StatusCode::NOT_IMPLEMENTED, why))
        }
        Err(why) => Err((StatusCode::UNPROCESSABLE_ENTITY, why)),
    }
}
