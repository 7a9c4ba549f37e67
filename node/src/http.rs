//! The node's HTTP server: the leaderboard page and board JSON (`web`), plus the lab's own
//! API (`POST /api/submit`, `GET /api/heads`).

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, post};
use tokio::net::TcpListener;
use tokio::sync::watch;

use crate::daemon::Shared;

pub async fn serve(shared: Arc<Shared>, listener: TcpListener, mut stop: watch::Receiver<bool>) {
    let api = axum::Router::new()
        .route("/api/submit", post(submit))
        .route("/api/heads", get(heads))
        .with_state(shared);
    let app = api;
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
        crate::submit::parse(&body).map_err(|e| (StatusCode::BAD_REQUEST, format!("{e:#}")))?;
    let bodies = {
        let st = shared.state.lock().map_err(|_| {
            (
                StatusCode::INTERNAL_SERVER_ERROR,
                "state poisoned".to_string(),
            )
        })?;
        crate::submit::bodies_for(&results, &st.ledger)
    };
    let recs = crate::daemon::author_and_publish(&shared, bodies)
        .await
        .map_err(|e| (StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")))?;
    Ok(Json(serde_json::json!({
        "records": recs.iter().map(|r| serde_json::json!({"id": r.id(), "seq": r.header().seq, "kind": r.kind()})).collect::<Vec<_>>(),
    })))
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
