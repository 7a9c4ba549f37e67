//! The node's public HTTP surface, read-only: the leaderboard page and board JSON (`web`),
//! `GET /api/heads` and `GET /api/export`. Nothing here can make the node sign or ingest:
//! that is the admin surface (`admin`), on a loopback listener of its own behind a token.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::future::Future;
use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::get;
use tokio::net::TcpListener;
use tokio::sync::watch;

use crate::daemon::Shared;

/// The daemon's latest derived board, for the web router.
struct NodeBoards(Arc<Shared>);

impl crate::web::BoardSource for NodeBoards {
    fn board(&self) -> Arc<rb2_ranker::board::Board> {
        // `NodeHandle::start` refuses to start without a derived board, and later
        // derivations only replace it, so a board is always there.
        let derived = self.0.board.read().map(|b| b.clone());
        match derived.ok().and_then(|d| d.board.clone()) {
            Some(b) => b,
            None => self.0.first_board.clone(),
        }
    }
}

pub async fn serve(shared: Arc<Shared>, listener: TcpListener, mut stop: watch::Receiver<bool>) {
    let source: Arc<dyn crate::web::BoardSource> = Arc::new(NodeBoards(shared.clone()));
    let api = axum::Router::new()
        .route("/api/heads", get(heads))
        .route("/api/export", get(export))
        .with_state(shared);
    let app = crate::web::router(source).merge(api);
    let served = serve_limited(listener, app, async move {
        let _ = stop.changed().await;
    });
    if let Err(e) = served.await {
        tracing::error!(error = %e, "HTTP server stopped");
    }
}

/// Serves `app` on `listener` until `shutdown` completes.
pub(crate) async fn serve_limited(
    listener: TcpListener,
    app: axum::Router,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    axum::serve(listener, app)
        .with_graceful_shutdown(shutdown)
        .await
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
async fn export(State(shared): State<Arc<Shared>>) -> Result<Vec<u8>, (StatusCode, String)> {
    export_bytes(&shared).await
}

pub(crate) async fn export_bytes(shared: &Arc<Shared>) -> Result<Vec<u8>, (StatusCode, String)> {
    crate::daemon::with_state(shared, |st, store| {
        Ok(rb2_store::export::snapshot(store, &st.ledger)?.to_bytes())
    })
    .await
    .map_err(|e| (StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")))
}
