//! The images a task comes with (VisualWebArena's `image`, `run --task-image`), read
//! into memory once so every request of the run shares them.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use crate::llm::Png;

/// How long one image URL may take: a task file's images are small, and a host that
/// does not answer should fail its task, not hold up the bench.
const FETCH_TIMEOUT: Duration = Duration::from_secs(30);

#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("cannot read the task image {}", path.display())]
    Unreadable {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("the task image {0} is empty")]
    Empty(String),
    #[error("cannot build the HTTP client for task images")]
    Client(#[source] reqwest::Error),
    #[error("cannot fetch the task image {url}")]
    Unfetched { url: String, source: reqwest::Error },
    #[error("cannot fetch the task image {url}: HTTP {status}")]
    Refused {
        url: String,
        status: reqwest::StatusCode,
    },
    #[error("cannot read the task image {url}")]
    Unreceived { url: String, source: reqwest::Error },
}

/// Local files, as given on the command line.
pub fn read_files(paths: &[PathBuf]) -> Result<Arc<[Png]>, ImageError> {
    paths
        .iter()
        .map(|p| read_file(p))
        .collect::<Result<Vec<_>, _>>()
        .map(Arc::from)
}

/// Each source an http(s) URL, fetched, or a path, read relative to `base` (the folder
/// of the task file) unless it is absolute. The first one that cannot be read fails the
/// whole set, naming it.
pub async fn load(sources: &[String], base: &Path) -> Result<Arc<[Png]>, ImageError> {
    if sources.is_empty() {
        return Ok(Arc::from([]));
    }
    let mut client: Option<reqwest::Client> = None;
    let mut images = Vec::with_capacity(sources.len());
    for source in sources {
        let image = if source.starts_with("http://") || source.starts_with("https://") {
            let http = match &client {
                Some(http) => http.clone(),
                None => {
                    crate::install_crypto_provider();
                    let http = reqwest::Client::builder()
                        .timeout(FETCH_TIMEOUT)
                        .build()
                        .map_err(ImageError::Client)?;
                    client = Some(http.clone());
                    http
                }
            };
            fetch(&http, source).await?
        } else {
            let path = source.strip_prefix("file://").unwrap_or(source);
            read_file(&base.join(path))?
        };
        images.push(image);
    }
    Ok(Arc::from(images))
}

fn read_file(path: &Path) -> Result<Png, ImageError> {
    let bytes = std::fs::read(path).map_err(|source| ImageError::Unreadable {
        path: path.to_path_buf(),
        source,
    })?;
    if bytes.is_empty() {
        return Err(ImageError::Empty(path.display().to_string()));
    }
    Ok(Png(Arc::new(bytes)))
}

async fn fetch(http: &reqwest::Client, url: &str) -> Result<Png, ImageError> {
    let response = http
        .get(url)
        .send()
        .await
        .map_err(|source| ImageError::Unfetched {
            url: url.to_string(),
            source,
        })?;
    let status = response.status();
    if !status.is_success() {
        return Err(ImageError::Refused {
            url: url.to_string(),
            status,
        });
    }
    let bytes = response
        .bytes()
        .await
        .map_err(|source| ImageError::Unreceived {
            url: url.to_string(),
            source,
        })?;
    if bytes.is_empty() {
        return Err(ImageError::Empty(url.to_string()));
    }
    Ok(Png(Arc::new(bytes.to_vec())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::runner::chain;

    #[tokio::test]
    async fn a_relative_path_is_read_from_the_task_file_s_folder_and_a_missing_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("cat.png"), b"\x89PNG cat").unwrap();
        let images = load(&["cat.png".into()], dir.path()).await.unwrap();
        assert_eq!(images.len(), 1);
        assert_eq!(images[0].0.as_slice(), b"\x89PNG cat");
        let err = load(&["dog.png".into()], dir.path()).await.unwrap_err();
        assert!(chain(&err).contains("dog.png"), "{}", chain(&err));
    }

    #[test]
    fn an_empty_file_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("blank.png");
        std::fs::write(&path, b"").unwrap();
        let err = read_files(std::slice::from_ref(&path)).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("the task image {} is empty", path.display())
        );
    }
}
