//! The scope's HTTP side (tokio + axum): the page and its script and style (compiled into the
//! binary), the page's WebSocket (`/ws`: the link's messages), `/metrics`, and
//! `POST /api/faults` (apply or clear a fault schedule through the plant's fault-control
//! service, as `ehas-hil faults` does, so the change is validated, applied at a tick boundary
//! and recorded like any other).

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::header;
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::json;
use tokio::sync::broadcast::error::RecvError;

use super::link::Link;
use crate::config::HilConfig;
use crate::faults::FaultSchedule;
use crate::wire::{FaultControl, FAULT_ACK_APPLIED, FAULT_ACK_BUSY, FAULT_OP_CLEAR};

const PAGE: &str = include_str!("assets/scope.html");
const SCRIPT: &str = include_str!("assets/scope.js");
const UPLOT_JS: &str = include_str!("assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("assets/uPlot.min.css");
const UPLOT_LICENSE: &str = include_str!("assets/uPlot.LICENSE");

/// How long a fault change waits for the plant's answer.
const FAULT_WAIT: Duration = Duration::from_secs(10);

/// What the handlers share.
pub struct AppState {
    /// The link to the plant.
    pub link: Arc<Link>,
    /// The configuration (service prefix, iceoryx2 configuration) for fault changes.
    pub cfg: HilConfig,
}

/// The routes.
pub fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route(
            "/scope.js",
            get(|| async { asset("text/javascript", SCRIPT) }),
        )
        .route(
            "/uPlot.js",
            get(|| async { asset("text/javascript", UPLOT_JS) }),
        )
        .route("/uPlot.css", get(|| async { asset("text/css", UPLOT_CSS) }))
        .route(
            "/uPlot.LICENSE",
            get(|| async { asset("text/plain", UPLOT_LICENSE) }),
        )
        .route("/ws", get(ws))
        .route("/metrics", get(metrics))
        .route("/api/faults", post(faults))
        .with_state(state)
}

fn asset(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

async fn metrics(State(st): State<Arc<AppState>>) -> Response {
    let text = super::metrics::render(&st.link.snapshot());
    ([(header::CONTENT_TYPE, super::metrics::CONTENT_TYPE)], text).into_response()
}

async fn ws(State(st): State<Arc<AppState>>, up: WebSocketUpgrade) -> Response {
    up.on_upgrade(move |socket| page_socket(socket, st.link.clone()))
}

/// Sends the greeting, then every message of the link, until the page goes. A page that falls
/// behind loses the oldest messages (a gap in its traces), never the scope's memory.
async fn page_socket(mut socket: WebSocket, link: Arc<Link>) {
    let mut rx = link.pages.subscribe();
    for m in link.greeting() {
        if socket.send(Message::Text(m.as_ref().into())).await.is_err() {
            return;
        }
    }
    loop {
        tokio::select! {
            m = rx.recv() => match m {
                Ok(m) => {
                    if socket.send(Message::Text(m.as_ref().into())).await.is_err() {
                        return;
                    }
                }
                Err(RecvError::Lagged(_)) => {}
                Err(RecvError::Closed) => return,
            },
            r = socket.recv() => match r {
                Some(Ok(_)) => {}
                _ => return,
            },
        }
    }
}

/// A fault change asked for by the page.
#[derive(Debug, Deserialize)]
pub struct FaultRequest {
    /// `apply` (replace the schedule with `text`) or `clear`.
    pub op: String,
    /// The schedule (TOML, the format of `hil-config/faults/`), for `apply`.
    #[serde(default)]
    pub text: String,
}

/// Checks a request against the plant the scope sees: a control request, or a one-line
/// reason.
fn fault_control(link: &Link, req: &FaultRequest) -> Result<FaultControl, String> {
    if req.op == "clear" {
        return FaultControl::new(FAULT_OP_CLEAR, "").ok_or_else(|| "clear".into());
    }
    if req.op != "apply" {
        return Err(format!("op {:?}: must be apply or clear", req.op));
    }
    let (tick_ns, names) = {
        let s = link.snapshot();
        match &s.description {
            Some(d) if s.connected => (d.tick_ns, s.actuator_names()),
            _ => return Err("no plant connected".into()),
        }
    };
    // validated here first so the page gets the reason; the plant validates it again
    let sched = FaultSchedule::from_toml_str("page", &req.text, tick_ns as f64 * 1e-9)
        .map_err(|e| e.to_string())?;
    sched
        .check_targets("page", &names)
        .map_err(|e| e.to_string())?;
    FaultControl::new(crate::wire::FAULT_OP_REPLACE, &req.text).ok_or_else(|| {
        format!(
            "the schedule is longer than {} bytes",
            crate::wire::FAULT_CONTROL_TEXT_BYTES
        )
    })
}

async fn faults(State(st): State<Arc<AppState>>, Json(req): Json<FaultRequest>) -> Response {
    let c = match fault_control(&st.link, &req) {
        Ok(c) => c,
        Err(e) => return Json(json!({"ok": false, "message": e})).into_response(),
    };
    let cfg = st.cfg.clone();
    let answer = tokio::task::spawn_blocking(move || {
        crate::ipc::fault_control::send_fault_control(&cfg, &c, FAULT_WAIT)
    })
    .await;
    let what = if req.op == "clear" {
        "cleared"
    } else {
        "applied"
    };
    let body = match answer {
        Ok(Ok(a)) if a.result == FAULT_ACK_APPLIED => json!({"ok": true, "tick": a.tick,
            "message": format!("fault schedule {what} from tick {}", a.tick)}),
        Ok(Ok(a)) if a.result == FAULT_ACK_BUSY => json!({"ok": false,
            "message": "the plant is still applying an earlier change; nothing changed"}),
        Ok(Ok(_)) => json!({"ok": false, "message": "the plant rejected the schedule"}),
        Ok(Err(e)) => json!({"ok": false, "message": e.to_string()}),
        Err(e) => json!({"ok": false, "message": format!("internal: {e}")}),
    };
    Json(body).into_response()
}
