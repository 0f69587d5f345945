//! `dreamscope replay`: a recorded session back as `run --no-tui` printed
//! it, or planned again with other models; and the session a `run` writes.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context as _;
use clap::Args;
use tokio::sync::mpsc::UnboundedSender;

use super::output::{errln, outln};
use dreamscope::app::{self, replay::ReplayIndex};
use dreamscope::domain::Screenshot;
use dreamscope::llm::config::ModelsConfig;
use dreamscope::planner::gate::{Autonomy, GateRules};
use dreamscope::planner::prompts::Prompts;
use dreamscope::planner::tree::record::TreeRecord;
use dreamscope::planner::{PlanEvent, StepEvent};
use dreamscope::session::mask::Masker;
use dreamscope::session::resimulate::resimulate;
use dreamscope::session::{Recorder, Session, SessionMeta};
use dreamscope::tui::{
    self,
    replay::{Replay, ShotLoader},
};

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The session folder (a run prints it as `session`).
    session: PathBuf,
    /// Print the recorded step objects and the summary, as `run --no-tui` did.
    #[arg(long)]
    no_tui: bool,
    /// Plan every recorded step again (no browser) and compare the choices.
    #[arg(long)]
    resimulate: bool,
    /// Models for --resimulate (a models.toml file). Without it: OPENAI_API_KEY if set, else offline.
    #[arg(
        long,
        value_name = "FILE",
        requires = "resimulate",
        conflicts_with = "offline"
    )]
    models: Option<PathBuf>,
    /// Re-simulate with the lexical offline models.
    #[arg(long, requires = "resimulate")]
    offline: bool,
    /// With --resimulate: predict every executed action again with the
    /// models' world model and judge both the recorded and the new
    /// predictions against what really happened (appended to the session;
    /// `dreamscope scorecard` then shows both world models side by side).
    #[arg(long, requires = "resimulate")]
    judge: bool,
    /// The step the inspector opens on.
    #[arg(long, value_name = "N", conflicts_with_all = ["no_tui", "resimulate"])]
    step: Option<u32>,
    /// The inspector's colours: dark (default), light, high-contrast, or a theme file.
    #[arg(long, value_name = "NAME|FILE", env = "DREAMSCOPE_THEME")]
    theme: Option<String>,
}

/// Opens a session for a command, with a message that says what is wrong.
pub fn open(dir: &Path) -> anyhow::Result<Session> {
    let session = Session::open(dir)?;
    if let Some(t) = &session.truncated {
        errln!("dreamscope: note: {t}");
    }
    Ok(session)
}

pub async fn run(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    let session = open(&args.session)?;
    if args.resimulate {
        return resimulate_command(&args, &session).await;
    }
    let tree = TreeRecord::from_events(&session.events_of_kind("tree"));
    if !args.no_tui {
        if let Some(tree) = tree {
            return show_record(&session, &tree, args.theme.as_deref()).await;
        }
        return inspect(&args, session).await;
    }
    // A tree search's run is its searched trees; every other run its steps.
    if let Some(tree) = &tree {
        for line in tree.text() {
            outln!("{line}");
        }
    }
    // Decoded and printed one at a time: a long session is never in memory.
    for report in session.reports() {
        outln!("{}", serde_json::to_string(&report)?);
    }
    match session.summary() {
        Some(mut summary) => {
            summary.session = Some(args.session.display().to_string());
            outln!("{}", serde_json::to_string(&summary)?);
            Ok(ExitCode::from(summary.status.exit_code()))
        }
        None => {
            errln!("dreamscope: the run did not finish: the session has no summary");
            Ok(ExitCode::from(1))
        }
    }
}

/// A tree-search session's trees in the inspector, read-only.
pub async fn show_tree(dir: &Path, theme: Option<&str>) -> anyhow::Result<ExitCode> {
    let session = open(dir)?;
    let tree = TreeRecord::from_events(&session.events_of_kind("tree"))
        .with_context(|| format!("{} is not a tree-search session", dir.display()))?;
    show_record(&session, &tree, theme).await
}

async fn show_record(
    session: &Session,
    tree: &TreeRecord,
    theme: Option<&str>,
) -> anyhow::Result<ExitCode> {
    super::inspect::ensure_terminal()?;
    let theme = super::inspect::theme(theme)?;
    let view = app::tree::TreeView::new(session.meta.task.clone(), tree);
    tui::tree::show(view, &theme)
        .await
        .context("the terminal")?;
    Ok(ExitCode::SUCCESS)
}

/// The session in the inspector, read-only.
async fn inspect(args: &ReplayArgs, session: Session) -> anyhow::Result<ExitCode> {
    super::inspect::ensure_terminal()?;
    let theme = super::inspect::theme(args.theme.as_deref())?;
    let keymap = super::inspect::keymap()?;
    let meta = &session.meta;
    let autonomy = Autonomy::from_name(&meta.autonomy).unwrap_or(Autonomy::Manual);
    let config = app::Config {
        task: meta.task.clone(),
        gate: GateRules::for_start(autonomy, &meta.start_url, &[]),
        settings: meta.settings.into(),
        models: (&meta.models).into(),
        keymap,
        read_only: true,
    };
    // The screenshots each step planned on, read when the step is shown.
    let loader = shot_loader(
        session
            .step_shots()
            .filter_map(|(step, shot, _)| Some((step, shot?.to_path_buf())))
            .collect(),
    );
    let marked = shot_loader(
        session
            .step_shots()
            .filter_map(|(step, _, som)| Some((step, som?.to_path_buf())))
            .collect(),
    );
    // Events are decoded from the journal as steps are shown.
    // Judgements appended after the run are shown beside their steps.
    let book = ReplayIndex::new(dreamscope::session::judged_replay::JudgedBeside::new(
        session,
    ));
    if book.last() == 0 {
        anyhow::bail!(
            "{} has no recorded step to show (the run stopped before its first page)",
            args.session.display()
        );
    }
    tui::replay::replay(Replay {
        book,
        app: config,
        theme,
        shots: loader,
        marked,
        start: args.step,
    })
    .await
    .context("the terminal")?;
    Ok(ExitCode::SUCCESS)
}

async fn resimulate_command(args: &ReplayArgs, session: &Session) -> anyhow::Result<ExitCode> {
    let config = super::models::load(args.models.as_deref(), args.offline)?;
    let roles = super::models::roles(&config, Arc::new(Prompts::default()))?;
    if args.judge {
        return super::judge::resimulated(&args.session, session, &roles).await;
    }
    let names = &roles.describe;
    if names.any_offline() {
        errln!("dreamscope: some roles use the OFFLINE models (lexical, no language model)");
    }
    let settings = session.meta.settings.into();
    let (_, summary) = resimulate(session, &roles, &settings, |r| {
        let show = |a: &Option<dreamscope::domain::Action>| {
            a.as_ref()
                .map_or_else(|| "-".to_string(), ToString::to_string)
        };
        errln!(
            "step {}: recorded {}, now {}{}",
            r.step,
            show(&r.recorded),
            show(&r.resimulated),
            match (&r.error, r.differs) {
                (Some(e), _) => format!("  ERROR {e}"),
                (None, true) => "  DIFFERS".into(),
                (None, false) => String::new(),
            }
        );
        match serde_json::to_string(r) {
            Ok(line) => outln!("{line}"),
            Err(e) => errln!("dreamscope: cannot print step {}: {e}", r.step),
        }
    })
    .await;
    errln!(
        "dreamscope: {} steps re-simulated: {} the same, {} differ, {} failed",
        summary.steps,
        summary.same,
        summary.differ,
        summary.errors
    );
    outln!("{}", serde_json::to_string(&summary)?);
    Ok(ExitCode::SUCCESS)
}

/// The process's masker, taught every API key and every `base_url` password
/// of the run's models, so none can reach an output even if a prompt or an
/// error quoted it.
pub fn masker_for(config: &ModelsConfig) -> Masker {
    let m = super::output::masker();
    for spec in config.roles.values() {
        if let Some(key) = &spec.api_key {
            m.add_secret(key.expose());
        }
        if let Some(url) = &spec.base_url {
            m.add_url(url);
        }
    }
    m
}

pub use dreamscope::bench::runner::record::RecorderTask;

/// Creates the run's session under `parent` and starts recording; returns
/// its folder, the sender the run streams into, and the recorder's task.
/// `then` sees each event after it is on disk.
pub fn start_session(
    parent: &Path,
    meta: &SessionMeta,
    masker: Masker,
    then: impl FnMut(&PlanEvent) + Send + 'static,
) -> anyhow::Result<(PathBuf, UnboundedSender<StepEvent>, RecorderTask)> {
    let recorder = Recorder::create_in(parent, meta, masker).with_context(|| {
        format!(
            "cannot save the session under {} (choose another folder with --session-dir)",
            parent.display()
        )
    })?;
    let dir = recorder.dir().to_path_buf();
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    Ok((
        dir,
        tx,
        dreamscope::session::spawn_recorder_then(recorder, rx, then),
    ))
}

/// Waits for the recorder to write what the run sent; a failure is reported,
/// the run's result stands.
pub async fn finish_session(task: RecorderTask) {
    dreamscope::bench::runner::record::finish(task, &super::progress::Stderr).await;
}

/// Reads a step's screenshot file when the step is shown.
fn shot_loader(paths: std::collections::BTreeMap<u32, PathBuf>) -> ShotLoader {
    Box::new(move |step| {
        let path = paths.get(&step)?;
        match std::fs::read(path) {
            Ok(png) => Some(Screenshot { png }),
            Err(e) => {
                tracing::warn!(path = %path.display(), "cannot read a screenshot: {e}");
                None
            }
        }
    })
}
