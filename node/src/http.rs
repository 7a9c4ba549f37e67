//! The node's public HTTP surface, read-only: the leaderboard page and board JSON (`web`),
//! `GET /api/heads` and `GET /api/export`. Nothing here can make the node sign or ingest:
//! that is the admin surface (`admin`), on a loopback listener of its own behind a token.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::routing::get;
use tokio::net::TcpListener;
use tokio::sync::{Semaphore, watch};

use crate::daemon::Shared;

/// The daemon's latest derived board, for the web router.
struct NodeBoards(Arc<Shared>);

impl crate::web::BoardSource for NodeBoards {
    fn board(&self) -> Option<Arc<rb2_ranker::board::Board>> {
        // None until the first derivation ends; later ones only replace the board.
        let derived = self.0.board.read().map(|b| b.clone());
        derived.ok().and_then(|d| d.board.clone())
    }

    fn derived(
        &self,
    ) -> Option<(
        Arc<rb2_ranker::board::Board>,
        Option<Arc<rb2_ranker::board::Samples>>,
    )> {
        // One read: the board and its trials are from the same derivation.
        let derived = self.0.board.read().map(|b| b.clone()).ok()?;
        Some((derived.board.clone()?, derived.samples.clone()))
    }

    fn campaigns(&self) -> Vec<crate::campaigns::CampaignProgress> {
        self.0.campaigns.list()
    }

    fn influence(&self) -> crate::influence::InfluenceState {
        self.0
            .influence
            .read()
            .map(|s| s.clone())
            .unwrap_or_default()
    }
}

pub async fn serve(
    shared: Arc<Shared>,
    listener: TcpListener,
    mut stop: watch::Receiver<bool>,
    limits: Limits,
) {
    let source: Arc<dyn crate::web::BoardSource> = Arc::new(NodeBoards(shared.clone()));
    let api = axum::Router::new()
        .route("/api/heads", get(heads))
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/api/export", get(export))
        .with_state(shared);
    let app = crate::web::router(source).merge(api);
    let served = serve_limited(
        listener,
        app,
        async move {
            let _ = stop.changed().await;
        },
        limits,
    );
    if let Err(e) = served.await {
        tracing::error!(error = %e, "HTTP server stopped");
    }
}

/// What one HTTP listener allows a client (`[http]` in `rb2.toml`).
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Until a request's headers are in; an idle keep-alive connection waits this long for
    /// the next request's, so idle and slowly trickling connections are closed.
    pub header_timeout: Duration,
    /// For reading a request's body and answering it (408 past it).
    pub request_timeout: Duration,
    /// Open connections; one more is closed as soon as it is accepted.
    pub max_connections: usize,
}

/// Longest a connection stays open whatever it does (a client that never reads its answer).
const CONNECTION_LIFETIME: Duration = Duration::from_secs(600);

impl Limits {
    /// The configured limits, with the connection cap at most a quarter of the process's
    /// file-descriptor limit (raised to its hard limit first, where the system allows): the
    /// two listeners together take at most half, the rest is Zenoh's and the store's.
    pub fn from_config(http: &rb2_store::lab::HttpSection) -> Limits {
        let fds = rlimit::increase_nofile_limit(u64::MAX)
            .ok()
            .or_else(|| {
                rlimit::getrlimit(rlimit::Resource::NOFILE)
                    .ok()
                    .map(|l| l.0)
            })
            .unwrap_or(1024);
        let cap = usize::try_from(fds / 4).unwrap_or(usize::MAX).max(16);
        if http.max_connections > cap {
            tracing::warn!(
                configured = http.max_connections,
                cap,
                fds,
                "HTTP connection cap lowered below the file-descriptor limit"
            );
        }
        Limits {
            header_timeout: Duration::from_millis(http.header_timeout_ms.max(1)),
            request_timeout: Duration::from_millis(http.request_timeout_ms.max(1)),
            max_connections: http.max_connections.clamp(1, cap),
        }
    }
}

/// Serves `app` on `listener` until `shutdown` completes, within `limits`: every connection
/// holds a slot of the cap while open, its request heads are read under a timeout (which
/// also closes it once idle), each request has a deadline, and no connection outlives
/// `CONNECTION_LIFETIME`. axum::serve has none of these: idle connections stayed forever.
pub(crate) async fn serve_limited(
    listener: TcpListener,
    app: axum::Router,
    shutdown: impl Future<Output = ()> + Send + 'static,
    limits: Limits,
) -> std::io::Result<()> {
    let app = app.layer(axum::middleware::from_fn_with_state(
        limits.request_timeout,
        deadline,
    ));
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let (closing, closed) = watch::channel(false);
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let stream = tokio::select! {
            r = listener.accept() => match r {
                Ok((stream, _)) => stream,
                Err(e) => {
                    // Out of descriptors, most likely: let connections close, then go on.
                    tracing::warn!(error = %e, "HTTP accept failed");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let Ok(slot) = slots.clone().try_acquire_owned() else {
            tracing::debug!(
                cap = limits.max_connections,
                "HTTP connection refused: at the cap"
            );
            drop(stream);
            continue;
        };
        let service = hyper_util::service::TowerToHyperService::new(app.clone());
        let mut closed = closed.clone();
        tokio::spawn(async move {
            let _slot = slot;
            let mut builder = hyper::server::conn::http1::Builder::new();
            builder
                .timer(hyper_util::rt::TokioTimer::new())
                .header_read_timeout(limits.header_timeout);
            let conn = builder.serve_connection(hyper_util::rt::TokioIo::new(stream), service);
            let mut conn = std::pin::pin!(conn);
            tokio::select! {
                _ = conn.as_mut() => {}
                _ = closed.changed() => {
                    conn.as_mut().graceful_shutdown();
                    let _ = tokio::time::timeout(Duration::from_secs(5), conn).await;
                }
                () = tokio::time::sleep(CONNECTION_LIFETIME) => {}
            }
        });
    }
    let _ = closing.send(true);
    Ok(())
}

/// Answers 408 to a request (its body included) that takes longer than `limit`.
async fn deadline(
    State(limit): State<Duration>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    match tokio::time::timeout(limit, next.run(req)).await {
        Ok(resp) => resp,
        Err(_) => (
            StatusCode::REQUEST_TIMEOUT,
            format!("the request took longer than {} ms", limit.as_millis()),
        )
            .into_response(),
    }
}

type ApiResult = Result<Json<serde_json::Value>, (StatusCode, String)>;

async fn heads(State(shared): State<Arc<Shared>>) -> ApiResult {
    let heads = shared
        .state
        .lock()
        .map_err(|_| {
            (
                StatusCode::INTERNAL_SERVER_ERROR,
                "state poisoned".to_string(),
            )
        })?
        .ledger
        .heads();
    Ok(Json(serde_json::to_value(heads).unwrap_or_default()))
}

/// The node's whole log as an export file (what `rb2 export` writes).
/// `GET /healthz`: 200 `{"status":"ok","board":"ready"|"deriving","records":N}` while the
/// store and the state can be read; 503 with the reason otherwise.
async fn healthz(State(shared): State<Arc<Shared>>) -> axum::response::Response {
    match crate::ops::health(&shared) {
        Ok(h) => Json(serde_json::json!({
            "status": "ok",
            "board": if h.board_ready { "ready" } else { "deriving" },
            "records": h.records,
        }))
        .into_response(),
        Err(e) => (
            StatusCode::SERVICE_UNAVAILABLE,
            Json(serde_json::json!({"status": "unhealthy", "why": e.to_string()})),
        )
            .into_response(),
    }
}

/// `GET /metrics`: the node's figures for Prometheus (`ops::prometheus`).
async fn metrics(State(shared): State<Arc<Shared>>) -> axum::response::Response {
    match crate::ops::status(&shared).await {
        Ok(s) => (
            [(
                axum::http::header::CONTENT_TYPE,
                crate::ops::METRICS_CONTENT_TYPE,
            )],
            crate::ops::prometheus(&s),
        )
            .into_response(),
        Err(e) => (StatusCode::SERVICE_UNAVAILABLE, e.to_string()).into_response(),
    }
}

async fn export(State(shared): State<Arc<Shared>>) -> Result<Vec<u8>, (StatusCode, String)> {
    export_bytes(&shared).await
}

/// The export: a store snapshot and the ledger's view taken under the state lock, the
/// records read and the board derived after it is released (ingest waits on that lock).
pub(crate) async fn export_bytes(shared: &Arc<Shared>) -> Result<Vec<u8>, (StatusCode, String)> {
    let failed = |e: String| (StatusCode::INTERNAL_SERVER_ERROR, e);
    let pending = crate::daemon::with_state(shared, |st, store| {
        Ok(rb2_store::export::begin_snapshot(store, &st.ledger)?)
    })
    .await
    .map_err(|e| failed(format!("{e:#}")))?;
    tokio::task::spawn_blocking(move || pending.finish().map(|e| e.to_bytes()))
        .await
        .map_err(|e| failed(e.to_string()))?
        .map_err(|e| failed(e.to_string()))
}
