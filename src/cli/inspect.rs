//! `dreamscope run` with the inspector, and the demo (plain `dreamscope`):
//! reads the theme and keymap files, starts the browser, hands the terminal
//! to the TUI, and gives it back with a one-line summary.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context as _;
use clap::Parser;

use dreamscope::app::{self, Keymap};
use dreamscope::browser::{Browser, CdpBrowser};
use dreamscope::planner::run::RunStatus;
use dreamscope::sandbox::SandboxServer;
use dreamscope::tui::theme::Theme;
use dreamscope::tui::{self, Inspect};

use super::output::errln;
use super::run::{RunArgs, roles, run_config, session_meta, start_url};

/// The demo: the shop, a sample task, the models the environment gives
/// (offline without a key), every action shown before it runs.
pub const DEMO_TASK: &str = "Find the page of the Voltra Portable Charger";

#[derive(Debug, Parser)]
struct Demo {
    #[command(flatten)]
    run: RunArgs,
}

pub async fn demo() -> anyhow::Result<ExitCode> {
    let demo = Demo::try_parse_from([
        "dreamscope",
        "--site",
        "shop",
        "--task",
        DEMO_TASK,
        "--autonomy",
        "manual",
    ])
    .context("the demo's own arguments")?;
    run(demo.run).await
}

/// The theme named by `--theme` (built in or a file), plain under NO_COLOR.
pub(super) fn theme(name: Option<&str>) -> anyhow::Result<Theme> {
    // https://no-color.org: set and not empty means no colour.
    if std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty()) {
        return Ok(Theme::plain());
    }
    let Some(name) = name else {
        return Ok(Theme::default());
    };
    if let Some(t) = Theme::built_in(name) {
        return Ok(t);
    }
    let text = std::fs::read_to_string(name).with_context(|| {
        format!(
            "theme `{name}` is not built in ({}) and cannot be read as a file",
            Theme::names().join(", ")
        )
    })?;
    Theme::parse(&text).with_context(|| format!("in the theme file {name}"))
}

/// `$DREAMSCOPE_KEYMAP`, else `$XDG_CONFIG_HOME/dreamscope/keymap.toml`
/// (`~/.config/...` without XDG_CONFIG_HOME).
fn keymap_path() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("DREAMSCOPE_KEYMAP") {
        return Some(PathBuf::from(p));
    }
    std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))
        .map(|dir| dir.join("dreamscope").join("keymap.toml"))
}

pub(super) fn keymap() -> anyhow::Result<Keymap> {
    let Some(path) = keymap_path() else {
        return Ok(Keymap::default());
    };
    match std::fs::read_to_string(&path) {
        Ok(text) => Keymap::with_overrides(&text)
            .with_context(|| format!("in the keymap file {}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Keymap::default()),
        Err(e) => Err(e).with_context(|| format!("cannot read the keymap {}", path.display())),
    }
}

/// The inspector draws on a terminal; piped output gets a clear refusal.
pub(super) fn ensure_terminal() -> anyhow::Result<()> {
    anyhow::ensure!(
        std::io::stdout().is_terminal(),
        "the inspector needs a terminal; add --no-tui for JSON output"
    );
    Ok(())
}

pub async fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    ensure_terminal()?;
    let theme = theme(args.theme.as_deref())?;
    let keymap = keymap()?;
    let (roles, masker) = roles(&args)?;
    let mut options = args.browser.options()?;
    let mut sandbox: Vec<SandboxServer> = Vec::new();
    let start_url = start_url(&args, &mut options, &mut sandbox).await?;
    masker.add_url(&start_url);
    let config = run_config(&args, &start_url)?;
    let app = app::Config {
        task: config.task.clone(),
        gate: config.gate.clone(),
        settings: config.settings,
        models: roles.describe.clone(),
        keymap,
        read_only: false,
    };
    tracing::info!(url = %start_url, "inspector: starting the browser");
    let browser: Arc<dyn Browser> = Arc::new(CdpBrowser::launch(&options).await?);
    let meta = session_meta(args.autonomy, &config, &roles, browser.as_ref()).await;
    let (session_dir, record, recorder) =
        match super::replay::start_session(&args.session_dir, &meta, masker.clone(), |_| {}) {
            Ok(s) => s,
            Err(e) => {
                let _ = browser.close().await;
                return Err(e);
            }
        };
    let (record, judging) = super::judge::tap(args.judge, &roles, record);
    let outcome = tui::inspect(Inspect {
        browser,
        roles,
        run: config,
        app,
        theme,
        record: Some(record),
        masker,
    })
    .await;
    super::judge::finish_tap(judging).await;
    super::replay::finish_session(recorder).await;
    for server in sandbox {
        server.shutdown().await;
    }
    errln!("dreamscope: the session is in {}", session_dir.display());
    let summary = outcome.context("the terminal")?;
    // The terminal is ours again: one line on what happened.
    Ok(match summary {
        Some(s) => {
            errln!(
                "dreamscope: {:?} after {} steps{}",
                s.status,
                s.steps,
                s.answer
                    .as_deref()
                    .map(|a| format!(", answer: {a}"))
                    .unwrap_or_default()
            );
            ExitCode::from(s.status.exit_code())
        }
        None => {
            errln!("dreamscope: quit before the run ended");
            ExitCode::from(RunStatus::Quit.exit_code())
        }
    })
}
