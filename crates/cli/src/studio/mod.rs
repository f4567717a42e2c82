//! The studio server: an axum router that serves the embedded editor and a small JSON/binary API.
//!
//! Where it sits: glue between the browser and the library. One upload is one call into the
//! library's analysis (decode → faces → maps → eq. 16 estimate); the browser then relights in
//! real time with the ratio image (eq. 8 / 13) in a shader from the textures served here; the
//! export is the library's relight of the full-resolution photo, the code of `relight apply`.
//!
//! Security rules (tested in `tests.rs`): every request carries the random token
//! ([`security`]); the Host header must name this server by IP literal or `localhost` (against
//! DNS rebinding); bodies are size-limited before they are read; photos are limited in pixels
//! before decoding allocates; nothing a client sends is ever used as a path.

pub mod api;
pub mod assets;
pub mod engine;
pub mod library;
pub mod preview;
pub mod security;
pub mod store;

#[cfg(test)]
mod tests;

use std::net::SocketAddr;
use std::sync::Arc;

use axum::extract::DefaultBodyLimit;
use axum::Router;

use engine::Engine;
use security::Token;

/// Limits on untrusted input.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Largest request body, in bytes.
    pub max_upload_bytes: usize,
    /// Largest photo, in pixels (width × height), checked before decoding allocates.
    pub max_pixels: u64,
    /// Largest side of a photo, in pixels.
    pub max_side: u32,
    /// Longest side of the preview textures (the shader's resolution).
    pub preview_side: u32,
    /// Photos kept in memory at once (the oldest is forgotten first).
    pub max_photos: usize,
    /// Brush points accepted in one solve.
    pub max_brush_points: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_upload_bytes: 64 * 1024 * 1024,
            max_pixels: 64_000_000,
            max_side: 16_384,
            preview_side: 2048,
            max_photos: 8,
            max_brush_points: 20_000,
        }
    }
}

/// Everything a request handler needs; cheap to clone (shared behind `Arc`s).
#[derive(Clone)]
pub struct App {
    pub(crate) engine: Arc<dyn Engine>,
    pub(crate) token: Token,
    pub(crate) addr: SocketAddr,
    pub(crate) limits: Limits,
    pub(crate) store: Arc<store::Store>,
}

impl App {
    /// A server for `addr` (the bound address; its port is part of the Host check).
    pub fn new(engine: Arc<dyn Engine>, token: Token, addr: SocketAddr, limits: Limits) -> App {
        App {
            engine,
            token,
            addr,
            limits,
            store: Arc::new(store::Store::new(limits.max_photos)),
        }
    }

    /// Analyses the photo given on the command line (`name`: its file name, which names the
    /// exports); the editor shows it when it loads.
    pub async fn open_initial(
        &self,
        bytes: Vec<u8>,
        name: &str,
    ) -> Result<(), engine::StudioError> {
        let id = api::analyze_and_store(self, bytes, name).await?;
        self.store.set_initial(id);
        Ok(())
    }

    /// The router with every route and the security layers.
    pub fn router(&self) -> Router {
        let routes = api::routes()
            .merge(assets::routes())
            .layer(DefaultBodyLimit::max(self.limits.max_upload_bytes));
        routes
            .layer(axum::middleware::from_fn_with_state(
                self.clone(),
                security::guard,
            ))
            .with_state(self.clone())
    }
}

/// The URL to print and open: the token travels in the query of the first request only; the
/// page then sends it in a header with every API call and in the query of its asset URLs.
pub fn url_for(addr: SocketAddr, token: &Token) -> String {
    let host = if addr.ip().is_unspecified() {
        // 0.0.0.0 / :: is not an address a browser can open; loopback reaches it from here.
        match addr {
            SocketAddr::V4(_) => format!("127.0.0.1:{}", addr.port()),
            SocketAddr::V6(_) => format!("[::1]:{}", addr.port()),
        }
    } else {
        addr.to_string()
    };
    format!("http://{host}/?token={}", token.as_str())
}
