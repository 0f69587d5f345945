//! `bench --suite mind2web:FILE`: Online-Mind2Web / Mind2Web-Live tasks on their live
//! sites. Each run may go only to its task's website (and `--allow-domain`), under
//! `guarded` autonomy by default (a risky step ends the run as needing approval rather
//! than buying or posting on a real site); afterwards the `[judge]` role reads the recorded
//! run and its verdict, with the reasons, goes into the session and the report. The flags;
//! the runs are `dreamscope::bench::runner::mind2web`'s.

use std::path::Path;
use std::process::ExitCode;

use clap::Args;

use dreamscope::bench::SuiteCheck;
use dreamscope::bench::mind2web;
use dreamscope::bench::runner::{self, mind2web::LiveOptions};
use dreamscope::planner::gate::Autonomy;

use super::BenchRunArgs;
use crate::cli::progress::Stderr;

#[derive(Debug, Clone, Args)]
pub(super) struct Mind2WebArgs {
    /// Mind2Web: how far the agent acts alone on the live sites (`auto` also lets it
    /// submit, buy and delete; `guarded` ends a run at such a step).
    #[arg(long, value_parser = crate::cli::choice::parser::<Autonomy>(), default_value_t = Autonomy::Guarded)]
    autonomy: Autonomy,
    /// Mind2Web: more domains the runs may reach beside each task's website (repeatable).
    #[arg(long = "allow-domain", value_name = "DOMAIN")]
    allow_domains: Vec<String>,
}

pub(super) fn check(file: &Path) -> anyhow::Result<SuiteCheck> {
    Ok(mind2web::load(file)?.check)
}

pub(super) async fn bench(args: BenchRunArgs, file: &Path) -> anyhow::Result<ExitCode> {
    let tasks = runner::mind2web::select(file, &super::selection(&args), &Stderr)?;
    let options = LiveOptions {
        autonomy: args.mind2web.autonomy,
        allow_domains: args.mind2web.allow_domains.clone(),
    };
    let (bench, models) = super::prepare(&args)?;
    let results = runner::mind2web::run(&bench, &tasks, &options, &Stderr).await?;
    super::finish(&args, models, results)
}
