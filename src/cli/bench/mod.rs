//! `dreamscope bench`: every task of a suite under every chosen planner, each
//! task in a fresh browser, checked by the task's evaluator; a report as a
//! table, JSON and Markdown. `bench merge` joins the reports of shards;
//! `bench check` says what a suite holds without running it.
//!
//! The runs themselves are `dreamscope::bench::runner`'s: this file and one per
//! published suite kind read the flags, build the runner's inputs (the models,
//! the browser options, the selection), print what it tells and write the report.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context as _;
use clap::{Args, Subcommand};

use dreamscope::bench::report::{self, BenchReport, TaskResult};
use dreamscope::bench::runner::{self, Bench, Planner, RunSettings, Selection};
use dreamscope::bench::{Suite, SuiteCheck, SuiteKind, SuiteSpec};
use dreamscope::planner::prompts::Prompts;

use super::BrowserArgs;
use super::progress::Stderr;

mod mind2web;
mod miniwob;
mod webarena;
use super::output::errln;

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchArgs {
    #[command(subcommand)]
    merge: Option<BenchCommand>,
    #[command(flatten)]
    run: BenchRunArgs,
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Join the JSON reports of shards into one report.
    Merge(MergeArgs),
    /// Load a suite and say what it holds (tasks found, loaded, refused and why, by site
    /// and by evaluator) without running anything.
    Check(CheckArgs),
}

#[derive(Debug, Args)]
struct CheckArgs {
    /// The suite: KIND:PATH (kinds: dreamscope, miniwob, webarena, visualwebarena,
    /// mind2web) or a folder of dreamscope task files; without it the built-in suite.
    #[arg(long, value_name = "SPEC")]
    suite: Option<SuiteSpec>,
    /// Print the report as JSON: {"tasks", "loaded", "refused": [{"id", "reason"}],
    /// "by_site", "by_evaluator"}.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    webarena: webarena::WebArenaArgs,
}

#[derive(Debug, Args)]
struct MergeArgs {
    /// Shard reports (`bench --shard I/N --out FILE`).
    #[arg(required = true)]
    reports: Vec<PathBuf>,
    /// Write the merged JSON report here.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Write the Markdown table here.
    #[arg(long, value_name = "FILE")]
    markdown: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub(super) struct BenchRunArgs {
    /// The suite: KIND:PATH (kinds: dreamscope, miniwob, webarena, visualwebarena,
    /// mind2web) or a folder of dreamscope task files (*.json); without it the built-in suite.
    #[arg(long, value_name = "SPEC")]
    suite: Option<SuiteSpec>,
    /// Planners, comma-separated: dreamer, reactive, reactive-vote, rerank, no-refine, tree.
    #[arg(long, value_delimiter = ',', default_value = "dreamer,reactive")]
    planner: Vec<String>,
    /// Per-role models (a models.toml file). Without it: OPENAI_API_KEY if set, else offline.
    #[arg(long, value_name = "FILE", conflicts_with = "offline")]
    models: Option<PathBuf>,
    #[arg(long)]
    offline: bool,
    /// Tasks run at once, each with its own browser and sites.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
    jobs: u32,
    /// Only shard I of N (1-based) of the suite, for a batch array.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Only the tasks whose id contains this text.
    #[arg(long, value_name = "TEXT")]
    only: Option<String>,
    /// Write the JSON report here.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Write the Markdown table here.
    #[arg(long, value_name = "FILE")]
    markdown: Option<PathBuf>,
    /// Where each task run's session goes.
    #[arg(long, value_name = "DIR", default_value = "sessions/bench")]
    session_dir: PathBuf,
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=100))]
    max_steps: u32,
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=50))]
    candidates: u32,
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=20))]
    sims: u32,
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=50))]
    samples: u32,
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=10))]
    horizon: u32,
    #[command(flatten)]
    tree: super::tree::TreeArgs,
    #[command(flatten)]
    browser: BrowserArgs,
    #[command(flatten)]
    miniwob: miniwob::MiniwobArgs,
    #[command(flatten)]
    mind2web: mind2web::Mind2WebArgs,
    #[command(flatten)]
    webarena: webarena::WebArenaArgs,
}

pub async fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    match args.merge {
        Some(BenchCommand::Merge(m)) => merge(m),
        Some(BenchCommand::Check(c)) => check(c),
        None => bench(args.run).await,
    }
}

fn check(args: CheckArgs) -> anyhow::Result<ExitCode> {
    let spec = args.suite.unwrap_or_else(SuiteSpec::builtin);
    let report = match (spec.kind, &spec.path) {
        (SuiteKind::Dreamscope, None) => SuiteCheck::of_suite(&Suite::builtin()?),
        (SuiteKind::Dreamscope, Some(dir)) => SuiteCheck::of_suite(&Suite::load_dir(dir)?),
        (SuiteKind::Miniwob, Some(dir)) => miniwob::check(dir)?,
        (SuiteKind::Mind2Web, Some(file)) => mind2web::check(file)?,
        (SuiteKind::WebArena | SuiteKind::VisualWebArena, Some(path)) => {
            webarena::check(spec.kind, path, &args.webarena)?
        }
        (kind, _) => anyhow::bail!("`bench check` cannot read {kind} suites yet"),
    };
    if args.json {
        super::output::out_text(&format!("{}\n", serde_json::to_string_pretty(&report)?));
    } else {
        super::output::out_text(&report.text(&spec.to_string()));
    }
    Ok(ExitCode::SUCCESS)
}

fn write_outputs(
    report: &BenchReport,
    out: Option<&PathBuf>,
    markdown: Option<&PathBuf>,
) -> anyhow::Result<()> {
    super::output::out_text(&report.table());
    // The report files are outputs too: task texts, URLs and errors pass the
    // masker as stdout does.
    let masker = super::output::masker();
    if let Some(path) = out {
        std::fs::write(path, masker.scrub(&serde_json::to_string_pretty(report)?))
            .with_context(|| format!("cannot write the report to {}", path.display()))?;
        errln!("dreamscope: the JSON report is in {}", path.display());
    }
    if let Some(path) = markdown {
        std::fs::write(path, masker.scrub(&report.markdown()))
            .with_context(|| format!("cannot write the table to {}", path.display()))?;
        errln!("dreamscope: the Markdown table is in {}", path.display());
    }
    Ok(())
}

fn merge(args: MergeArgs) -> anyhow::Result<ExitCode> {
    let mut texts = Vec::new();
    for path in &args.reports {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the report {}", path.display()))?;
        texts.push((path.display().to_string(), text));
    }
    let merged = report::merge(&texts)?;
    write_outputs(&merged, args.out.as_ref(), args.markdown.as_ref())?;
    Ok(ExitCode::SUCCESS)
}

/// The runner's inputs every suite kind shares: the planners, the models and the
/// browser options; and the models in one line, for the report.
fn prepare(args: &BenchRunArgs) -> anyhow::Result<(Bench, String)> {
    let planners = args
        .planner
        .iter()
        .map(|p| Planner::parse(p.trim()))
        .collect::<Result<Vec<_>, _>>()?;
    let config = super::models::load(args.models.as_deref(), args.offline)?;
    let masker = super::replay::masker_for(&config);
    let roles = super::models::roles(&config, Arc::new(Prompts::default()))?;
    let names = &roles.describe;
    let models = format!(
        "policy {}, refiner {}, world model {}, reward {}",
        names.policy, names.refiner, names.world_model, names.reward
    );
    if names.any_offline() {
        errln!("dreamscope: some roles use the OFFLINE models (lexical, no language model)");
    }
    let options = args.browser.options()?;
    let settings = RunSettings {
        max_steps: args.max_steps,
        candidates: args.candidates,
        sims: args.sims,
        samples: args.samples,
        horizon: args.horizon,
        tree: args.tree.settings(args.max_steps),
        session_dir: args.session_dir.clone(),
    };
    let bench = Bench {
        roles,
        masker,
        options,
        settings,
        planners,
        jobs: args.jobs as usize,
    };
    Ok((bench, models))
}

/// `--shard` and `--only`.
fn selection(args: &BenchRunArgs) -> Selection {
    Selection {
        shard: args.shard.clone(),
        only: args.only.clone(),
    }
}

/// Prints the table and writes the report files.
fn finish(
    args: &BenchRunArgs,
    models: String,
    results: Vec<TaskResult>,
) -> anyhow::Result<ExitCode> {
    super::progress::finish();
    let report = runner::report(results, models, args.shard.clone());
    write_outputs(&report, args.out.as_ref(), args.markdown.as_ref())?;
    Ok(ExitCode::SUCCESS)
}

async fn bench(args: BenchRunArgs) -> anyhow::Result<ExitCode> {
    let spec = args.suite.clone().unwrap_or_else(SuiteSpec::builtin);
    let suite = match (spec.kind, &spec.path) {
        (SuiteKind::Dreamscope, None) => Suite::builtin()?,
        (SuiteKind::Dreamscope, Some(dir)) => Suite::load_dir(dir)?,
        (SuiteKind::Miniwob, Some(dir)) => {
            let dir = dir.clone();
            return miniwob::bench(args, &dir).await;
        }
        (SuiteKind::Mind2Web, Some(file)) => {
            let file = file.clone();
            return mind2web::bench(args, &file).await;
        }
        (SuiteKind::WebArena | SuiteKind::VisualWebArena, Some(path)) => {
            let path = path.clone();
            return webarena::bench(args, spec.kind, &path).await;
        }
        (kind, _) => anyhow::bail!("`bench` cannot run {kind} suites yet"),
    };
    let tasks = runner::sandbox::select(&suite, &selection(&args))?;
    let (mut bench, models) = prepare(&args)?;
    // Nothing on the sandbox needs the web.
    bench.options.local_only = true;
    let results = runner::sandbox::run(Arc::new(bench), &tasks, Arc::new(Stderr)).await?;
    finish(&args, models, results)
}
