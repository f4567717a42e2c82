//! The studio's access rules, applied to every request before any handler runs.
//!
//! (No equation of the paper: this is the edge of the program.) Two checks:
//! * **Token.** A random 256-bit token is printed in the URL. Each request must carry it in the
//!   `x-relight-token` header (API calls from the page) or the `token` query parameter (the page
//!   and its assets). No cookie: cookies of `127.0.0.1` are shared by every port, so another
//!   local server could read or plant one.
//!   The one exception is `/favicon.ico`, which browsers fetch by themselves without it: the
//!   same small icon for every server, nothing of the user's.
//! * **Host.** A web page on another site can make a victim's browser resolve its own domain to
//!   127.0.0.1 (DNS rebinding) and then talk to this server as "same origin". Such a request
//!   carries that domain in `Host`, so only IP literals and `localhost`, with this server's port,
//!   are accepted. (The token alone would also stop it; the check is defence in depth.)

use std::net::{IpAddr, SocketAddr};

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::App;

/// The access token: 32 random bytes as 64 lowercase hex digits.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Token(String);

impl Token {
    /// Draws a token from the operating system's random source.
    pub fn random() -> Result<Token, getrandom::Error> {
        let mut bytes = [0u8; 32];
        getrandom::fill(&mut bytes)?;
        Ok(Token(bytes.iter().map(|b| format!("{b:02x}")).collect()))
    }

    /// A fixed token (tests).
    #[cfg(test)]
    pub fn fixed(s: &str) -> Token {
        Token(s.to_string())
    }

    /// The token as it appears in URLs and headers.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Constant-time comparison: the time taken does not reveal how many leading bytes matched.
    pub fn matches(&self, given: &str) -> bool {
        let a = self.0.as_bytes();
        let b = given.as_bytes();
        if a.len() != b.len() {
            return false;
        }
        a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

/// The token a request carries, from the header or the `token` query parameter.
fn token_of(req: &Request) -> Option<String> {
    if let Some(v) = req.headers().get("x-relight-token") {
        return v.to_str().ok().map(str::to_string);
    }
    let query = req.uri().query()?;
    query
        .split('&')
        .find_map(|kv| kv.strip_prefix("token="))
        .map(str::to_string)
}

/// True when `host` (the Host header) names this server: an IP literal or `localhost`, with
/// the port the server is bound to.
pub fn host_allowed(host: &str, addr: SocketAddr) -> bool {
    let (name, port) = match split_host_port(host) {
        Some(hp) => hp,
        None => return false,
    };
    if port != addr.port() {
        return false;
    }
    if name.eq_ignore_ascii_case("localhost") {
        return addr.ip().is_loopback() || addr.ip().is_unspecified();
    }
    let ip: IpAddr = match name.parse() {
        Ok(ip) => ip,
        Err(_) => return false,
    };
    if addr.ip().is_unspecified() {
        // Bound to every interface (--listen 0.0.0.0:P): any address of this machine may be
        // used; an IP literal cannot be rebound by DNS.
        true
    } else if addr.ip().is_loopback() {
        ip.is_loopback()
    } else {
        ip == addr.ip()
    }
}

/// Splits `name:port` / `[v6]:port`. A Host without a port is refused: the server never runs
/// on port 80, so a portless Host was not typed for it.
fn split_host_port(host: &str) -> Option<(&str, u16)> {
    if let Some(rest) = host.strip_prefix('[') {
        let (name, after) = rest.split_once(']')?;
        let port = after.strip_prefix(':')?.parse().ok()?;
        return Some((name, port));
    }
    let (name, port) = host.rsplit_once(':')?;
    if name.contains(':') {
        return None;
    }
    Some((name, port.parse().ok()?))
}

fn refuse(status: StatusCode, msg: &str) -> Response {
    let body = serde_json::json!({ "error": msg }).to_string();
    (
        status,
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body,
    )
        .into_response()
}

/// The middleware: Host first (a rebinding page must learn nothing, not even "wrong token"),
/// then the token; responses are never cached and never framed by other sites.
pub async fn guard(State(app): State<App>, req: Request, next: Next) -> Response {
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .map(str::to_string)
        // HTTP/2 and absolute-form requests carry the authority in the URI instead.
        .or_else(|| req.uri().authority().map(|a| a.to_string()));
    match host {
        Some(h) if host_allowed(&h, app.addr) => {}
        _ => return refuse(StatusCode::FORBIDDEN, "this Host is not allowed"),
    }
    // The browser asks for the icon on its own, without the token; the icon is public (it is
    // the same for every server), so it is the one thing served without it.
    let public = req.uri().path() == super::assets::FAVICON_PATH;
    match token_of(&req) {
        _ if public => {}
        Some(t) if app.token.matches(&t) => {}
        _ => return refuse(StatusCode::UNAUTHORIZED, "missing or wrong access token"),
    }
    let mut res = next.run(req).await;
    add_safety_headers(res.headers_mut());
    res
}

fn add_safety_headers(h: &mut HeaderMap) {
    use axum::http::HeaderValue;
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        "x-content-type-options",
        HeaderValue::from_static("nosniff"),
    );
    h.insert("x-frame-options", HeaderValue::from_static("DENY"));
    h.insert("referrer-policy", HeaderValue::from_static("no-referrer"));
    // Everything the page needs is served here; blob: for the downloads, data: for nothing else.
    h.insert(
        "content-security-policy",
        HeaderValue::from_static(
            "default-src 'self'; img-src 'self' blob: data:; connect-src 'self'; \
             style-src 'self'; script-src 'self'; frame-ancestors 'none'",
        ),
    );
}
