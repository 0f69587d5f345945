//! The WebDreamer step and the run loop against the scripted
//! OpenAI-compatible server on loopback: real HTTP, scripted answers.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::sync::Arc;
use std::time::Duration;

use dreamscope::browser::{BrowserOptions, CdpBrowser};
use dreamscope::domain::{Action, DecidedBy, Element, ElementId, Observation, TrajectoryState};
use dreamscope::llm::Png;
use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::planner::decide::{Decider, Decision, DecisionPoint};
use dreamscope::planner::event::FailureCause;
use dreamscope::planner::gate::{Autonomy, GateRules, GateVerdict};
use dreamscope::planner::run::{RunConfig, RunStatus, run, run_with};
use dreamscope::planner::{Emitter, StepEvent};
use dreamscope::planner::{
    PlanEvent, PlannerKind, Roles, Settings, StepContext, expand_depth, plan_step,
};

fn roles(server: &ScriptedServer) -> Roles {
    common::scripted_roles(server, Duration::from_secs(5))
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
            elements: vec![link(1, "Shoes"), link(2, "Hats"), link(3, "Sign in")],
            ..Observation::default()
        }),
        screenshot: Some(Png(Arc::new(b"\x89PNG fake".to_vec()))),
        history: Vec::new(),
        task_images: Arc::default(),
    }
}

fn answer(action: &str) -> String {
    format!(
        "The page lists categories. In summary, the next action I will perform is ```{action}```"
    )
}

/// Proposals favour click [1] three to one; the world model says where each
/// click leads; the reward model only likes the Hats page.
fn script() -> Script {
    Script::new()
        .rule(Rule::role("policy").reply([
            answer("click [1]"),
            answer("click [1]"),
            answer("click [1]"),
            answer("click [2]"),
        ]))
        .rule(Rule::role("refiner").reply(["0: fine\n1: fine\nSelected actions: 0;1"]))
        .rule(Rule::role("world_model").reply_with(|r| {
            let page = if r.text.contains("ACTION: click [2]") { "Hats" } else { "Shoes" };
            vec![format!("State changes: the \"{page}\" category page opens."); r.n as usize]
        }))
        .rule(Rule::role("reward").reply_with(|r| {
            let good = r.text.contains("\"Hats\" category page");
            let text = if good {
                "Thoughts: this is the Hats page.\nStatus: \"success\"\nOn the right track to success: \"yes\""
            } else {
                "Thoughts: wrong category.\nStatus: \"failure\"\nOn the right track to success: \"no\""
            };
            vec![text.to_string(); r.n as usize]
        }))
}

fn roles_asked(server: &ScriptedServer, role: &str) -> usize {
    server
        .requests()
        .iter()
        .filter(|r| r.role.as_deref() == Some(role))
        .count()
}

#[tokio::test]
async fn dreamer_picks_what_the_reward_model_prefers_over_the_most_frequent() {
    let server = ScriptedServer::start(script()).await.unwrap();
    let plan = plan_step(
        &roles(&server),
        &Settings::default(),
        &ctx(),
        Emitter::none(),
    )
    .await
    .unwrap();
    assert_eq!(
        plan.candidates[0].action,
        Action::Click { id: ElementId(1) },
        "most frequent first"
    );
    assert_eq!(plan.candidates[0].count, 15);
    assert_eq!(
        plan.chosen_action(),
        Some(&Action::Click { id: ElementId(2) })
    );
    assert_eq!(plan.chosen.unwrap().1, DecidedBy::Value);
    assert_eq!(plan.candidates[1].value(), Some(1.0));
    assert_eq!(plan.candidates[0].value(), Some(0.0));
    assert_eq!(
        plan.candidates[1].trajectories.len(),
        3,
        "S = 3 trajectories"
    );
    assert_eq!(
        plan.candidates[1].trajectories[0].samples.len(),
        10,
        "N = 10 samples"
    );
    // n = 20 proposals in one request; S world-model samples in one request per
    // candidate; the S identical predictions of a candidate scored once.
    let policy = server
        .requests()
        .into_iter()
        .find(|r| r.role.as_deref() == Some("policy"))
        .unwrap();
    assert_eq!(policy.n, 20);
    assert_eq!(roles_asked(&server, "world_model"), 2);
    assert_eq!(
        roles_asked(&server, "reward"),
        2,
        "identical trajectories are scored once"
    );
}

fn requests_of(server: &ScriptedServer, role: &str) -> Vec<(u32, String)> {
    server
        .requests()
        .into_iter()
        .filter(|r| r.role.as_deref() == Some(role))
        .map(|r| (r.n, r.text))
        .collect()
}

/// The first script, with an imagined policy that goes on with `stop` after
/// the Shoes page and answers `next` (one per sample) after the Hats page.
fn deeper_script(next: &'static [&'static str]) -> Script {
    Script::new()
        .rule(
            Rule::role("policy")
                .and_containing("IMAGINED SO FAR")
                .reply_with(move |r| {
                    if r.text.contains("\"Shoes\" category page") {
                        vec![answer("stop []"); r.n as usize]
                    } else {
                        next.iter()
                            .cycle()
                            .take(r.n as usize)
                            .map(|a| answer(a))
                            .collect()
                    }
                }),
        )
        .rule(
            Rule::role("world_model")
                .and_containing("EARLIER IMAGINED ACTIONS")
                .reply_with(|r| {
                    (0..r.n)
                        .map(|i| format!("State changes: hat {i} is shown."))
                        .collect()
                }),
        )
        .rule(
            Rule::role("reward")
                .and_containing("Predicted change: hat ")
                .reply_with(|r| {
                    vec![
                "Thoughts: a hat.\nStatus: \"success\"\nOn the right track to success: \"yes\""
                    .to_string();
                r.n as usize
            ]
                }),
        )
}

fn with_base(extra: Script) -> Script {
    // Rules are tried in order: the deeper ones first, then the first script's.
    let mut s = extra;
    for rule in script_rules() {
        s = s.rule(rule);
    }
    s
}

fn script_rules() -> Vec<Rule> {
    vec![
        Rule::role("policy").reply([
            answer("click [1]"),
            answer("click [1]"),
            answer("click [1]"),
            answer("click [2]"),
        ]),
        Rule::role("refiner").reply(["0: fine\n1: fine\nSelected actions: 0;1"]),
        Rule::role("world_model").reply_with(|r| {
            let page = if r.text.contains("ACTION: click [2]") { "Hats" } else { "Shoes" };
            vec![format!("State changes: the \"{page}\" category page opens."); r.n as usize]
        }),
        Rule::role("reward").reply_with(|r| {
            let good = r.text.contains("\"Hats\" category page");
            let text = if good {
                "Thoughts: this is the Hats page.\nStatus: \"success\"\nOn the right track to success: \"yes\""
            } else {
                "Thoughts: wrong category.\nStatus: \"failure\"\nOn the right track to success: \"no\""
            };
            vec![text.to_string(); r.n as usize]
        }),
    ]
}

#[tokio::test]
async fn identical_trajectories_share_each_deeper_request_until_their_samples_differ() {
    // The S = 3 first predictions of a candidate are identical, so each
    // candidate asks the imagined policy once with n = 3. After Hats the three
    // samples split into two actions: one world-model request per action,
    // with n = how many chose it.
    let server = ScriptedServer::start(with_base(deeper_script(&[
        "click [3]",
        "click [3]",
        "scroll [down]",
    ])))
    .await
    .unwrap();
    let settings = Settings {
        horizon: 2,
        ..Settings::default()
    };
    let plan = plan_step(&roles(&server), &settings, &ctx(), Emitter::none())
        .await
        .unwrap();
    let imagined: Vec<u32> = requests_of(&server, "policy")
        .into_iter()
        .filter(|(_, text)| text.contains("IMAGINED SO FAR"))
        .map(|(n, _)| n)
        .collect();
    assert_eq!(
        imagined,
        [3, 3],
        "one imagined-policy request per candidate"
    );
    let mut deeper: Vec<(u32, bool)> = requests_of(&server, "world_model")
        .into_iter()
        .filter(|(_, text)| text.contains("EARLIER IMAGINED ACTIONS"))
        .map(|(n, text)| (n, text.contains("ACTION: click [3]")))
        .collect();
    deeper.sort_unstable();
    assert_eq!(
        deeper,
        [(1, false), (2, true)],
        "no prediction for the stops"
    );
    let hats = &plan.candidates[1];
    assert_eq!(hats.trajectories.len(), 3);
    let second: Vec<String> = hats
        .trajectories
        .iter()
        .map(|t| format!("{} / {}", t.steps[1].text(), t.steps[1].change))
        .collect();
    assert_eq!(
        second,
        [
            "click [3] / hat 0 is shown.",
            "click [3] / hat 1 is shown.",
            "scroll [down] / hat 0 is shown.",
        ],
        "each trajectory keeps its own sample, in order"
    );
    assert!(plan.candidates[0].trajectories.iter().all(|t| t.stopped()));
    assert!(
        hats.trajectories
            .iter()
            .all(|t| t.state == TrajectoryState::Scored && t.samples.len() == 10)
    );
    // Shoes (stopped, identical): scored once; Hats: three distinct ones.
    assert_eq!(roles_asked(&server, "reward"), 4);
    assert_eq!(
        plan.chosen_action(),
        Some(&Action::Click { id: ElementId(2) })
    );
}

#[tokio::test]
async fn expanding_depth_extends_identical_trajectories_together_and_rescores_them() {
    let server = ScriptedServer::start(with_base(deeper_script(&["click [3]"])))
        .await
        .unwrap();
    let r = roles(&server);
    let settings = Settings::default();
    let mut plan = plan_step(&r, &settings, &ctx(), Emitter::none())
        .await
        .unwrap();
    let before = server.requests().len();
    expand_depth(&r, &settings, &ctx(), &mut plan, Some(1), Emitter::none()).await;
    let after: Vec<(Option<String>, u32)> = server.requests()[before..]
        .iter()
        .map(|q| (q.role.clone(), q.n))
        .collect();
    let role = |s: &str| Some(s.to_string());
    assert_eq!(
        after,
        [
            (role("policy"), 3),
            (role("world_model"), 3),
            (role("reward"), 10),
            (role("reward"), 10),
            (role("reward"), 10)
        ],
        "one imagined proposal and one prediction for the three identical trajectories, then three distinct scores"
    );
    let hats = &plan.candidates[1];
    assert!(hats.trajectories.iter().all(|t| t.steps.len() == 2));
    assert!(
        plan.candidates[0]
            .trajectories
            .iter()
            .all(|t| t.steps.len() == 1),
        "only the candidate asked for is expanded"
    );
    assert_eq!(hats.value(), Some(1.0));
}

#[tokio::test]
async fn reactive_vote_picks_the_most_frequent_and_simulates_nothing() {
    let server = ScriptedServer::start(script()).await.unwrap();
    let settings = Settings {
        planner: PlannerKind::ReactiveVote,
        ..Settings::default()
    };
    let plan = plan_step(&roles(&server), &settings, &ctx(), Emitter::none())
        .await
        .unwrap();
    assert_eq!(
        plan.chosen_action(),
        Some(&Action::Click { id: ElementId(1) })
    );
    assert_eq!(plan.chosen.unwrap().1, DecidedBy::Prior);
    assert_eq!(
        roles_asked(&server, "world_model") + roles_asked(&server, "reward"),
        0
    );
}

#[tokio::test]
async fn rerank_scores_candidates_directly() {
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("reward").and_containing("PROPOSED ACTION: click [2]").reply([
                "Thoughts: yes\nStatus: \"success\"\nOn the right track to success: \"yes\"",
            ]))
            .rule(Rule::role("reward").reply([
                "Thoughts: no\nStatus: \"failure\"\nOn the right track to success: \"no\"",
            ])),
    )
    .await
    .unwrap();
    let scripted = ScriptedServer::start(script()).await.unwrap();
    // Proposals and refinement from the full script, scores from the rerank one.
    let mut r = roles(&scripted);
    r.reward = roles(&server).reward;
    let settings = Settings {
        planner: PlannerKind::Rerank,
        ..Settings::default()
    };
    let plan = plan_step(&r, &settings, &ctx(), Emitter::none())
        .await
        .unwrap();
    assert_eq!(
        plan.chosen_action(),
        Some(&Action::Click { id: ElementId(2) })
    );
    assert!(
        plan.candidates.iter().all(|c| c.trajectories.is_empty()),
        "no simulation"
    );
    assert_eq!(roles_asked(&scripted, "world_model"), 0);
}

#[tokio::test]
async fn a_refiner_answering_garbage_keeps_every_candidate() {
    let server =
        ScriptedServer::start(Script::new().rule(Rule::role("refiner").reply(["I like turtles."])))
            .await
            .unwrap();
    let full = ScriptedServer::start(script()).await.unwrap();
    let mut r = roles(&full);
    r.refiner = roles(&server).refiner;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let plan = plan_step(&r, &Settings::default(), &ctx(), Emitter::new(tx))
        .await
        .unwrap();
    assert!(plan.candidates.iter().all(|c| !c.refined_out));
    let mut refined = None;
    while let Ok(StepEvent { event: e, .. }) = rx.try_recv() {
        if let PlanEvent::Refined { kept, readable } = e {
            refined = Some((kept, readable));
        }
    }
    assert_eq!(refined, Some((vec![0, 1], false)));
}

#[tokio::test]
async fn a_failed_world_model_call_is_shown_failed_and_the_step_completes() {
    let server = ScriptedServer::start(
        Script::new().rule(
            Rule::role("world_model")
                .and_containing("ACTION: click [2]")
                .status(500, "model crashed"),
        ),
    )
    .await
    .unwrap();
    let full = ScriptedServer::start(script()).await.unwrap();
    let full_roles = roles(&full);
    let failing = roles(&server);
    // click [2] goes to the failing server, click [1] to the working one.
    struct Split(
        Arc<dyn dreamscope::planner::roles::WorldModel>,
        Arc<dyn dreamscope::planner::roles::WorldModel>,
    );
    #[async_trait::async_trait]
    impl dreamscope::planner::roles::WorldModel for Split {
        async fn predict(
            &self,
            ctx: &StepContext,
            chain: &[dreamscope::domain::ImaginedStep],
            action: &Action,
            samples: u32,
        ) -> dreamscope::planner::roles::Answer<Vec<String>> {
            let which = if *action == (Action::Click { id: ElementId(2) }) {
                &self.1
            } else {
                &self.0
            };
            which.predict(ctx, chain, action, samples).await
        }
    }
    let mut r = full_roles.clone();
    r.world_model = Arc::new(Split(
        full_roles.world_model.clone(),
        failing.world_model.clone(),
    ));
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let plan = plan_step(&r, &Settings::default(), &ctx(), Emitter::new(tx))
        .await
        .unwrap();
    let hats = &plan.candidates[1];
    assert!(
        hats.trajectories
            .iter()
            .all(|t| t.state == TrajectoryState::Failed)
    );
    assert!(
        hats.trajectories[0]
            .error
            .as_deref()
            .unwrap()
            .contains("500"),
        "{:?}",
        hats.trajectories[0].error
    );
    assert_eq!(hats.value(), None, "a failed candidate has no value");
    assert_eq!(
        plan.chosen_action(),
        Some(&Action::Click { id: ElementId(1) }),
        "the step still decides"
    );
    let mut failed = false;
    while let Ok(StepEvent { event: e, .. }) = rx.try_recv() {
        failed |= matches!(
            e,
            PlanEvent::Failed {
                candidate: 1,
                cause: FailureCause::Predict,
                ..
            }
        );
    }
    assert!(
        failed,
        "the failure is an event that names the world model's call"
    );
}

#[tokio::test]
async fn a_failed_reward_call_fails_the_trajectories_it_was_scoring_by_that_cause() {
    let full = ScriptedServer::start(script()).await.unwrap();
    let down = ScriptedServer::start(
        Script::new().rule(Rule::role("reward").status(500, "reward model down")),
    )
    .await
    .unwrap();
    let mut r = roles(&full);
    r.reward = roles(&down).reward;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let plan = plan_step(&r, &Settings::default(), &ctx(), Emitter::new(tx))
        .await
        .unwrap();
    let trajectories: Vec<_> = plan
        .candidates
        .iter()
        .flat_map(|c| &c.trajectories)
        .collect();
    assert!(!trajectories.is_empty());
    assert!(
        trajectories
            .iter()
            .all(|t| t.state == TrajectoryState::Failed)
    );
    let mut failed = Vec::new();
    while let Ok(StepEvent { event: e, .. }) = rx.try_recv() {
        if let PlanEvent::Failed {
            trajectory,
            error,
            cause,
            ..
        } = e
        {
            failed.push((trajectory.is_some(), cause, error.contains("500")));
        }
    }
    assert_eq!(
        failed,
        vec![(true, FailureCause::Score, true); trajectories.len()],
        "one event per trajectory, each naming the reward's call and keeping its message"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn guarded_autonomy_stops_before_placing_an_order() {
    let fixtures = common::fixture_server().await;
    // The policy finds the Place order button's id in the element list it is shown.
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply_with(|r| {
                let id = r
                    .text
                    .lines()
                    .find(|l| l.ends_with("[button] [Place order]"))
                    .and_then(|l| l.trim_start_matches('[').split(']').next())
                    .unwrap_or("0")
                    .to_string();
                vec![answer(&format!("click [{id}]")); r.n as usize]
            }))
            .rule(Rule::role("world_model").reply(["State changes: the order is placed."]))
            .rule(Rule::role("reward").reply([
                "Thoughts: done\nStatus: \"success\"\nOn the right track to success: \"yes\"",
            ])),
    )
    .await
    .unwrap();
    let browser = CdpBrowser::launch(&BrowserOptions::default())
        .await
        .unwrap();
    let start = fixtures.url("/fixtures/checkout.html");
    let config = RunConfig {
        task: "Buy the items in the cart".into(),
        start_url: start.clone(),
        settings: Settings::default(),
        gate: GateRules::for_start(Autonomy::Guarded, &start, &[]),
        max_steps: 5,
        task_images: Default::default(),
    };
    let mut reports = Vec::new();
    let summary = run(&browser, &roles(&server), &config, Emitter::none(), |r| {
        reports.push(r.clone())
    })
    .await;
    assert_eq!(summary.status, RunStatus::NeedsApproval);
    assert_eq!(reports.len(), 1);
    assert!(!reports[0].executed);
    let Some(GateVerdict::Ask { reasons }) = &reports[0].gate else {
        panic!("{:?}", reports[0].gate)
    };
    assert!(
        reasons.iter().any(|r| r.contains("Place order")),
        "{reasons:?}"
    );
    assert!(
        summary.llm.requests >= 3,
        "the plan was made with the models: {:?}",
        summary.llm
    );
    let roles_used: Vec<&str> = summary.llm_by_role.keys().map(String::as_str).collect();
    // One distinct proposal: nothing to refine.
    assert_eq!(roles_used, ["policy", "reward", "world_model"]);
    let per_role: u64 = summary.llm_by_role.values().map(|t| t.requests).sum();
    assert_eq!(
        per_role, summary.llm.requests,
        "the roles add up to the total"
    );
    let _ = dreamscope::browser::Browser::close(&browser).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn three_unreadable_proposals_in_a_row_end_the_run() {
    let fixtures = common::fixture_server().await;
    let server =
        ScriptedServer::start(Script::new().rule(Rule::any().reply(["I am not sure what to do."])))
            .await
            .unwrap();
    let browser = CdpBrowser::launch(&BrowserOptions::default())
        .await
        .unwrap();
    let start = fixtures.url("/fixtures/next.html");
    let config = RunConfig {
        task: "Do something".into(),
        start_url: start.clone(),
        settings: Settings::default(),
        gate: GateRules::for_start(Autonomy::Auto, &start, &[]),
        max_steps: 10,
        task_images: Default::default(),
    };
    let summary = run(&browser, &roles(&server), &config, Emitter::none(), |_| {}).await;
    assert_eq!(summary.status, RunStatus::ParseFailures);
    assert_eq!(summary.steps, 3);
    let _ = dreamscope::browser::Browser::close(&browser).await;
}

/// A decider standing in for a person: the first step is skipped with a new
/// task, the second answers `stop` by hand.
struct Person {
    asked: u32,
}

#[async_trait::async_trait]
impl Decider for Person {
    async fn decide(&mut self, point: DecisionPoint<'_>) -> Decision {
        self.asked += 1;
        assert!(point.proposed.is_some(), "the planner's pick is offered");
        if self.asked == 1 {
            return Decision::Skip {
                reason: "not yet".into(),
                task: Some("Say hello".into()),
            };
        }
        assert_eq!(point.ctx.task, "Say hello", "the edited task is planned on");
        Decision::Execute {
            action: Action::Stop {
                answer: "hello".into(),
            },
            decided_by: DecidedBy::Human,
            reason: "typed by a person".into(),
        }
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_person_s_decisions_are_carried_out_and_streamed_in_order() {
    let fixtures = common::fixture_server().await;
    let server = ScriptedServer::start(script()).await.unwrap();
    let browser = CdpBrowser::launch(&BrowserOptions::default())
        .await
        .unwrap();
    let start = fixtures.url("/fixtures/next.html");
    let config = RunConfig {
        task: "Open the Hats category".into(),
        start_url: start.clone(),
        settings: Settings {
            planner: PlannerKind::Reactive,
            ..Settings::default()
        },
        gate: GateRules::for_start(Autonomy::Manual, &start, &[]),
        max_steps: 5,
        task_images: Default::default(),
    };
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let mut person = Person { asked: 0 };
    let summary = run_with(
        &browser,
        &roles(&server),
        &config,
        &mut person,
        Emitter::new(tx),
        |_| {},
    )
    .await;
    assert_eq!(summary.status, RunStatus::Stopped);
    assert_eq!(summary.answer.as_deref(), Some("hello"));
    let mut kinds = Vec::new();
    while let Ok(StepEvent { event: e, .. }) = rx.try_recv() {
        let json = serde_json::to_value(&e).unwrap();
        let kind = json["kind"].as_str().unwrap().to_string();
        // Every event survives the journal's round trip.
        let back: PlanEvent = serde_json::from_value(json).unwrap();
        assert_eq!(serde_json::to_value(&back).unwrap()["kind"], kind.as_str());
        if !matches!(kind.as_str(), "call" | "proposed" | "decided") {
            kinds.push(kind);
        }
    }
    assert_eq!(
        kinds,
        [
            "observed",
            "decision",
            "step_ended",
            "observed",
            "decision",
            "step_ended",
            "run_ended"
        ]
    );
    let _ = dreamscope::browser::Browser::close(&browser).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn cancelling_a_step_aborts_every_call_in_flight() {
    // World-model calls never answer: the step is stuck simulating.
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("world_model").hang())
            .rule(Rule::role("policy").reply([answer("click [1]"), answer("click [2]")]))
            .rule(Rule::role("refiner").reply(["Selected actions: 0;1"])),
    )
    .await
    .unwrap();
    let roles = roles(&server);
    let (settings, ctx) = (Settings::default(), ctx());
    let step = plan_step(&roles, &settings, &ctx, Emitter::none());
    // The inspector cancels by dropping the step's future (quit, or a new step).
    let cancelled = tokio::time::timeout(Duration::from_millis(800), step).await;
    assert!(cancelled.is_err(), "the step was still simulating");
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while server.in_flight() > 0 && std::time::Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(server.in_flight(), 0, "every open request was abandoned");
    let sent = server.requests().len();
    assert!(
        server
            .requests()
            .iter()
            .any(|r| r.role.as_deref() == Some("world_model")),
        "the world model was being asked"
    );
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(
        server.requests().len(),
        sent,
        "nothing is sent after cancelling"
    );
}
