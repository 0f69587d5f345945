//! `dreamscope observe URL`: what the agent would see of a page.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Args;
use serde::Serialize;

use dreamscope::browser::{Browser, CdpBrowser, ObserveOptions, ObserveTiming, Settle};
use dreamscope::domain::Observation;
use dreamscope::sandbox::{SandboxServer, Site};

use super::BrowserArgs;
use super::output::{errln, outln};

#[derive(Debug, Args)]
pub struct ObserveArgs {
    /// The page: a URL, or the path of a local HTML file; with --site, a path
    /// on that site (default `/`).
    #[arg(required_unless_present = "site")]
    url: Option<String>,
    /// Observe a page of a built-in sandbox site, started for this command.
    #[arg(long, value_enum)]
    site: Option<SiteName>,
    /// Print JSON (the observation's fields and timing_ms) instead of text.
    #[arg(long)]
    json: bool,
    /// Label every element with its id on the screenshot (Set-of-Mark).
    #[arg(long)]
    som: bool,
    /// Save the screenshot (the labelled one with --som) as a PNG file.
    #[arg(long, value_name = "FILE")]
    screenshot: Option<PathBuf>,
    #[command(flatten)]
    browser: BrowserArgs,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum SiteName {
    Shop,
    Classifieds,
    Forum,
}

impl From<SiteName> for Site {
    fn from(s: SiteName) -> Site {
        match s {
            SiteName::Shop => Site::Shop,
            SiteName::Classifieds => Site::Classifieds,
            SiteName::Forum => Site::Forum,
        }
    }
}

#[derive(Serialize)]
struct ObserveJson<'a> {
    #[serde(flatten)]
    observation: &'a Observation,
    timing_ms: ObserveTiming,
    #[serde(skip_serializing_if = "Option::is_none")]
    screenshot: Option<&'a Path>,
}

/// A local file is easier to name by its path than by a file:// URL. What
/// reads as a path must name something that exists: `/tmp/missing.html`
/// read as a URL would become host "tmp", looked up in DNS, and fail with a
/// message about the network instead of the typo.
fn to_url(arg: &str) -> anyhow::Result<String> {
    if let Ok(url) = url::Url::parse(arg)
        && url.scheme() == "file"
    {
        if let Ok(path) = url.to_file_path() {
            anyhow::ensure!(path.exists(), "no such file: {}", path.display());
        }
        return Ok(arg.to_string());
    }
    let path = Path::new(arg);
    if !arg.contains("://") && (path.exists() || looks_like_path(arg)) {
        anyhow::ensure!(path.exists(), "no such file: {arg}");
        let abs = path
            .canonicalize()
            .with_context(|| format!("cannot resolve {arg}"))?;
        return url::Url::from_file_path(&abs)
            .map(String::from)
            .map_err(|()| anyhow::anyhow!("cannot turn {} into a file:// URL", abs.display()));
    }
    Ok(arg.to_string())
}

/// Whether `arg` can only be meant as a file: an absolute or explicitly
/// relative path, or a first part that no host name has (`page.html`,
/// `saved/page.htm`: no top-level domain is called html).
fn looks_like_path(arg: &str) -> bool {
    if arg.starts_with('/') || arg.starts_with("./") || arg.starts_with("../") {
        return true;
    }
    let first = arg.split('/').next().unwrap_or(arg);
    let last = arg.rsplit('/').next().unwrap_or(arg);
    let is_page = |part: &str| {
        let lower = part.to_ascii_lowercase();
        lower.ends_with(".html") || lower.ends_with(".htm") || lower.ends_with(".xhtml")
    };
    // `example.com/page.html` is a URL; `saved/page.html` a path.
    let host_like = first.contains('.') || first.contains(':') || first == "localhost";
    is_page(first) || (is_page(last) && !host_like)
}

pub async fn run(args: ObserveArgs) -> anyhow::Result<ExitCode> {
    // Kept alive until the observation is done.
    let mut sandbox = None;
    let url = match args.site {
        Some(site) => {
            let server = SandboxServer::start(site.into(), 0).await?;
            let path = args.url.as_deref().unwrap_or("/").trim_start_matches('/');
            let url = format!("{}{path}", server.url());
            sandbox = Some(server);
            url
        }
        None => to_url(args.url.as_deref().unwrap_or_default())?,
    };
    let mut options = args.browser.options()?;
    // A sandbox page has nothing to fetch from the web.
    options.local_only |= sandbox.is_some();
    // Refuse an unwritable screenshot path before spending a browser launch on it.
    if let Some(path) = &args.screenshot {
        check_writable(path)?;
    }
    let browser = CdpBrowser::launch(&options).await?;
    let result = observe(&browser, &url, &args).await;
    let _ = browser.close().await;
    if let Some(server) = sandbox {
        server.shutdown().await;
    }
    result
}

async fn observe(browser: &CdpBrowser, url: &str, args: &ObserveArgs) -> anyhow::Result<ExitCode> {
    let opened = browser.goto(url).await?;
    if opened.settle == Settle::Deadline {
        errln!(
            "dreamscope: warning: {url} was still loading after {}s; observing what is there",
            opened.settle_ms / 1000
        );
    }
    let (observation, timing) = browser
        .observe(ObserveOptions {
            screenshot: true,
            som: args.som,
        })
        .await?;
    if let Some(path) = &args.screenshot {
        let shot = if args.som {
            observation.som_screenshot.as_ref()
        } else {
            observation.screenshot.as_ref()
        };
        if let Some(shot) = shot {
            std::fs::write(path, &shot.png)
                .with_context(|| format!("cannot write the screenshot to {}", path.display()))?;
        }
    }
    if args.json {
        let json = ObserveJson {
            observation: &observation,
            timing_ms: timing,
            screenshot: args.screenshot.as_deref(),
        };
        outln!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        super::output::out_text(&observation.to_string());
    }
    Ok(ExitCode::SUCCESS)
}

fn check_writable(path: &Path) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    anyhow::ensure!(
        dir.is_dir(),
        "cannot save the screenshot to {}: the folder {} does not exist",
        path.display(),
        dir.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_that_exist_become_file_urls() {
        let tmp = tempfile::tempdir().unwrap();
        let page = tmp.path().join("page.html");
        std::fs::write(&page, "<p>hi</p>").unwrap();
        let url = to_url(page.to_str().unwrap()).unwrap();
        assert!(
            url.starts_with("file:///") && url.ends_with("/page.html"),
            "{url}"
        );
        let as_url = url::Url::from_file_path(&page).unwrap().to_string();
        assert_eq!(to_url(&as_url).unwrap(), as_url);
    }

    #[test]
    fn a_missing_path_is_no_such_file_not_a_host() {
        for missing in [
            "/tmp/dreamscope-missing-page.html",
            "./missing-page.html",
            "missing-page.html",
            "saved/missing-page.htm",
            "file:///tmp/dreamscope-missing-page.html",
        ] {
            let err = to_url(missing).unwrap_err().to_string();
            assert!(err.starts_with("no such file: "), "{missing}: {err}");
            assert!(err.contains("missing-page"), "{err}");
        }
    }

    #[test]
    fn urls_and_host_names_are_left_to_the_browser() {
        for url in [
            "example.com",
            "example.com/page.html",
            "localhost:8080/a.html",
            "localhost/a.html",
            "http://127.0.0.1:1/x.html",
            "about:blank",
        ] {
            assert_eq!(to_url(url).unwrap(), url);
        }
    }
}
