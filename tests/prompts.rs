//! What each role's requests say, as the scripted OpenAI-compatible server
//! on loopback receives them: the world model never reads the task, every
//! reward request carries the warning about predicted changes, imagined
//! actions after the first travel as sentences, and rerank asks its own way.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::sync::Arc;
use std::time::Duration;

use dreamscope::domain::{Action, Element, ElementId, Observation};
use dreamscope::llm::Png;
use dreamscope::llm::scripted::{Rule, Script, ScriptedRequest, ScriptedServer};
use dreamscope::planner::Emitter;
use dreamscope::planner::{PlannerKind, Settings, StepContext, plan_step};

const TASK: &str = "Put the red felt hat in the cart";
const WARNING: &str = "the predicted changes come from the agent's world model";

fn ctx() -> StepContext {
    let link = |id: u32, name: &str| Element {
        id: Some(ElementId(id)),
        role: "link".into(),
        name: name.into(),
        ..Element::default()
    };
    StepContext {
        task: TASK.into(),
        observation: Arc::new(Observation {
            url: "http://127.0.0.1:9/".into(),
            title: "Shop".into(),
            elements: vec![link(1, "Shoes"), link(2, "Hats")],
            ..Observation::default()
        }),
        screenshot: Some(Png(Arc::new(b"\x89PNG fake".to_vec()))),
        history: vec!["click [4] where [4] is [link] [Home]".into()],
        task_images: Arc::default(),
    }
}

fn lead(action: &str) -> String {
    format!("Thinking it over. In summary, the next action I will perform is ```{action}```")
}

/// A script whose imagined policy (asked after an imagined chain) answers
/// `imagined`; every other role answers plausibly.
fn script(imagined: &'static str) -> Script {
    Script::new()
        .rule(
            Rule::role("policy")
                .and_containing("IMAGINED SO FAR")
                .reply_with(move |r| vec![imagined.to_string(); r.n as usize]),
        )
        .rule(Rule::role("policy").reply([lead("click [2]"), lead("click [1]")]))
        .rule(
            Rule::role("refiner")
                .reply(["action: click [2] rationale: hats\nSelected actions: 0;1"]),
        )
        .rule(
            Rule::role("world_model").reply_with(|r| {
                vec!["State changes: a page of hats opens.".to_string(); r.n as usize]
            }),
        )
        .rule(Rule::role("reward").reply_with(|r| {
            vec![
                "Thoughts: close.\nStatus: \"failure\"\nOn the right track to success: \"yes\""
                    .to_string();
                r.n as usize
            ]
        }))
}

fn asked(server: &ScriptedServer, role: &str) -> Vec<ScriptedRequest> {
    server
        .requests()
        .into_iter()
        .filter(|r| r.role.as_deref() == Some(role))
        .collect()
}

fn horizon(h: u32) -> Settings {
    Settings {
        horizon: h,
        ..Settings::default()
    }
}

#[tokio::test]
async fn the_world_model_never_reads_the_task_and_every_reward_request_carries_the_warning() {
    let server = ScriptedServer::start(script(
        "In summary, the next action I will perform is ```click the 'Red felt hat' link```",
    ))
    .await
    .unwrap();
    let roles = common::scripted_roles(&server, Duration::from_secs(5));
    plan_step(&roles, &horizon(2), &ctx(), Emitter::none())
        .await
        .unwrap();
    let world = asked(&server, "world_model");
    assert!(
        world.len() >= 4,
        "both candidates, both imagined steps: {}",
        world.len()
    );
    for r in &world {
        assert!(
            !r.text.contains(TASK) && !r.text.contains("OBJECTIVE"),
            "a world-model request names the task:\n{}",
            r.text
        );
        assert!(
            !r.text.contains("[Home]"),
            "a world-model request has the real history:\n{}",
            r.text
        );
    }
    let reward = asked(&server, "reward");
    assert!(!reward.is_empty());
    for r in &reward {
        assert!(r.text.contains(WARNING), "{}", r.text);
        assert!(
            r.text.contains(TASK) && r.text.contains("[Home]"),
            "{}",
            r.text
        );
    }
}

#[tokio::test]
async fn an_imagined_step_at_horizon_two_reaches_the_world_model_as_a_sentence() {
    let sentence = "click the 'Red felt hat' link";
    let server = ScriptedServer::start(script(
        "The hats page lists the red felt hat. In summary, the next action I will perform is ```click the 'Red felt hat' link```",
    ))
    .await
    .unwrap();
    let roles = common::scripted_roles(&server, Duration::from_secs(5));
    let plan = plan_step(&roles, &horizon(2), &ctx(), Emitter::none())
        .await
        .unwrap();
    let imagined: Vec<_> = asked(&server, "policy")
        .into_iter()
        .filter(|r| r.text.contains("IMAGINED SO FAR"))
        .collect();
    assert!(!imagined.is_empty());
    assert!(
        imagined[0]
            .text
            .contains("one short sentence that says the operation and the element"),
        "{}",
        imagined[0].text
    );
    let second: Vec<_> = asked(&server, "world_model")
        .into_iter()
        .filter(|r| r.text.contains("EARLIER IMAGINED ACTIONS"))
        .collect();
    assert!(!second.is_empty(), "the second imagined step was predicted");
    for r in &second {
        assert!(
            r.text.contains(&format!("ACTION: {sentence}")),
            "the world model is asked about the sentence:\n{}",
            r.text
        );
    }
    let step = &plan.candidates[0].trajectories[0].steps[1];
    assert_eq!(step.said.as_deref(), Some(sentence));
    assert_eq!(step.action, None, "no id of the real page");
    assert_eq!(step.change, "a page of hats opens.");
}

#[tokio::test]
async fn an_imagined_stop_ends_the_trajectory_and_an_unreadable_action_is_shown() {
    let server = ScriptedServer::start(script(
        "In summary, the next action I will perform is ```stop [in the cart]```",
    ))
    .await
    .unwrap();
    let roles = common::scripted_roles(&server, Duration::from_secs(5));
    let plan = plan_step(&roles, &horizon(3), &ctx(), Emitter::none())
        .await
        .unwrap();
    let steps = &plan.candidates[0].trajectories[0].steps;
    assert_eq!(steps.len(), 2, "the candidate, then the stop: {steps:?}");
    assert_eq!(
        steps[1].action,
        Some(Action::Stop {
            answer: "in the cart".into()
        })
    );
    assert!(
        asked(&server, "world_model")
            .iter()
            .all(|r| !r.text.contains("EARLIER IMAGINED ACTIONS")),
        "nothing is predicted after a stop"
    );

    let server = ScriptedServer::start(script("I would rather not say."))
        .await
        .unwrap();
    let roles = common::scripted_roles(&server, Duration::from_secs(5));
    let plan = plan_step(&roles, &horizon(2), &ctx(), Emitter::none())
        .await
        .unwrap();
    let trajectory = &plan.candidates[0].trajectories[0];
    assert_eq!(trajectory.steps.len(), 2, "{:?}", trajectory.steps);
    assert_eq!(trajectory.steps[1].text(), "(unreadable imagined action)");
    assert!(trajectory.score().is_some(), "still scored on what it has");
}

#[tokio::test]
async fn rerank_asks_the_reward_model_with_its_own_prompt() {
    let server = ScriptedServer::start(script("unused")).await.unwrap();
    let roles = common::scripted_roles(&server, Duration::from_secs(5));
    let settings = Settings {
        planner: PlannerKind::Rerank,
        ..Settings::default()
    };
    let plan = plan_step(&roles, &settings, &ctx(), Emitter::none())
        .await
        .unwrap();
    assert!(plan.chosen_action().is_some());
    assert!(
        asked(&server, "world_model").is_empty(),
        "nothing is imagined"
    );
    let reward = asked(&server, "reward");
    assert!(!reward.is_empty());
    for r in &reward {
        assert!(
            r.text.contains("you cannot see the future")
                && r.text.contains("PROPOSED ACTION: click [")
                && r.text.contains(TASK),
            "{}",
            r.text
        );
        assert!(
            !r.text.contains(WARNING) && !r.text.contains("SIMULATED STEPS"),
            "not the trajectory prompt:\n{}",
            r.text
        );
    }
}
