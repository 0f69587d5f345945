//! `dreamscope explore`: random walks from seed URLs into world-model
//! training data (WebDreamer's data synthesis), resumable and shardable.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context as _;
use clap::Args;

use dreamscope::browser::{Browser, BrowserOptions, CdpBrowser};
use dreamscope::explore::describe::{Describer, ModelDescriber, ObservedDescriber};
use dreamscope::explore::query::{ModelQueries, PageWords, QueryWriter};
use dreamscope::explore::seeds::{Seed, parse_seeds, shard_seeds};
use dreamscope::explore::store::{Manifest, Store};
use dreamscope::explore::summary::{Summary, counts};
use dreamscope::explore::walk::ActionMix;
use dreamscope::explore::{ExploreError, ExploreEvent, ExploreSettings, Explorer, Run};
use dreamscope::llm::config::RoleName;
use dreamscope::planner::prompts::{Prompts, Sight};
use dreamscope::sandbox::{SandboxServer, start_sites};
use dreamscope::shard::Shard;

use super::BrowserArgs;
use super::models::RoleModels;
use super::output::{errln, outln};
use super::sandbox::SiteChoice;

#[derive(Debug, Args)]
pub struct ExploreArgs {
    /// A file of seed URLs, one per line (`#` starts a comment).
    #[arg(long, value_name = "FILE", required_unless_present = "site")]
    seeds: Option<PathBuf>,
    /// Explore the built-in sandbox sites instead, served on 127.0.0.1.
    #[arg(long, value_enum, conflicts_with = "seeds")]
    site: Option<SiteChoice>,
    /// Instances each walk collects.
    #[arg(long, default_value_t = 10, value_name = "N")]
    steps: usize,
    /// Walks from each seed.
    #[arg(long, default_value_t = 1, value_name = "W")]
    walks: usize,
    /// Instances per site (host) at most, over all its walks.
    #[arg(long, default_value_t = 1000, value_name = "M")]
    max_per_site: usize,
    /// The output folder; an existing one is continued.
    #[arg(long, default_value = "explore", value_name = "DIR")]
    out: PathBuf,
    /// Only shard I of N (1-based) of the seeds, for a batch array.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// How often each interaction is drawn (the default keeps about the
    /// paper's share of clicks: hovers that change nothing are dropped).
    #[arg(long, default_value = "click=0.76,hover=0.08,type=0.1,select=0.06")]
    mix: String,
    /// Makes the walks' choices repeatable.
    #[arg(long, default_value_t = 0, value_name = "S")]
    rng_seed: u64,
    /// The chance that a step first scrolls down, when the page goes on below
    /// the viewport (scrolls are not instances).
    #[arg(long, default_value_t = 0.1, value_name = "P")]
    scroll_chance: f64,
    /// Walks at once, each in its own browser.
    #[arg(long, default_value_t = 1, value_name = "J")]
    jobs: usize,
    /// Model settings (models.toml): `[describer]` describes transitions,
    /// `[policy]` writes what is typed.
    #[arg(long, value_name = "FILE")]
    models: Option<PathBuf>,
    /// Describe transitions from the observed difference, type the page's own words.
    #[arg(long)]
    offline: bool,
    /// Prompt templates to use instead of the built-ins (DIR/NAME.txt, e.g.
    /// describer_change.txt; `dreamscope prompts --dump DIR` writes them out).
    #[arg(long, value_name = "DIR")]
    prompts: Option<PathBuf>,
    /// Put each screenshot into train.jsonl as base64 PNG instead of its
    /// path (as `export --format training --embed-images`).
    #[arg(long)]
    embed_images: bool,
    #[command(flatten)]
    browser: BrowserArgs,
}

fn settings(args: &ExploreArgs) -> anyhow::Result<ExploreSettings> {
    anyhow::ensure!(
        (1..=10_000).contains(&args.steps),
        "--steps must be between 1 and 10000, not {}",
        args.steps
    );
    anyhow::ensure!(
        (1..=100_000).contains(&args.walks),
        "--walks must be between 1 and 100000, not {}",
        args.walks
    );
    anyhow::ensure!(args.max_per_site >= 1, "--max-per-site must be at least 1");
    anyhow::ensure!(
        (1..=64).contains(&args.jobs),
        "--jobs must be between 1 and 64, not {}",
        args.jobs
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&args.scroll_chance),
        "--scroll-chance must be between 0 and 1, not {}",
        args.scroll_chance
    );
    let mix: ActionMix = args.mix.parse()?;
    Ok(ExploreSettings {
        steps: args.steps,
        walks: args.walks,
        max_per_site: args.max_per_site,
        mix,
        rng_seed: args.rng_seed,
        scroll_chance: args.scroll_chance,
        ..ExploreSettings::default()
    })
}

/// The seeds, and the sandbox servers that serve them when `--site` is used.
async fn seeds(args: &ExploreArgs) -> anyhow::Result<(Vec<Seed>, Vec<SandboxServer>)> {
    if let Some(site) = args.site {
        let servers = start_sites(&site.sites(), 0).await?;
        let text: String = servers.iter().map(|s| format!("{}\n", s.url())).collect();
        return Ok((parse_seeds(&text, "--site")?, servers));
    }
    // `required_unless_present` makes one of the two present.
    let path = args.seeds.clone().unwrap_or_default();
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read the seed file {}", path.display()))?;
    Ok((parse_seeds(&text, &path.display().to_string())?, Vec::new()))
}

struct Models {
    describer: Box<dyn Describer>,
    queries: Box<dyn QueryWriter>,
    what: String,
}

fn models(args: &ExploreArgs) -> anyhow::Result<Models> {
    let config = super::models::load(args.models.as_deref(), args.offline)?;
    let prompts = match &args.prompts {
        Some(dir) => super::prompts::load_dir(dir)?,
        None => Prompts::default(),
    };
    let mut roles = RoleModels::new(&config, Arc::new(prompts));
    let describer: Box<dyn Describer> = match roles.llm(RoleName::Describer)? {
        Some(r) => Box::new(ModelDescriber {
            model: r.model,
            prompts: r.prompts,
            detail: r.detail,
            // Descriptions are facts, not samples.
            temperature: 0.0,
            max_tokens: r.max_tokens.min(400),
            images: r.sight != Sight::TextOnly,
        }),
        None => Box::new(ObservedDescriber),
    };
    let queries: Box<dyn QueryWriter> = match roles.llm(RoleName::Policy)? {
        Some(r) => Box::new(ModelQueries {
            model: r.model,
            prompts: r.prompts,
            detail: r.detail,
            temperature: r.temperature,
            images: r.sight != Sight::TextOnly,
        }),
        None => Box::new(PageWords),
    };
    let what = format!(
        "describer {}, queries {}",
        if config.is_offline(RoleName::Describer) {
            "OFFLINE (lexical: worded from the element lists' difference, no screenshots)"
                .to_string()
        } else {
            roles.describe(RoleName::Describer)
        },
        if config.is_offline(RoleName::Policy) {
            "OFFLINE (the page's own words)".to_string()
        } else {
            roles.describe(RoleName::Policy)
        }
    );
    Ok(Models {
        describer,
        queries,
        what,
    })
}

/// How many times a crashed browser is started again before giving up.
const RELAUNCHES: u32 = 3;

pub async fn run(args: ExploreArgs) -> anyhow::Result<ExitCode> {
    let settings = settings(&args)?;
    let shard: Shard = match &args.shard {
        Some(text) => text.parse()?,
        None => Shard::ALL,
    };
    let models = models(&args)?;
    let mut options = args.browser.options()?;
    let (all, servers) = seeds(&args).await?;
    if args.site.is_some() {
        // Nothing on the sandbox needs the web.
        options.local_only = true;
    }
    let mine = shard_seeds(&all, shard);
    let (store, resume) = Store::open(&args.out, &Manifest::of_run(&settings, shard, &all))?;
    if mine.is_empty() {
        errln!(
            "dreamscope: shard {shard} holds none of the {} seeds; nothing to do",
            all.len()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let resumed: usize = resume.walks.values().map(|p| p.instances).sum();
    errln!(
        "dreamscope: exploring {} seeds x {} walks x {} steps into {}, {} at a time{}; {}",
        mine.len(),
        settings.walks,
        settings.steps,
        args.out.display(),
        args.jobs,
        if resumed > 0 {
            format!(" (continuing: {resumed} instances already there)")
        } else {
            String::new()
        },
        models.what
    );
    let run = Run::new(&mine, &settings, store, resume);
    let work = Work {
        run: &run,
        options: &options,
        settings: &settings,
        models: &models,
    };
    // The first failure (a describer that is down) stops every worker; the
    // journal keeps whole lines, so their walks go on in the next run.
    let workers = futures::future::try_join_all((0..args.jobs).map(|_| work.worker()));
    let outcome = tokio::select! {
        results = workers => Some(results),
        _ = tokio::signal::ctrl_c() => None,
    };
    super::progress::finish();
    let summary = finish(&run.store(), args.embed_images)?;
    for server in servers {
        server.shutdown().await;
    }
    match outcome {
        Some(Err(e)) => Err(e),
        None => {
            super::output::err_text(&summary.table());
            outln!("{}", serde_json::to_string(&summary)?);
            errln!(
                "dreamscope: stopped; the same command continues where this run stopped ({})",
                args.out.display()
            );
            Ok(ExitCode::from(1))
        }
        Some(Ok(_)) => {
            super::output::err_text(&summary.table());
            outln!("{}", serde_json::to_string(&summary)?);
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// What every worker of a run uses.
struct Work<'a> {
    run: &'a Run,
    options: &'a BrowserOptions,
    settings: &'a ExploreSettings,
    models: &'a Models,
}

impl Work<'_> {
    /// Walks in its own browser until the run has none left; a browser that
    /// crashes is replaced a few times, its walk taken up again.
    async fn worker(&self) -> anyhow::Result<()> {
        let mut relaunches = 0;
        loop {
            if self.run.walks_left() == 0 {
                return Ok(());
            }
            let browser = CdpBrowser::launch(self.options).await?;
            let explorer = Explorer {
                browser: &browser,
                describer: self.models.describer.as_ref(),
                queries: self.models.queries.as_ref(),
                settings: self.settings,
            };
            let outcome = explorer.work(self.run, &on_event).await;
            let _ = browser.close().await;
            match outcome {
                Ok(()) => return Ok(()),
                Err(ExploreError::BrowserLost) if relaunches < RELAUNCHES => {
                    relaunches += 1;
                    errln!(
                        "dreamscope: a browser was lost; starting a new one ({relaunches}/{RELAUNCHES})"
                    );
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
}

fn on_event(event: ExploreEvent) {
    match event {
        ExploreEvent::Instance { done, total, .. } => {
            super::progress::report(None, done, total, "instances");
        }
        ExploreEvent::WalkEnded {
            done,
            total,
            instances,
            instances_total,
            end,
        } => {
            let dropped = counts(&end.dropped, "");
            let line = format!(
                "[walk {done}/{total}] seed {} walk {}: {}, {} instances{}{}",
                end.seed,
                end.walk,
                end.end,
                end.instances,
                end.reason
                    .as_deref()
                    .map(|r| format!(" ({r})"))
                    .unwrap_or_default(),
                if dropped.is_empty() {
                    String::new()
                } else {
                    format!("; dropped {dropped}")
                }
            );
            // The bar counts instances throughout; the line counts walks.
            super::progress::report(Some(&line), instances, instances_total, "instances");
        }
    }
}

/// Writes `train.jsonl` and `summary.json` from the journal.
fn finish(store: &Store, embed_images: bool) -> anyhow::Result<Summary> {
    let mut summary = Summary::default();
    store.write_training(embed_images, |r| summary.count(r))?;
    summary.count_walk_ends(store.dir())?;
    let path = store.dir().join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(summary)
}
