//! `dreamscope judge SESSION`: the `[judge]` role reads every executed
//! step's predictions against what really happened; the judgements are
//! appended to the session's journal (a session judged twice keeps both).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Args;

use super::output::{errln, outln};
use dreamscope::judge::{Label, StepJudgement};
use dreamscope::planner::PlanEvent;
use dreamscope::planner::prompts::Prompts;
use dreamscope::session::judged::{Appender, judge_session};
use dreamscope::session::scorecard::{self, By, JudgedStep};

#[derive(Debug, Args)]
pub struct JudgeArgs {
    /// The session folder (a run prints it as `session`).
    session: PathBuf,
    /// The models file whose `[judge]` (or, without one, `[reward]`) judges.
    #[arg(long, value_name = "FILE", conflicts_with = "offline")]
    models: Option<PathBuf>,
    /// Judge with the lexical offline judge (no language model).
    #[arg(long)]
    offline: bool,
}

/// One line per judged step on stderr, as `replay --resimulate` prints.
pub fn step_line(j: &StepJudgement) -> String {
    let mut line = format!(
        "step {}: {} supported, {} contradicted, {} unverifiable",
        j.step,
        j.count(Label::Supported),
        j.count(Label::Contradicted),
        j.count(Label::Unverifiable)
    );
    let missed: usize = j.predictions.iter().map(|p| p.missed.len()).sum();
    if missed > 0 {
        line.push_str(&format!(", {missed} real changes missed"));
    }
    let failed = j.predictions.iter().filter(|p| p.error.is_some()).count();
    if failed > 0 {
        line.push_str(&format!("  ({failed} predictions not judged)"));
    }
    line
}

pub async fn run(args: JudgeArgs) -> anyhow::Result<ExitCode> {
    let session = super::replay::open(&args.session)?;
    let config = super::models::load(args.models.as_deref(), args.offline)?;
    let roles = super::models::roles(&config, Arc::new(Prompts::default()))?;
    let name = roles.describe.judge.clone();
    errln!("dreamscope: judging with {name}");
    if config.is_offline(dreamscope::llm::config::RoleName::Judge) {
        errln!("dreamscope: the judge is OFFLINE: lexical verdicts, no language model");
    }
    // Opened first: a journal that cannot take more lines is refused
    // before any model is paid.
    let mut appender = Appender::open(&session, super::output::masker())?;
    let judged = judge_session(&session, roles.judge.as_ref(), &name, |j| {
        errln!("{}", step_line(j));
    })
    .await;
    record(
        &mut appender,
        judged,
        &args.session,
        "no executed step with a prediction to judge",
    )
}

/// Appends each judgement to the journal, prints it as a JSON line, and ends
/// with the session's scorecard by world model; exit 1 when there was
/// nothing to judge.
fn record(
    appender: &mut Appender,
    judged: Vec<StepJudgement>,
    session: &std::path::Path,
    nothing: &str,
) -> anyhow::Result<ExitCode> {
    for j in &judged {
        appender.append(&PlanEvent::Judged {
            judgement: Box::new(j.clone()),
        })?;
        outln!("{}", serde_json::to_string(j)?);
    }
    if judged.is_empty() {
        errln!("dreamscope: {nothing}");
        return Ok(ExitCode::from(1));
    }
    let steps: Vec<JudgedStep> = judged
        .into_iter()
        .map(|judgement| JudgedStep {
            session: session.display().to_string(),
            judgement,
        })
        .collect();
    let card = scorecard::scorecard(&steps, By::Model);
    errln!("{}", scorecard::text(&card).trim_end());
    Ok(ExitCode::SUCCESS)
}

/// `run --judge`: a sender that judges each executed step on its way to
/// the recorder; without the flag, the recorder's own sender.
pub fn tap(
    enabled: bool,
    roles: &dreamscope::planner::Roles,
    record: tokio::sync::mpsc::UnboundedSender<dreamscope::planner::StepEvent>,
) -> (
    tokio::sync::mpsc::UnboundedSender<dreamscope::planner::StepEvent>,
    Option<tokio::task::JoinHandle<()>>,
) {
    if !enabled {
        return (record, None);
    }
    let names = dreamscope::judge::JudgeNames {
        judge: roles.describe.judge.clone(),
        world_model: roles.describe.world_model.clone(),
        resimulated: false,
    };
    errln!("dreamscope: judging each step with {}", names.judge);
    let (tx, handle) =
        dreamscope::session::judged_live::judging_tap(record, roles.judge.clone(), names);
    (tx, Some(handle))
}

/// Waits for the judgements still being made, so the journal has them.
pub async fn finish_tap(handle: Option<tokio::task::JoinHandle<()>>) {
    if let Some(h) = handle
        && let Err(e) = h.await
    {
        errln!("dreamscope: the judge stopped: {e}");
    }
}

/// `replay --resimulate --judge`: both world models' predictions judged,
/// appended, and scored side by side.
pub async fn resimulated(
    dir: &std::path::Path,
    session: &dreamscope::session::Session,
    roles: &dreamscope::planner::Roles,
) -> anyhow::Result<ExitCode> {
    errln!(
        "dreamscope: predicting again with {}, judging with {}",
        roles.describe.world_model,
        roles.describe.judge
    );
    let mut appender = Appender::open(session, super::output::masker())?;
    let sims = session.meta.settings.sims;
    let judged = dreamscope::session::judged::resimulate_and_judge(session, roles, sims, |a, b| {
        errln!("recorded   {}", step_line(a));
        errln!("resimulated {}", step_line(b));
    })
    .await;
    record(
        &mut appender,
        judged,
        dir,
        "no executed step to predict again",
    )
}
