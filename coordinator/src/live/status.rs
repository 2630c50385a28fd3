//! `--status ADDR`: the live status page of a render, and its data.
//!
//! - `/`: the page (`status.html`, self-contained): it asks for
//!   `/status.json` every second and shows the image, the error map, the
//!   workers, the error curve, the iterations, photons/s and the ETA.
//! - `/status.json`: the same data.
//! - `/image.png`, `/error.png`: the last published preview (sRGB, as the
//!   .png beside the EXR) and error map (false colour).
//!
//! On loopback anyone on the machine may look. Bound elsewhere, every
//! request must present the render's token: `?token=T` (which the page
//! passes on) or `Authorization: Bearer T`.

use super::{Live, State};
use axum::http::{HeaderMap, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use std::sync::Arc;

/// The page, one self-contained file.
const PAGE: &str = include_str!("status.html");

/// The data of `/status.json`, `elapsed` seconds into the render.
pub fn json(s: &State, elapsed: f64) -> serde_json::Value {
    let workers: Vec<serde_json::Value> = s
        .workers
        .iter()
        .map(|w| {
            serde_json::json!({
                "addr": w.addr,
                "live": s.live_addrs.contains(&w.addr),
                "jobs": w.jobs,
                "queued_photons": w.samples,
                "seconds": w.seconds,
                "failures": w.failures,
                "late": w.late,
                "dropped": w.dropped,
                "backups": w.backups,
            })
        })
        .collect();
    let done = s.iterations.saturating_sub(s.iterations_at_start);
    serde_json::json!({
        "integrator": s.integrator,
        "width": s.width,
        "height": s.height,
        "iterations": s.iterations,
        "iterations_total": s.iterations_total,
        "iterations_per_second": done as f64 / elapsed.max(1e-9),
        "photons_merged": s.merged,
        "photons_traced": s.traced,
        "photons_per_second": s.merged as f64 / elapsed.max(1e-9),
        "elapsed_seconds": elapsed,
        "eta_seconds": s.eta(elapsed),
        "target_error": s.target_error,
        "time_limit": s.time_limit,
        "error_median": s.error_median,
        "error_coverage": s.error_coverage,
        "checkpoint_age_seconds": s.checkpoint_at.map(|t| t.elapsed().as_secs_f64()),
        "bytes_sent": s.bytes_sent,
        "bytes_received": s.bytes_received,
        "snapshot": s.snapshot,
        "finished": s.finished,
        "workers": workers,
        "curve": s.curve,
    })
}

/// Whether `token` (when one is needed) is presented in the query or
/// the Authorization header.
fn allowed(token: Option<&str>, uri: &Uri, headers: &HeaderMap) -> bool {
    let Some(secret) = token else { return true };
    let in_query = uri
        .query()
        .into_iter()
        .flat_map(|q| q.split('&'))
        .any(|kv| {
            kv.strip_prefix("token=")
                .is_some_and(|t| sppm_proto::token::same_token(t, secret))
        });
    let in_header = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .is_some_and(|t| sppm_proto::token::same_token(t, secret));
    in_query || in_header
}

/// One request: the page, the data or an image, if it may be seen.
fn answer(live: &Live, token: Option<&str>, uri: &Uri, headers: &HeaderMap) -> Response {
    if !allowed(token, uri, headers) {
        return (
            StatusCode::UNAUTHORIZED,
            "this status page needs the render's token: ?token=T\n",
        )
            .into_response();
    }
    let no_store = || (header::CACHE_CONTROL, "no-store");
    let png = |b: Option<bytes::Bytes>| match b {
        Some(b) => ([(header::CONTENT_TYPE, "image/png"), no_store()], b).into_response(),
        None => (StatusCode::NOT_FOUND, "no image yet\n").into_response(),
    };
    match uri.path() {
        "/" => (
            [
                (header::CONTENT_TYPE, "text/html; charset=utf-8"),
                no_store(),
            ],
            PAGE,
        )
            .into_response(),
        "/status.json" => {
            let body = json(&live.get(), live.elapsed()).to_string();
            (
                [(header::CONTENT_TYPE, "application/json"), no_store()],
                body,
            )
                .into_response()
        }
        "/image.png" => png(live.get_image(false)),
        "/error.png" => png(live.get_image(true)),
        _ => (StatusCode::NOT_FOUND, "no such page\n").into_response(),
    }
}

impl Live {
    /// The last preview (or error map) published, without copying the
    /// rest of the state.
    fn get_image(&self, error: bool) -> Option<bytes::Bytes> {
        let s = self.0.state.lock().unwrap();
        if error {
            s.error_png.clone()
        } else {
            s.image_png.clone()
        }
    }
}

/// Serves the status page of `live` on `listener`, until the process
/// ends; with `token`, only to requests that present it.
pub fn serve(listener: tokio::net::TcpListener, live: Live, token: Option<String>) {
    let token: Option<Arc<str>> = token.map(Arc::from);
    let app = axum::Router::new().fallback(move |uri: Uri, headers: HeaderMap| {
        let (live, token) = (live.clone(), token.clone());
        async move { answer(&live, token.as_deref(), &uri, &headers) }
    });
    tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::warn!(error = %e, "the status server stopped");
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_is_needed_only_when_there_is_one() {
        let uri = |s: &str| s.parse::<Uri>().unwrap();
        let none = HeaderMap::new();
        assert!(allowed(None, &uri("/status.json"), &none));
        assert!(!allowed(Some("s3cret"), &uri("/status.json"), &none));
        assert!(!allowed(
            Some("s3cret"),
            &uri("/status.json?token=s3cre"),
            &none
        ));
        assert!(allowed(
            Some("s3cret"),
            &uri("/image.png?n=3&token=s3cret"),
            &none
        ));
        let mut h = HeaderMap::new();
        h.insert(header::AUTHORIZATION, "Bearer s3cret".parse().unwrap());
        assert!(allowed(Some("s3cret"), &uri("/"), &h));
    }
}
