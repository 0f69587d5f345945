//! `dreamscope run`: the agent on a task, planning by simulation.

use std::process::ExitCode;
use std::sync::Arc;

use clap::Args;

use dreamscope::browser::{Browser, CdpBrowser};
use dreamscope::domain::UnreadableRewards;
use dreamscope::planner::gate::{Autonomy, GateRules};
use dreamscope::planner::prompts::Prompts;
use dreamscope::planner::run::{RunConfig, RunStatus, run};
use dreamscope::planner::{Emitter, PlanEvent};
use dreamscope::planner::{PlannerKind, Roles, Settings};
use dreamscope::sandbox::SandboxServer;
use dreamscope::session::mask::Masker;

use super::BrowserArgs;
use super::output::{errln, outln};
use super::sandbox::SiteChoice;

#[derive(Debug, Args)]
pub struct RunArgs {
    /// What the agent should do, in plain words.
    #[arg(long)]
    pub(super) task: String,
    /// Where to start.
    #[arg(long, conflicts_with = "site", required_unless_present = "site")]
    pub(super) url: Option<String>,
    /// Start on a built-in sandbox site, served for this run.
    #[arg(long, value_enum)]
    pub(super) site: Option<SiteChoice>,
    #[arg(long, value_parser = super::choice::parser::<PlannerKind>(), default_value_t = PlannerKind::Dreamer)]
    pub(super) planner: PlannerKind,
    #[command(flatten)]
    pub(super) tree: super::tree::TreeArgs,
    /// Tree search: the task's kind, which decides how the value model
    /// judges it; without it the model reads it from the task's wording.
    #[arg(long, value_enum, value_name = "KIND")]
    pub(super) task_kind: Option<super::tree::TaskKindArg>,
    /// Tree search on a site other than the sandbox: the shell command that
    /// puts the site back to its seed state (the search backtracks by reset
    /// and replay, so it needs one).
    #[arg(long, value_name = "CMD")]
    pub(super) reset_command: Option<String>,
    /// K: candidate actions kept after proposing.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=50))]
    candidates: u32,
    /// S: imagined trajectories per candidate.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=20))]
    sims: u32,
    /// N: reward samples per trajectory.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=50))]
    samples: u32,
    /// H: imagined steps per trajectory.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=10))]
    horizon: u32,
    /// What a reward sample that cannot be read does to its trajectory's
    /// mean: `zero` counts it 0 (the paper's reference), `skip` leaves it out.
    #[arg(long, value_enum, default_value_t = UnreadableArg::Zero)]
    unreadable_rewards: UnreadableArg,
    #[arg(long, default_value_t = 15, value_parser = clap::value_parser!(u32).range(1..=500))]
    pub(super) max_steps: u32,
    /// An image the task comes with (repeatable): roles that see get it
    /// after the objective, text-only roles are told it is there.
    #[arg(long = "task-image", value_name = "FILE")]
    pub(super) task_image: Vec<std::path::PathBuf>,
    #[arg(long, value_parser = super::choice::parser::<Autonomy>(), default_value_t = Autonomy::Guarded)]
    pub(super) autonomy: Autonomy,
    /// Per-role models (a models.toml file). Without it: OPENAI_API_KEY if set, else offline.
    #[arg(long, value_name = "FILE", conflicts_with = "offline")]
    pub(super) models: Option<std::path::PathBuf>,
    /// Use the lexical offline models: no key, no network.
    #[arg(long)]
    pub(super) offline: bool,
    /// Set-of-Mark: every role that sees screenshots gets them with each
    /// interactive element boxed and labelled with its id (as `observe --som`
    /// draws them), and its prompt explains the marks (`som = true` in
    /// models.toml does it for one role).
    #[arg(long)]
    pub(super) som: bool,
    /// Prompt templates to use instead of the built-in ones: DIR/NAME.txt
    /// (`dreamscope prompts --dump DIR` writes the built-ins out).
    #[arg(long, value_name = "DIR")]
    prompts: Option<std::path::PathBuf>,
    /// Print one JSON object per step and a summary, instead of the inspector.
    #[arg(long)]
    pub(super) no_tui: bool,
    /// Judge each executed step's predictions as it completes (the [judge]
    /// role); the judgements go into the session, as `dreamscope judge` does.
    #[arg(long)]
    pub(super) judge: bool,
    /// The inspector's colours: dark (default), light, high-contrast, or a theme file.
    #[arg(long, value_name = "NAME|FILE", env = "DREAMSCOPE_THEME")]
    pub(super) theme: Option<String>,
    /// A further domain navigation may reach (the start URL's site always can).
    #[arg(long = "allow-domain", value_name = "D")]
    pub(super) allow_domains: Vec<String>,
    /// Where the run's session is saved, one folder per run.
    #[arg(
        long,
        value_name = "DIR",
        default_value = "sessions",
        env = "DREAMSCOPE_SESSION_DIR"
    )]
    pub(super) session_dir: std::path::PathBuf,
    #[command(flatten)]
    pub(super) browser: BrowserArgs,
}

/// `--unreadable-rewards`, kept out of the domain's type so the core does
/// not depend on the argument parser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum UnreadableArg {
    Zero,
    Skip,
}

pub(super) fn roles(args: &RunArgs) -> anyhow::Result<(Roles, Masker)> {
    let mut config = super::models::load(args.models.as_deref(), args.offline)?;
    if args.som {
        config.mark_screenshots();
    }
    let prompts = match &args.prompts {
        Some(dir) => super::prompts::load_dir(dir)?,
        None => Prompts::default(),
    };
    let masker = super::replay::masker_for(&config);
    Ok((super::models::roles(&config, Arc::new(prompts))?, masker))
}

/// Where the run starts: the URL, or a sandbox site served for the run (the
/// server is pushed to `sandbox` and must be shut down by the caller).
pub(super) async fn start_url(
    args: &RunArgs,
    options: &mut dreamscope::browser::BrowserOptions,
    sandbox: &mut Vec<SandboxServer>,
) -> anyhow::Result<String> {
    Ok(match (&args.url, args.site) {
        (Some(url), _) => {
            // Refused before any browser opens it: an agent never starts on
            // the disk or on the browser's own pages.
            if let Some(reason) = dreamscope::planner::gate::refused_start(url) {
                anyhow::bail!("refusing --url: {reason}");
            }
            url.clone()
        }
        (None, Some(choice)) => {
            let sites = choice.sites();
            anyhow::ensure!(
                sites.len() == 1,
                "--site takes one site for a run: shop, classifieds or forum"
            );
            let server = SandboxServer::start(sites[0], 0).await?;
            let url = server.url().to_string();
            sandbox.push(server);
            // Nothing on the sandbox needs the web.
            options.local_only = true;
            url
        }
        (None, None) => anyhow::bail!("give --url or --site"),
    })
}

pub(super) fn run_config(args: &RunArgs, start_url: &str) -> anyhow::Result<RunConfig> {
    Ok(RunConfig {
        task: args.task.clone(),
        start_url: start_url.to_string(),
        settings: Settings {
            planner: args.planner,
            candidates: args.candidates as usize,
            sims: args.sims,
            samples: args.samples,
            horizon: args.horizon,
            unreadable_rewards: match args.unreadable_rewards {
                UnreadableArg::Zero => UnreadableRewards::Zero,
                UnreadableArg::Skip => UnreadableRewards::Skip,
            },
        },
        gate: GateRules::for_start(args.autonomy, start_url, &args.allow_domains),
        max_steps: args.max_steps,
        task_images: dreamscope::bench::runner::images::read_files(&args.task_image)?,
    })
}

/// What the session records about the run before its first event: the same for a bench's
/// runs, so it is the runner's.
pub(super) use dreamscope::bench::runner::record::session_meta;

pub async fn run_command(args: RunArgs) -> anyhow::Result<ExitCode> {
    if args.planner == PlannerKind::Tree {
        anyhow::ensure!(
            args.task_image.is_empty(),
            "tree search does not show --task-image to its roles yet; choose another planner"
        );
        return super::tree::run_command(args).await;
    }
    if !args.no_tui {
        return super::inspect::run(args).await;
    }
    let (roles, masker) = roles(&args)?;
    let mut options = args.browser.options()?;
    let mut sandbox: Vec<SandboxServer> = Vec::new();
    let start_url = start_url(&args, &mut options, &mut sandbox).await?;
    masker.add_url(&start_url);
    let config = run_config(&args, &start_url)?;
    let names = &roles.describe;
    if names.any_offline() {
        errln!("dreamscope: some roles use the OFFLINE models (lexical, no language model)");
    }
    errln!(
        "dreamscope: policy {}, refiner {}, world model {}, reward {}",
        names.policy,
        names.refiner,
        names.world_model,
        names.reward
    );
    let browser = CdpBrowser::launch(&options).await?;
    let meta = session_meta(args.autonomy, &config, &roles, &browser).await;
    // A step's line is printed once the journal has it (a kill -9 after a
    // line never loses that step).
    let print_step = |event: &PlanEvent| {
        let PlanEvent::StepEnded { report } = event else {
            return;
        };
        let chosen = report
            .chosen
            .as_ref()
            .map(ToString::to_string)
            .unwrap_or_else(|| "-".into());
        errln!(
            "step {}: {chosen}{}{}",
            report.step,
            if report.executed {
                ""
            } else {
                " (not executed)"
            },
            report
                .error
                .as_deref()
                .map(|e| format!(" error: {e}"))
                .unwrap_or_default()
        );
        match serde_json::to_string(report) {
            Ok(line) => outln!("{line}"),
            Err(e) => errln!("dreamscope: cannot print step {}: {e}", report.step),
        }
    };
    let (session_dir, events, recorder) =
        match super::replay::start_session(&args.session_dir, &meta, masker.clone(), print_step) {
            Ok(s) => s,
            Err(e) => {
                let _ = browser.close().await;
                return Err(e);
            }
        };
    errln!(
        "dreamscope: saving the session in {}",
        session_dir.display()
    );
    let (events, judging) = super::judge::tap(args.judge, &roles, events);
    let summary = run(&browser, &roles, &config, Emitter::new(events), |_| {}).await;
    super::judge::finish_tap(judging).await;
    super::replay::finish_session(recorder).await;
    // Printed as the journal holds it, so a replay prints the same.
    let mut summary = summary;
    summary.answer = summary.answer.map(|a| masker.scrub(&a));
    summary.error = summary.error.map(|e| masker.scrub(&e));
    summary.session = Some(session_dir.display().to_string());
    let _ = browser.close().await;
    for server in sandbox {
        server.shutdown().await;
    }
    outln!("{}", serde_json::to_string(&summary)?);
    if summary.status == RunStatus::Error && summary.steps == 0 {
        // The run never started: a setup problem.
        anyhow::bail!(
            "{}",
            summary
                .error
                .unwrap_or_else(|| "the run could not start".into())
        );
    }
    Ok(ExitCode::from(summary.status.exit_code()))
}
