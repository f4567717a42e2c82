//! `relight studio [PHOTO]`: the interactive editor in the browser.
//!
//! Glue only: this file parses the flags, binds the socket, prints the URL with its access token
//! and runs the server of [`server`] until Ctrl-C. The editor relights with the paper's ratio
//! image (eq. 8 and 13) in a WebGL2 shader; the server does the per-photo analysis (eq. 16) once
//! per upload, the brush solve and the full-resolution export (the code of `relight apply`).

#[path = "../studio/mod.rs"]
pub mod server;

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;

use anyhow::Context as _;

/// Flags of `relight studio`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight studio                          (then open or drop a photo in the page)
  relight studio portrait.jpg --open      (opens the editor in the default browser)
  relight studio --port 8080 portrait.jpg
  relight studio --listen 0.0.0.0:8080    (reachable from other machines: prints a warning)

Prints a URL with a random access token; every request must carry it. Stop with Ctrl-C.")]
pub struct Args {
    /// A photo to open at start (more can be opened or dropped in the editor).
    pub photo: Option<PathBuf>,
    /// Port on 127.0.0.1 (default: a random free port).
    #[arg(long)]
    pub port: Option<u16>,
    /// Listen on this address instead of loopback (e.g. 0.0.0.0:8080). Anyone who can reach it
    /// and knows the token can use the editor: a warning is printed.
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// Open the editor in the default browser (xdg-open / open).
    #[arg(long)]
    pub open: bool,
    /// Largest upload accepted, in MiB.
    #[arg(long, default_value_t = 64, value_name = "MIB")]
    pub max_upload_mib: usize,
    /// Largest photo accepted, in megapixels (checked before decoding allocates).
    #[arg(long, default_value_t = 64, value_name = "MP")]
    pub max_megapixels: u32,
    /// The faces' normals in every photo opened, as for the relighting commands (the preview
    /// and the export alike).
    #[arg(long, value_parser = crate::common::normals_parser(), default_value = "mesh", value_name = "MODE")]
    pub normals: relight::NormalsMode,
}

/// Runs `relight studio`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.port.is_some() && args.listen.is_some() {
        anyhow::bail!(
            "--port and --listen cannot be used together (give the port inside --listen)"
        );
    }
    let addr = match args.listen {
        Some(a) => a,
        None => SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), args.port.unwrap_or(0)),
    };
    if !addr.ip().is_loopback() {
        eprintln!(
            "relight studio: warning: listening on {addr}, not loopback: anyone who can reach this \
             address and sees the URL can use the editor and upload photos to this machine"
        );
    }
    let limits = server::Limits {
        max_upload_bytes: args.max_upload_mib.saturating_mul(1024 * 1024),
        max_pixels: u64::from(args.max_megapixels) * 1_000_000,
        ..server::Limits::default()
    };
    let initial = match &args.photo {
        Some(p) => Some(std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?),
        None => None,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .with_context(|| format!("cannot listen on {addr}"))?;
        let local = listener
            .local_addr()
            .context("cannot read the bound address")?;
        let token = server::security::Token::random()
            .map_err(|e| anyhow::anyhow!("cannot draw a random token: {e}"))?;
        let engine: std::sync::Arc<dyn server::engine::Engine> =
            std::sync::Arc::new(server::library::LibraryEngine::with_normals(args.normals));
        // The models load while the server starts and the page opens.
        let warm = engine.clone();
        let warming = tokio::task::spawn_blocking(move || warm.warm_up());
        let app = server::App::new(engine, token.clone(), local, limits);
        if let Some(bytes) = initial {
            // The photo's analysis needs the models anyway: let it find them loaded.
            let _ = warming.await;
            let name = args
                .photo
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default();
            app.open_initial(bytes, &name)
                .await
                .with_context(|| format!("cannot open {name}"))?;
        }
        let url = server::url_for(local, &token);
        println!("relight studio: {url}");
        println!("relight studio: press Ctrl-C to stop");
        if args.open {
            open_browser(&url);
        }
        axum::serve(listener, app.router())
            .with_graceful_shutdown(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await
            .context("the server stopped with an error")?;
        println!("relight studio: stopped");
        Ok(())
    })
}

/// Best effort: a missing opener is reported, never fatal (the URL is printed anyway).
fn open_browser(url: &str) {
    let opener = if cfg!(target_os = "macos") {
        "open"
    } else {
        "xdg-open"
    };
    match std::process::Command::new(opener)
        .arg(url)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
    {
        Ok(_) => {}
        Err(e) => eprintln!("relight studio: cannot run {opener} ({e}); open the URL by hand"),
    }
}
