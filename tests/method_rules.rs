//! The method's rules against the scripted OpenAI-compatible server on
//! loopback: the described history every role sees, repeats judged by the
//! element acted on (real Chromium, real pages), the reactive baseline's one
//! sample, and how unreadable reward samples count.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::sync::Arc;
use std::time::Duration;

use dreamscope::browser::{Browser, CdpBrowser};
use dreamscope::domain::{Action, DecidedBy, Element, ElementId, Observation, UnreadableRewards};
use dreamscope::llm::Png;
use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::planner::Emitter;
use dreamscope::planner::gate::{Autonomy, GateRules};
use dreamscope::planner::run::{RunConfig, RunStatus, StepReport, run};
use dreamscope::planner::{PlannerKind, Roles, Settings, StepContext, plan_step};
use dreamscope::session::{
    FORMAT_VERSION, ModelIds, Recorder, Session, SessionMeta, SessionSettings, spawn_recorder,
};

fn roles(server: &ScriptedServer) -> Roles {
    common::scripted_roles(server, Duration::from_secs(5))
}

fn answer(action: &str) -> String {
    format!("I look at the page. In summary, the next action I will perform is ```{action}```")
}

const SUCCESS: &str =
    "Thoughts: fine.\nStatus: \"success\"\nOn the right track to success: \"yes\"";

/// The id the element list shows on the first line containing `pattern`.
fn id_of(text: &str, pattern: &str) -> String {
    text.lines()
        .find(|l| l.contains(pattern))
        .and_then(|l| l.trim_start().trim_start_matches('[').split(']').next())
        .unwrap_or("?")
        .to_string()
}

/// A policy that always clicks the element whose line contains `pattern`,
/// a world model and a reward that answer anything readable.
fn clicking(pattern: &'static str) -> Script {
    Script::new()
        .rule(Rule::role("policy").reply_with(move |r| {
            vec![answer(&format!("click [{}]", id_of(&r.text, pattern))); r.n as usize]
        }))
        .rule(Rule::role("world_model").reply(["State changes: another page opens."]))
        .rule(Rule::role("reward").reply([SUCCESS]))
}

fn small() -> Settings {
    Settings {
        candidates: 1,
        sims: 1,
        samples: 1,
        ..Settings::default()
    }
}

async fn run_on_chain(
    script: Script,
    max_steps: u32,
) -> (
    ScriptedServer,
    Vec<StepReport>,
    RunStatus,
    (tempfile::TempDir, Session),
) {
    let fixtures = common::fixture_server().await;
    let server = ScriptedServer::start(script).await.unwrap();
    let browser = CdpBrowser::launch(&common::test_options()).await.unwrap();
    let start = fixtures.url("/fixtures/chain.html");
    let config = RunConfig {
        task: "Read every page".into(),
        start_url: start.clone(),
        settings: small(),
        gate: GateRules::for_start(Autonomy::Auto, &start, &[]),
        max_steps,
        task_images: Default::default(),
    };
    // Recorded as the CLI records a run, so the journal's history can be read back.
    let tmp = tempfile::tempdir().unwrap();
    let meta = SessionMeta {
        format: FORMAT_VERSION,
        dreamscope: "test".into(),
        created: "2026-01-01T00:00:00Z".into(),
        task: config.task.clone(),
        start_url: start.clone(),
        settings: SessionSettings::from(config.settings),
        max_steps,
        autonomy: "auto".into(),
        models: ModelIds::default(),
        offline: false,
        browser: None,
        note: None,
    };
    let recorder = Recorder::create(&tmp.path().join("s"), &meta).unwrap();
    let dir = recorder.dir().to_path_buf();
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    let recording = spawn_recorder(recorder, rx);
    let mut reports = Vec::new();
    let summary = run(&browser, &roles(&server), &config, Emitter::new(tx), |r| {
        reports.push(r.clone())
    })
    .await;
    recording.await.unwrap().unwrap();
    let _ = browser.close().await;
    assert_eq!(summary.error, None);
    let session = Session::open(&dir).unwrap();
    // The folder stays while the session is read: steps are decoded from it.
    (server, reports, summary.status, (tmp, session))
}

fn texts(server: &ScriptedServer, role: &str) -> Vec<String> {
    server
        .requests()
        .into_iter()
        .filter(|r| r.role.as_deref() == Some(role))
        .map(|r| r.text)
        .collect()
}

#[tokio::test(flavor = "multi_thread")]
async fn the_same_click_on_successive_renumbered_pages_is_no_repeat_and_history_names_each_target()
{
    // The policy clicks whatever id the "Go to page" link has: the same
    // text `click [k]` on every page, another element each time.
    let (server, reports, status, (_tmp, session)) =
        run_on_chain(clicking("[link] [Go to page"), 5).await;
    assert_eq!(
        status,
        RunStatus::MaxSteps,
        "five clicks of `click [k]` are five different clicks"
    );
    assert_eq!(reports.len(), 5);
    let chosen: Vec<String> = reports
        .iter()
        .map(|r| {
            r.chosen
                .as_ref()
                .map(ToString::to_string)
                .unwrap_or_default()
        })
        .collect();
    assert!(
        chosen.windows(2).all(|w| w[0] == w[1]),
        "the same text each step: {chosen:?}"
    );
    let targets: Vec<&str> = reports
        .iter()
        .map(|r| r.target.as_ref().map(|t| t.name.as_str()).unwrap_or(""))
        .collect();
    assert_eq!(
        targets,
        [
            "Go to page 2",
            "Go to page 3",
            "Go to page 4",
            "Go to page 5",
            "Go to page 6"
        ],
        "the journal keeps each target as it was"
    );

    // Every role that sees history gets the described form.
    let id = chosen[0]
        .trim_start_matches("click [")
        .trim_end_matches(']')
        .to_string();
    let line = format!("click [{id}] where [{id}] is [link] [Go to page 2]");
    let later = format!("click [{id}] where [{id}] is [link] [Go to page 4]");
    let policy = texts(&server, "policy");
    assert_eq!(policy.len(), 5);
    assert!(!policy[0].contains(&line), "nothing happened before step 1");
    assert!(policy[1].contains(&line), "{}", policy[1]);
    assert!(
        policy[4].contains(&line) && policy[4].contains(&later),
        "{}",
        policy[4]
    );
    let reward = texts(&server, "reward");
    assert!(!reward.is_empty());
    assert!(
        reward.last().unwrap().contains(&later),
        "{}",
        reward.last().unwrap()
    );
    assert!(
        !policy[4].contains(&format!("click [{id}]\n")),
        "no bare id line in the history"
    );

    // The journal gives replay and resimulate the history the run planned on.
    let fifth = session.steps().find(|s| s.step == 5).expect("step 5");
    assert_eq!(fifth.history().len(), 4);
    assert_eq!(fifth.history()[0], line);
    assert_eq!(fifth.history()[2], later);
}

#[tokio::test(flavor = "multi_thread")]
async fn the_same_click_on_an_unchanged_page_ends_the_run_after_three_repeats() {
    let (_server, reports, status, _) = run_on_chain(clicking("[button] [Show more]"), 10).await;
    assert_eq!(status, RunStatus::Repeated);
    // The first click and three repeats run; the fourth repeat is never planned.
    assert_eq!(reports.len(), 4);
    assert!(reports.iter().all(|r| r.executed));
    assert!(
        reports.iter().all(|r| r.url == reports[0].url),
        "the page never changed"
    );
}

fn link(id: u32, name: &str) -> Element {
    Element {
        id: Some(ElementId(id)),
        role: "link".into(),
        name: name.into(),
        ..Element::default()
    }
}

fn ctx() -> StepContext {
    StepContext {
        task: "Open the Hats category".into(),
        observation: Arc::new(Observation {
            url: "http://127.0.0.1:9/".into(),
            title: "Shop".into(),
            elements: vec![link(1, "Shoes"), link(2, "Hats")],
            ..Observation::default()
        }),
        screenshot: Some(Png(Arc::new(b"\x89PNG fake".to_vec()))),
        history: Vec::new(),
        task_images: Arc::default(),
    }
}

fn requests(server: &ScriptedServer, role: &str) -> Vec<u32> {
    server
        .requests()
        .into_iter()
        .filter(|r| r.role.as_deref() == Some(role))
        .map(|r| r.n)
        .collect()
}

#[tokio::test]
async fn reactive_executes_one_policy_sample_and_reactive_vote_the_majority_of_n() {
    let script = || {
        Script::new().rule(Rule::role("policy").reply([
            answer("click [2]"),
            answer("click [1]"),
            answer("click [1]"),
        ]))
    };
    let server = ScriptedServer::start(script()).await.unwrap();
    let reactive = Settings {
        planner: PlannerKind::Reactive,
        ..Settings::default()
    };
    let plan = plan_step(&roles(&server), &reactive, &ctx(), Emitter::none())
        .await
        .unwrap();
    assert_eq!(
        requests(&server, "policy"),
        [1],
        "one request for one sample"
    );
    assert_eq!(server.requests().len(), 1, "nothing else is asked");
    assert_eq!(plan.samples, 1);
    assert_eq!(
        plan.chosen_action(),
        Some(&Action::Click { id: ElementId(2) })
    );

    let server = ScriptedServer::start(script()).await.unwrap();
    let vote = Settings {
        planner: PlannerKind::ReactiveVote,
        ..Settings::default()
    };
    let plan = plan_step(&roles(&server), &vote, &ctx(), Emitter::none())
        .await
        .unwrap();
    assert_eq!(requests(&server, "policy"), [20], "n = max(2K, 20)");
    assert_eq!(
        plan.chosen_action(),
        Some(&Action::Click { id: ElementId(1) })
    );
    assert_eq!(plan.chosen.unwrap().1, DecidedBy::Prior);
    assert_eq!(
        requests(&server, "world_model").len() + requests(&server, "reward").len(),
        0
    );
}

/// One candidate, one trajectory, two reward samples: one readable success
/// and one the parser cannot read.
async fn value_with(rule: UnreadableRewards) -> (Option<f64>, usize) {
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply([answer("click [2]")]))
            .rule(Rule::role("world_model").reply(["State changes: the Hats page opens."]))
            .rule(Rule::role("reward").reply([SUCCESS, "I would rather not say."])),
    )
    .await
    .unwrap();
    let settings = Settings {
        sims: 1,
        samples: 2,
        unreadable_rewards: rule,
        ..Settings::default()
    };
    let plan = plan_step(&roles(&server), &settings, &ctx(), Emitter::none())
        .await
        .unwrap();
    let t = &plan.candidates[0].trajectories[0];
    assert_eq!(t.samples.len(), 2);
    (plan.candidates[0].value(), t.unreadable_samples())
}

#[tokio::test]
async fn an_unreadable_reward_sample_counts_zero_by_default_and_is_left_out_with_skip() {
    assert_eq!(
        Settings::default().unreadable_rewards,
        UnreadableRewards::Zero
    );
    assert_eq!(
        value_with(UnreadableRewards::Zero).await,
        (Some(0.5), 1),
        "(1 + 0) / 2, and the sample is still shown unreadable"
    );
    assert_eq!(value_with(UnreadableRewards::Skip).await, (Some(1.0), 1));
}
