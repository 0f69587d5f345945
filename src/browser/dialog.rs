//! JavaScript dialogs in a tab: seen as they open, answered on request, and
//! never allowed to hang a DevTools call.
//!
//! While `alert`, `confirm`, `prompt` or a `beforeunload` question is open,
//! the tab's renderer waits for an answer: `Runtime.evaluate`,
//! `Page.createIsolatedWorld`, input events and screenshots get no reply
//! until someone answers. So every tab has a [`DialogWatch`], fed by the
//! `Page.javascriptDialogOpening`/`Closed` events; a call the renderer must
//! answer goes through [`unblocked`], which fails at once with
//! [`BrowserError::DialogOpen`] while a dialog is open and gives up when one
//! opens. An alert has nothing to decide: the watch accepts it at once and
//! keeps its text as a note for the next observation.

use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::lock::lock;

use chromiumoxide::cdp::browser_protocol::page::{
    DialogType, EventJavascriptDialogClosed, EventJavascriptDialogOpening,
    HandleJavaScriptDialogParams,
};
use chromiumoxide::error::CdpError;
use chromiumoxide::page::Page;
use futures::StreamExt;
use tokio::sync::watch;

use super::BrowserError;
use crate::domain::effects::PageDialog;
use crate::domain::{Action, ActionEffects, Dialog, DialogKind};

/// What one tab's dialogs are doing.
pub struct DialogWatch {
    open: watch::Sender<Opened>,
    inner: Mutex<Remembered>,
}

/// Openings and closings are counted, not paired: they come from two event
/// streams whose order is not kept, and a closing does not say which dialog
/// closed. With `alert(); confirm()` the alert's closing may be read after
/// the confirm's opening; counting both keeps the confirm open until a
/// second closing arrives.
#[derive(Default)]
struct Opened {
    /// How many dialogs have opened, alerts included: also tells a dialog
    /// that replaced the one just answered from that one's closing.
    generation: u64,
    /// How many closings were reported (or taken as reported), never more
    /// than `generation`.
    closings: u64,
    /// The newest dialog that opened and must be reported while one is
    /// open (never an alert that was answered).
    dialog: Option<Dialog>,
}

impl Opened {
    /// The dialog open now: while openings exceed closings, the newest.
    fn current(&self) -> Option<&Dialog> {
        (self.generation > self.closings)
            .then_some(self.dialog.as_ref())
            .flatten()
    }
}

#[derive(Default)]
struct Remembered {
    /// Alerts accepted automatically since the tab was last observed.
    notes: Vec<Dialog>,
    /// The action that opened the open dialog and what it was set to
    /// trigger, read just before it ran: accepting the dialog lets that
    /// through, so the gate judges the acceptance by it.
    opener: Option<(Action, Option<ActionEffects>)>,
    /// The action executed last, what it was set to trigger, and when it
    /// ended (`None` while it runs): a dialog that opens while it runs or
    /// shortly after (from a timer) was opened by it.
    last_action: Option<(Action, Option<ActionEffects>, Option<Instant>)>,
}

/// How long after an action ends a dialog that opens is still its doing: a
/// page that asks from a short timer or after a fetch asks about that
/// action, and one that opens much later is the page's own.
const OPENER_WINDOW: Duration = Duration::from_secs(3);

impl Default for DialogWatch {
    fn default() -> Self {
        DialogWatch {
            open: watch::Sender::new(Opened::default()),
            inner: Mutex::new(Remembered::default()),
        }
    }
}

impl DialogWatch {
    fn remembered(&self) -> std::sync::MutexGuard<'_, Remembered> {
        // A poisoned lock means a panic elsewhere mid-update; the notes and
        // the opener are still what they were.
        lock(&self.inner)
    }

    /// The open dialog, with the action that opened it when known.
    pub fn open(&self) -> Option<Dialog> {
        let mut dialog = self.open.borrow().current()?.clone();
        dialog.opened_by = self
            .remembered()
            .opener
            .as_ref()
            .map(|(action, _)| action.to_string());
        Some(dialog)
    }

    /// The alerts answered since the last call.
    pub fn take_notes(&self) -> Vec<Dialog> {
        std::mem::take(&mut self.remembered().notes)
    }

    /// Records that `action` (with what it was set to trigger) starts
    /// running: a dialog that opens from now on, until shortly after
    /// [`DialogWatch::acted`], was opened by it.
    pub fn acting(&self, action: &Action, effects: Option<ActionEffects>) {
        self.remembered().last_action = Some((action.clone(), effects, None));
    }

    /// Records that the action recorded by [`DialogWatch::acting`] ended.
    pub fn acted(&self) {
        if let Some((_, _, ended)) = &mut self.remembered().last_action {
            *ended = Some(Instant::now());
        }
    }

    /// Resolves once a dialog is open (at once if one is).
    async fn opened(&self) -> Dialog {
        let mut rx = self.open.subscribe();
        let seen = rx
            .wait_for(|o| o.current().is_some())
            .await
            .map(|o| o.current().cloned().unwrap_or_else(unknown_dialog));
        match seen {
            Ok(dialog) => dialog,
            // The sender lives as long as `self`, which outlives this call.
            Err(_) => std::future::pending().await,
        }
    }

    /// A dialog opened; `dialog` is what to report while it is open, `None`
    /// for an alert that was answered at once (its closing is still to come
    /// and is counted against its opening).
    fn opening(&self, dialog: Option<Dialog>) {
        {
            let mut remembered = self.remembered();
            let recent =
                |ended: &Option<Instant>| ended.is_none_or(|t| t.elapsed() < OPENER_WINDOW);
            remembered.opener = match &remembered.last_action {
                Some((action, effects, ended)) if recent(ended) => {
                    Some((action.clone(), effects.clone()))
                }
                _ => None,
            };
        }
        self.open.send_modify(|o| {
            o.generation += 1;
            o.dialog = dialog;
        });
    }

    /// Some dialog closed (which one, the event does not say).
    fn closed(&self) {
        let mut still_open = false;
        self.open.send_modify(|o| {
            o.closings = (o.closings + 1).min(o.generation);
            still_open = o.current().is_some();
            if o.generation == o.closings {
                o.dialog = None;
            }
        });
        if !still_open {
            self.remembered().opener = None;
        }
    }

    /// Waits (up to `bound`) for the closing of the dialog of `generation`
    /// to be reported, and takes it as closed when it is not: it was
    /// answered, and the next call must not wait on it. A dialog that opened
    /// since (a prompt followed by an alert) is left as it is.
    async fn answered(&self, generation: u64, bound: Duration) {
        let mut rx = self.open.subscribe();
        let seen = rx.wait_for(|o| o.generation != generation || o.current().is_none());
        if tokio::time::timeout(bound, seen).await.is_err() {
            self.open.send_if_modified(|o| {
                let same = o.generation == generation;
                if same {
                    o.closings = o.generation;
                    o.dialog = None;
                }
                same
            });
        }
    }

    fn note(&self, dialog: Dialog) {
        self.remembered().notes.push(dialog);
    }

    /// What answering the open dialog lets through, for the gate: the
    /// dialog itself and the action that opened it, with its effects.
    pub fn effects(&self) -> ActionEffects {
        let Some(dialog) = self.open() else {
            return ActionEffects::default();
        };
        let (opened_by, opener) = match &self.remembered().opener {
            Some((action, effects)) => (Some(action.clone()), effects.clone().map(Box::new)),
            None => (None, None),
        };
        ActionEffects {
            page_dialog: Some(Box::new(PageDialog {
                dialog,
                opened_by,
                opener,
            })),
            ..ActionEffects::default()
        }
    }
}

fn unknown_dialog() -> Dialog {
    Dialog {
        kind: DialogKind::Confirm,
        message: String::new(),
        default_text: None,
        opened_by: None,
    }
}

fn kind_of(kind: &DialogType) -> DialogKind {
    match kind {
        DialogType::Alert => DialogKind::Alert,
        DialogType::Confirm => DialogKind::Confirm,
        DialogType::Prompt => DialogKind::Prompt,
        DialogType::Beforeunload => DialogKind::Beforeunload,
    }
}

/// How long the automatic answer to an alert may take before the alert is
/// reported open instead (and left to the agent to answer).
const ALERT_ANSWER: Duration = Duration::from_secs(5);

/// Starts watching `page`'s dialogs into `watch`, for as long as the page lives.
pub async fn watch_dialogs(page: &Page, watch: Arc<DialogWatch>) -> Result<(), CdpError> {
    let mut opening = page
        .event_listener::<EventJavascriptDialogOpening>()
        .await?;
    let mut closed = page.event_listener::<EventJavascriptDialogClosed>().await?;
    let page = page.clone();
    tokio::spawn(async move {
        loop {
            tokio::select! {
                Some(e) = opening.next() => {
                    let dialog = Dialog {
                        kind: kind_of(&e.r#type),
                        message: e.message.clone(),
                        default_text: e.default_prompt.clone().filter(|_| e.r#type == DialogType::Prompt),
                        opened_by: None,
                    };
                    tracing::debug!(kind = %dialog.kind, message = %dialog.message, "dialog opened");
                    if dialog.kind.decides() {
                        watch.opening(Some(dialog));
                        continue;
                    }
                    let answer = page.execute(HandleJavaScriptDialogParams::new(true));
                    match tokio::time::timeout(ALERT_ANSWER, answer).await {
                        Ok(Ok(_)) => {
                            watch.opening(None);
                            watch.note(dialog);
                        }
                        failed => {
                            let why = match failed {
                                Ok(Err(e)) => e.to_string(),
                                _ => "no answer".into(),
                            };
                            tracing::warn!("could not accept an alert by itself: {why}");
                            watch.opening(Some(dialog));
                        }
                    }
                }
                Some(_) = closed.next() => watch.closed(),
                else => break,
            }
        }
    });
    Ok(())
}

/// Runs `call`, which the tab's renderer must answer, unless a dialog holds
/// the tab: then it fails at once, or as soon as a dialog opens, with
/// [`BrowserError::DialogOpen`] instead of waiting for its timeout.
pub async fn unblocked<T>(
    watch: &DialogWatch,
    call: impl Future<Output = Result<T, BrowserError>>,
) -> Result<T, BrowserError> {
    if let Some(dialog) = watch.open() {
        return Err(held(&dialog));
    }
    tokio::select! {
        biased;
        done = call => done,
        dialog = watch.opened() => Err(held(&dialog)),
    }
}

fn held(dialog: &Dialog) -> BrowserError {
    BrowserError::DialogOpen {
        dialog: dialog.short(),
    }
}

/// Why `action` may not run while `dialog` is open, if it may not: only
/// answering it (and `stop`, which touches nothing) does.
pub fn refusal(action: &Action, dialog: &Dialog) -> Option<BrowserError> {
    (!action.answers_dialog() && !action.is_stop()).then(|| held(dialog))
}

/// Why `action` cannot answer `dialog` as written, if it cannot: only a
/// prompt takes text, and accepting anything else with text would drop it
/// silently while the agent believes it was entered somewhere.
fn misplaced_text(action: &Action, dialog: &Dialog) -> Option<String> {
    match action {
        Action::AcceptDialog { text: Some(_) } if dialog.kind != DialogKind::Prompt => {
            Some(format!(
                "the open {} takes no text (only a prompt does): answer it with \
             `accept_dialog` or `dismiss_dialog`",
                dialog.kind
            ))
        }
        _ => None,
    }
}

/// Answers the open dialog as `action` says. A prompt accepted without text
/// keeps the text it offered, as its OK button would.
pub async fn answer(
    page: &Page,
    watch: &DialogWatch,
    action: &Action,
    bound: Duration,
) -> Result<(), BrowserError> {
    let Some(dialog) = watch.open() else {
        return Err(BrowserError::Action {
            action: action.to_string(),
            reason: "no dialog is open on this page".into(),
        });
    };
    if let Some(reason) = misplaced_text(action, &dialog) {
        return Err(BrowserError::Action {
            action: action.to_string(),
            reason,
        });
    }
    let mut params =
        HandleJavaScriptDialogParams::new(matches!(action, Action::AcceptDialog { .. }));
    if let Action::AcceptDialog { text } = action
        && dialog.kind == DialogKind::Prompt
    {
        params.prompt_text = text.clone().or(dialog.default_text.clone());
    }
    let what = "Page.handleJavaScriptDialog";
    let generation = watch.open.borrow().generation;
    match tokio::time::timeout(bound, page.execute(params)).await {
        Ok(Ok(_)) => {
            watch.answered(generation, Duration::from_secs(1)).await;
            Ok(())
        }
        Ok(Err(e)) => Err(BrowserError::Protocol {
            what: what.into(),
            reason: e.to_string(),
        }),
        Err(_) => Err(BrowserError::Timeout {
            what: what.into(),
            after: bound,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_call_fails_at_once_while_a_dialog_is_open() {
        let watch = DialogWatch::default();
        watch.opening(Some(Dialog::confirm("Delete this listing?")));
        let never = std::future::pending::<Result<(), BrowserError>>();
        let e = unblocked(&watch, never).await.unwrap_err();
        assert!(
            e.to_string().contains("confirm \"Delete this listing?\""),
            "{e}"
        );
    }

    #[tokio::test]
    async fn a_call_gives_up_when_a_dialog_opens_and_runs_when_none_does() {
        let watch = Arc::new(DialogWatch::default());
        let opener = watch.clone();
        tokio::spawn(async move {
            tokio::time::sleep(Duration::from_millis(20)).await;
            opener.opening(Some(Dialog::confirm("Leave?")));
        });
        let never = std::future::pending::<Result<(), BrowserError>>();
        let e = unblocked(&watch, never).await.unwrap_err();
        assert!(matches!(e, BrowserError::DialogOpen { .. }), "{e}");
        watch.closed();
        assert_eq!(unblocked(&watch, async { Ok(7) }).await.unwrap(), 7);
    }

    #[test]
    fn the_opener_is_remembered_until_the_dialog_closes() {
        let watch = DialogWatch::default();
        let click = Action::Click {
            id: crate::domain::ElementId(4),
        };
        watch.acting(&click, Some(ActionEffects::unreadable("test")));
        watch.opening(Some(Dialog::confirm("Delete this listing?")));
        watch.acted();
        assert_eq!(
            watch.open().and_then(|d| d.opened_by).as_deref(),
            Some("click [4]")
        );
        let effects = watch.effects();
        let page = effects.page_dialog.expect("a dialog is open");
        assert_eq!(page.opened_by, Some(click));
        assert!(page.opener.is_some());
        watch.closed();
        assert!(watch.open().is_none());
        assert_eq!(watch.effects(), ActionEffects::default());
    }

    #[test]
    fn an_alerts_closing_read_after_the_next_dialogs_opening_leaves_that_dialog_open() {
        let watch = DialogWatch::default();
        // `alert('a'); confirm('b')`: the alert was answered by the watch,
        // and the confirm's opening is read before the alert's closing.
        watch.opening(None);
        watch.opening(Some(Dialog::confirm("b")));
        watch.closed();
        assert_eq!(watch.open().map(|d| d.message).as_deref(), Some("b"));
        watch.closed();
        assert!(watch.open().is_none());
        // A late extra closing does not count against the next dialog.
        watch.closed();
        watch.opening(Some(Dialog::confirm("c")));
        assert_eq!(watch.open().map(|d| d.message).as_deref(), Some("c"));
    }

    #[test]
    fn the_opener_is_kept_through_the_alerts_closing_and_expires_after_a_while() {
        let watch = DialogWatch::default();
        let click = Action::Click {
            id: crate::domain::ElementId(2),
        };
        watch.acting(&click, None);
        watch.acted();
        watch.opening(None);
        watch.opening(Some(Dialog::confirm("b")));
        watch.closed();
        assert_eq!(
            watch.open().and_then(|d| d.opened_by).as_deref(),
            Some("click [2]")
        );
        watch.closed();
        // An action that ended long ago opened nothing that opens now.
        if let Some((_, _, ended)) = &mut watch.remembered().last_action {
            *ended = Instant::now().checked_sub(OPENER_WINDOW * 2);
        }
        watch.opening(Some(Dialog::confirm("later")));
        assert_eq!(watch.open().and_then(|d| d.opened_by), None);
    }

    #[test]
    fn only_answers_and_stop_run_while_a_dialog_is_open() {
        let d = Dialog::confirm("Sure?");
        assert!(refusal(&Action::DismissDialog, &d).is_none());
        assert!(refusal(&Action::AcceptDialog { text: None }, &d).is_none());
        assert!(
            refusal(
                &Action::Stop {
                    answer: String::new()
                },
                &d
            )
            .is_none()
        );
        assert!(refusal(&Action::GoBack, &d).is_some());
    }

    #[test]
    fn text_is_refused_for_every_dialog_but_a_prompt() {
        let with_text = Action::AcceptDialog {
            text: Some("yes".into()),
        };
        let why = misplaced_text(&with_text, &Dialog::confirm("Delete?")).expect("refused");
        assert!(why.contains("confirm takes no text"), "{why}");
        assert!(why.contains("`accept_dialog`"), "{why}");
        let prompt = Dialog {
            kind: DialogKind::Prompt,
            ..Dialog::confirm("Name?")
        };
        assert_eq!(misplaced_text(&with_text, &prompt), None);
        assert_eq!(
            misplaced_text(
                &Action::AcceptDialog { text: None },
                &Dialog::confirm("Delete?")
            ),
            None
        );
    }

    #[test]
    fn notes_are_handed_out_once() {
        let watch = DialogWatch::default();
        watch.note(Dialog {
            kind: DialogKind::Alert,
            ..Dialog::confirm("Saved")
        });
        assert_eq!(watch.take_notes().len(), 1);
        assert!(watch.take_notes().is_empty());
    }
}
