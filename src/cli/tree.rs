//! Tree search from the command line: its flags (shared by `run` and
//! `bench`), a recorded run (a session like every planner's), and
//! `run --planner tree`.

use clap::Args;

use dreamscope::browser::{Browser as _, CdpBrowser};
use dreamscope::planner::event::PlanEvent;
use dreamscope::planner::roles::TaskType;
use dreamscope::planner::tree::{TreeSettings, TreeTask};

use super::output::{errln, outln};

/// The search's shape (Koh et al.'s defaults).
#[derive(Debug, Args, Clone)]
pub struct TreeArgs {
    /// Tree search: nodes valued per search (the root is not valued).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=500))]
    pub tree_budget: u32,
    /// Tree search: how far below its first action a searched sequence may
    /// go (4: sequences of up to 5 actions).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=50))]
    pub tree_depth: u32,
    /// Tree search: children per expanded node, the most proposed of 20 samples.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=20))]
    pub tree_branching: u32,
    /// Tree search: value samples per valued node.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=50))]
    pub value_samples: u32,
}

impl TreeArgs {
    pub fn settings(&self, max_steps: u32) -> TreeSettings {
        let branching = self.tree_branching as usize;
        TreeSettings {
            branching,
            max_depth: self.tree_depth as usize,
            budget: self.tree_budget as usize,
            // max(2b, 20) samples, as the reference draws them.
            proposals: (2 * self.tree_branching).max(20),
            value_samples: self.value_samples,
            max_steps: max_steps as usize,
            ..TreeSettings::default()
        }
    }
}

/// `--task-kind`, kept out of the planner's type so the core does not
/// depend on the argument parser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskKindArg {
    Info,
    Navigation,
    State,
}

impl From<TaskKindArg> for TaskType {
    fn from(k: TaskKindArg) -> TaskType {
        match k {
            TaskKindArg::Info => TaskType::Info,
            TaskKindArg::Navigation => TaskType::Navigation,
            TaskKindArg::State => TaskType::State,
        }
    }
}

/// A tree-search run's session: the same for `run --planner tree` and a bench's runs, so
/// it is the runner's.
pub use dreamscope::bench::runner::record::{
    SessionPlace, recorded_tree, tree_session_meta as session_meta,
};

/// A line on stderr for what a person watching a tree run wants to see.
pub fn progress_line(event: &PlanEvent) {
    use dreamscope::planner::tree::TreeEvent;
    let PlanEvent::Tree { event } = event else {
        return;
    };
    match event {
        TreeEvent::SearchBegan {
            search,
            committed,
            url,
            ..
        } => errln!("search {search} from {url} ({committed} committed)"),
        TreeEvent::Valued {
            actions,
            value,
            url,
            ..
        } => errln!("  valued {value:.2}: {} -> {url}", actions.join("; ")),
        TreeEvent::Diverged {
            expected, reached, ..
        } => errln!("  a replay diverged: expected {expected}, reached {reached}"),
        TreeEvent::Committed { actions, value, .. } => {
            errln!("  committed {} (value {value:.2})", actions.join("; "))
        }
        _ => {}
    }
}

/// Whether `url` is on a sandbox server: it answers `/__state` with JSON.
async fn is_sandbox(url: &str) -> bool {
    let Ok(state) = url::Url::parse(url).and_then(|u| u.join("/__state")) else {
        return false;
    };
    dreamscope::install_crypto_provider();
    let Ok(http) = reqwest::Client::builder()
        .timeout(std::time::Duration::from_secs(3))
        .build()
    else {
        return false;
    };
    match http.get(state).send().await {
        Ok(r) if r.status().is_success() => r.json::<serde_json::Value>().await.is_ok(),
        _ => false,
    }
}

/// `run --planner tree`: the search on the sandbox (or a site with a reset
/// command), recorded as a session; the tree is shown in the inspector
/// afterwards unless `--no-tui`.
pub async fn run_command(args: super::run::RunArgs) -> anyhow::Result<std::process::ExitCode> {
    use std::process::ExitCode;
    let (roles, masker) = super::run::roles(&args)?;
    let mut options = args.browser.options()?;
    let mut sandbox = Vec::new();
    let start_url = super::run::start_url(&args, &mut options, &mut sandbox).await?;
    masker.add_url(&start_url);
    let on_sandbox = !sandbox.is_empty() || is_sandbox(&start_url).await;
    if !on_sandbox && args.reset_command.is_none() {
        for server in sandbox {
            server.shutdown().await;
        }
        errln!(
            "dreamscope: tree search backtracks by resetting the site and replaying actions, so it runs only on a site it can reset: the sandbox (--site, or a `dreamscope sandbox` URL, reset through /__reset). For {start_url}, give --reset-command CMD, a shell command that puts the site back to its seed state."
        );
        return Ok(ExitCode::from(2));
    }
    let settings = args.tree.settings(args.max_steps);
    let task = TreeTask {
        intent: args.task.clone(),
        task_type: args.task_kind.map(Into::into),
        task_type_from: if args.task_kind.is_some() {
            dreamscope::planner::tree::TaskTypeSource::Flag
        } else {
            dreamscope::planner::tree::TaskTypeSource::Model
        },
        allowed_domains: args.allow_domains.clone(),
        autonomy: args.autonomy,
    };
    if roles.describe.any_offline() {
        errln!("dreamscope: some roles use the OFFLINE models (lexical, no language model)");
    }
    let browser = CdpBrowser::launch(&options).await?;
    let site = match &args.reset_command {
        Some(command) if !on_sandbox => {
            dreamscope::sandbox::reset::SandboxSite::with_command(&browser, &start_url, command)
        }
        _ => dreamscope::sandbox::reset::SandboxSite::new(&browser, &start_url),
    };
    let site = match site {
        Ok(site) => site.masked_by(masker.clone()),
        Err(e) => {
            let _ = browser.close().await;
            return Err(e.into());
        }
    };
    let meta = session_meta(&task, &start_url, &settings, &roles, &browser).await;
    let recorded = recorded_tree(
        SessionPlace {
            parent: &args.session_dir,
            meta: &meta,
            masker: masker.clone(),
        },
        &site,
        &roles,
        &task,
        settings,
        progress_line,
        &super::progress::Stderr,
    )
    .await;
    let _ = browser.close().await;
    for server in sandbox {
        server.shutdown().await;
    }
    let (outcome, dir) = recorded?;
    errln!("dreamscope: the session is in {}", dir.display());
    let mut summary = outcome.summary();
    summary.answer = summary.answer.map(|a| masker.scrub(&a));
    summary.error = summary.error.map(|e| masker.scrub(&e));
    summary.session = Some(dir.display().to_string());
    outln!("{}", serde_json::to_string(&summary)?);
    // The run is over and recorded: a terminal that cannot show the tree
    // does not make it fail.
    if !args.no_tui
        && let Err(e) = super::replay::show_tree(&dir, args.theme.as_deref()).await
    {
        errln!("dreamscope: not showing the tree ({e:#}); `dreamscope replay --no-tui` prints it");
    }
    Ok(ExitCode::from(summary.status.exit_code()))
}
