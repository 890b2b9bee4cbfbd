//! The browser dashboard: the files of `web/`, embedded in the binary (rust-embed), served at
//! `/` and `/web/...`. Only embedded files are served; any other path gets the API's JSON 404.

use axum::Router;
use axum::extract::Path;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use rust_embed::Embed;

use super::{ApiError, AppState};

/// The files of `web/` (read from disk in debug builds, embedded in release builds).
#[derive(Embed)]
#[folder = "../web/"]
struct Assets;

pub(crate) fn router() -> Router<AppState> {
    Router::new().route("/", get(index)).route("/web/{*path}", get(asset))
}

async fn index() -> Response {
    serve("index.html")
}

async fn asset(Path(path): Path<String>) -> Response {
    serve(&path)
}

fn content_type(path: &str) -> &'static str {
    match path.rsplit('.').next() {
        Some("html") => "text/html; charset=utf-8",
        Some("js") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("png") => "image/png",
        Some("svg") => "image/svg+xml",
        Some("json") => "application/json",
        _ => "text/plain; charset=utf-8",
    }
}

fn serve(path: &str) -> Response {
    // Only plain relative names: no traversal, no absolute or Windows paths.
    let plain = !path.is_empty() && path.split('/').all(|p| !p.is_empty() && p != "." && p != "..") && !path.contains('\\');
    match Assets::get(path).filter(|_| plain) {
        Some(f) => {
            let cache = if path == "index.html" { "no-cache" } else { "public, max-age=300" };
            ([(header::CONTENT_TYPE, content_type(path)), (header::CACHE_CONTROL, cache)], f.data).into_response()
        }
        None => ApiError::NotFound { what: "resource" }.into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serves_embedded_files_only() {
        assert_eq!(serve("index.html").status(), 200);
        assert_eq!(serve("vendor/uplot/uPlot.esm.js").headers()[header::CONTENT_TYPE], "text/javascript; charset=utf-8");
        for bad in ["../Cargo.toml", "vendor/../../Cargo.toml", "/etc/passwd", "", "nope.js", "vendor//uplot/LICENSE"] {
            assert_eq!(serve(bad).status(), 404, "{bad}");
        }
    }
}
