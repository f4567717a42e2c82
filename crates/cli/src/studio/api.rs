//! The studio's API: uploads in, coefficients and textures out.
//!
//! | route | body → answer |
//! | --- | --- |
//! | `POST /api/photo?back=dark&shadows=off&side=N&name=F` | photo bytes → faces, their estimated coefficients (eq. 16) and the preview size |
//! | `GET /api/initial` | the photo given on the command line (as above) or `null` |
//! | `GET /api/photo/{id}` | an open photo (as above; a page reloaded finds its photo again) |
//! | `POST /api/photo/{id}/resize?side=N` | the preview rebuilt at another size (the window grew) → as above |
//! | `GET /api/photo/{id}/preview` | the photo at preview size, 8-bit sRGB RGBA |
//! | `GET /api/photo/{id}/face/{n}/maps` | normals and mask over the face's preview window, f32 RGBA, then the skin and highlight planes, then the folds' crease and feature guides, the albedo bound's local mean and the shadows' plane (f32 RGBA each) |
//! | `GET /api/photo/{id}/face/{n}/shadows` | the face's occlusion grid (f32: columns, rows, azimuths, penumbra, least share, then each cell's 9 hidden transfer coefficients, then each cell's horizon angles); empty with shadows off |
//! | `POST /api/photo/{id}/face/{n}/brush` | `{sh, strokes}` → `{sh}` (regularized least squares) |
//! | `POST /api/photo/{id}/face/{n}/reference?keep=none` | another face photo → `{sh}` (eq. 13) |
//! | `POST /api/photo/{id}/face/{n}/hdr?yaw=0&intensity=auto` | .hdr / .exr → `{sh}` |
//! | `POST /api/photo/{id}/face/{n}/export` | `{sh, repair, highlights, folds}` → the relit photo at full resolution (eq. 8 / 13, `relight apply`'s code) |
//! | `POST /api/photo/{id}/export` | `{faces: [{face, sh}], repair, highlights, folds}` → the photo with every listed face relit (as `relight apply --face all` relights each face) |
//! | `POST /api/photo/{id}/region?region=head` | the maps of another region (`--region face\|head\|person`) → as `GET /api/photo/{id}` |
//! | `POST /api/photo/{id}/back?back=light&shadows=hard` | the faces estimated again under another back assumption (§6), with or without their own shadows (`shadows` not given: as they were) → as `GET /api/photo/{id}` |
//! | `GET /api/photo/{id}/view?x=&y=&w=&h=&factor=` | a part of the photo at reduction `factor` (1: full resolution, for 100 %), 8-bit sRGB RGBA, then each face's window (4 × u32), normals + mask, skin, highlights, the folds' crease and feature guides, the albedo bound's local mean and the shadows' plane over it (f32) |
//! | `POST /api/photo/{id}/face/{n}/lighting` | `{sh}` → the lighting file (`relight apply PHOTO FILE --intensity 1` gives the same photo) |
//! | `POST /api/photo/{id}/face/{n}/light` | a lighting file → `{sh}`, as `relight apply PHOTO FILE --intensity 1` lights the face |
//!
//! Heavy work runs on the blocking pool so concurrent requests don't stall the server. Ids are
//! random and only ever map keys; nothing from a client becomes a path.

use std::collections::HashMap;
use std::sync::Arc;

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::{json, Value};

use relight::brush::{self, Stroke};
use relight::{BackMode, RelightRegion, RepairMode, ShRgb, ShadowsMode, SH_COUNT};

use super::engine::{Analysis, AnalyzeOptions, Engine, ExportOptions, KeepLook, StudioError};
use super::preview::{self, FacePreview};
use super::store::{safe_stem, Entry};
use super::App;

impl IntoResponse for StudioError {
    fn into_response(self) -> Response {
        let status = self.status();
        (status, Json(json!({ "error": self.to_string() }))).into_response()
    }
}

type ApiResult<T> = Result<T, StudioError>;

/// The API routes (the security layer is added by [`App::router`]).
pub fn routes() -> Router<App> {
    Router::new()
        .route("/api/initial", get(initial))
        .route("/api/photo", post(upload_photo))
        .route("/api/photo/{id}", get(photo_info))
        .route("/api/photo/{id}/resize", post(resize))
        .route("/api/photo/{id}/region", post(region))
        .route("/api/photo/{id}/back", post(back))
        .route("/api/photo/{id}/view", get(view))
        .route("/api/photo/{id}/export", post(export_faces))
        .route("/api/photo/{id}/preview", get(preview_rgba))
        .route("/api/photo/{id}/face/{n}/maps", get(face_maps))
        .route("/api/photo/{id}/face/{n}/shadows", get(face_shadows))
        .route("/api/photo/{id}/face/{n}/brush", post(brush_solve))
        .route("/api/photo/{id}/face/{n}/reference", post(reference))
        .route("/api/photo/{id}/face/{n}/hdr", post(hdr))
        .route("/api/photo/{id}/face/{n}/export", post(export))
        .route("/api/photo/{id}/face/{n}/lighting", post(lighting))
        .route("/api/photo/{id}/face/{n}/light", post(load_light))
}

fn body(b: Result<Bytes, BytesRejection>, limit: usize) -> ApiResult<Bytes> {
    match b {
        Ok(b) if b.is_empty() => Err(StudioError::BadInput("the upload is empty".into())),
        Ok(b) => Ok(b),
        Err(BytesRejection::FailedToBufferBody(_)) => Err(StudioError::TooLarge(format!(
            "the upload is larger than the limit of {} MiB",
            limit / (1024 * 1024)
        ))),
        Err(e) => Err(StudioError::BadInput(format!(
            "cannot read the upload: {e}"
        ))),
    }
}

/// `back`: a back assumption by name. Dark when not given, like `relight apply`: a lighting
/// file exported from the studio then reproduces the preview through `relight apply` (which
/// uses dark by default).
fn back_of(q: &HashMap<String, String>) -> ApiResult<BackMode> {
    match q.get("back") {
        None => Ok(BackMode::Dark),
        Some(s) => BackMode::from_name(s).ok_or_else(|| {
            let names: Vec<&str> = BackMode::ALL.iter().map(|m| m.name()).collect();
            StudioError::BadInput(format!(
                "back must be one of {}, not {s:?}",
                names.join(", ")
            ))
        }),
    }
}

/// `shadows`: off, soft or hard (`relight apply --shadows`); `None` when not given.
fn shadows_of(q: &HashMap<String, String>) -> ApiResult<Option<ShadowsMode>> {
    q.get("shadows")
        .map(|s| {
            ShadowsMode::from_name(s).ok_or_else(|| {
                let names: Vec<&str> = ShadowsMode::ALL.iter().map(|m| m.name()).collect();
                StudioError::BadInput(format!(
                    "shadows must be one of {}, not {s:?}",
                    names.join(", ")
                ))
            })
        })
        .transpose()
}

fn options(app: &App, q: &HashMap<String, String>) -> ApiResult<AnalyzeOptions> {
    let back = back_of(q)?;
    let quick = match q.get("quick").map(String::as_str) {
        None | Some("0") => false,
        Some("1") => true,
        Some(s) => {
            return Err(StudioError::BadInput(format!(
                "quick must be 0 or 1, not {s:?}"
            )))
        }
    };
    Ok(AnalyzeOptions {
        max_pixels: app.limits.max_pixels,
        max_side: app.limits.max_side,
        back,
        region: region_of(q)?,
        shadows: shadows_of(q)?.unwrap_or_default(),
        quick,
    })
}

/// `region`: face, head or person (`relight apply --region`); the library's default when not
/// given.
fn region_of(q: &HashMap<String, String>) -> ApiResult<RelightRegion> {
    match q.get("region") {
        None => Ok(relight::AnalyzeOptions::default().region),
        Some(s) => RelightRegion::from_name(s).ok_or_else(|| {
            StudioError::BadInput(format!("region must be face, head or person, not {s:?}"))
        }),
    }
}

/// Runs CPU work off the async threads; a panic inside becomes a 500, not a dead server.
async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> ApiResult<T> + Send + 'static,
) -> ApiResult<T> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| StudioError::Internal(format!("a worker failed: {e}")))?
}

fn new_id() -> ApiResult<String> {
    let mut b = [0u8; 16];
    getrandom::fill(&mut b).map_err(|e| StudioError::Internal(format!("no randomness: {e}")))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// Analyses `bytes` (one library call), builds the preview and keeps both under the name
/// `name` (a file name; its safe stem names the exports); returns the id.
pub async fn analyze_and_store(app: &App, bytes: Vec<u8>, name: &str) -> ApiResult<String> {
    let opts = AnalyzeOptions {
        max_pixels: app.limits.max_pixels,
        max_side: app.limits.max_side,
        back: BackMode::Dark,
        region: relight::AnalyzeOptions::default().region,
        shadows: ShadowsMode::Off,
        quick: false,
    };
    store_analysis(app, bytes.into(), opts, app.limits.preview_side, name).await
}

/// The preview's longest side the page asks for (`side`, its canvas in device pixels): at most
/// the server's limit, at least 256; the limit when not given.
fn preview_side(app: &App, q: &HashMap<String, String>) -> ApiResult<u32> {
    let max = app.limits.preview_side;
    match q.get("side") {
        None => Ok(max),
        Some(s) => s
            .parse::<u32>()
            .map(|v| v.clamp(256.min(max), max))
            .map_err(|_| StudioError::BadInput(format!("side must be a whole number, not {s:?}"))),
    }
}

async fn store_analysis(
    app: &App,
    bytes: Bytes,
    opts: AnalyzeOptions,
    side: u32,
    name: &str,
) -> ApiResult<String> {
    let engine = app.engine.clone();
    let name = safe_stem(name);
    let entry = blocking(move || {
        let analysis = engine.analyze(&bytes, &opts)?;
        if analysis.faces.is_empty() {
            return Err(StudioError::NoFace);
        }
        let preview = preview::build(&analysis, side);
        Ok(Entry {
            analysis: Arc::new(analysis),
            preview,
            name,
        })
    })
    .await?;
    let id = new_id()?;
    app.store.insert(id.clone(), entry);
    Ok(id)
}

fn sh_json(sh: &ShRgb) -> Value {
    json!(sh.0)
}

fn photo_json(id: &str, e: &Entry) -> Value {
    let a = &e.analysis;
    let faces: Vec<Value> = a
        .faces
        .iter()
        .zip(&e.preview.faces)
        .map(|(f, p)| {
            json!({
                "bbox": f.bbox,
                "sh": sh_json(&f.sh),
                "pixels": f.pixels,
                "residual": f.residual,
                "back": f.back,
                "light_direction": f.light_direction,
                "tint": f.tint,
                "level": f.level,
                "max_albedo": f.max_albedo,
                "window": p.window,
                "shadows": f.shadows.as_ref().map(|s| s.mode.name()),
            })
        })
        .collect();
    let regions: Vec<Value> = RelightRegion::ALL
        .iter()
        .map(|r| json!({ "name": r.name(), "describe": r.describe() }))
        .collect();
    json!({
        "id": id,
        "name": e.name,
        "region": a.region.name(),
        "shadows": a.shadows.name(),
        "complete": a.complete,
        "default_region": relight::AnalyzeOptions::default().region.name(),
        "regions": regions,
        "width": a.width,
        "height": a.height,
        "preview": { "width": e.preview.width, "height": e.preview.height, "factor": e.preview.factor },
        "faces": faces,
    })
}

fn entry(app: &App, id: &str) -> ApiResult<Arc<Entry>> {
    app.store
        .get(id)
        .ok_or_else(|| StudioError::NotFound("this photo is no longer open: open it again".into()))
}

fn face_of(e: &Entry, n: usize) -> ApiResult<&FacePreview> {
    e.preview
        .faces
        .get(n)
        .ok_or_else(|| StudioError::NotFound(format!("the photo has no face {n}")))
}

async fn initial(State(app): State<App>) -> ApiResult<Json<Value>> {
    Ok(Json(match app.store.initial() {
        Some(id) => photo_json(&id, &*entry(&app, &id)?),
        None => Value::Null,
    }))
}

async fn upload_photo(
    State(app): State<App>,
    Query(q): Query<HashMap<String, String>>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Json<Value>> {
    let opts = options(&app, &q)?;
    let side = preview_side(&app, &q)?;
    let bytes = body(b, app.limits.max_upload_bytes)?;
    let name = q.get("name").map(String::as_str).unwrap_or("photo");
    let id = store_analysis(&app, bytes, opts, side, name).await?;
    Ok(Json(photo_json(&id, &*entry(&app, &id)?)))
}

async fn photo_info(State(app): State<App>, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    Ok(Json(photo_json(&id, &*entry(&app, &id)?)))
}

/// The preview of an open photo at another size (`side`, as for an upload): the page asks when
/// its window grew past the preview it has. The analysis is shared, not redone.
async fn resize(
    State(app): State<App>,
    Path(id): Path<String>,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Json<Value>> {
    let side = preview_side(&app, &q)?;
    let e = entry(&app, &id)?;
    let analysis = e.analysis.clone();
    let name = e.name.clone();
    let next = blocking(move || {
        let preview = preview::build(&analysis, side);
        Ok(Entry {
            analysis,
            preview,
            name,
        })
    })
    .await?;
    replace_entry(&app, &id, next)
}

/// Puts `next` in the store in place of the open photo `id` and answers with the photo's JSON;
/// not found when the photo was closed (evicted) meanwhile.
fn replace_entry(app: &App, id: &str, next: Entry) -> ApiResult<Json<Value>> {
    if !app.store.replace(id, next) {
        return Err(StudioError::NotFound(
            "this photo is no longer open: open it again".into(),
        ));
    }
    Ok(Json(photo_json(id, &*entry(app, id)?)))
}

/// The open photo with the maps of another region around each face (the analysis reused: no
/// new estimate; a head or person region adds one person matte).
async fn region(
    State(app): State<App>,
    Path(id): Path<String>,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Json<Value>> {
    let region = region_of(&q)?;
    let e = entry(&app, &id)?;
    if e.analysis.region != region || !e.analysis.complete {
        return reanalyzed(&app, &id, &e, move |engine, a| {
            engine.with_region(a, region)
        })
        .await;
    }
    Ok(Json(photo_json(&id, &*entry(&app, &id)?)))
}

/// The open photo `id` (its entry `e`) with the analysis `redo` makes of its analysis, the
/// preview rebuilt at the same reduction; answered as `GET /api/photo/{id}`.
async fn reanalyzed(
    app: &App,
    id: &str,
    e: &Entry,
    redo: impl FnOnce(&dyn Engine, &Analysis) -> Result<Analysis, StudioError> + Send + 'static,
) -> ApiResult<Json<Value>> {
    let analysis = e.analysis.clone();
    let name = e.name.clone();
    let k = e.preview.factor;
    let engine = app.engine.clone();
    let next = blocking(move || {
        let analysis = Arc::new(redo(&*engine, &analysis)?);
        let (w, h) = preview::size_at(&analysis, k);
        let preview = preview::build_rect(&analysis, k, [0, 0, w, h]);
        Ok(Entry {
            analysis,
            preview,
            name,
        })
    })
    .await?;
    replace_entry(app, id, next)
}

/// The open photo's faces estimated again under another back assumption (§6) and with or
/// without their own shadows: the page's "light behind the head" and "shadows" menus, for a
/// photo given on the command line or found again after a reload as for an upload (the photo is
/// not sent again).
async fn back(
    State(app): State<App>,
    Path(id): Path<String>,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Json<Value>> {
    let back = back_of(&q)?;
    let e = entry(&app, &id)?;
    let shadows = shadows_of(&q)?.unwrap_or(e.analysis.shadows);
    reanalyzed(&app, &id, &e, move |engine, a| {
        engine.reestimate(a, back, shadows)
    })
    .await
}

/// The largest view, in pixels a side and in all (a 4K screen at 100 % is 8.3 megapixels).
const MAX_VIEW_SIDE: u32 = 4096;
const MAX_VIEW_PIXELS: u64 = 4096 * 4096;

fn whole(q: &HashMap<String, String>, key: &str, min: u32, max: u32) -> ApiResult<u32> {
    let s = q
        .get(key)
        .ok_or_else(|| StudioError::BadInput(format!("{key} is missing")))?;
    let v: u32 = s
        .parse()
        .map_err(|_| StudioError::BadInput(format!("{key} must be a whole number, not {s:?}")))?;
    if v < min || v > max {
        return Err(StudioError::BadInput(format!(
            "{key} must be between {min} and {max}, not {v}"
        )));
    }
    Ok(v)
}

/// A part of the photo for the view at 100 % (or any zoom past the preview's resolution):
/// `x, y, w, h` in full-resolution pixels, `factor` the reduction (1 = the photo's own pixels,
/// at most the preview's). The same pixels and maps the whole preview would have at that
/// factor, cut out, so the shader draws them exactly as the export relights them.
async fn view(
    State(app): State<App>,
    Path(id): Path<String>,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Response> {
    let e = entry(&app, &id)?;
    let a = e.analysis.clone();
    let k = whole(&q, "factor", 1, e.preview.factor.max(1))?;
    let x = whole(&q, "x", 0, a.width.saturating_sub(1))?;
    let y = whole(&q, "y", 0, a.height.saturating_sub(1))?;
    let w = whole(&q, "w", 1, a.width)?;
    let h = whole(&q, "h", 1, a.height)?;
    let rect = [
        x / k,
        y / k,
        (x + w).min(a.width).div_ceil(k),
        (y + h).min(a.height).div_ceil(k),
    ];
    let (vw, vh) = (rect[2] - rect[0], rect[3] - rect[1]);
    if vw > MAX_VIEW_SIDE || vh > MAX_VIEW_SIDE || u64::from(vw) * u64::from(vh) > MAX_VIEW_PIXELS {
        return Err(StudioError::TooLarge(format!(
            "a view is at most {MAX_VIEW_SIDE} pixels a side and {MAX_VIEW_PIXELS} in all, not {vw}×{vh}"
        )));
    }
    let v = blocking(move || Ok(preview::build_rect(&a, k, rect))).await?;
    let mut out = v.rgba;
    for f in &v.faces {
        for w in f.window {
            out.extend_from_slice(&w.to_le_bytes());
        }
        face_planes(f, &mut out);
    }
    let mut res = binary(out, v.width, v.height);
    let hd = res.headers_mut();
    for (k, val) in [
        ("x-x0", v.origin[0]),
        ("x-y0", v.origin[1]),
        ("x-factor", v.factor),
        ("x-faces", v.faces.len() as u32),
    ] {
        hd.insert(
            header::HeaderName::from_static(k),
            header::HeaderValue::from(val),
        );
    }
    Ok(res)
}

fn binary(bytes: Vec<u8>, w: u32, h: u32) -> Response {
    (
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_string()),
            (header::HeaderName::from_static("x-width"), w.to_string()),
            (header::HeaderName::from_static("x-height"), h.to_string()),
        ],
        bytes,
    )
        .into_response()
}

async fn preview_rgba(State(app): State<App>, Path(id): Path<String>) -> ApiResult<Response> {
    let e = entry(&app, &id)?;
    Ok(binary(
        e.preview.rgba.clone(),
        e.preview.width,
        e.preview.height,
    ))
}

async fn face_maps(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
) -> ApiResult<Response> {
    let e = entry(&app, &id)?;
    let f = face_of(&e, n)?;
    let mut out = Vec::with_capacity(f.texels.len() * 88);
    face_planes(f, &mut out);
    Ok(binary(out, f.window[2], f.window[3]))
}

/// A face's occlusion grid for the preview's shadows ([`relight::ShadowPlanes`]), little-endian
/// f32: its columns, rows and azimuths, the hard light's penumbra and the least share the ratio
/// divides by, then each cell's hidden transfer `O` (9 floats), then each cell's horizon angles
/// (one per azimuth); nothing for a face without shadows.
async fn face_shadows(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
) -> ApiResult<Response> {
    let e = entry(&app, &id)?;
    face_of(&e, n)?;
    let mut out = Vec::new();
    if let Some(s) = &e.analysis.faces[n].shadows {
        let (cols, rows) = s.cells;
        let head = [
            cols as f32,
            rows as f32,
            s.azimuths as f32,
            s.penumbra,
            s.least_visible,
        ];
        out.reserve(4 * (head.len() + s.occlusion.len() * SH_COUNT + s.horizons.len()));
        for v in head
            .iter()
            .chain(s.occlusion.iter().flatten())
            .chain(&s.horizons)
        {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    let (cols, rows) = e.analysis.faces[n]
        .shadows
        .as_ref()
        .map_or((0, 0), |s| s.cells);
    Ok(binary(out, cols as u32, rows as u32))
}

/// A face's preview planes as `/maps` and `/view` send them, little-endian f32: the texels
/// (4 floats each), the skin and the highlight planes (1 float each), the folds' crease and
/// feature guides, the albedo bound's local mean and the shadows' plane (4 floats each).
fn face_planes(f: &FacePreview, out: &mut Vec<u8>) {
    let floats = |out: &mut Vec<u8>, v: &[f32]| {
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
    };
    f.texels.iter().for_each(|t| floats(out, t));
    floats(out, &f.skin);
    floats(out, &f.highlights);
    f.crease
        .iter()
        .chain(&f.feature)
        .chain(&f.local)
        .chain(&f.shade)
        .for_each(|t| floats(out, t));
}

/// Coefficients from JSON: 9 rows of 3 finite numbers.
fn parse_sh(v: &Value) -> ApiResult<ShRgb> {
    let rows: Vec<[f32; 3]> = serde_json::from_value(v.clone())
        .map_err(|_| StudioError::BadInput("sh must be 9 rows of [r, g, b]".into()))?;
    if rows.len() != SH_COUNT {
        return Err(StudioError::BadInput(
            "sh must be 9 rows of [r, g, b]".into(),
        ));
    }
    let mut sh = ShRgb::ZERO;
    for (o, r) in sh.0.iter_mut().zip(rows) {
        *o = r;
    }
    if !sh.is_finite() || sh.0.iter().flatten().any(|v| v.abs() > 1e6) {
        return Err(StudioError::BadInput(
            "sh has non-finite or huge values".into(),
        ));
    }
    Ok(sh)
}

fn json_body(b: Result<Bytes, BytesRejection>, limit: usize) -> ApiResult<Value> {
    let b = body(b, limit)?;
    serde_json::from_slice(&b).map_err(|e| StudioError::BadInput(format!("bad JSON: {e}")))
}

async fn brush_solve(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Json<Value>> {
    #[derive(Deserialize)]
    struct Req {
        sh: Value,
        strokes: Vec<Stroke>,
    }
    let v = json_body(b, app.limits.max_upload_bytes)?;
    let req: Req = serde_json::from_value(v)
        .map_err(|e| StudioError::BadInput(format!("bad brush request: {e}")))?;
    let points: usize = req.strokes.iter().map(|s| s.points.len()).sum();
    if points > app.limits.max_brush_points || req.strokes.len() > app.limits.max_brush_points {
        return Err(StudioError::TooLarge(format!(
            "too many brush points ({points} > {})",
            app.limits.max_brush_points
        )));
    }
    let current = parse_sh(&req.sh)?;
    let e = entry(&app, &id)?;
    face_of(&e, n)?;
    let sh = blocking(move || {
        let f = &e.preview.faces[n];
        let surface = brush::Surface {
            window: f.window,
            texels: &f.texels,
        };
        brush::solve(surface, &current, &req.strokes)
            .map_err(|e| StudioError::BadInput(e.to_string()))
    })
    .await?;
    Ok(Json(json!({ "sh": sh_json(&sh) })))
}

async fn reference(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
    Query(q): Query<HashMap<String, String>>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Json<Value>> {
    let keep = match q.get("keep").map(String::as_str).unwrap_or("none") {
        "none" => KeepLook::Nothing,
        "brightness" => KeepLook::Brightness,
        "colour" => KeepLook::Colour,
        _ => {
            return Err(StudioError::BadInput(
                "keep must be none, brightness or colour".into(),
            ))
        }
    };
    // The other photo's light only: its face alone is analysed.
    let opts = AnalyzeOptions {
        region: RelightRegion::Face,
        ..options(&app, &q)?
    };
    let bytes = body(b, app.limits.max_upload_bytes)?;
    let e = entry(&app, &id)?;
    face_of(&e, n)?;
    let engine = app.engine.clone();
    let sh = blocking(move || engine.reference_target(&e.analysis, n, &bytes, &opts, keep)).await?;
    Ok(Json(json!({ "sh": sh_json(&sh) })))
}

async fn hdr(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
    Query(q): Query<HashMap<String, String>>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Json<Value>> {
    let yaw: f32 = match q.get("yaw") {
        None => 0.0,
        Some(s) => s
            .parse()
            .ok()
            .filter(|v: &f32| v.is_finite() && v.abs() <= 3600.0)
            .ok_or_else(|| StudioError::BadInput("yaw must be a number of degrees".into()))?,
    };
    // `auto` keeps the face's mean brightness, as `relight apply --intensity auto` does; a
    // number multiplies the HDR's own scale (tinted by the skin, as `relight apply` does).
    let intensity: Option<f32> = match q.get("intensity").map(String::as_str).unwrap_or("auto") {
        "auto" => None,
        s => Some(
            s.parse()
                .ok()
                .filter(|v: &f32| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| {
                    StudioError::BadInput("intensity must be auto or a non-negative number".into())
                })?,
        ),
    };
    let bytes = body(b, app.limits.max_upload_bytes)?;
    let e = entry(&app, &id)?;
    face_of(&e, n)?;
    let engine = app.engine.clone();
    let sh = blocking(move || engine.hdr_target(&e.analysis, n, &bytes, yaw, intensity)).await?;
    Ok(Json(json!({ "sh": sh_json(&sh) })))
}

/// The lighting file of a target map: the light that `relight apply PHOTO FILE --intensity 1`
/// turns back into exactly this map for this face (apply multiplies a file's light by the
/// face's skin tint, so the file holds the map divided by it).
pub fn lighting_file(sh: &ShRgb, tint: [f32; 3]) -> String {
    let k: [f32; 3] = std::array::from_fn(|c| if tint[c] > 1e-6 { 1.0 / tint[c] } else { 1.0 });
    relight::lighting::to_json(&sh.scale_rgb(k), None)
}

async fn lighting(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Response> {
    let v = json_body(b, app.limits.max_upload_bytes)?;
    let sh = parse_sh(v.get("sh").unwrap_or(&Value::Null))?;
    let e = entry(&app, &id)?;
    face_of(&e, n)?;
    let text = lighting_file(&sh, e.analysis.faces[n].tint);
    Ok((
        [
            (header::CONTENT_TYPE, "application/json".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{}-lighting.json\"", e.name),
            ),
        ],
        text,
    )
        .into_response())
}

/// A lighting file read back: the target map `relight apply PHOTO FILE --intensity 1` lights
/// face `n` with (the file's light times the face's skin tint), so a file exported by the
/// studio gives back the lighting it was exported from. Files that name an HDR by path are
/// refused: nothing a client sends becomes a path (the HDR itself can be loaded instead).
async fn load_light(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Json<Value>> {
    let b = body(b, app.limits.max_upload_bytes)?;
    if b.len() > relight::lighting::MAX_FILE_BYTES {
        return Err(StudioError::TooLarge(format!(
            "a lighting file is at most {} bytes",
            relight::lighting::MAX_FILE_BYTES
        )));
    }
    let text = std::str::from_utf8(&b)
        .map_err(|_| StudioError::BadInput("a lighting file is JSON text (UTF-8)".into()))?;
    let file = relight::lighting::parse(text)
        .map_err(|e| StudioError::BadInput(format!("not a lighting file: {e}")))?;
    let light = file.resolve(|env| {
        Err(StudioError::BadInput(format!(
            "this lighting file names the environment {:?} by its path: load that HDR itself",
            env.path
        )))
    })?;
    let e = entry(&app, &id)?;
    face_of(&e, n)?;
    let sh = light.scale_rgb(e.analysis.faces[n].tint);
    Ok(Json(json!({ "sh": sh_json(&sh) })))
}

/// The string at `key` of a request, `default` when it is absent; anything but a string is
/// refused.
fn choice<'a>(v: &'a Value, key: &str, default: &'a str) -> ApiResult<&'a str> {
    match v.get(key) {
        None | Some(Value::Null) => Ok(default),
        Some(Value::String(s)) => Ok(s),
        Some(_) => Err(StudioError::BadInput(format!("{key} must be a string"))),
    }
}

fn export_options_of(v: &Value) -> ApiResult<ExportOptions> {
    // The §5.1 repair, as `relight apply --repair`; the live preview is the ratio alone, so
    // `off` is what it matches pixel for pixel.
    let repair = match choice(v, "repair", "auto")? {
        "auto" => RepairMode::Auto,
        "on" => RepairMode::On,
        "off" => RepairMode::Off,
        _ => {
            return Err(StudioError::BadInput(
                "repair must be auto, on or off".into(),
            ))
        }
    };
    // As `relight apply --highlights` and `--folds`; the preview re-renders the highlights
    // (`relight`) and bounds the folds (`bound`).
    let highlights = match choice(v, "highlights", "relight")? {
        "relight" => true,
        "scale" => false,
        _ => {
            return Err(StudioError::BadInput(
                "highlights must be relight or scale".into(),
            ))
        }
    };
    let folds = match choice(v, "folds", "bound")? {
        "bound" => true,
        "off" => false,
        _ => return Err(StudioError::BadInput("folds must be bound or off".into())),
    };
    Ok(ExportOptions {
        repair,
        highlights,
        folds,
    })
}

async fn export_jobs(
    app: &App,
    id: &str,
    jobs: Vec<(usize, ShRgb)>,
    opts: ExportOptions,
) -> ApiResult<Response> {
    let e = entry(app, id)?;
    for &(n, _) in &jobs {
        face_of(&e, n)?;
    }
    let engine = app.engine.clone();
    let name = e.name.clone();
    let out = blocking(move || engine.export(&e.analysis, &jobs, opts)).await?;
    let disposition = format!("attachment; filename=\"{name}-relit.{}\"", out.ext);
    Ok((
        [
            (header::CONTENT_TYPE, out.mime.to_string()),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        out.bytes,
    )
        .into_response())
}

async fn export(
    State(app): State<App>,
    Path((id, n)): Path<(String, usize)>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Response> {
    let v = json_body(b, app.limits.max_upload_bytes)?;
    let sh = parse_sh(v.get("sh").unwrap_or(&Value::Null))?;
    let opts = export_options_of(&v)?;
    export_jobs(&app, &id, vec![(n, sh)], opts).await
}

/// Every edited face relit at once, in the order of their numbers (as `relight apply` relights
/// the faces it finds, each on the photo the one before left); the faces not listed unchanged.
async fn export_faces(
    State(app): State<App>,
    Path(id): Path<String>,
    b: Result<Bytes, BytesRejection>,
) -> ApiResult<Response> {
    let v = json_body(b, app.limits.max_upload_bytes)?;
    let opts = export_options_of(&v)?;
    let list = v
        .get("faces")
        .and_then(Value::as_array)
        .ok_or_else(|| StudioError::BadInput("faces must be a list of {face, sh}".into()))?;
    let mut jobs: Vec<(usize, ShRgb)> = Vec::with_capacity(list.len());
    for item in list {
        let n = item
            .get("face")
            .and_then(Value::as_u64)
            .ok_or_else(|| StudioError::BadInput("each face needs its number, face".into()))?
            as usize;
        if jobs.iter().any(|&(m, _)| m == n) {
            return Err(StudioError::BadInput(format!("face {n} is listed twice")));
        }
        jobs.push((n, parse_sh(item.get("sh").unwrap_or(&Value::Null))?));
    }
    jobs.sort_by_key(|&(n, _)| n);
    export_jobs(&app, &id, jobs, opts).await
}
