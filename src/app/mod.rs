//! The inspector's state machine (after atuin's fsm; ARCHITECTURE.md, Code map):
//! `update(&mut State, Msg) -> Vec<Effect>` is pure: no IO, no async, no
//! clock. The runtime in `tui` feeds it messages (plan events, the decider's
//! questions, keys, mouse, resizes, ticks) and carries out the effects.

pub mod keymap;
pub mod layout;
pub mod pick;
pub mod picture;
pub mod replay;
pub mod state;
pub mod tree;

use ratatui_textarea::{Input, Key};

pub use keymap::{Command, Keymap};
pub use pick::{Judgement, Pick};
pub use state::{
    Config, ConfirmPick, DetailTab, EditPurpose, Editor, Overlay, Pane, Phase, ReplayCursor, State,
};

use crate::domain::{Action, ActionEffects, DecidedBy};
use crate::planner::PlanEvent;
use crate::planner::decide::{Decision, HaltStatus, Recommendation, planner_reason, unvalued};
use crate::planner::gate::{Autonomy, GateVerdict};
use crate::planner::remote_decider::Instruction;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MouseKind {
    Click,
    ScrollUp,
    ScrollDown,
}

#[derive(Debug, Clone)]
pub enum Msg {
    /// An event of the run, tagged with the step it belongs to.
    Plan {
        step: u32,
        event: PlanEvent,
    },
    /// The decider asks what step `step` executes, with what each
    /// candidate's action triggers (index-aligned with the candidates).
    Asked {
        step: u32,
        proposed: Option<Recommendation>,
        effects: Vec<ActionEffects>,
    },
    /// What the pick holding `ticket` triggers, as the browser read it.
    Assessed {
        step: u32,
        ticket: u32,
        effects: ActionEffects,
    },
    /// The decider finished deepening step `step` (expand or resimulate);
    /// the planner's proposal after it.
    WorkDone {
        step: u32,
        proposed: Option<Recommendation>,
    },
    Key(Input),
    Mouse {
        kind: MouseKind,
        column: u16,
        row: u16,
    },
    Resize {
        width: u16,
        height: u16,
    },
    /// Advances the spinner while calls run.
    Tick,
    /// The agent task ended without a summary (it failed or was cancelled).
    AgentStopped {
        error: Option<String>,
    },
}

/// What the runtime should do.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Tell the decider: a decision, deeper work, or a pick whose effects to
    /// read (answered as `Msg::Assessed`). Each names the step it is about,
    /// so the decider ignores an answer to a question it no longer asks.
    Decider(Instruction),
    /// Replay: show recorded step `step` (the runtime rebuilds the state
    /// from the journal up to the end of that step).
    ShowStep { step: u32 },
    /// Leave: cancel what runs (drop the planning) and restore the terminal.
    Quit,
}

pub fn update(state: &mut State, msg: Msg) -> Vec<Effect> {
    match msg {
        Msg::Plan { step, event } => {
            state.apply(step, event);
            ask_pending(state)
        }
        Msg::Asked {
            step,
            proposed,
            effects,
        } => {
            state.pending = Some(state::Asking {
                step,
                proposed,
                effects,
                checking: None,
            });
            ask_pending(state)
        }
        Msg::Assessed {
            step,
            ticket,
            effects,
        } => {
            let waiting = match &mut state.asking {
                Some(a) if a.step == step && state.phase == Phase::Checking => {
                    match a.checking.take() {
                        Some((t, pick)) if t == ticket => Some(pick),
                        other => {
                            a.checking = other;
                            None
                        }
                    }
                }
                _ => None,
            };
            match waiting {
                Some(pick) => {
                    state.phase = Phase::Asking;
                    judge_pick(state, pick, Some(&effects))
                }
                None => Vec::new(),
            }
        }
        Msg::WorkDone { step, proposed } => {
            if step == state.step && matches!(state.phase, Phase::Expanding | Phase::Resimulating) {
                // The person asked for the work, so the person decides after it.
                state.phase = Phase::Asking;
                state.settle();
                if let Some(asking) = &mut state.asking {
                    asking.proposed = proposed;
                }
            }
            Vec::new()
        }
        Msg::Key(input) => key(state, input),
        Msg::Mouse { kind, column, row } => {
            mouse(state, kind, column, row);
            Vec::new()
        }
        Msg::Resize { width, height } => {
            state.ui.width = width;
            state.ui.height = height;
            Vec::new()
        }
        Msg::Tick => {
            if state.busy() {
                state.ui.tick = state.ui.tick.wrapping_add(1);
            }
            Vec::new()
        }
        Msg::AgentStopped { error } => {
            if state.phase != Phase::Ended {
                state.phase = Phase::Ended;
                state.asking = None;
                state.notice(match error {
                    Some(e) => format!("the agent stopped: {e}"),
                    None => "the agent stopped".to_string(),
                });
            }
            Vec::new()
        }
    }
}

/// Asks the held question once the state shows the plan it is about, and
/// drops it once the state has moved past its step. The decider asks after
/// the step's events on the same stream, but the state machine does not
/// count on that: the question's effects are index-aligned with the
/// candidates, its proposal names one, and the gate may approve at once
/// with the planner's reason, so taking it before the plan is in would
/// select, judge or approve on a half-told step. A question with a proposal
/// comes from a plan that chose a candidate, whose last planning event is
/// `Chosen`; one without, from a plan that chose none, after its
/// `Proposed` (a step whose proposals could not be read is planned again
/// without a question).
fn ask_pending(state: &mut State) -> Vec<Effect> {
    let Some(question) = state.pending.take() else {
        return Vec::new();
    };
    if question.step < state.step {
        return Vec::new();
    }
    let planned =
        !state.candidates.is_empty() && (question.proposed.is_none() || state.chosen.is_some());
    if question.step > state.step || !planned {
        state.pending = Some(question);
        return Vec::new();
    }
    asked(state, question.step, question.proposed, question.effects)
}

/// Whether the person must answer: manual (or paused) always, otherwise
/// only when the gate does not let the proposal through on its own.
fn must_ask(state: &State, proposed: &Option<Recommendation>) -> bool {
    state.paused
        || state.autonomy() == Autonomy::Manual
        || !matches!(
            proposed,
            Some(Recommendation {
                verdict: GateVerdict::Execute,
                ..
            })
        )
}

fn asked(
    state: &mut State,
    step: u32,
    proposed: Option<Recommendation>,
    effects: Vec<ActionEffects>,
) -> Vec<Effect> {
    if step != state.step || state.config.read_only {
        return Vec::new();
    }
    state.phase = Phase::Asking;
    state.judge_candidates(&effects);
    if let Some(p) = &proposed {
        state.ui.selected = p.index;
        state.follow_selection();
        match &p.verdict {
            GateVerdict::Refuse { reason } => state.notice(format!(
                "the gate refuses the proposal: {reason}; pick another"
            )),
            GateVerdict::Ask { reasons } => {
                state.notice(format!("needs you: {}", reasons.join("; ")))
            }
            _ => {}
        }
    }
    let auto = !must_ask(state, &proposed);
    state.asking = Some(state::Asking {
        step,
        proposed,
        effects,
        checking: None,
    });
    if auto {
        approve(state, false)
    } else {
        Vec::new()
    }
}

fn deciding(state: &State) -> bool {
    state.asking.is_some()
        && matches!(
            state.phase,
            Phase::Asking | Phase::Expanding | Phase::Resimulating | Phase::Checking
        )
}

/// Sends a decision for the open question; the question is then closed.
fn decide(state: &mut State, decision: Decision) -> Vec<Effect> {
    decide_candidate(state, decision, None)
}

/// [`decide`] for a pick of the proposal's candidate `candidate`.
fn decide_candidate(
    state: &mut State,
    decision: Decision,
    candidate: Option<usize>,
) -> Vec<Effect> {
    let Some(asking) = state.asking.take() else {
        return Vec::new();
    };
    state.phase = Phase::Executing;
    state.ui.overlay = None;
    vec![Effect::Decider(Instruction::Decide {
        step: asking.step,
        decision,
        candidate,
    })]
}

/// Carries out a person's pick as the gate would: one whose effects depend
/// on the page and are not known yet waits for the browser's account of
/// them; then it is judged.
fn carry_out(state: &mut State, pick: Pick) -> Vec<Effect> {
    let Some(asking) = state.asking.as_mut() else {
        return Vec::new();
    };
    // The run loop does not read the effects of a refined-out candidate (it
    // sends "nothing known" for it): picking one is read like an edit.
    let index = pick
        .candidate
        .filter(|&i| state.candidates.get(i).is_some_and(|c| !c.refined_out))
        .or_else(|| {
            state
                .candidates
                .iter()
                .position(|c| c.action == pick.action && !c.refined_out)
        });
    let known = index.and_then(|i| asking.effects.get(i)).cloned();
    if known.is_none() && pick::reads_page(&pick.action) {
        state.tickets += 1;
        let (step, ticket, action) = (asking.step, state.tickets, pick.action.clone());
        let candidate = pick.candidate;
        asking.checking = Some((ticket, pick));
        state.phase = Phase::Checking;
        state.ui.overlay = None;
        return vec![Effect::Decider(Instruction::Assess {
            step,
            ticket,
            action,
            candidate,
        })];
    }
    judge_pick(state, pick, known.as_ref())
}

/// The gate's judgement on a pick, as the run loop will judge it again
/// before executing: a refused pick stays in the question with its reason
/// (the run loop would end the run on it), a risky one waits for the
/// person's yes unless they gave it already, the rest is executed.
fn judge_pick(state: &mut State, pick: Pick, effects: Option<&ActionEffects>) -> Vec<Effect> {
    let judgement = match &state.observation {
        Some(obs) => pick::judge(&pick.action, obs, effects, &state.config.gate),
        None => Judgement::Clear,
    };
    match judgement {
        Judgement::Refused(reason) => {
            let text = format!("refused: {reason}; pick another");
            if pick.edited {
                let mut editor = Editor::new(EditPurpose::Action, &pick.action.to_string());
                editor.error = Some(text.clone());
                state.ui.overlay = Some(Overlay::Editor(Box::new(editor)));
            }
            state.notice(text);
            Vec::new()
        }
        Judgement::Risky(reasons) if !pick.confirmed => {
            state.ui.overlay = Some(Overlay::ConfirmPick(Box::new(ConfirmPick {
                pick,
                reasons,
            })));
            Vec::new()
        }
        _ => decide_candidate(
            state,
            Decision::Execute {
                action: pick.action,
                decided_by: pick.decided_by,
                reason: pick.reason,
            },
            pick.candidate,
        ),
    }
}

/// The person's answer to a risky pick: only `y` executes it, anything else
/// leaves the question open. Enter also approves, so accepting it here would
/// let a doubled Enter (or key auto-repeat) run a risky pick unread.
fn confirm_pick(state: &mut State, confirm: ConfirmPick, input: &Input) -> Vec<Effect> {
    let ConfirmPick { pick, reasons } = confirm;
    if !deciding(state) {
        return Vec::new();
    }
    if input.key != Key::Char('y') {
        state.notice(format!("not executed: {}; choose again", pick.action));
        return Vec::new();
    }
    decide_candidate(
        state,
        Decision::Execute {
            action: pick.action,
            decided_by: pick.decided_by,
            reason: format!("{}, confirming: {}", pick.reason, reasons.join("; ")),
        },
        pick.candidate,
    )
}

/// Approves the selected candidate; `by_person` when a person pressed the
/// key (not when the gate let the proposal through on its own).
fn approve(state: &mut State, by_person: bool) -> Vec<Effect> {
    let Some(candidate) = state.selected().cloned() else {
        state.notice("no candidate to approve: override (edit), skip or stop");
        return Vec::new();
    };
    let proposed = state.asking.as_ref().and_then(|a| a.proposed.clone());
    let pick = match proposed {
        Some(p) if p.index == state.ui.selected => {
            // With no value the planner had nothing to go on but the prior:
            // a person's yes is then what decides the step, not the planner.
            let blind = unvalued(&state.candidates, &state.config.settings);
            let by = if by_person
                && (state.autonomy() == Autonomy::Manual || state.paused || blind.is_some())
            {
                DecidedBy::Human
            } else {
                p.decided_by
            };
            let planner = planner_reason(&candidate, p.decided_by);
            let reason = match (by, blind) {
                (DecidedBy::Human, Some(why)) => {
                    format!("a person approved a step with no value ({why}; {planner})")
                }
                (DecidedBy::Human, None) => {
                    format!("a person approved the planner's choice ({planner})")
                }
                _ => planner,
            };
            Pick {
                action: candidate.action,
                decided_by: by,
                reason,
                // The question named the gate's reasons; approving answers them.
                confirmed: true,
                edited: false,
                candidate: Some(state.ui.selected),
            }
        }
        _ => Pick {
            action: candidate.action,
            decided_by: DecidedBy::Human,
            reason: "a person picked another candidate".to_string(),
            confirmed: false,
            edited: false,
            candidate: Some(state.ui.selected),
        },
    };
    carry_out(state, pick)
}

fn open_editor(state: &mut State, purpose: EditPurpose, initial: &str) {
    state.ui.overlay = Some(Overlay::Editor(Box::new(Editor::new(purpose, initial))));
}

fn key(state: &mut State, input: Input) -> Vec<Effect> {
    match state.ui.overlay.take() {
        Some(Overlay::Help) => return Vec::new(),
        Some(Overlay::ConfirmQuit) => {
            let command = state.config.keymap.command(&input);
            let yes =
                command == Some(Command::Quit) || matches!(input.key, Key::Char('y') | Key::Enter);
            return if yes { quit_now(state) } else { Vec::new() };
        }
        Some(Overlay::Editor(editor)) => return edit(state, editor, input),
        Some(Overlay::ConfirmPick(confirm)) => return confirm_pick(state, *confirm, &input),
        None => {}
    }
    let Some(command) = state.config.keymap.command(&input) else {
        return Vec::new();
    };
    run_command(state, command)
}

fn quit_now(state: &mut State) -> Vec<Effect> {
    let mut effects = Vec::new();
    if state.asking.is_some() {
        effects = decide(
            state,
            Decision::Halt {
                status: HaltStatus::Quit,
                reason: "a person quit the inspector".into(),
            },
        );
    }
    effects.push(Effect::Quit);
    effects
}

fn requires_question(state: &mut State) -> bool {
    if state.config.read_only {
        state.notice("a recorded session is read-only");
        return false;
    }
    if !deciding(state) {
        state.notice(match state.phase {
            Phase::Ended => "the run is over",
            _ => "the planner is still working; it asks when the step is planned",
        });
        return false;
    }
    true
}

fn run_command(state: &mut State, command: Command) -> Vec<Effect> {
    let step = state.step;
    match command {
        Command::Approve => {
            if requires_question(state) {
                return approve(state, true);
            }
        }
        Command::Override => {
            if requires_question(state) {
                let text = state
                    .selected()
                    .map(|c| c.action.to_string())
                    .unwrap_or_default();
                open_editor(state, EditPurpose::Action, &text);
            }
        }
        Command::StopWithAnswer => {
            if requires_question(state) {
                open_editor(state, EditPurpose::Answer, "");
            }
        }
        Command::EditTask => {
            if requires_question(state) {
                let task = state.task.clone();
                open_editor(state, EditPurpose::Task, &task);
            }
        }
        Command::Skip => {
            if requires_question(state) {
                return decide(
                    state,
                    Decision::Skip {
                        reason: "a person skipped the step".into(),
                        task: None,
                    },
                );
            }
        }
        Command::ExpandSelected | Command::ExpandAll => {
            if requires_question(state) && state.phase == Phase::Asking {
                let only = (command == Command::ExpandSelected).then_some(state.ui.selected);
                state.phase = Phase::Expanding;
                return vec![Effect::Decider(Instruction::Expand { step, only })];
            }
        }
        Command::ResimulateSelected | Command::ResimulateAll => {
            if requires_question(state) && state.phase == Phase::Asking {
                let only = (command == Command::ResimulateSelected).then_some(state.ui.selected);
                state.phase = Phase::Resimulating;
                return vec![Effect::Decider(Instruction::Resimulate {
                    step,
                    only,
                    samples: state.config.settings.samples.max(1),
                })];
            }
        }
        Command::TogglePause => {
            state.paused = !state.paused;
            state.notice(if state.paused {
                "autonomy paused: every action waits for you"
            } else {
                "autonomy resumed"
            });
            // Resuming hands an open question back to the gate.
            if !state.paused && state.phase == Phase::Asking {
                let proposed = state.asking.as_ref().and_then(|a| a.proposed.clone());
                if !must_ask(state, &proposed)
                    && proposed.as_ref().map(|p| p.index) == Some(state.ui.selected)
                {
                    return approve(state, false);
                }
            }
        }
        Command::Up => move_in_pane(state, -1),
        Command::Down => move_in_pane(state, 1),
        Command::PageUp => move_in_pane(state, -10),
        Command::PageDown => move_in_pane(state, 10),
        Command::NextPane | Command::PrevPane => {
            let panes = [Pane::Elements, Pane::Candidates, Pane::Detail];
            let at = panes.iter().position(|&p| p == state.ui.focus).unwrap_or(0);
            let next = if command == Command::NextPane {
                (at + 1) % 3
            } else {
                (at + 2) % 3
            };
            state.ui.focus = panes[next];
        }
        Command::Filter => {
            let filter = state.ui.filter.clone();
            open_editor(state, EditPurpose::Filter, &filter);
        }
        Command::ToggleScreenshot => state.cycle_screenshot(),
        Command::ShowTrajectories => show(state, DetailTab::Trajectories),
        Command::ShowCalls => show(state, DetailTab::Calls),
        Command::ShowComparison => show(state, DetailTab::Comparison),
        Command::PrevCall | Command::NextCall => {
            let n = state.calls.len();
            if n > 0 {
                state.ui.call = if command == Command::NextCall {
                    (state.ui.call + 1).min(n - 1)
                } else {
                    state.ui.call.saturating_sub(1)
                };
            }
            show(state, DetailTab::Calls);
        }
        Command::PrevStep | Command::NextStep => {
            if let Some(cursor) = replaying(state) {
                let step = if command == Command::NextStep {
                    cursor.step.saturating_add(1).min(cursor.last)
                } else {
                    cursor.step.saturating_sub(1).max(1)
                };
                return show_step(state, step);
            }
        }
        Command::JumpStep => {
            if let Some(cursor) = replaying(state) {
                open_editor(state, EditPurpose::JumpStep, &cursor.step.to_string());
            }
        }
        Command::Help => state.ui.overlay = Some(Overlay::Help),
        Command::Quit => {
            if state.busy() {
                state.ui.overlay = Some(Overlay::ConfirmQuit);
            } else {
                return quit_now(state);
            }
        }
    }
    Vec::new()
}

/// The replay cursor, or a notice that there is nothing to step through.
fn replaying(state: &mut State) -> Option<ReplayCursor> {
    if state.replay.is_none() {
        state.notice("stepping through steps is for replays (dreamscope replay SESSION)");
    }
    state.replay
}

fn show_step(state: &mut State, step: u32) -> Vec<Effect> {
    match state.replay {
        Some(cursor) if cursor.step != step => vec![Effect::ShowStep { step }],
        _ => Vec::new(),
    }
}

fn show(state: &mut State, tab: DetailTab) {
    // Asking for the comparison again shows (or hides) the judge's reasons.
    if tab == DetailTab::Comparison && state.ui.detail == tab {
        state.ui.reasons = !state.ui.reasons;
    }
    state.ui.detail = tab;
    state.ui.detail_scroll = 0;
}

fn move_in_pane(state: &mut State, delta: i64) {
    match state.ui.focus {
        Pane::Candidates => {
            let order = state.order();
            if order.is_empty() {
                return;
            }
            let at = order
                .iter()
                .position(|&i| i == state.ui.selected)
                .unwrap_or(0) as i64;
            let to = (at + delta).clamp(0, order.len() as i64 - 1) as usize;
            state.ui.selected = order[to];
            state.ui.detail_scroll = 0;
            state.follow_selection();
        }
        Pane::Elements => {
            let max = state.ui.filtered.len().saturating_sub(1) as i64;
            state.ui.element_scroll =
                (state.ui.element_scroll as i64 + delta).clamp(0, max.max(0)) as usize;
        }
        Pane::Detail => {
            state.ui.detail_scroll =
                (i64::from(state.ui.detail_scroll) + delta).clamp(0, i64::from(u16::MAX)) as u16;
        }
    }
}

fn edit(state: &mut State, mut editor: Box<Editor>, input: Input) -> Vec<Effect> {
    match input.key {
        Key::Esc => {
            if editor.purpose == EditPurpose::Filter {
                state.ui.filter.clear();
                state.refilter();
            }
            Vec::new()
        }
        Key::Enter => submit(state, editor),
        _ => {
            editor.text.input(input);
            editor.error = None;
            if editor.purpose == EditPurpose::Filter {
                // The element list follows the filter as it is typed.
                state.ui.filter = editor.value();
                state.refilter();
            }
            state.ui.overlay = Some(Overlay::Editor(editor));
            Vec::new()
        }
    }
}

fn submit(state: &mut State, mut editor: Box<Editor>) -> Vec<Effect> {
    let text = editor.value().trim().to_string();
    match editor.purpose {
        EditPurpose::Filter => {
            state.ui.filter = text;
            state.refilter();
            Vec::new()
        }
        EditPurpose::Action => match Action::parse(&text) {
            Ok(action) => carry_out(
                state,
                Pick {
                    action,
                    decided_by: DecidedBy::Human,
                    reason: "a person edited the action".into(),
                    confirmed: false,
                    edited: true,
                    // Taken as written, even when it reads like a masked candidate.
                    candidate: None,
                },
            ),
            Err(e) => {
                editor.error = Some(e.to_string());
                state.ui.overlay = Some(Overlay::Editor(editor));
                Vec::new()
            }
        },
        EditPurpose::Answer => carry_out(
            state,
            Pick {
                action: Action::Stop { answer: text },
                decided_by: DecidedBy::Human,
                reason: "a person stopped the run with an answer".into(),
                confirmed: false,
                edited: false,
                candidate: None,
            },
        ),
        EditPurpose::JumpStep => {
            let last = state.replay.map_or(0, |c| c.last);
            match text.parse::<u32>() {
                Ok(step) if (1..=last).contains(&step) => show_step(state, step),
                _ => {
                    editor.error = Some(format!("a step from 1 to {last}"));
                    state.ui.overlay = Some(Overlay::Editor(editor));
                    Vec::new()
                }
            }
        }
        EditPurpose::Task => {
            if text.is_empty() {
                editor.error = Some("the task cannot be empty".into());
                state.ui.overlay = Some(Overlay::Editor(editor));
                return Vec::new();
            }
            state.task.clone_from(&text);
            decide(
                state,
                Decision::Skip {
                    reason: "a person edited the task".into(),
                    task: Some(text),
                },
            )
        }
    }
}

fn mouse(state: &mut State, kind: MouseKind, column: u16, row: u16) {
    let areas = layout::areas(state);
    let Some(pane) = areas.pane_at(column, row) else {
        return;
    };
    match kind {
        MouseKind::Click => {
            state.ui.focus = pane;
            if pane == Pane::Candidates {
                // Inside the border, below the column header.
                let first = areas.candidates.y + 2;
                if row >= first {
                    let rows = layout::candidate_rows(&areas);
                    let offset = layout::candidate_offset(state, rows);
                    let at = offset + usize::from(row - first);
                    if let Some(&i) = state.order().get(at) {
                        state.ui.selected = i;
                        state.ui.detail_scroll = 0;
                        state.follow_selection();
                    }
                }
            }
        }
        MouseKind::ScrollUp | MouseKind::ScrollDown => {
            let focus = state.ui.focus;
            state.ui.focus = pane;
            move_in_pane(state, if kind == MouseKind::ScrollUp { -3 } else { 3 });
            state.ui.focus = focus;
        }
    }
}

#[cfg(test)]
pub(crate) mod tests;
