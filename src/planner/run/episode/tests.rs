//! The loop's ways of ending, run without a browser: a scripted page source
//! stands in for Chromium, a scripted policy proposes, a scripted decider
//! answers, and the offline roles do the rest.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use async_trait::async_trait;

use super::*;
use crate::browser::{Execution, ObserveTiming, Settle};
use crate::domain::{Element, ElementId, ImaginedStep, parse_model_output};
use crate::planner::decide::GateDecider;
use crate::planner::gate::{Autonomy, GateRules};
use crate::planner::roles::{Answer, ImaginedProposal, Policy, Proposal, RoleError};
use crate::planner::run::{RunConfig, run_watched, run_with};
use crate::planner::step::{PlannerKind, Settings};
use crate::planner::{StepEvent, offline};

/// The pages `observe` returns, in order; once they run out the browser is
/// gone. Every action executed is kept.
#[derive(Default)]
struct Pages {
    pages: Mutex<VecDeque<Observation>>,
    /// Why `goto` fails, if it does.
    goto_fails: Option<String>,
    /// Why `execute` fails, if it does.
    execute_fails: Option<String>,
    /// What `effects` says on each call, in order; then nothing is known.
    effects: Mutex<VecDeque<Result<ActionEffects, String>>>,
    opened: Mutex<Vec<String>>,
    executed: Mutex<Vec<Action>>,
}

impl Pages {
    fn of(pages: impl IntoIterator<Item = Observation>) -> Pages {
        Pages {
            pages: Mutex::new(pages.into_iter().collect()),
            ..Pages::default()
        }
    }

    fn executed(&self) -> Vec<Action> {
        self.executed.lock().unwrap().clone()
    }
}

#[async_trait]
impl Browser for Pages {
    async fn observe(
        &self,
        _options: ObserveOptions,
    ) -> Result<(Observation, ObserveTiming), BrowserError> {
        let page = self.pages.lock().unwrap().pop_front();
        page.map(|p| (p, ObserveTiming::default()))
            .ok_or(BrowserError::Closed)
    }

    async fn execute(&self, action: &Action) -> Result<Execution, BrowserError> {
        if let Action::Goto { url } = action {
            self.opened.lock().unwrap().push(url.clone());
            if let Some(reason) = &self.goto_fails {
                return Err(BrowserError::Navigation {
                    url: url.clone(),
                    reason: reason.clone(),
                });
            }
        } else {
            self.executed.lock().unwrap().push(action.clone());
            if let Some(reason) = &self.execute_fails {
                return Err(BrowserError::Action {
                    action: action.to_string(),
                    reason: reason.clone(),
                });
            }
        }
        Ok(Execution {
            settle: Settle::Immediate,
            settle_ms: 0,
            navigated: false,
            url: String::new(),
        })
    }

    async fn effects(&self, _action: &Action) -> Result<ActionEffects, BrowserError> {
        match self.effects.lock().unwrap().pop_front() {
            None => Ok(ActionEffects::default()),
            Some(Ok(effects)) => Ok(effects),
            Some(Err(reason)) => Err(BrowserError::Protocol {
                what: "reading effects".into(),
                reason,
            }),
        }
    }

    async fn version(&self) -> Result<String, BrowserError> {
        Ok("scripted pages".into())
    }

    async fn close(&self) -> Result<(), BrowserError> {
        Ok(())
    }
}

/// Proposes the next of its answers each step, read by the action grammar
/// (so gibberish is an unreadable sample); `None` is a failed model call.
struct Answers(Mutex<VecDeque<Option<&'static str>>>);

#[async_trait]
impl Policy for Answers {
    async fn propose(&self, _ctx: &StepContext, n: u32) -> Answer<Vec<Proposal>> {
        let answer = self.0.lock().unwrap().pop_front().flatten();
        let Some(text) = answer else {
            return Err(RoleError::Offline {
                role: "policy",
                reason: "the scripted policy has no answer".into(),
            });
        };
        let proposal = Proposal {
            parsed: parse_model_output(text),
            raw: text.into(),
        };
        Ok((vec![proposal; n as usize], Vec::new()))
    }

    async fn imagine_next(
        &self,
        _ctx: &StepContext,
        _chain: &[ImaginedStep],
        n: u32,
    ) -> Answer<Vec<ImaginedProposal>> {
        // The reactive planner never imagines; an empty answer would end
        // any imagined trajectory as unreadable.
        let _ = n;
        Ok((Vec::new(), Vec::new()))
    }
}

/// What the scripted decider does at a step.
enum Say {
    /// Execute what the planner chose, as the planner.
    Planner,
    Give(Decision),
}

/// Answers each step with the next of its answers, and keeps the task each
/// step was planned for.
struct Script {
    says: VecDeque<Say>,
    tasks: Vec<String>,
}

impl Script {
    fn new(says: impl IntoIterator<Item = Say>) -> Script {
        Script {
            says: says.into_iter().collect(),
            tasks: Vec::new(),
        }
    }
}

#[async_trait]
impl Decider for Script {
    async fn decide(&mut self, point: DecisionPoint<'_>) -> Decision {
        self.tasks.push(point.ctx.task.clone());
        match self.says.pop_front() {
            Some(Say::Give(decision)) => decision,
            Some(Say::Planner) | None => {
                let (index, decided_by) = point.plan.chosen.expect("the planner chose");
                Decision::Execute {
                    action: point.plan.candidates[index].action.clone(),
                    decided_by,
                    reason: "scripted".into(),
                }
            }
        }
    }
}

fn page(n: u32) -> Observation {
    Observation {
        url: format!("http://shop.test/{n}"),
        title: format!("Page {n}"),
        elements: vec![
            Element::control(1, "button", "Apply"),
            Element::control(2, "link", &format!("Next {n}")),
        ],
        ..Observation::default()
    }
}

fn roles(answers: impl IntoIterator<Item = Option<&'static str>>) -> Roles {
    Roles {
        policy: Arc::new(Answers(Mutex::new(answers.into_iter().collect()))),
        ..offline::roles().expect("the offline roles")
    }
}

fn config(start_url: &str, max_steps: u32) -> RunConfig {
    RunConfig {
        task: "apply the coupon".into(),
        start_url: start_url.into(),
        settings: Settings {
            planner: PlannerKind::Reactive,
            candidates: 1,
            ..Settings::default()
        },
        gate: GateRules::for_start(Autonomy::Guarded, start_url, &[]),
        max_steps,
        task_images: Arc::from(Vec::new()),
    }
}

const START: &str = "http://shop.test/";

/// What a run did: its summary, every step record, every event.
struct Ran {
    summary: RunSummary,
    reports: Vec<StepReport>,
    events: Vec<StepEvent>,
}

impl Ran {
    /// Each event's kind and step stamp, in order.
    fn stamps(&self) -> Vec<(String, u32)> {
        self.events
            .iter()
            .map(|e| {
                let json = serde_json::to_value(&e.event).expect("events serialize");
                (json["kind"].as_str().unwrap_or("?").to_string(), e.step)
            })
            .collect()
    }

    fn errors(&self) -> Vec<Option<&str>> {
        self.reports.iter().map(|r| r.error.as_deref()).collect()
    }
}

async fn run_script(
    browser: &Pages,
    roles: &Roles,
    config: &RunConfig,
    decider: &mut dyn Decider,
    watch: Option<&dyn EpisodeWatch>,
) -> Ran {
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let mut reports = Vec::new();
    let on_step = |r: &StepReport| reports.push(r.clone());
    // Through the public entry points, as every caller runs the loop.
    let summary = match watch {
        None => run_with(browser, roles, config, decider, Emitter::new(tx), on_step).await,
        Some(watch) => run_watched(browser, roles, config, watch, Emitter::new(tx), on_step).await,
    };
    let events = std::iter::from_fn(|| rx.try_recv().ok()).collect();
    Ran {
        summary,
        reports,
        events,
    }
}

async fn run_gated(browser: &Pages, roles: &Roles, config: &RunConfig) -> Ran {
    run_script(browser, roles, config, &mut GateDecider, None).await
}

fn stamps(expected: &[(&str, u32)]) -> Vec<(String, u32)> {
    expected.iter().map(|(k, s)| (k.to_string(), *s)).collect()
}

#[tokio::test]
async fn a_refused_start_ends_the_run_before_the_browser_opens_anything() {
    let browser = Pages::of([page(1)]);
    let url = "file:///etc/passwd";
    let ran = run_gated(&browser, &roles([]), &config(url, 5)).await;
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.steps, 0);
    assert_eq!(
        ran.summary.error,
        gate::refused_start(url),
        "the gate's reason, as it is"
    );
    assert!(browser.opened.lock().unwrap().is_empty());
    assert_eq!(ran.stamps(), stamps(&[("run_ended", 0)]));
}

#[tokio::test]
async fn a_start_page_that_does_not_load_ends_the_run_with_the_browsers_reason() {
    let browser = Pages {
        goto_fails: Some("connection refused".into()),
        ..Pages::of([page(1)])
    };
    let ran = run_gated(&browser, &roles([]), &config(START, 5)).await;
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.steps, 0);
    assert_eq!(
        ran.summary.error.as_deref(),
        Some("could not load http://shop.test/: connection refused")
    );
    assert!(ran.reports.is_empty());
}

#[tokio::test]
async fn a_start_page_that_cannot_be_observed_ends_the_run_before_step_one() {
    let browser = Pages::of([]);
    let ran = run_gated(&browser, &roles([]), &config(START, 5)).await;
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.steps, 0);
    assert_eq!(ran.summary.error, Some(BrowserError::Closed.to_string()));
    assert_eq!(ran.stamps(), stamps(&[("run_ended", 0)]));
}

#[tokio::test]
async fn stop_ends_the_run_with_its_answer_and_executes_nothing() {
    let browser = Pages::of([page(1)]);
    let ran = run_gated(
        &browser,
        &roles([Some("stop [15% off]")]),
        &config(START, 5),
    )
    .await;
    assert_eq!(ran.summary.status, RunStatus::Stopped);
    assert_eq!(ran.summary.steps, 1);
    assert_eq!(ran.summary.answer.as_deref(), Some("15% off"));
    assert_eq!(ran.summary.error, None);
    assert!(ran.reports[0].executed, "stop counts as done");
    assert!(browser.executed().is_empty());
    assert_eq!(
        ran.stamps(),
        stamps(&[
            ("observed", 1),
            ("proposed", 1),
            ("decided", 1),
            ("decision", 1),
            ("step_ended", 1),
            ("run_ended", 1),
        ])
    );
}

#[tokio::test]
async fn a_failed_proposal_call_ends_the_run_with_the_planning_error() {
    let browser = Pages::of([page(1)]);
    let ran = run_gated(&browser, &roles([None]), &config(START, 5)).await;
    let said = "proposing failed: policy: the scripted policy has no answer";
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.steps, 1);
    assert_eq!(ran.summary.error.as_deref(), Some(said));
    assert_eq!(
        ran.errors(),
        [Some(said)],
        "the step's record says the same"
    );
}

#[tokio::test]
async fn three_unreadable_steps_in_a_row_end_the_run_on_the_same_page() {
    let browser = Pages::of([page(1)]);
    let gibberish = Some("I would rather not say");
    let roles = roles([gibberish, gibberish, gibberish]);
    let ran = run_gated(&browser, &roles, &config(START, 10)).await;
    let said = "none of the 1 proposals could be read";
    assert_eq!(ran.summary.status, RunStatus::ParseFailures);
    assert_eq!(ran.summary.steps, 3);
    assert_eq!(ran.summary.error.as_deref(), Some(said));
    assert_eq!(ran.errors(), [Some(said); 3]);
    let observed = ran.stamps().iter().filter(|(k, _)| k == "observed").count();
    assert_eq!(
        observed, 1,
        "an unreadable step plans again on the same page"
    );
}

#[tokio::test]
async fn an_action_then_a_closed_browser_ends_the_run_in_that_step() {
    let browser = Pages::of([page(1)]);
    let ran = run_gated(&browser, &roles([Some("click [2]")]), &config(START, 5)).await;
    let closed = BrowserError::Closed.to_string();
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.steps, 1);
    assert_eq!(ran.summary.error.as_deref(), Some(closed.as_str()));
    assert_eq!(ran.errors(), [Some(closed.as_str())]);
    assert!(ran.reports[0].executed, "the click itself went through");
    assert_eq!(browser.executed(), [Action::Click { id: ElementId(2) }]);
    assert_eq!(
        ran.stamps(),
        stamps(&[
            ("observed", 1),
            ("proposed", 1),
            ("decided", 1),
            ("decision", 1),
            ("executed", 1),
            ("step_ended", 1),
            ("run_ended", 1),
        ])
    );
}

#[tokio::test]
async fn a_failed_action_fails_its_step_and_the_run_goes_on() {
    let browser = Pages {
        execute_fails: Some("the element is hidden".into()),
        ..Pages::of([page(1), page(2)])
    };
    let ran = run_gated(&browser, &roles([Some("click [2]")]), &config(START, 1)).await;
    assert_eq!(ran.summary.status, RunStatus::MaxSteps);
    assert_eq!(ran.summary.steps, 1);
    assert_eq!(ran.summary.error, None, "the run did not fail");
    assert_eq!(
        ran.errors(),
        [Some("`click [2]` failed: the element is hidden")]
    );
    assert!(!ran.reports[0].executed);
    assert!(ran.reports[0].comparison.is_none(), "nothing to compare");
    let executed = ran.events.iter().find_map(|e| match &e.event {
        PlanEvent::Executed { error, .. } => Some(error.clone()),
        _ => None,
    });
    assert_eq!(
        executed,
        Some(Some("`click [2]` failed: the element is hidden".into()))
    );
    assert_eq!(ran.stamps().last(), Some(&("run_ended".to_string(), 1)));
}

#[tokio::test]
async fn each_step_is_stamped_and_the_page_after_it_belongs_to_the_next() {
    let browser = Pages::of([page(1), page(2), page(3)]);
    let roles = roles([Some("click [2]"), Some("click [1]")]);
    let ran = run_gated(&browser, &roles, &config(START, 2)).await;
    assert_eq!(ran.summary.status, RunStatus::MaxSteps);
    assert_eq!(ran.summary.steps, 2);
    let step = |k: u32| {
        [
            ("proposed", k),
            ("decided", k),
            ("decision", k),
            ("executed", k),
            ("observed", k + 1),
            ("compared", k),
            ("step_ended", k),
        ]
    };
    let mut expected = vec![("observed", 1)];
    expected.extend(step(1));
    expected.extend(step(2));
    expected.push(("run_ended", 2));
    assert_eq!(ran.stamps(), stamps(&expected));
    assert_eq!(
        ran.reports
            .iter()
            .map(|r| r.url.as_str())
            .collect::<Vec<_>>(),
        ["http://shop.test/1", "http://shop.test/2"]
    );
}

/// Says the episode is over once it has been asked `after` times.
struct EndsAfter {
    after: u32,
    asked: Mutex<u32>,
}

#[async_trait]
impl EpisodeWatch for EndsAfter {
    async fn ended(&self) -> bool {
        let mut asked = self.asked.lock().unwrap();
        *asked += 1;
        *asked > self.after
    }
}

#[tokio::test]
async fn the_watch_ends_the_run_before_the_step_it_is_asked_at() {
    let browser = Pages::of([page(1), page(2), page(3)]);
    let roles = roles([Some("click [2]"), Some("click [1]")]);
    let watch = EndsAfter {
        after: 1,
        asked: Mutex::new(0),
    };
    let ran = run_script(
        &browser,
        &roles,
        &config(START, 5),
        &mut GateDecider,
        Some(&watch),
    )
    .await;
    assert_eq!(ran.summary.status, RunStatus::EpisodeEnded);
    assert_eq!(ran.summary.steps, 1, "step 2 never started");
    assert_eq!(ran.summary.error, None);
    assert_eq!(ran.reports.len(), 1);
}

#[tokio::test]
async fn after_the_last_step_the_watch_decides_between_ended_and_out_of_steps() {
    let browser = Pages::of([page(1), page(2)]);
    let roles = roles([Some("click [2]")]);
    let watch = EndsAfter {
        after: 1,
        asked: Mutex::new(0),
    };
    let ran = run_script(
        &browser,
        &roles,
        &config(START, 1),
        &mut GateDecider,
        Some(&watch),
    )
    .await;
    assert_eq!(ran.summary.status, RunStatus::EpisodeEnded);
    assert_eq!(ran.summary.steps, 1);
}

#[tokio::test]
async fn a_skip_observes_again_and_the_edited_task_is_planned_for_next() {
    let browser = Pages::of([page(1), page(2)]);
    let roles = roles([Some("click [2]"), Some("click [1]")]);
    let mut decider = Script::new([
        Say::Give(Decision::Skip {
            reason: "a person wants another try".into(),
            task: Some("apply the coupon SAVE15".into()),
        }),
        Say::Give(Decision::Halt {
            status: HaltStatus::Quit,
            reason: "enough".into(),
        }),
    ]);
    let ran = run_script(&browser, &roles, &config(START, 5), &mut decider, None).await;
    assert_eq!(ran.summary.status, RunStatus::Quit);
    assert_eq!(ran.summary.steps, 2);
    assert_eq!(ran.summary.error, None, "quitting is not an error");
    assert_eq!(
        ran.errors(),
        [Some("skipped: a person wants another try"), None]
    );
    assert_eq!(
        decider.tasks,
        ["apply the coupon", "apply the coupon SAVE15"]
    );
    assert_eq!(
        ran.reports[1].url, "http://shop.test/2",
        "planned on the fresh page"
    );
    assert!(browser.executed().is_empty());
    assert_eq!(
        ran.reports[1].chosen,
        Some(Action::Click { id: ElementId(1) })
    );
}

#[tokio::test]
async fn a_skip_with_the_browser_gone_ends_the_run_in_the_skipped_step() {
    let browser = Pages::of([page(1)]);
    let mut decider = Script::new([Say::Give(Decision::Skip {
        reason: "not this one".into(),
        task: None,
    })]);
    let roles = roles([Some("click [2]")]);
    let ran = run_script(&browser, &roles, &config(START, 5), &mut decider, None).await;
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.steps, 1);
    assert_eq!(ran.summary.error, Some(BrowserError::Closed.to_string()));
    assert_eq!(
        ran.errors(),
        [Some("skipped: not this one")],
        "the step's record was sent before the page was asked for"
    );
}

#[tokio::test]
async fn a_refusing_decider_ends_the_run_as_an_error_in_its_own_words() {
    let browser = Pages::of([page(1)]);
    let mut decider = Script::new([Say::Give(Decision::Halt {
        status: HaltStatus::Refused,
        reason: "refused: the only action left deletes the account".into(),
    })]);
    let roles = roles([Some("click [1]")]);
    let ran = run_script(&browser, &roles, &config(START, 5), &mut decider, None).await;
    let said = "refused: the only action left deletes the account";
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.error.as_deref(), Some(said));
    assert_eq!(ran.errors(), [Some(said)]);
    assert_eq!(
        ran.reports[0].chosen,
        Some(Action::Click { id: ElementId(1) }),
        "the planner's choice is recorded though nothing ran"
    );
}

#[tokio::test]
async fn waiting_for_approval_ends_the_run_without_an_error() {
    let browser = Pages::of([page(1)]);
    let mut config = config(START, 5);
    config.gate.autonomy = Autonomy::Manual;
    let ran = run_gated(&browser, &roles([Some("click [1]")]), &config).await;
    assert_eq!(ran.summary.status, RunStatus::NeedsApproval);
    assert_eq!(ran.summary.error, None);
    assert_eq!(ran.errors(), [None]);
    assert!(browser.executed().is_empty());
}

#[tokio::test]
async fn the_gate_refuses_a_persons_forbidden_pick_at_execution() {
    let browser = Pages::of([page(1)]);
    let pick = Action::Goto {
        url: "file:///etc/passwd".into(),
    };
    let mut decider = Script::new([Say::Give(Decision::Execute {
        action: pick.clone(),
        decided_by: DecidedBy::Human,
        reason: "a person typed it".into(),
    })]);
    let roles = roles([Some("click [1]")]);
    let ran = run_script(&browser, &roles, &config(START, 5), &mut decider, None).await;
    let refused = gate::assess(&pick, &page(1), None, &[], None, &config(START, 5).gate);
    let GateVerdict::Refuse { reason } = &refused else {
        panic!("the gate refuses a local file: {refused:?}");
    };
    let said = format!("refused: {reason}");
    assert_eq!(ran.summary.status, RunStatus::Error);
    assert_eq!(ran.summary.error.as_deref(), Some(said.as_str()));
    assert_eq!(ran.errors(), [Some(said.as_str())]);
    assert_eq!(ran.reports[0].gate, Some(refused));
    assert_eq!(ran.reports[0].decided_by, Some(DecidedBy::Human));
    assert!(browser.opened.lock().unwrap().len() == 1, "only the start");
}

#[tokio::test]
async fn a_risk_that_rose_after_the_decision_sends_the_step_back_to_planning() {
    let browser = Pages {
        // Before the decision the click is known to do nothing; at
        // execution the browser can no longer tell.
        effects: Mutex::new(VecDeque::from([
            Ok(ActionEffects::default()),
            Err("the page changed".into()),
        ])),
        ..Pages::of([page(1), page(2), page(3)])
    };
    let roles = roles([Some("click [1]"), Some("click [2]")]);
    let mut decider = Script::new([Say::Planner, Say::Planner]);
    let ran = run_script(&browser, &roles, &config(START, 2), &mut decider, None).await;
    let first = ran.errors()[0].unwrap_or_default().to_string();
    assert!(
        first.starts_with("not executed: the page changed since the decision (cannot tell"),
        "{first}"
    );
    assert!(first.ends_with("); planning again"), "{first}");
    assert!(matches!(ran.reports[0].gate, Some(GateVerdict::Ask { .. })));
    assert_eq!(
        browser.executed(),
        [Action::Click { id: ElementId(2) }],
        "only the second step's action ran"
    );
    assert_eq!(ran.summary.status, RunStatus::MaxSteps);
    assert_eq!(ran.reports[1].url, "http://shop.test/2");
}

#[test]
fn a_risk_that_rose_after_the_decision_is_new_one_already_seen_is_not() {
    let ask = |r: &[&str]| GateVerdict::Ask {
        reasons: r.iter().map(|s| s.to_string()).collect(),
    };
    let seen = ask(&["the runner-up is close"]);
    let now = ask(&["the runner-up is close", "Enter may place an order"]);
    assert_eq!(new_reasons(&now, &seen), vec!["Enter may place an order"]);
    assert!(new_reasons(&seen, &seen).is_empty());
    assert_eq!(
        new_reasons(&now, &GateVerdict::Execute),
        vec!["the runner-up is close", "Enter may place an order"],
        "a step the gate let through that now asks"
    );
    assert!(new_reasons(&GateVerdict::Execute, &seen).is_empty());
}
