//! What every request must show before a route sees it: the server answers only to itself.
//!
//! `drivelab serve` listens on 127.0.0.1 and runs simulations and writes files for whoever
//! asks, so a page on another site must not be able to ask through the user's browser:
//! - **Host** must name the loopback (`127.0.0.1`, `localhost`, `[::1]`, any port): a DNS
//!   rebinding page reaches the port under its own name and is refused (421);
//! - a request that changes state (POST, PUT, PATCH, DELETE) or opens a WebSocket must carry
//!   no **Origin** or a loopback one (a cross-site form or script always sends its own): 403;
//! - a POST with a body must say `Content-Type: application/json` (a cross-site form can send
//!   `text/plain`, never JSON, without a preflight the server would refuse): 415.
//!
//! Key decision: checks by header only, no tokens — the UI is served by this server, so its
//! own requests pass every check and nothing is stored.

use axum::extract::Request;
use axum::http::{header, HeaderMap, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use serde_json::json;

/// Whether `host` (a Host header, or an Origin's authority) names the loopback.
fn loopback(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        // `[::1]:8080`
        Some(rest) => rest.split(']').next().map(|h| format!("[{h}]")),
        None => host.split(':').next().map(str::to_string),
    };
    matches!(
        name.as_deref().map(str::to_ascii_lowercase).as_deref(),
        Some("127.0.0.1" | "localhost" | "[::1]")
    )
}

/// The refusal of a request, if any (status and message).
pub fn refusal(method: &Method, headers: &HeaderMap) -> Option<(StatusCode, String)> {
    let text = |h: header::HeaderName| headers.get(h).and_then(|v| v.to_str().ok());
    match text(header::HOST) {
        Some(h) if loopback(h) => {}
        other => {
            return Some((
                StatusCode::MISDIRECTED_REQUEST,
                format!(
                    "Host {}: this server answers only to 127.0.0.1, localhost or [::1]",
                    other.map_or("(none)".to_string(), |h| format!("`{h}`"))
                ),
            ))
        }
    }
    let changes = matches!(
        *method,
        Method::POST | Method::PUT | Method::PATCH | Method::DELETE
    );
    let upgrade = text(header::UPGRADE).is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
    if changes || upgrade {
        if let Some(o) = text(header::ORIGIN) {
            let authority = o
                .strip_prefix("http://")
                .or_else(|| o.strip_prefix("https://"));
            if !authority.is_some_and(loopback) {
                return Some((
                    StatusCode::FORBIDDEN,
                    format!("Origin `{o}`: requests that change state come from this server's own page only"),
                ));
            }
        }
    }
    let has_body = text(header::CONTENT_LENGTH).is_some_and(|n| n.trim() != "0")
        || headers.contains_key(header::TRANSFER_ENCODING);
    if *method == Method::POST && has_body {
        let json = text(header::CONTENT_TYPE).is_some_and(|c| {
            c.split(';')
                .next()
                .is_some_and(|m| m.trim().eq_ignore_ascii_case("application/json"))
        });
        if !json {
            return Some((
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                format!(
                    "Content-Type {}: the API takes application/json",
                    text(header::CONTENT_TYPE).map_or("(none)".to_string(), |c| format!("`{c}`"))
                ),
            ));
        }
    }
    None
}

/// The middleware: refuses with `{"error": …}` or passes the request on.
pub async fn guard(req: Request, next: Next) -> Response {
    match refusal(req.method(), req.headers()) {
        Some((status, message)) => {
            (status, axum::Json(json!({ "error": message }))).into_response()
        }
        None => next.run(req).await,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&'static str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, v.parse().unwrap());
        }
        h
    }

    /// The UI's own requests pass; rebinding, cross-site and non-JSON requests do not.
    #[test]
    fn only_the_servers_own_requests_pass() {
        let local = ("host", "127.0.0.1:8080");
        let json = ("content-type", "application/json");
        let body = ("content-length", "12");
        let pass = [
            (Method::GET, vec![local]),
            (Method::GET, vec![("host", "localhost:9")]),
            (Method::GET, vec![("host", "[::1]:9")]),
            (Method::POST, vec![local, json, body]),
            (
                Method::POST,
                vec![local, json, body, ("origin", "http://127.0.0.1:8080")],
            ),
            (Method::POST, vec![local, ("content-length", "0")]),
            (
                Method::DELETE,
                vec![local, ("origin", "http://localhost:8080")],
            ),
            (
                Method::GET,
                vec![
                    local,
                    ("upgrade", "websocket"),
                    ("origin", "http://127.0.0.1:1"),
                ],
            ),
        ];
        for (m, h) in pass {
            assert_eq!(refusal(&m, &headers(&h)), None, "{m} {h:?}");
        }
        let refuse = [
            (Method::GET, vec![("host", "attacker.example")], 421),
            (
                Method::GET,
                vec![("host", "127.0.0.1.attacker.example:80")],
                421,
            ),
            (Method::GET, vec![], 421),
            (
                Method::POST,
                vec![local, ("content-type", "text/plain"), body],
                415,
            ),
            (Method::POST, vec![local, body], 415),
            (
                Method::POST,
                vec![local, json, body, ("origin", "https://evil.example")],
                403,
            ),
            (Method::DELETE, vec![local, ("origin", "null")], 403),
            (
                Method::GET,
                vec![
                    local,
                    ("upgrade", "websocket"),
                    ("origin", "http://evil.example"),
                ],
                403,
            ),
        ];
        for (m, h, code) in refuse {
            let r = refusal(&m, &headers(&h));
            assert_eq!(r.map(|x| x.0.as_u16()), Some(code), "{m} {h:?}");
        }
    }
}
