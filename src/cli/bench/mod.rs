//! `dreamscope bench`: every task of a suite under every chosen planner, each
//! task in a fresh browser, checked by the task's evaluator; a report as a
//! table, JSON and Markdown. `bench merge` joins the reports of shards;
//! `bench check` says what a suite holds without running it.
//!
//! This file runs dreamscope suites (the built-in sandbox sites, each task on
//! a freshly reset site) and holds what every suite kind shares: the models,
//! the browser options, [`drive`] (one planner on one task, recorded as a
//! session) and the report. Each published kind has its own file here.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::Context as _;
use clap::{Args, Subcommand};

use dreamscope::bench::report::{self, BenchReport, REPORT_FORMAT, TaskResult};
use dreamscope::bench::{
    HttpVisitor, Outcome, Suite, SuiteCheck, SuiteKind, SuiteSpec, Task, evaluate,
};
use dreamscope::browser::{Browser, BrowserOptions, CdpBrowser};
use dreamscope::planner::gate::{Autonomy, GatePolicy};
use dreamscope::planner::prompts::Prompts;
use dreamscope::planner::run::{self as agent, RunConfig};
use dreamscope::planner::tree::{TaskTypeSource, TreeTask};
use dreamscope::planner::watch::{EpisodeWatch, Unwatched};
use dreamscope::planner::{PlannerKind, Roles, Settings};
use dreamscope::sandbox::reset::SandboxSite;
use dreamscope::sandbox::{SandboxServer, Site};
use dreamscope::session::mask::Masker;

use super::BrowserArgs;

mod mind2web;
mod miniwob;
mod pool;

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

/// A planner of the bench: one of the run's, or tree search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Planner {
    Run(PlannerKind),
    Tree,
}

impl Planner {
    fn parse(text: &str) -> anyhow::Result<Planner> {
        if text == "tree" {
            return Ok(Planner::Tree);
        }
        PlannerKind::from_name(text).map(Planner::Run).ok_or_else(|| {
            anyhow::anyhow!(
                "`{text}` is not a planner; choose from dreamer, reactive, reactive-vote, rerank, no-refine, tree"
            )
        })
    }

    pub(super) fn name(self) -> &'static str {
        match self {
            Planner::Run(kind) => kind.as_str(),
            Planner::Tree => "tree",
        }
    }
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

/// What every run of a bench shares, whatever the suite's kind.
pub(super) struct Bench {
    pub roles: Roles,
    pub masker: Masker,
    pub options: BrowserOptions,
    pub args: BenchRunArgs,
    /// The models of each role, in one line, for the report.
    pub models: String,
    pub planners: Vec<Planner>,
}

impl Bench {
    /// Reads the planners and the models and prepares the browser options.
    fn prepare(args: BenchRunArgs) -> anyhow::Result<Bench> {
        let planners = args
            .planner
            .iter()
            .map(|p| Planner::parse(p.trim()))
            .collect::<anyhow::Result<Vec<_>>>()?;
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
        Ok(Bench {
            roles,
            masker,
            options,
            args,
            models,
            planners,
        })
    }

    /// Prints the table and writes the report files.
    fn finish(&self, mut results: Vec<TaskResult>) -> anyhow::Result<ExitCode> {
        super::progress::finish();
        results.sort_by(|a, b| (&a.task, &a.planner).cmp(&(&b.task, &b.planner)));
        let report = BenchReport {
            format: REPORT_FORMAT,
            models: self.models.clone(),
            shard: self.args.shard.clone(),
            tasks: results,
        };
        write_outputs(&report, self.args.out.as_ref(), self.args.markdown.as_ref())?;
        Ok(ExitCode::SUCCESS)
    }
}

/// One task as [`drive`] runs it, whatever suite it came from.
pub(super) struct RunSpec {
    pub id: String,
    pub site: String,
    pub kind: String,
    pub intent: String,
    pub start_url: String,
    /// The images the task comes with, for the roles that see.
    pub images: std::sync::Arc<[dreamscope::llm::Png]>,
}

impl RunSpec {
    fn of_task(task: &Task, start_url: String) -> RunSpec {
        RunSpec {
            id: task.id.clone(),
            site: task.site.name().into(),
            kind: task.kind.name().into(),
            intent: task.intent.clone(),
            start_url,
            images: std::sync::Arc::from([]),
        }
    }
}

/// What the workers of a dreamscope suite share.
struct Shared {
    bench: Bench,
    queue: Mutex<VecDeque<(Task, Planner)>>,
    results: Mutex<Vec<TaskResult>>,
    total: usize,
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
    let mut tasks: Vec<Task> = suite.tasks().to_vec();
    if let Some(text) = &args.shard {
        let (i, n) = report::parse_shard(text)?;
        tasks = report::shard(&tasks, i, n);
    }
    if let Some(only) = &args.only {
        tasks.retain(|t| t.id.contains(only.as_str()));
    }
    anyhow::ensure!(
        !tasks.is_empty(),
        "no task to run (check --suite, --shard, --only)"
    );
    let mut bench = Bench::prepare(args)?;
    // Nothing on the sandbox needs the web.
    bench.options.local_only = true;
    let planners = bench.planners.clone();
    let queue: VecDeque<(Task, Planner)> = tasks
        .iter()
        .flat_map(|t| planners.iter().map(move |p| (t.clone(), *p)))
        .collect();
    let total = queue.len();
    errln!(
        "dreamscope: {} tasks x {} planners = {total} runs, {} at a time",
        tasks.len(),
        planners.len(),
        bench.args.jobs
    );
    let jobs = bench.args.jobs as usize;
    let shared = Arc::new(Shared {
        bench,
        queue: Mutex::new(queue),
        results: Mutex::new(Vec::new()),
        total,
    });
    let workers: Vec<_> = (0..jobs)
        .map(|_| tokio::spawn(worker(shared.clone())))
        .collect();
    for w in workers {
        w.await.context("a bench worker stopped")??;
    }
    let results = std::mem::take(&mut *lock(&shared.results));
    shared.bench.finish(results)
}

pub(super) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A poisoned lock only means another worker panicked; the data is whole.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Takes runs from the queue until it is empty; its own sites, so runs in
/// parallel never share a site's state.
async fn worker(shared: Arc<Shared>) -> anyhow::Result<()> {
    let mut sites: BTreeMap<Site, SandboxServer> = BTreeMap::new();
    loop {
        let next = lock(&shared.queue).pop_front();
        let Some((task, planner)) = next else { break };
        if let std::collections::btree_map::Entry::Vacant(e) = sites.entry(task.site) {
            e.insert(SandboxServer::start(task.site, 0).await?);
        }
        let server = &sites[&task.site];
        let started = Instant::now();
        let result = match run_task(&shared.bench, server.url(), &task, planner).await {
            Ok(r) => r,
            Err(e) => failed(
                &RunSpec::of_task(&task, String::new()),
                planner,
                format!("{e:#}"),
            ),
        };
        let result = TaskResult {
            wall_ms: started.elapsed().as_millis() as u64,
            ..result
        };
        let done = {
            let mut results = lock(&shared.results);
            results.push(result.clone());
            results.len()
        };
        let line = format!(
            "[{done}/{}] {} {}: {} ({}, {} steps, {:.1} s){}",
            shared.total,
            task.id,
            planner.name(),
            if result.pass { "pass" } else { "FAIL" },
            result.status,
            result.steps,
            result.wall_ms as f64 / 1000.0,
            result
                .error
                .as_deref()
                .map(|e| format!(" error: {e}"))
                .unwrap_or_default()
        );
        super::progress::report(Some(&line), done, shared.total, "runs");
    }
    for (_, server) in sites {
        server.shutdown().await;
    }
    Ok(())
}

/// A result with nothing measured yet.
pub(super) fn blank(run: &RunSpec, planner: Planner) -> TaskResult {
    TaskResult {
        task: run.id.clone(),
        site: run.site.clone(),
        kind: run.kind.clone(),
        planner: planner.name().into(),
        pass: false,
        reason: String::new(),
        status: String::new(),
        steps: 0,
        wall_ms: 0,
        requests: 0,
        input_tokens: 0,
        output_tokens: 0,
        cost_usd: 0.0,
        session: None,
        error: None,
        suite: None,
        episode: None,
        seed: None,
        reward: None,
        search: None,
    }
}

pub(super) fn failed(run: &RunSpec, planner: Planner, error: String) -> TaskResult {
    TaskResult {
        reason: "the run could not be carried out".into(),
        status: "error".into(),
        error: Some(error),
        ..blank(run, planner)
    }
}

/// One task under one planner: reset the site, a fresh browser, the run,
/// then the evaluator on the final page, answer and site state.
async fn run_task(
    shared: &Bench,
    base: &str,
    task: &Task,
    planner: Planner,
) -> anyhow::Result<TaskResult> {
    let mut http = HttpVisitor::new(base)?;
    let reset = http.post("/__reset", &[]).await?;
    anyhow::ensure!(
        reset.status.is_success(),
        "resetting the site answered {}",
        reset.status
    );
    let start_url = format!("{}{}", base.trim_end_matches('/'), task.start);
    let browser = CdpBrowser::launch(&shared.options).await?;
    let run = RunSpec::of_task(task, start_url);
    let outcome = drive(shared, &browser, &run, planner).await;
    let final_url = match browser.observe(Default::default()).await {
        Ok((page, _)) => page.url,
        Err(e) => {
            tracing::warn!("bench: observing the final page: {e}");
            String::new()
        }
    };
    let _ = browser.close().await;
    let mut result = outcome?;
    let state_page = http.get("/__state").await?;
    let state: serde_json::Value =
        serde_json::from_str(&state_page.body).context("the site's /__state is not JSON")?;
    let verdict = evaluate(
        &task.evaluator,
        &Outcome {
            answer: result.answer.take(),
            final_url,
            state,
        },
    );
    Ok(TaskResult {
        pass: verdict.pass,
        reason: verdict.reason,
        ..result.result
    })
}

/// What a planner did on a task: the report's entry so far (the caller adds
/// the verdict) and the `stop` answer.
pub(super) struct Driven {
    pub result: TaskResult,
    pub answer: Option<String>,
}

/// The tree search on one task, on `site` (reset the way its suite resets
/// it), acting within `gate`'s autonomy and domains; recorded as a session
/// under `--session-dir`/tree.
pub(super) async fn drive_tree(
    shared: &Bench,
    browser: &CdpBrowser,
    run: &RunSpec,
    gate: &GatePolicy,
    site: SandboxSite<'_>,
) -> anyhow::Result<Driven> {
    let args = &shared.args;
    // The run's masker learns the password fields from the pages the site reaches.
    let masker = shared.masker.for_run();
    let site = site.masked_by(masker.clone());
    let planner = Planner::Tree;
    let mut result = blank(run, planner);
    let settings = args.tree.settings(args.max_steps);
    // The suite's kind decides the value rubric; a kind that is not
    // one of the three leaves it to the value model.
    let task_type = dreamscope::planner::roles::TaskType::parse(&run.kind);
    let task = TreeTask {
        intent: run.intent.clone(),
        task_type,
        task_type_from: if task_type.is_some() {
            TaskTypeSource::Suite
        } else {
            TaskTypeSource::Model
        },
        allowed_domains: gate.allowed_domains.clone(),
        autonomy: gate.autonomy,
    };
    let meta =
        super::tree::session_meta(&task, &run.start_url, &settings, &shared.roles, browser).await;
    let (outcome, dir) = super::tree::recorded(
        super::tree::SessionPlace {
            parent: &args.session_dir.join(planner.name()),
            meta: &meta,
            masker,
        },
        &site,
        &shared.roles,
        &task,
        settings,
        |_| {},
    )
    .await?;
    let summary = outcome.summary();
    result.status = outcome.status.name().into();
    result.steps = outcome.steps;
    result.requests = summary.llm.requests;
    result.input_tokens = summary.llm.input_tokens;
    result.output_tokens = summary.llm.output_tokens;
    result.cost_usd = summary.llm.cost_usd;
    let s = outcome.stats;
    result.search = Some(dreamscope::bench::report::SearchReport {
        searches: s.searches,
        nodes_valued: s.nodes_valued,
        max_nodes_per_search: s.max_nodes_per_search,
        budget: s.budget,
        replays: s.replays,
        diverged: s.diverged,
    });
    result.session = Some(dir.display().to_string());
    result.error = outcome.error.clone();
    Ok(Driven {
        result,
        answer: outcome.answer,
    })
}

/// One planner on one task in `browser`, recorded as a session under
/// `--session-dir`/PLANNER.
pub(super) async fn drive(
    shared: &Bench,
    browser: &CdpBrowser,
    run: &RunSpec,
    planner: Planner,
) -> anyhow::Result<Driven> {
    // The sandbox is where mistakes cost nothing: the agent may
    // buy and delete, which state-changing tasks need.
    let gate = GatePolicy::for_start(Autonomy::Auto, &run.start_url, &[]);
    drive_with(shared, browser, run, planner, gate, &Unwatched).await
}

/// [`drive`] under `gate` (live sites want a person's say on what is
/// risky), ending also when `watch` says the page's episode is over.
pub(super) async fn drive_with(
    shared: &Bench,
    browser: &CdpBrowser,
    run: &RunSpec,
    planner: Planner,
    gate: GatePolicy,
    watch: &dyn EpisodeWatch,
) -> anyhow::Result<Driven> {
    let args = &shared.args;
    let start_url = run.start_url.as_str();
    let mut result = blank(run, planner);
    match planner {
        Planner::Tree => {
            // Inside the sandbox suites a site resets through its /__reset.
            let site = SandboxSite::new(browser, start_url)?;
            drive_tree(shared, browser, run, &gate, site).await
        }
        Planner::Run(kind) => {
            let config = RunConfig {
                task: run.intent.clone(),
                start_url: start_url.to_string(),
                settings: Settings {
                    planner: kind,
                    candidates: args.candidates as usize,
                    sims: args.sims,
                    samples: args.samples,
                    horizon: args.horizon,
                    ..Settings::default()
                },
                gate,
                max_steps: args.max_steps,
                task_images: run.images.clone(),
            };
            let meta =
                super::run::session_meta(config.gate.autonomy, &config, &shared.roles, browser)
                    .await;
            let parent = args.session_dir.join(planner.name());
            let (dir, events, recorder) =
                super::replay::start_session(&parent, &meta, shared.masker.for_run(), |_| {})?;
            let events = dreamscope::planner::Emitter::new(events);
            let summary =
                agent::run_watched(browser, &shared.roles, &config, watch, events, |_| {}).await;
            super::replay::finish_session(recorder).await;
            // The name the summary's JSON uses (`max_steps`, ...).
            result.status = serde_json::to_value(summary.status)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default();
            result.steps = summary.steps;
            result.requests = summary.llm.requests;
            result.input_tokens = summary.llm.input_tokens;
            result.output_tokens = summary.llm.output_tokens;
            result.cost_usd = summary.llm.cost_usd;
            result.session = Some(dir.display().to_string());
            result.error = summary.error.clone();
            Ok(Driven {
                result,
                answer: summary.answer,
            })
        }
    }
}
