//! The MiniWoB++ folder on loopback: its files as they are, and the place the pages
//! report their episodes to (see `episode.js`).
//!
//! Task pages load `../core/core.js` and friends, so the folder is served from its root
//! and a page is `/miniwob/NAME.html`. Nothing outside the folder is ever served.

use std::collections::BTreeMap;
use std::net::{Ipv4Addr, SocketAddr};
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path as UrlPath, State};
use axum::http::{StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

use super::episode::{Episode, EpisodeLog};
use crate::lock::lock;

/// Where pages report, below the server's origin; no MiniWoB++ file lives there.
pub const REPORT_PREFIX: &str = "/__dreamscope/episode";

#[derive(Default)]
struct Episodes {
    next: AtomicU64,
    logs: Mutex<BTreeMap<u64, Arc<Mutex<EpisodeLog>>>>,
}

struct Served {
    root: PathBuf,
    episodes: Episodes,
}

/// A MiniWoB++ folder served on 127.0.0.1.
pub struct MiniwobServer {
    url: String,
    served: Arc<Served>,
    stop: Option<oneshot::Sender<()>>,
    task: JoinHandle<()>,
}

impl MiniwobServer {
    /// Serves `root` (the folder that holds `miniwob/` and `core/`) on a free port.
    pub async fn start(root: &Path) -> std::io::Result<MiniwobServer> {
        let root = root.canonicalize()?;
        let listener = TcpListener::bind(SocketAddr::from((Ipv4Addr::LOCALHOST, 0))).await?;
        let url = format!("http://{}", listener.local_addr()?);
        let served = Arc::new(Served {
            root,
            episodes: Episodes::default(),
        });
        let app = Router::new()
            .route(&format!("{REPORT_PREFIX}/{{id}}/{{what}}"), post(report))
            .fallback(file)
            .with_state(served.clone());
        let (stop, stopped) = oneshot::channel::<()>();
        let task = tokio::spawn(async move {
            let serve = axum::serve(listener, app).with_graceful_shutdown(async {
                let _ = stopped.await;
            });
            if let Err(e) = serve.await {
                tracing::warn!(error = %e, "the MiniWoB++ server stopped with an error");
            }
        });
        Ok(MiniwobServer {
            url,
            served,
            stop: Some(stop),
            task,
        })
    }

    /// `http://127.0.0.1:PORT`, without a trailing slash.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The URL of a task page (`miniwob/click-button.html`).
    pub fn page_url(&self, page: &str) -> String {
        format!("{}/{}", self.url, page.trim_start_matches('/'))
    }

    /// A new episode's place to report to.
    pub fn episode(&self) -> Episode {
        let id = self.served.episodes.next.fetch_add(1, Ordering::Relaxed);
        let log = Arc::new(Mutex::new(EpisodeLog::default()));
        lock(&self.served.episodes.logs).insert(id, log.clone());
        Episode { id, log }
    }

    /// Forgets an episode's reports once its result is taken (a long run has many).
    pub fn forget(&self, episode: &Episode) {
        lock(&self.served.episodes.logs).remove(&episode.id);
    }

    pub async fn shutdown(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if tokio::time::timeout(Duration::from_secs(5), &mut self.task)
            .await
            .is_err()
        {
            self.task.abort();
        }
    }
}

async fn report(
    State(served): State<Arc<Served>>,
    UrlPath((id, what)): UrlPath<(u64, String)>,
    body: Bytes,
) -> Response {
    let log = lock(&served.episodes.logs).get(&id).cloned();
    let Some(log) = log else {
        return (StatusCode::NOT_FOUND, "no such episode").into_response();
    };
    match lock(&log).record(&what, &body) {
        Ok(()) => StatusCode::NO_CONTENT.into_response(),
        Err(e) => {
            tracing::warn!(episode = id, "{e}");
            (StatusCode::BAD_REQUEST, e).into_response()
        }
    }
}

async fn file(State(served): State<Arc<Served>>, uri: Uri) -> Response {
    let Some(path) = inside(&served.root, uri.path()) else {
        return (StatusCode::NOT_FOUND, "not in the MiniWoB++ folder").into_response();
    };
    match tokio::fs::read(&path).await {
        Ok(bytes) => (
            [
                (header::CONTENT_TYPE, content_type(&path)),
                (header::CACHE_CONTROL, "no-store"),
            ],
            bytes,
        )
            .into_response(),
        Err(_) => (StatusCode::NOT_FOUND, "no such file").into_response(),
    }
}

/// The file a URL path names below `root`, if it names one there: no `..`, no absolute
/// parts, no percent-encoded tricks (a path needing decoding is refused), and no symlink
/// that leads out.
fn inside(root: &Path, url_path: &str) -> Option<PathBuf> {
    if url_path.contains('%') || url_path.contains('\\') {
        return None;
    }
    let relative = Path::new(url_path.trim_start_matches('/'));
    if !relative
        .components()
        .all(|c| matches!(c, Component::Normal(_)))
    {
        return None;
    }
    let full = root.join(relative).canonicalize().ok()?;
    (full.starts_with(root) && full.is_file()).then_some(full)
}

fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "html" | "htm" => "text/html; charset=utf-8",
        "js" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "json" => "application/json",
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "gif" => "image/gif",
        "svg" => "image/svg+xml",
        "ico" => "image/x-icon",
        "woff" => "font/woff",
        "woff2" => "font/woff2",
        "ttf" => "font/ttf",
        "txt" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_plain_paths_below_the_root_are_served() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("served/core")).unwrap();
        std::fs::write(dir.path().join("secret.txt"), "s").unwrap();
        let root = dir.path().join("served").canonicalize().unwrap();
        std::fs::write(root.join("core/core.js"), "x").unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(dir.path().join("secret.txt"), root.join("link.txt")).unwrap();
        assert_eq!(
            inside(&root, "/core/core.js"),
            Some(root.join("core/core.js"))
        );
        for bad in [
            "/../secret.txt",
            "/core/../../secret.txt",
            "/core/%2e%2e/x",
            "/core",
            "/nope.js",
            "/core\\core.js",
            "/link.txt",
        ] {
            assert_eq!(inside(&root, bad), None, "{bad}");
        }
    }
}
