//! The studio's security rules and API, tested through axum's tower service (no network): the
//! token on every request, the Host check against DNS rebinding, upload limits, no client path
//! reaching the filesystem, concurrent uploads. The library is replaced by a small stand-in
//! engine (a synthetic sphere "face") so these tests need no models; the real pipeline is
//! tested by the browser tests and `tests/studio_*.rs`.

use std::net::SocketAddr;
use std::sync::Arc;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use relight::{FaceMaps, ShRgb, Window};
use serde_json::Value;
use tower::ServiceExt;

use super::engine::{
    Analysis, AnalyzeOptions, Engine, ExportOptions, Exported, FaceResult, KeepLook, StudioError,
};
use super::security::{host_allowed, Token};
use super::{App, Limits};

const TOKEN: &str = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

/// Stand-in: a "photo" is the bytes `FAKE <w> <h>`; it has one sphere-shaped face in the middle.
struct StandIn;

fn parse_fake(bytes: &[u8]) -> Option<(u32, u32)> {
    let s = std::str::from_utf8(bytes).ok()?;
    let mut it = s.strip_prefix("FAKE ")?.split_whitespace();
    Some((it.next()?.parse().ok()?, it.next()?.parse().ok()?))
}

impl Engine for StandIn {
    fn analyze(&self, bytes: &[u8], o: &AnalyzeOptions) -> Result<Analysis, StudioError> {
        let (w, h) = parse_fake(bytes).ok_or_else(|| {
            StudioError::BadInput("cannot decode the photo: unknown format".into())
        })?;
        if u64::from(w) * u64::from(h) > o.max_pixels || w.max(h) > o.max_side {
            return Err(StudioError::TooLarge(
                "the photo has too many pixels".into(),
            ));
        }
        let side = w.min(h) / 2;
        let window = Window {
            x0: (w - side) / 2,
            y0: (h - side) / 2,
            width: side,
            height: side,
        };
        let mut maps = FaceMaps {
            window,
            ..FaceMaps::default()
        };
        for y in 0..side {
            for x in 0..side {
                let u = (x as f32 + 0.5) / side as f32 * 2.0 - 1.0;
                let v = 1.0 - (y as f32 + 0.5) / side as f32 * 2.0;
                let r2 = u * u + v * v;
                let inside = r2 < 0.9;
                maps.normals.push(if inside {
                    [u, v, (1.0 - r2).sqrt()]
                } else {
                    [0.0; 3]
                });
                maps.mask.push(if inside { 1.0 } else { 0.0 });
                maps.region.push(inside as u8);
                maps.depth.push(0.0);
            }
        }
        let sh = ShRgb::uniform([0.5; 3]);
        // A quick analysis is the face's, without planes (as the library's).
        let region = if o.quick {
            relight::RelightRegion::Face
        } else {
            o.region
        };
        Ok(Analysis {
            width: w,
            height: h,
            linear: Arc::new(vec![[0.25f32; 3]; (w * h) as usize]),
            faces: vec![FaceResult {
                bbox: [window.x0 as f32, window.y0 as f32, side as f32, side as f32],
                beyond_face: region != relight::RelightRegion::Face,
                sh,
                pixels: 1,
                residual: 0.0,
                // The assumption asked for, as the library reports the one it applied.
                back: o.back.name().into(),
                light_direction: [0.0, 0.0, 1.0],
                tint: [1.2, 1.0, 0.8],
                level: 0.5,
                max_albedo: None,
                highlights: if o.quick {
                    Vec::new()
                } else {
                    vec![0.0; (window.width * window.height) as usize]
                },
                folds: Default::default(),
                local: Vec::new(),
                face_window: window,
                shadows: None,
            }],
            maps: Arc::new(vec![maps]),
            region,
            shadows: o.shadows,
            complete: !o.quick,
            keep: Arc::new(()),
        })
    }
    fn export(
        &self,
        a: &Analysis,
        jobs: &[(usize, ShRgb)],
        opts: ExportOptions,
    ) -> Result<Exported, StudioError> {
        let faces: Vec<String> = jobs
            .iter()
            .map(|(n, sh)| format!("{n}:{}", sh.0[0][0]))
            .collect();
        let first = jobs.first().map_or(0.0, |j| j.1 .0[0][0]);
        Ok(Exported {
            bytes: format!(
                "RELIT {} {} {} [{}] {:?} highlights {} folds {}",
                a.width,
                a.height,
                first,
                faces.join(","),
                opts.repair,
                opts.highlights,
                opts.folds
            )
            .into_bytes(),
            mime: "image/png",
            ext: "png",
        })
    }
    fn with_region(
        &self,
        a: &Analysis,
        region: relight::RelightRegion,
    ) -> Result<Analysis, StudioError> {
        let mut faces = a.faces.clone();
        for f in &mut faces {
            f.beyond_face = region != relight::RelightRegion::Face;
            let win = f.face_window;
            f.highlights = vec![0.0; (win.width * win.height) as usize];
        }
        Ok(completed(a, faces, region))
    }
    fn reestimate(
        &self,
        a: &Analysis,
        back: relight::BackMode,
        shadows: relight::ShadowsMode,
    ) -> Result<Analysis, StudioError> {
        let k = relight::BackMode::ALL
            .iter()
            .position(|b| *b == back)
            .unwrap();
        let mut faces = a.faces.clone();
        for f in &mut faces {
            f.back = back.name().into();
            // Another estimate: a map that says which assumption made it.
            f.sh = ShRgb::uniform([0.5 + 0.1 * k as f32; 3]);
        }
        Ok(Analysis {
            shadows,
            ..completed(a, faces, a.region)
        })
    }
    fn hdr_target(
        &self,
        _a: &Analysis,
        _face: usize,
        bytes: &[u8],
        yaw: f32,
        intensity: Option<f32>,
    ) -> Result<ShRgb, StudioError> {
        if !bytes.starts_with(b"#?RADIANCE") {
            return Err(StudioError::BadInput("not an HDR file".into()));
        }
        let mut sh = ShRgb::ZERO;
        sh.0[0] = [intensity.unwrap_or(1.0); 3];
        sh.0[3] = [yaw.to_radians().sin(); 3];
        Ok(sh)
    }
    fn reference_target(
        &self,
        _a: &Analysis,
        _face: usize,
        bytes: &[u8],
        o: &AnalyzeOptions,
        _keep: KeepLook,
    ) -> Result<ShRgb, StudioError> {
        Ok(self.analyze(bytes, o)?.faces[0].sh)
    }
}

/// The stand-in's analysis `a` with other `faces` over `region`, complete.
fn completed(a: &Analysis, faces: Vec<FaceResult>, region: relight::RelightRegion) -> Analysis {
    Analysis {
        width: a.width,
        height: a.height,
        linear: a.linear.clone(),
        maps: a.maps.clone(),
        faces,
        region,
        shadows: a.shadows,
        complete: true,
        keep: a.keep.clone(),
    }
}

fn addr() -> SocketAddr {
    "127.0.0.1:40123".parse().unwrap()
}

fn app_with(limits: Limits) -> App {
    App::new(Arc::new(StandIn), Token::fixed(TOKEN), addr(), limits)
}

fn app() -> App {
    app_with(Limits {
        max_upload_bytes: 4096,
        max_pixels: 1_000_000,
        ..Limits::default()
    })
}

fn req(method: &str, uri: &str, body: impl Into<Body>) -> axum::http::request::Builder {
    let _ = body;
    Request::builder()
        .method(method)
        .uri(uri)
        .header("host", "127.0.0.1:40123")
}

async fn send(app: &App, r: Request<Body>) -> (StatusCode, Vec<u8>) {
    let res = app.router().oneshot(r).await.unwrap();
    let status = res.status();
    let body = axum::body::to_bytes(res.into_body(), usize::MAX)
        .await
        .unwrap();
    (status, body.to_vec())
}

fn authed(method: &str, uri: &str) -> axum::http::request::Builder {
    req(method, uri, ()).header("x-relight-token", TOKEN)
}

/// An authorized GET of `uri`.
async fn get(app: &App, uri: &str) -> (StatusCode, Vec<u8>) {
    send(app, authed("GET", uri).body(Body::empty()).unwrap()).await
}

/// An authorized GET of /api/initial with the Host header `host` (`None`: without one).
fn initial_with_host(host: Option<&str>) -> Request<Body> {
    let mut b = Request::builder().uri("/api/initial");
    if let Some(host) = host {
        b = b.header("host", host);
    }
    b.header("x-relight-token", TOKEN)
        .body(Body::empty())
        .unwrap()
}

async fn upload(app: &App, body: &str) -> (StatusCode, Value) {
    let r = authed("POST", "/api/photo")
        .body(Body::from(body.to_string()))
        .unwrap();
    let (s, b) = send(app, r).await;
    (s, serde_json::from_slice(&b).unwrap_or(Value::Null))
}

#[tokio::test]
async fn every_request_needs_the_token() {
    let app = app();
    for uri in [
        "/",
        "/assets/app.js",
        "/api/initial",
        "/api/photo/x/preview",
        "/nope",
    ] {
        let (s, _) = send(&app, req("GET", uri, ()).body(Body::empty()).unwrap()).await;
        assert_eq!(s, StatusCode::UNAUTHORIZED, "{uri} without a token");
        let wrong = format!("{uri}?token={}", &TOKEN[..63]);
        let (s, _) = send(&app, req("GET", &wrong, ()).body(Body::empty()).unwrap()).await;
        assert_eq!(s, StatusCode::UNAUTHORIZED, "{uri} with a wrong token");
    }
    let r = req("POST", "/api/photo", ())
        .body(Body::from("FAKE 8 8"))
        .unwrap();
    assert_eq!(send(&app, r).await.0, StatusCode::UNAUTHORIZED);
    let (s, page) = send(
        &app,
        req("GET", &format!("/?token={TOKEN}"), ())
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_eq!(s, StatusCode::OK);
    let page = String::from_utf8(page).unwrap();
    assert!(page.contains(TOKEN) && !page.contains("{{TOKEN}}"));
    let (s, _) = get(&app, "/api/initial").await;
    assert_eq!(s, StatusCode::OK);
}

#[tokio::test]
async fn foreign_hosts_are_refused_even_with_the_token() {
    let app = app();
    for host in [
        "evil.example:40123",
        "127.0.0.1.evil.example:40123",
        "127.0.0.1:40124",
        "127.0.0.1",
        "",
    ] {
        let r = initial_with_host(Some(host));
        assert_eq!(
            send(&app, r).await.0,
            StatusCode::FORBIDDEN,
            "Host {host:?}"
        );
    }
    let r = initial_with_host(None);
    assert_eq!(send(&app, r).await.0, StatusCode::FORBIDDEN, "no Host");
    for host in [
        "localhost:40123",
        "LOCALHOST:40123",
        "127.0.0.1:40123",
        "[::1]:40123",
    ] {
        let r = initial_with_host(Some(host));
        assert_eq!(send(&app, r).await.0, StatusCode::OK, "Host {host:?}");
    }
}

#[test]
fn host_rules_for_listen_addresses() {
    let any: SocketAddr = "0.0.0.0:9000".parse().unwrap();
    assert!(host_allowed("192.168.1.20:9000", any));
    assert!(host_allowed("localhost:9000", any));
    assert!(
        !host_allowed("myhost.lan:9000", any),
        "names can be rebound"
    );
    assert!(!host_allowed("192.168.1.20:9001", any));
    let one: SocketAddr = "192.168.1.20:9000".parse().unwrap();
    assert!(host_allowed("192.168.1.20:9000", one));
    assert!(!host_allowed("192.168.1.21:9000", one));
    assert!(
        !host_allowed("localhost:9000", one),
        "not bound to loopback"
    );
    assert!(!host_allowed("[::1:9000", one));
}

#[test]
fn tokens_are_random_and_compared_whole() {
    let a = Token::random().unwrap();
    let b = Token::random().unwrap();
    assert_ne!(a, b);
    assert_eq!(a.as_str().len(), 64);
    assert!(a.matches(a.as_str()));
    assert!(!a.matches(b.as_str()));
    assert!(!a.matches(&a.as_str()[..32]));
    assert!(!a.matches(""));
}

#[tokio::test]
async fn uploads_over_the_limit_get_a_clear_413() {
    let app = app();
    let big = format!("FAKE 8 8 {}", "x".repeat(5000));
    let (s, v) = upload(&app, &big).await;
    assert_eq!(s, StatusCode::PAYLOAD_TOO_LARGE);
    assert!(
        v["error"]
            .as_str()
            .unwrap()
            .contains("larger than the limit"),
        "{v}"
    );
}

#[tokio::test]
async fn photos_over_the_pixel_limit_are_refused() {
    let app = app();
    let (s, v) = upload(&app, "FAKE 2000 1000").await;
    assert_eq!(s, StatusCode::PAYLOAD_TOO_LARGE, "{v}");
}

#[tokio::test]
async fn a_broken_upload_gets_one_clear_line() {
    let app = app();
    let (s, v) = upload(&app, "\u{89}PNG garbage").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    let msg = v["error"].as_str().unwrap();
    assert!(
        msg.contains("cannot decode") && !msg.contains('\n'),
        "{msg}"
    );
    let (s, v) = upload(&app, "").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert!(v["error"].as_str().unwrap().contains("empty"));
}

#[tokio::test]
async fn upload_serves_faces_and_textures() {
    let app = app();
    let (s, v) = upload(&app, "FAKE 40 30").await;
    assert_eq!(s, StatusCode::OK, "{v}");
    let id = v["id"].as_str().unwrap();
    assert_eq!(v["faces"].as_array().unwrap().len(), 1);
    assert_eq!(v["faces"][0]["sh"].as_array().unwrap().len(), 9);
    let (s, rgba) = get(&app, &format!("/api/photo/{id}/preview")).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(rgba.len(), 40 * 30 * 4);
    // 0.25 linear is sRGB 137.
    assert_eq!(&rgba[..4], &[137, 137, 137, 255]);
    let (s, maps) = get(&app, &format!("/api/photo/{id}/face/0/maps")).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(maps.len(), 15 * 15 * 88);
    let (s, _) = get(&app, &format!("/api/photo/{id}/face/1/maps")).await;
    assert_eq!(s, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn every_back_assumption_is_accepted_by_name_for_uploads_and_open_photos() {
    let app = app();
    // An authorized POST of `body` to `uri`: the status and the answer as JSON.
    let post = |uri: String, body: &'static str| {
        let app = app.clone();
        async move {
            let r = authed("POST", &uri).body(Body::from(body)).unwrap();
            let (s, b) = send(&app, r).await;
            (
                s,
                serde_json::from_slice::<Value>(&b).unwrap_or(Value::Null),
            )
        }
    };
    for back in relight::BackMode::ALL {
        let (s, v) = post(format!("/api/photo?back={}", back.name()), "FAKE 40 30").await;
        assert_eq!(s, StatusCode::OK, "{v}");
        assert_eq!(v["faces"][0]["back"].as_str(), Some(back.name()));
    }
    // An open photo estimated again under another assumption, without sending it again.
    let (s, v) = upload(&app, "FAKE 40 30").await;
    assert_eq!(s, StatusCode::OK);
    let id = v["id"].as_str().unwrap().to_string();
    assert_eq!(v["faces"][0]["back"].as_str(), Some("dark"));
    let (s, w) = post(format!("/api/photo/{id}/back?back=light"), "").await;
    assert_eq!(s, StatusCode::OK, "{w}");
    assert_eq!(w["id"].as_str(), Some(id.as_str()));
    assert_eq!(w["faces"][0]["back"].as_str(), Some("light"));
    assert_ne!(w["faces"][0]["sh"], v["faces"][0]["sh"]);
    let (s, b) = get(&app, &format!("/api/photo/{id}")).await;
    assert_eq!(s, StatusCode::OK);
    let kept: Value = serde_json::from_slice(&b).unwrap();
    assert_eq!(
        kept["faces"][0]["back"].as_str(),
        Some("light"),
        "the store keeps it"
    );
    let (s, _) = post("/api/photo/0123/back?back=light".into(), "").await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    let (s, _) = post(format!("/api/photo/{id}/back?back=bright"), "").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    let (s, v) = post("/api/photo?back=bright".into(), "FAKE 40 30").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    let msg = v["error"].as_str().unwrap();
    assert!(
        msg.contains("light") && msg.contains("bright") && !msg.contains('\n'),
        "{msg}"
    );
    // The shadows menu: by name on an upload and on an open photo, kept when a later call
    // changes only the back; a wrong name is one line.
    for shadows in relight::ShadowsMode::ALL {
        let (s, v) = post(
            format!("/api/photo?shadows={}", shadows.name()),
            "FAKE 40 30",
        )
        .await;
        assert_eq!(s, StatusCode::OK, "{v}");
        assert_eq!(v["shadows"].as_str(), Some(shadows.name()));
    }
    let (s, w) = post(format!("/api/photo/{id}/back?back=dark&shadows=hard"), "").await;
    assert_eq!(s, StatusCode::OK, "{w}");
    assert_eq!(w["shadows"].as_str(), Some("hard"));
    let (s, w) = post(format!("/api/photo/{id}/back?back=light"), "").await;
    assert_eq!(s, StatusCode::OK, "{w}");
    assert_eq!(
        (w["shadows"].as_str(), w["faces"][0]["back"].as_str()),
        (Some("hard"), Some("light"))
    );
    let (s, v) = post(format!("/api/photo/{id}/back?back=dark&shadows=on"), "").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    let msg = v["error"].as_str().unwrap();
    assert!(
        msg.contains("hard") && msg.contains("\"on\"") && !msg.contains('\n'),
        "{msg}"
    );
}

#[tokio::test]
async fn client_paths_never_reach_the_filesystem() {
    let app = app();
    for uri in [
        "/assets/..%2F..%2FCargo.toml",
        "/assets/../../Cargo.toml",
        "/assets/%2Fetc%2Fpasswd",
        "/api/photo/..%2F..%2Fetc%2Fpasswd/preview",
        "/api/photo/%2Fetc%2Fpasswd/face/0/maps",
    ] {
        let (s, b) = get(&app, uri).await;
        assert!(s == StatusCode::NOT_FOUND, "{uri}: {s}");
        assert!(
            !String::from_utf8_lossy(&b).contains("[package]")
                && !String::from_utf8_lossy(&b).contains("root:")
        );
    }
}

#[tokio::test]
async fn concurrent_uploads_are_safe() {
    let app = app_with(Limits {
        max_photos: 64,
        ..Limits::default()
    });
    let mut tasks = Vec::new();
    for i in 0..24u32 {
        let app = app.clone();
        tasks.push(tokio::spawn(async move {
            upload(&app, &format!("FAKE {} {}", 20 + i, 20)).await
        }));
    }
    let mut ids = std::collections::HashSet::new();
    for t in tasks {
        let (s, v) = t.await.unwrap();
        assert_eq!(s, StatusCode::OK);
        ids.insert(v["id"].as_str().unwrap().to_string());
    }
    assert_eq!(ids.len(), 24);
}

#[tokio::test]
async fn brush_export_and_hdr_round_trip() {
    let app = app();
    let (_, v) = upload(&app, "FAKE 64 64").await;
    let id = v["id"].as_str().unwrap().to_string();
    let sh = v["faces"][0]["sh"].clone();
    // A stroke over the left of the 32 × 32 face (window at 16, 16).
    let brush = serde_json::json!({
        "sh": sh,
        "strokes": [{ "points": [[22.0, 20.0], [22.0, 44.0]], "radius": 4.0, "factor": [1.5, 1.5, 1.5] }]
    });
    let r = authed("POST", &format!("/api/photo/{id}/face/0/brush"))
        .body(Body::from(brush.to_string()))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    let out: Value = serde_json::from_slice(&b).unwrap();
    assert!(
        out["sh"][3][0].as_f64().unwrap() < -0.01,
        "light moved to the left: {out}"
    );

    let bad = serde_json::json!({ "sh": [[1, 2]], "strokes": [] });
    let r = authed("POST", &format!("/api/photo/{id}/face/0/brush"))
        .body(Body::from(bad.to_string()))
        .unwrap();
    assert_eq!(send(&app, r).await.0, StatusCode::BAD_REQUEST);

    let r = authed("POST", &format!("/api/photo/{id}/face/0/export"))
        .body(Body::from(serde_json::json!({ "sh": sh }).to_string()))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK);
    assert!(b.starts_with(b"RELIT 64 64"));
    assert!(
        b.ends_with(b"Auto highlights true folds true"),
        "repair, highlights and folds default as in relight apply"
    );
    let r = authed("POST", &format!("/api/photo/{id}/face/0/export"))
        .body(Body::from(
            serde_json::json!({ "sh": sh, "repair": "off" }).to_string(),
        ))
        .unwrap();
    let (_, b) = send(&app, r).await;
    assert!(b.ends_with(b"Off highlights true folds true"));

    // The lighting file holds the map divided by the skin tint: `relight apply --intensity 1`
    // multiplies it back.
    let r = authed("POST", &format!("/api/photo/{id}/face/0/lighting"))
        .body(Body::from(serde_json::json!({ "sh": sh }).to_string()))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK);
    let parsed = relight::lighting::parse(std::str::from_utf8(&b).unwrap()).unwrap();
    let relight::lighting::LightingFile::Coefficients(c) = parsed else {
        panic!("not coefficients")
    };
    let c0 = sh[0][0].as_f64().unwrap() as f32;
    assert!((c.0[0][0] * 1.2 - c0).abs() < 1e-5 && (c.0[0][2] * 0.8 - c0).abs() < 1e-5);

    let r = authed(
        "POST",
        &format!("/api/photo/{id}/face/0/hdr?yaw=30&intensity=2"),
    )
    .body(Body::from("#?RADIANCE fake"))
    .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK);
    let out: Value = serde_json::from_slice(&b).unwrap();
    assert!((out["sh"][0][0].as_f64().unwrap() - 2.0).abs() < 1e-5);
    assert!(
        (out["sh"][3][0].as_f64().unwrap() - 0.5).abs() < 1e-5,
        "yaw 30° passed through"
    );
    let r = authed("POST", &format!("/api/photo/{id}/face/0/hdr?yaw=abc"))
        .body(Body::from("#?RADIANCE fake"))
        .unwrap();
    assert_eq!(send(&app, r).await.0, StatusCode::BAD_REQUEST);
}

/// The HDR environment presets embedded in the editor (web/hdr_presets.js) are the projections
/// of ../shared/data/hdr/pmndrs (CC0) by relight::lighting: recomputed here and compared, so the numbers
/// in the page cannot drift from the library. Regenerate with
/// `STUDIO_WRITE_PRESETS=1 cargo test -p relight-cli hdr_presets`.
#[test]
fn hdr_presets_are_the_projections_of_the_shared_hdris() {
    // Reference data (CC0, but not committed): skipped without it.
    let Some(dir) = relight_testdata::shared("data/hdr/pmndrs") else {
        return;
    };
    let mut js = String::from(
        "// Generated by `STUDIO_WRITE_PRESETS=1 cargo test -p relight-cli hdr_presets` from\n\
         // ../shared/data/hdr/pmndrs (Poly Haven, CC0, via @pmndrs/assets): each lat-long map\n\
         // projected by relight_sh::project::latlong_to_radiance (yaw 0, its own scale).\n\
         'use strict';\nconst HDR_PRESETS = {\n",
    );
    let mut computed = Vec::new();
    for name in HDR_NAMES {
        let sh =
            relight::lighting::environment_coefficients(&dir.join(format!("{name}.exr")), 0.0, 1.0)
                .unwrap();
        let rows: Vec<String> =
            sh.0.iter()
                .map(|r| format!("[{:.6}, {:.6}, {:.6}]", r[0], r[1], r[2]))
                .collect();
        js.push_str(&format!("  {name}: [{}],\n", rows.join(", ")));
        computed.push((name, sh));
    }
    js.push_str("};\n");
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/web/hdr_presets.js");
    if std::env::var_os("STUDIO_WRITE_PRESETS").is_some() {
        std::fs::write(path, &js).unwrap();
    }
    let embedded = super::assets::HDR_PRESETS_JS;
    for (name, sh) in computed {
        let line = embedded
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name}:")))
            .unwrap_or_else(|| panic!("preset {name} missing from web/hdr_presets.js"));
        let nums: Vec<f32> = line
            .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
            .filter_map(|t| t.parse().ok())
            .collect();
        assert_eq!(nums.len(), 27, "{name}: {line}");
        for (i, v) in sh.0.iter().flatten().enumerate() {
            assert!(
                (nums[i] - v).abs() <= 1e-5 * v.abs().max(1.0),
                "{name}[{i}]: {} vs {v}",
                nums[i]
            );
        }
    }
}

/// The HDRIs offered as presets.
const HDR_NAMES: &[&str] = &[
    "studio",
    "warehouse",
    "lobby",
    "apartment",
    "city",
    "park",
    "forest",
    "sunset",
    "dawn",
    "night",
];

#[tokio::test]
async fn the_favicon_needs_no_token_but_the_host_check_stays() {
    let app = app();
    let r = req("GET", "/favicon.ico", ()).body(Body::empty()).unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK);
    assert!(String::from_utf8_lossy(&b).contains("<svg"));
    let r = Request::builder()
        .uri("/favicon.ico")
        .header("host", "evil.example:40123")
        .body(Body::empty())
        .unwrap();
    assert_eq!(send(&app, r).await.0, StatusCode::FORBIDDEN);
    // Only that exact path: the rest still needs the token.
    for uri in [
        "/favicon.ico/../api/initial",
        "/favicon.icox",
        "/assets/favicon.ico",
    ] {
        let r = req("GET", uri, ()).body(Body::empty()).unwrap();
        assert_eq!(send(&app, r).await.0, StatusCode::UNAUTHORIZED, "{uri}");
    }
}

#[tokio::test]
async fn the_store_forgets_the_least_recently_used_and_keeps_the_initial_photo() {
    let app = app_with(Limits {
        max_photos: 3,
        ..Limits::default()
    });
    app.open_initial(b"FAKE 20 20".to_vec(), "start.png")
        .await
        .unwrap();
    let mut ids = Vec::new();
    for i in 0..5 {
        let (s, v) = upload(&app, &format!("FAKE {} 20", 20 + i)).await;
        assert_eq!(s, StatusCode::OK);
        ids.push(v["id"].as_str().unwrap().to_string());
        // The first upload is used all along (the page keeps editing it).
        let (s, _) = get(&app, &format!("/api/photo/{}", ids[0])).await;
        assert_eq!(s, StatusCode::OK, "upload {i}");
    }
    let (s, v) = get(&app, "/api/initial").await;
    assert_eq!(s, StatusCode::OK);
    let v: Value = serde_json::from_slice(&v).unwrap();
    assert_eq!(
        v["name"], "start",
        "the photo given on the command line is kept: {v}"
    );
    let (s, _) = get(&app, &format!("/api/photo/{}", ids[4])).await;
    assert_eq!(s, StatusCode::OK, "the newest is open");
    for old in &ids[1..4] {
        let (s, _) = get(&app, &format!("/api/photo/{old}")).await;
        assert_eq!(
            s,
            StatusCode::NOT_FOUND,
            "the least recently used are forgotten"
        );
    }
}

#[tokio::test]
async fn a_preview_can_be_rebuilt_larger_without_a_new_analysis() {
    let app = app();
    let r = authed("POST", "/api/photo?side=256")
        .body(Body::from("FAKE 1000 600"))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK);
    let v: Value = serde_json::from_slice(&b).unwrap();
    let id = v["id"].as_str().unwrap();
    assert_eq!(v["preview"]["factor"], 4);
    let r = authed("POST", &format!("/api/photo/{id}/resize?side=1000"))
        .body(Body::empty())
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    let w: Value = serde_json::from_slice(&b).unwrap();
    assert_eq!(w["id"], id);
    assert_eq!(w["preview"]["factor"], 1);
    assert_eq!(w["preview"]["width"], 1000);
    let (_, rgba) = get(&app, &format!("/api/photo/{id}/preview")).await;
    assert_eq!(rgba.len(), 1000 * 600 * 4);
    let (_, maps) = get(&app, &format!("/api/photo/{id}/face/0/maps")).await;
    assert_eq!(maps.len(), 300 * 300 * 88);
    let r = authed("POST", "/api/photo/0123/resize?side=1000")
        .body(Body::empty())
        .unwrap();
    assert_eq!(send(&app, r).await.0, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn exports_are_named_after_the_photo_and_lighting_files_load_back() {
    let app = app();
    let r = authed("POST", "/api/photo?name=My%20Portrait%20%22x%22.jpg")
        .body(Body::from("FAKE 64 64"))
        .unwrap();
    let (_, b) = send(&app, r).await;
    let v: Value = serde_json::from_slice(&b).unwrap();
    let id = v["id"].as_str().unwrap().to_string();
    let mut sh = v["faces"][0]["sh"].clone();
    sh[3] = serde_json::json!([0.1, -0.2, 0.3]);
    let res = app
        .router()
        .oneshot(
            authed("POST", &format!("/api/photo/{id}/face/0/export"))
                .body(Body::from(serde_json::json!({ "sh": sh }).to_string()))
                .unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(
        res.headers()["content-disposition"],
        "attachment; filename=\"My_Portrait__x_-relit.png\""
    );
    let res = app
        .router()
        .oneshot(
            authed("POST", &format!("/api/photo/{id}/face/0/lighting"))
                .body(Body::from(serde_json::json!({ "sh": sh }).to_string()))
                .unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(
        res.headers()["content-disposition"],
        "attachment; filename=\"My_Portrait__x_-lighting.json\""
    );
    let file = axum::body::to_bytes(res.into_body(), usize::MAX)
        .await
        .unwrap();
    // Loaded back, the file gives the map it was exported from (times the tint it was divided by).
    let r = authed("POST", &format!("/api/photo/{id}/face/0/light"))
        .body(Body::from(file))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    let back: Value = serde_json::from_slice(&b).unwrap();
    for i in 0..9 {
        for c in 0..3 {
            let (x, y) = (
                back["sh"][i][c].as_f64().unwrap(),
                sh[i][c].as_f64().unwrap(),
            );
            assert!((x - y).abs() < 1e-5, "{i} {c}: {x} vs {y}");
        }
    }
    // Lights in a file are resolved too; a path to an HDR is never followed.
    let lights = r#"{"version": 1, "lights": [{"type": "directional", "direction": [0, 0, 1], "intensity": 1}]}"#;
    let r = authed("POST", &format!("/api/photo/{id}/face/0/light"))
        .body(Body::from(lights))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    let env = r#"{"version": 1, "environment": {"path": "/etc/passwd"}}"#;
    let r = authed("POST", &format!("/api/photo/{id}/face/0/light"))
        .body(Body::from(env))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert!(String::from_utf8_lossy(&b).contains("load that HDR itself"));
    let r = authed("POST", &format!("/api/photo/{id}/face/0/light"))
        .body(Body::from("not json"))
        .unwrap();
    assert_eq!(send(&app, r).await.0, StatusCode::BAD_REQUEST);
}

#[tokio::test]
async fn every_edited_face_is_exported_at_once() {
    let app = app();
    let (_, v) = upload(&app, "FAKE 64 64").await;
    let id = v["id"].as_str().unwrap().to_string();
    let sh = v["faces"][0]["sh"].clone();
    let post = |body: Value| {
        authed("POST", &format!("/api/photo/{id}/export"))
            .body(Body::from(body.to_string()))
            .unwrap()
    };
    let (s, b) = send(
        &app,
        post(serde_json::json!({ "faces": [{ "face": 0, "sh": sh }], "repair": "off" })),
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    assert!(
        String::from_utf8_lossy(&b).contains("[0:1.7724538] Off"),
        "{}",
        String::from_utf8_lossy(&b)
    );
    // No face edited: the photo as it is (an empty list).
    let (s, b) = send(&app, post(serde_json::json!({ "faces": [] }))).await;
    assert_eq!(s, StatusCode::OK);
    assert!(String::from_utf8_lossy(&b).contains("[] Auto highlights true folds true"));
    // The highlights and folds as `relight apply --highlights scale --folds off`.
    let (s, b) = send(
        &app,
        post(serde_json::json!({ "faces": [], "highlights": "scale", "folds": "off" })),
    )
    .await;
    assert_eq!(s, StatusCode::OK);
    assert!(String::from_utf8_lossy(&b).contains("[] Auto highlights false folds false"));
    for (body, status) in [
        (
            serde_json::json!({ "faces": [{ "face": 0, "sh": sh }, { "face": 0, "sh": sh }] }),
            StatusCode::BAD_REQUEST,
        ),
        (
            serde_json::json!({ "faces": [{ "face": 3, "sh": sh }] }),
            StatusCode::NOT_FOUND,
        ),
        (
            serde_json::json!({ "faces": [{ "sh": sh }] }),
            StatusCode::BAD_REQUEST,
        ),
        (
            serde_json::json!({ "faces": [{ "face": 0, "sh": [[1]] }] }),
            StatusCode::BAD_REQUEST,
        ),
        (serde_json::json!({ "sh": sh }), StatusCode::BAD_REQUEST),
        (
            serde_json::json!({ "faces": [], "repair": "maybe" }),
            StatusCode::BAD_REQUEST,
        ),
        (
            serde_json::json!({ "faces": [], "highlights": "remove" }),
            StatusCode::BAD_REQUEST,
        ),
        (
            serde_json::json!({ "faces": [], "folds": 1 }),
            StatusCode::BAD_REQUEST,
        ),
    ] {
        let (s, b) = send(&app, post(body.clone())).await;
        assert_eq!(s, status, "{body}: {}", String::from_utf8_lossy(&b));
        let e: Value = serde_json::from_slice(&b).unwrap();
        assert!(
            e["error"].as_str().is_some_and(|m| !m.contains('\n')),
            "{e}"
        );
    }
}

fn header_u32(h: &axum::http::HeaderMap, k: &str) -> u32 {
    h[k].to_str().unwrap().parse().unwrap()
}

#[tokio::test]
async fn a_view_is_the_preview_cut_out_and_full_resolution_at_factor_1() {
    let app = app_with(Limits {
        max_upload_bytes: 4096,
        max_pixels: 1_000_000,
        preview_side: 256,
        ..Limits::default()
    });
    let (_, v) = upload(&app, "FAKE 1000 600").await;
    let id = v["id"].as_str().unwrap().to_string();
    assert_eq!(v["preview"]["factor"], 4);
    let view = |q: String| {
        let app = app.clone();
        let id = id.clone();
        async move {
            let res = app
                .router()
                .oneshot(
                    authed("GET", &format!("/api/photo/{id}/view?{q}"))
                        .body(Body::empty())
                        .unwrap(),
                )
                .await
                .unwrap();
            let (status, h) = (res.status(), res.headers().clone());
            let b = axum::body::to_bytes(res.into_body(), usize::MAX)
                .await
                .unwrap()
                .to_vec();
            (status, h, b)
        }
    };
    // The whole photo at the preview's factor: the preview's bytes, then face 0's maps.
    let (s, h, b) = view("x=0&y=0&w=1000&h=600&factor=4".into()).await;
    assert_eq!(s, StatusCode::OK);
    let (_, rgba) = get(&app, &format!("/api/photo/{id}/preview")).await;
    let (_, maps) = get(&app, &format!("/api/photo/{id}/face/0/maps")).await;
    assert_eq!(
        (header_u32(&h, "x-width"), header_u32(&h, "x-height")),
        (250, 150)
    );
    assert_eq!(&b[..rgba.len()], &rgba[..]);
    assert_eq!(&b[rgba.len() + 16..], &maps[..]);
    // A part at full resolution: 1 pixel per photo pixel, the face's window cut to it.
    let (s, h, b) = view("x=450&y=250&w=200&h=100&factor=1".into()).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(
        (header_u32(&h, "x-width"), header_u32(&h, "x-height")),
        (200, 100)
    );
    assert_eq!(
        (
            header_u32(&h, "x-x0"),
            header_u32(&h, "x-y0"),
            header_u32(&h, "x-factor")
        ),
        (450, 250, 1)
    );
    let n = 200 * 100 * 4;
    let win: Vec<u32> = (0..4)
        .map(|i| u32::from_le_bytes(b[n + 4 * i..n + 4 * i + 4].try_into().unwrap()))
        .collect();
    // The face's window is 300 × 300 at 350, 150: all of the view.
    assert_eq!(win, [0, 0, 200, 100]);
    assert_eq!(b.len(), n + 16 + 200 * 100 * 88);
    // Limits: factor past the preview's, numbers, sizes, an unknown photo.
    for (q, status) in [
        ("x=0&y=0&w=10&h=10&factor=5", StatusCode::BAD_REQUEST),
        ("x=0&y=0&w=10&h=10&factor=0", StatusCode::BAD_REQUEST),
        ("x=-1&y=0&w=10&h=10&factor=1", StatusCode::BAD_REQUEST),
        ("x=0&y=0&w=ten&h=10&factor=1", StatusCode::BAD_REQUEST),
        ("x=0&y=0&w=10&factor=1", StatusCode::BAD_REQUEST),
        ("x=0&y=0&w=1001&h=10&factor=1", StatusCode::BAD_REQUEST),
        ("x=1000&y=0&w=1&h=10&factor=1", StatusCode::BAD_REQUEST),
    ] {
        let (s, _, b) = view(q.into()).await;
        assert_eq!(s, status, "{q}: {}", String::from_utf8_lossy(&b));
    }
    let (s, _) = get(&app, "/api/photo/00ff/view?x=0&y=0&w=1&h=1&factor=1").await;
    assert_eq!(s, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn a_view_larger_than_a_4k_screen_is_refused() {
    let app = app_with(Limits {
        max_upload_bytes: 4096,
        max_pixels: 50_000_000,
        preview_side: 2048,
        ..Limits::default()
    });
    let (_, v) = upload(&app, "FAKE 5000 100").await;
    let id = v["id"].as_str().unwrap();
    let (s, b) = get(
        &app,
        &format!("/api/photo/{id}/view?x=0&y=0&w=5000&h=100&factor=1"),
    )
    .await;
    assert_eq!(
        s,
        StatusCode::PAYLOAD_TOO_LARGE,
        "{}",
        String::from_utf8_lossy(&b)
    );
    let (s, _) = get(
        &app,
        &format!("/api/photo/{id}/view?x=0&y=0&w=4000&h=100&factor=1"),
    )
    .await;
    assert_eq!(s, StatusCode::OK);
}

/// `POST /api/photo/{id}/region?{q}`.
fn region_request(id: &str, q: &str) -> Request<Body> {
    authed("POST", &format!("/api/photo/{id}/region?{q}"))
        .body(Body::empty())
        .unwrap()
}

#[tokio::test]
async fn the_region_is_the_librarys_default_until_asked_and_bad_names_are_refused() {
    let app = app();
    let (_, v) = upload(&app, "FAKE 64 64").await;
    let id = v["id"].as_str().unwrap().to_string();
    let default = relight::AnalyzeOptions::default().region.name();
    assert_eq!(v["region"], default);
    assert_eq!(v["default_region"], default);
    assert_eq!(v["regions"].as_array().unwrap().len(), 3);
    let post = |q: &str| region_request(&id, q);
    let (s, b) = send(&app, post("region=head")).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    let h: Value = serde_json::from_slice(&b).unwrap();
    assert_eq!(
        (h["region"].as_str(), h["id"].as_str()),
        (Some("head"), Some(id.as_str()))
    );
    let (s, b) = send(&app, post("region=nose")).await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert!(String::from_utf8_lossy(&b).contains("face, head or person"));
    // An upload can ask for one too.
    let r = authed("POST", "/api/photo?region=person")
        .body(Body::from("FAKE 64 64"))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(
        serde_json::from_slice::<Value>(&b).unwrap()["region"],
        "person"
    );
}

#[tokio::test]
async fn a_quick_upload_is_the_face_without_planes_until_completed() {
    let app = app();
    let r = authed("POST", "/api/photo?quick=1&region=head")
        .body(Body::from("FAKE 64 64"))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    let v: Value = serde_json::from_slice(&b).unwrap();
    assert_eq!(
        (v["region"].as_str(), v["complete"].as_bool()),
        (Some("face"), Some(false))
    );
    let id = v["id"].as_str().unwrap().to_string();
    // Its planes are there, zero (no highlight to re-render, no fold bound, no local mean).
    let (s, maps) = get(&app, &format!("/api/photo/{id}/face/0/maps")).await;
    assert_eq!(s, StatusCode::OK);
    let window = v["faces"][0]["window"].as_array().unwrap();
    let texels = (window[2].as_u64().unwrap() * window[3].as_u64().unwrap()) as usize;
    assert_eq!(maps.len(), texels * 22 * 4);
    // Completing it with the face region too gives the planes; the same id, same estimate.
    let post = |q: &str| region_request(&id, q);
    let (s, b) = send(&app, post("region=face")).await;
    assert_eq!(s, StatusCode::OK, "{}", String::from_utf8_lossy(&b));
    let c: Value = serde_json::from_slice(&b).unwrap();
    assert_eq!(
        (
            c["region"].as_str(),
            c["complete"].as_bool(),
            c["id"].as_str()
        ),
        (Some("face"), Some(true), Some(id.as_str()))
    );
    assert_eq!(c["faces"][0]["sh"], v["faces"][0]["sh"]);
    let (s, b) = send(&app, post("region=head")).await;
    assert_eq!(s, StatusCode::OK);
    let h: Value = serde_json::from_slice(&b).unwrap();
    assert_eq!(
        (h["region"].as_str(), h["complete"].as_bool()),
        (Some("head"), Some(true))
    );
    // A full upload is complete at once; a bad value is refused.
    let (_, f) = upload(&app, "FAKE 64 64").await;
    assert_eq!(f["complete"].as_bool(), Some(true));
    let r = authed("POST", "/api/photo?quick=yes")
        .body(Body::from("FAKE 64 64"))
        .unwrap();
    let (s, b) = send(&app, r).await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert!(String::from_utf8_lossy(&b).contains("quick must be 0 or 1"));
}
