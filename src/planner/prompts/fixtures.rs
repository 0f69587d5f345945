//! The step the prompt tests render requests for, and each role's request
//! rendered for it.

use std::sync::Arc;

use super::Prompts;
use crate::domain::{Action, Element, ElementId, ImaginedStep, Observation};
use crate::llm::{ImageDetail, Message, Png};
use crate::planner::roles::{ImaginedAction, StepContext, ValueQuery};

pub(super) fn ctx() -> StepContext {
    StepContext {
        task: "Buy a red hat".into(),
        observation: Arc::new(Observation {
            url: "http://shop/".into(),
            title: "Shop".into(),
            elements: vec![Element {
                id: Some(ElementId(3)),
                role: "button".into(),
                name: "Add to cart".into(),
                ..Element::default()
            }],
            ..Observation::default()
        }),
        screenshot: Some(Png(Arc::new(vec![1, 2]))),
        history: vec!["click [1]".into()],
        task_images: Arc::from([]),
    }
}

/// The default request of each role, as one text.
pub(super) fn rendered(role: &str) -> String {
    let (p, c) = (Prompts::default(), ctx());
    let click = Action::Click { id: ElementId(3) };
    let imagined = [ImaginedStep::acting(
        click.clone(),
        "The cart shows one item.",
    )];
    let m = match role {
        "policy" => p.policy(&c, &[], ImageDetail::Auto),
        "imagined" => p.policy(&c, &imagined, ImageDetail::Auto),
        "refiner" => p.refiner(&c, std::slice::from_ref(&click), ImageDetail::Auto),
        "world_model" => p.world_model(
            &c,
            &imagined,
            &ImaginedAction::Said("click the 'Checkout' link".into()),
            ImageDetail::Auto,
        ),
        "dreamer" => p.world_model_dreamer(&c, &imagined, "clicking", ImageDetail::Auto),
        "reward" => p.reward(&c, &imagined, ImageDetail::Auto),
        "rerank" => p.rerank(&c, &click, ImageDetail::Auto),
        "value" => p.value(
            &c,
            &ValueQuery {
                earlier: vec![Png(Arc::new(vec![7]))],
                ..ValueQuery::default()
            },
            ImageDetail::Auto,
        ),
        other => panic!("no role {other}"),
    };
    m.iter().map(Message::text).collect::<Vec<_>>().join("\n")
}
