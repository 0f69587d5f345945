//! Flags and subcommands (ARCHITECTURE.md, Code map). The only place that reads the
//! environment and config files, and composes the adapters.

mod bench;
mod choice;
mod eval;
mod explore;
mod export;
mod inspect;
mod judge;
mod logging;
mod models;
mod observe;
pub(crate) mod output;
mod progress;
mod prompts;
mod replay;
mod run;
mod sandbox;
mod scorecard;
mod tree;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};

use dreamscope::browser::BrowserOptions;

#[derive(Debug, Parser)]
#[command(
    name = "dreamscope",
    version,
    about = "A terminal inspector for web agents that plan by imagination",
    long_about = "dreamscope plans web actions by simulation (WebDreamer): a world model imagines what each \
                  candidate action would do, a reward model judges the imagined outcome, and only the best \
                  action is executed."
)]
pub struct Cli {
    /// Without a command: the demo (the shop, a sample task, the inspector).
    #[command(subcommand)]
    command: Option<Command>,
    /// Where the log goes (default: $XDG_STATE_HOME/dreamscope/dreamscope.log).
    #[arg(long, global = true, value_name = "FILE")]
    log: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Observe a page: url, title, tabs, then one line per element.
    Observe(observe::ObserveArgs),
    /// Run the agent on a task, planning by simulation.
    Run(run::RunArgs),
    /// List the prompt templates, or write the built-ins out to edit them.
    Prompts(prompts::PromptsArgs),
    /// Serve the built-in websites (shop, classifieds, forum) on 127.0.0.1 until Ctrl-C.
    Sandbox(sandbox::SandboxArgs),
    /// Replay a recorded session, or plan its steps again with other models.
    Replay(replay::ReplayArgs),
    /// Export a session as HTML, world-model training pairs or an intrinsic-evaluation set.
    Export(export::ExportArgs),
    /// Evaluate models on a dataset.
    Eval(eval::EvalArgs),
    /// Judge a session's predictions against what really happened (the [judge] role); appended to its journal.
    Judge(judge::JudgeArgs),
    /// What judged sessions say about their world models: claim precision, contradictions, recall, per model/action/site.
    Scorecard(scorecard::ScorecardArgs),
    /// Run a task suite on the sandbox under several planners and report (`bench merge` joins shards).
    // Boxed: its flags (every suite kind's, tree search's) outweigh the others'.
    Bench(Box<bench::BenchArgs>),
    /// Collect world-model training data by random walks from seed URLs (WebDreamer's data synthesis).
    Explore(explore::ExploreArgs),
}

/// How to get a browser; shared by every command that drives one.
#[derive(Debug, Args, Clone)]
pub struct BrowserArgs {
    /// Show the browser window instead of running headless.
    #[arg(long, conflicts_with = "cdp")]
    headed: bool,
    /// Attach to a running browser at this DevTools address (ws://... or http://host:port).
    #[arg(long, value_name = "WS_URL")]
    cdp: Option<String>,
    /// Refuse every host but localhost (for saved pages and the sandbox).
    #[arg(long)]
    local_only: bool,
    /// Seconds to wait for a page to load.
    #[arg(long, value_name = "SECS", default_value_t = 15.0)]
    page_timeout: f64,
}

impl BrowserArgs {
    fn options(&self) -> anyhow::Result<BrowserOptions> {
        if !(self.page_timeout.is_finite()
            && self.page_timeout > 0.0
            && self.page_timeout <= 3600.0)
        {
            anyhow::bail!(
                "--page-timeout must be a number of seconds between 0 and 3600, not {}",
                self.page_timeout
            );
        }
        Ok(BrowserOptions {
            headed: self.headed,
            cdp_url: self.cdp.clone(),
            local_only: self.local_only,
            navigation_timeout: Duration::from_secs_f64(self.page_timeout),
            ..BrowserOptions::default()
        })
    }
}

pub async fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    // The process's one masker: the log, stdout and stderr, the journal and
    // the inspector all go through it; the commands teach it the run's keys.
    logging::init(cli.log.as_deref(), output::masker());
    match cli.command {
        None => inspect::demo().await,
        Some(Command::Observe(args)) => observe::run(args).await,
        Some(Command::Sandbox(args)) => sandbox::run(args).await,
        Some(Command::Run(args)) => run::run_command(args).await,
        Some(Command::Prompts(args)) => prompts::prompts_command(args),
        Some(Command::Replay(args)) => replay::run(args).await,
        Some(Command::Export(args)) => export::run(args),
        Some(Command::Eval(args)) => eval::run(args).await,
        Some(Command::Judge(args)) => judge::run(args).await,
        Some(Command::Scorecard(args)) => scorecard::run(args),
        Some(Command::Bench(args)) => bench::run(*args).await,
        Some(Command::Explore(args)) => explore::run(args).await,
    }
}
