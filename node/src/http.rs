//! The node's HTTP server: the leaderboard page and board JSON (`web`), plus the lab's own
//! API (`POST /api/submit`, `POST /api/records`, `GET /api/heads`, `GET /api/export`).

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, post};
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
        .route("/api/submit", post(submit))
        .route("/api/records", post(records))
        .route("/api/heads", get(heads))
        .route("/api/export", get(export))
        .with_state(shared);
    let app = crate::web::router(source).merge(api);
    let served = axum::serve(listener, app).with_graceful_shutdown(async move {
        let _ = stop.changed().await;
    });
    if let Err(e) = served.await {
        tracing::error!(error = %e, "HTTP server stopped");
    }
}

type ApiResult = Result<Json<serde_json::Value>, (StatusCode, String)>;

async fn submit(State(shared): State<Arc<Shared>>, body: axum::body::Bytes) -> ApiResult {
    let results =
        rb2_store::submit::parse(&body).map_err(|e| (StatusCode::BAD_REQUEST, format!("{e:#}")))?;
    let bodies = {
        let st = shared.state.lock().map_err(|_| {
            (
                StatusCode::INTERNAL_SERVER_ERROR,
                "state poisoned".to_string(),
            )
        })?;
        // A file that is not the method it names is the submitter's mistake: 422, named.
        rb2_store::submit::bodies_for(&results, &st.ledger)
            .map_err(|e| (StatusCode::UNPROCESSABLE_ENTITY, e.to_string()))?
    };
    let recs = crate::daemon::author_and_publish(&shared, bodies)
        .await
        .map_err(|e| (StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")))?;
    Ok(Json(serde_json::json!({
        "records": recs.iter().map(|r| serde_json::json!({"id": r.id(), "seq": r.header().seq, "kind": r.kind()})).collect::<Vec<_>>(),
    })))
}

/// One signed record (its canonical bytes) for the ingest pipeline, then the live push.
async fn records(State(shared): State<Arc<Shared>>, body: axum::body::Bytes) -> ApiResult {
    let report = crate::daemon::ingest_and_publish(&shared, vec![body.to_vec()])
        .await
        .map_err(|e| (StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")))?;
    Ok(Json(report.to_json()))
}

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
    crate::daemon::with_state(&shared, |st, store| {
        Ok(rb2_store::export::snapshot(store, &st.ledger)?.to_bytes())
    })
    .await
    .map_err(|e| (StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")))
}
