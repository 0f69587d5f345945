//! The journal reader: a session folder back as typed events, grouped by step.
//!
//! Opening a session reads every line once, but only its head (number, time,
//! screenshots, kind, step): a 1,000-step journal is ~90 MB of JSON, and
//! decoding all of it took longer than a person waits for the inspector.
//! The index keeps each line's byte range; a step's events are decoded when
//! they are asked for.
//!
//! Each line belongs to a step. Format 2 writes it on the line, as the
//! event's emitter stamped it; a format-1 journal has none, and one function
//! (`infer_steps_of_format_1`) infers them from the order of its lines.
//! Everything after that reads the steps alone.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::{Read as _, Seek as _};
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::SessionError;
use super::journal::{EVENTS_FILE, Line, META_FILE, SHOTS_DIR};
use super::meta::{FORMAT_VERSION, OLDEST_FORMAT, SessionMeta};
use crate::domain::{Executed, Observation};
use crate::planner::decide::Decision;
use crate::planner::report::{Comparison, RunSummary, StepReport};
use crate::planner::{PlanEvent, StepEvent};

/// One recorded event with its number, time, step and screenshot.
#[derive(Debug, Clone)]
pub struct Entry {
    pub n: u64,
    pub t_ms: u64,
    /// The step the event belongs to (see [`StepEvent`]).
    pub step: u32,
    /// The screenshot file, for an `observed` event that has one.
    pub shot: Option<PathBuf>,
    /// The Set-of-Mark screenshot file, when the run planned on one.
    pub som_shot: Option<PathBuf>,
    pub event: PlanEvent,
}

impl From<Entry> for StepEvent {
    fn from(e: Entry) -> StepEvent {
        StepEvent {
            step: e.step,
            event: e.event,
        }
    }
}

/// The journal's last line was cut short (the run was killed while writing
/// it): everything before it was read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Truncation {
    /// The 1-based line number of the partial line.
    pub line: usize,
    pub bytes: usize,
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the journal's last line ({}, {} bytes) was cut short and is left out; the run was probably killed",
            self.line, self.bytes
        )
    }
}

/// Where one event's line is in the journal, and what its head says.
#[derive(Debug, Clone)]
pub struct LineHead {
    offset: u64,
    len: usize,
    /// The 1-based line number, for messages.
    line: usize,
    pub n: u64,
    pub t_ms: u64,
    pub shot: Option<PathBuf>,
    pub som_shot: Option<PathBuf>,
    /// The event's `kind` as written: kinds this build does not know are
    /// indexed like any other and skipped when decoded.
    pub kind: Box<str>,
    /// The step the event belongs to: the line's own (format 2), or what
    /// the order of a format-1 journal says.
    pub step: u32,
    /// The step the event names itself, where it names one: the page's for
    /// `observed`, the report's for `step_ended`, the judged step's for
    /// `judged`. Format 1 infers from these.
    named: Option<u32>,
    /// Whether the line has its step (every format-2 line does).
    stamped: bool,
}

impl LineHead {
    fn is(&self, kind: &str) -> bool {
        &*self.kind == kind
    }
}

/// Where one planning step's events are (indices into the line index).
#[derive(Debug, Clone)]
struct StepIndex {
    step: u32,
    /// The page it planned on.
    observation: Option<usize>,
    /// The page that followed its action (the next step's page).
    after: Option<usize>,
    /// Its lines, in journal order.
    events: Vec<usize>,
    report: Option<usize>,
}

/// A session read back.
#[derive(Debug, Clone)]
pub struct Session {
    pub dir: PathBuf,
    pub meta: SessionMeta,
    pub truncated: Option<Truncation>,
    events_path: PathBuf,
    lines: Vec<LineHead>,
    steps: Vec<StepIndex>,
}

/// One step of a session, decoded: the page it planned on, its events, its
/// record, and the actions before it.
#[derive(Debug, Clone)]
pub struct StepView<'a> {
    pub step: u32,
    session: &'a Session,
    /// The step's lines and its two pages, decoded, by line index in
    /// journal order; `None` where a line did not decode.
    decoded: Vec<(usize, Option<Entry>)>,
    index: StepIndex,
    history: Vec<String>,
}

impl StepView<'_> {
    fn at(&self, line: usize) -> Option<&Entry> {
        let k = self.decoded.binary_search_by_key(&line, |(i, _)| *i).ok()?;
        self.decoded[k].1.as_ref()
    }

    /// The observation the step planned on.
    pub fn observation(&self) -> Option<&Observation> {
        self.index.observation.and_then(|i| observed(self.at(i)?))
    }

    /// Its screenshot file.
    pub fn shot(&self) -> Option<&Path> {
        let i = self.index.observation?;
        self.session.lines[i].shot.as_deref()
    }

    /// Its Set-of-Mark screenshot file (boxes and ids drawn), if it has one.
    pub fn som_shot(&self) -> Option<&Path> {
        let i = self.index.observation?;
        self.session.lines[i].som_shot.as_deref()
    }

    /// The page observed after the step's action, and its screenshot file.
    pub fn after(&self) -> Option<(&Observation, Option<&Path>)> {
        let e = self.at(self.index.after?)?;
        observed(e).map(|o| (o, e.shot.as_deref()))
    }

    /// Every event of the step, in journal order (its page, its plan, its
    /// record, its judgements).
    pub fn entries(&self) -> impl Iterator<Item = &Entry> + '_ {
        self.index.events.iter().filter_map(|&i| self.at(i))
    }

    pub fn report(&self) -> Option<&StepReport> {
        match &self.at(self.index.report?)?.event {
            PlanEvent::StepEnded { report } => Some(report),
            _ => None,
        }
    }

    pub fn decision(&self) -> Option<&Decision> {
        self.entries().find_map(|e| match &e.event {
            PlanEvent::Decision { decision, .. } => Some(decision),
            _ => None,
        })
    }

    pub fn comparison(&self) -> Option<&Comparison> {
        self.entries().find_map(|e| match &e.event {
            PlanEvent::Compared { comparison } => Some(comparison),
            _ => None,
        })
    }

    /// The actions executed before this step, oldest first (the planner's history).
    pub fn history(&self) -> Vec<String> {
        self.history.clone()
    }
}

fn observed(e: &Entry) -> Option<&Observation> {
    match &e.event {
        PlanEvent::Observed { observation, .. } => Some(observation),
        _ => None,
    }
}

/// The history line a step's report adds, when it executed its action.
fn executed_line(report: &StepReport) -> Option<String> {
    if !report.executed {
        return None;
    }
    report.chosen.as_ref().map(|action| {
        Executed {
            action: action.clone(),
            target: report.target.clone(),
        }
        .to_string()
    })
}

impl Session {
    /// Reads a session folder. A missing folder, a folder without
    /// `session.json`, an unknown format version or a line that is not JSON
    /// is an error; a cut-short last line is not (see [`Session::truncated`]).
    pub fn open(dir: &Path) -> Result<Session, SessionError> {
        if !dir.is_dir() {
            return Err(SessionError::NotFound(dir.into()));
        }
        let meta_path = dir.join(META_FILE);
        if !meta_path.is_file() {
            return Err(SessionError::NotASession(dir.into()));
        }
        let meta = read_meta(&meta_path)?;
        let events_path = dir.join(EVENTS_FILE);
        let file =
            std::fs::File::open(&events_path).map_err(SessionError::io("read", &events_path))?;
        let (mut lines, truncated) = index_lines(dir, &events_path, file)?;
        if meta.format == 1 {
            infer_steps_of_format_1(&mut lines);
        } else if let Some(h) = lines.iter().find(|h| !h.stamped) {
            return Err(SessionError::Corrupt {
                path: events_path,
                reason: format!(
                    "line {} has no step (format {} has one on every line)",
                    h.line, meta.format
                ),
            });
        }
        let steps = index_steps(&lines);
        Ok(Session {
            dir: dir.into(),
            meta,
            truncated,
            events_path,
            lines,
            steps,
        })
    }

    /// Every line's head, in journal order.
    pub fn heads(&self) -> &[LineHead] {
        &self.lines
    }

    /// How many events the journal holds.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// Every event, decoded (the whole journal in memory: for short
    /// sessions and for tools that need all of it).
    pub fn entries(&self) -> Vec<Entry> {
        self.decode(0..self.lines.len())
            .into_iter()
            .flatten()
            .collect()
    }

    /// Every event of one kind, decoded (the rest of the journal is not read).
    pub fn events_of_kind(&self, kind: &str) -> Vec<PlanEvent> {
        self.decode_with(0..self.lines.len(), |h| h.is(kind))
            .into_iter()
            .flatten()
            .map(|e| e.event)
            .collect()
    }

    /// The events of lines `range`, decoded; a line that does not decode
    /// (a kind this build does not know) is `None`.
    pub fn decode(&self, range: Range<usize>) -> Vec<Option<Entry>> {
        self.decode_with(range, |_| true)
    }

    /// As [`Session::decode`], decoding only the lines `wanted` accepts
    /// (each read on its own: what is skipped is never read).
    pub fn decode_with(
        &self,
        range: Range<usize>,
        wanted: impl Fn(&LineHead) -> bool + Sync,
    ) -> Vec<Option<Entry>> {
        let heads: Vec<&LineHead> = self.lines
            [range.start.min(self.lines.len())..range.end.min(self.lines.len())]
            .iter()
            .collect();
        self.decode_many(&heads, &wanted)
    }

    /// The lines `ids` (indices into the index), decoded.
    fn decode_lines(&self, ids: &[usize]) -> Vec<Option<Entry>> {
        let heads: Vec<&LineHead> = ids.iter().filter_map(|&i| self.lines.get(i)).collect();
        self.decode_many(&heads, &|_: &LineHead| true)
    }

    fn decode_many(
        &self,
        heads: &[&LineHead],
        wanted: &(impl Fn(&LineHead) -> bool + Sync),
    ) -> Vec<Option<Entry>> {
        // Long prefixes (the inspector's first jump) on two threads.
        if heads.len() > 512 {
            let (a, b) = heads.split_at(heads.len() / 2);
            let (mut da, db) = std::thread::scope(|s| {
                let hb = s.spawn(|| self.decode_heads(b, wanted));
                (self.decode_heads(a, wanted), hb.join())
            });
            match db {
                Ok(db) => da.extend(db),
                Err(_) => da.extend(std::iter::repeat_n(None, b.len())),
            }
            return da;
        }
        self.decode_heads(heads, wanted)
    }

    fn decode_heads(
        &self,
        heads: &[&LineHead],
        wanted: &(impl Fn(&LineHead) -> bool + Sync),
    ) -> Vec<Option<Entry>> {
        let mut file = match std::fs::File::open(&self.events_path) {
            Ok(f) => f,
            Err(e) => {
                tracing::warn!("cannot read the journal: {e}");
                return vec![None; heads.len()];
            }
        };
        let mut buf = Vec::new();
        heads
            .iter()
            .map(|h| {
                if !wanted(h) {
                    return None;
                }
                buf.resize(h.len, 0);
                let read = file
                    .seek(std::io::SeekFrom::Start(h.offset))
                    .and_then(|_| file.read_exact(&mut buf));
                if let Err(e) = read {
                    tracing::warn!(line = h.line, "cannot read the journal: {e}");
                    return None;
                }
                match serde_json::from_slice::<Line<PlanEvent>>(&buf) {
                    Ok(l) => Some(Entry {
                        n: l.n,
                        t_ms: l.t_ms,
                        step: h.step,
                        shot: h.shot.clone(),
                        som_shot: h.som_shot.clone(),
                        event: l.event,
                    }),
                    Err(e) => {
                        tracing::warn!(line = h.line, kind = %h.kind, "an event left out: {e}");
                        None
                    }
                }
            })
            .collect()
    }

    /// The steps, each decoded as the iteration reaches it.
    pub fn steps(&self) -> impl Iterator<Item = StepView<'_>> + '_ {
        let mut history = Vec::new();
        self.steps.iter().map(move |index| {
            let mut ids = index.events.clone();
            ids.extend(index.observation);
            ids.extend(index.after);
            ids.sort_unstable();
            ids.dedup();
            let decoded = self.decode_lines(&ids);
            let view = StepView {
                step: index.step,
                session: self,
                decoded: ids.into_iter().zip(decoded).collect(),
                index: index.clone(),
                history: history.clone(),
            };
            if let Some(line) = view.report().and_then(executed_line) {
                history.push(line);
            }
            view
        })
    }

    pub fn step_count(&self) -> usize {
        self.steps.len()
    }

    /// The number of the last step recorded (0 when none is), from the
    /// index alone.
    pub fn last_step(&self) -> u32 {
        self.steps.last().map_or(0, |s| s.step)
    }

    /// Each step's screenshot files (the page it planned on), without
    /// decoding anything.
    pub fn step_shots(&self) -> impl Iterator<Item = (u32, Option<&Path>, Option<&Path>)> + '_ {
        self.steps.iter().map(|s| {
            let head = s.observation.map(|i| &self.lines[i]);
            (
                s.step,
                head.and_then(|h| h.shot.as_deref()),
                head.and_then(|h| h.som_shot.as_deref()),
            )
        })
    }

    /// The recorded step reports, as `run --no-tui` printed them, decoded
    /// one at a time.
    pub fn reports(&self) -> impl Iterator<Item = StepReport> + '_ {
        (0..self.lines.len())
            .filter(|&i| self.lines[i].is("step_ended"))
            .filter_map(|i| match self.decode(i..i + 1).pop().flatten()?.event {
                PlanEvent::StepEnded { report } => Some(*report),
                _ => None,
            })
    }

    /// The run's summary, when the run ended (a killed run has none).
    pub fn summary(&self) -> Option<RunSummary> {
        let i = self.lines.iter().rposition(|h| h.is("run_ended"))?;
        match self.decode(i..i + 1).pop().flatten()?.event {
            PlanEvent::RunEnded { summary } => Some(summary),
            _ => None,
        }
    }

    /// The bytes of a screenshot named by an entry.
    pub fn read_shot(&self, shot: &Path) -> Result<Vec<u8>, SessionError> {
        std::fs::read(shot).map_err(SessionError::io("read the screenshot", shot))
    }
}

fn read_meta(path: &Path) -> Result<SessionMeta, SessionError> {
    let text = std::fs::read_to_string(path).map_err(SessionError::io("read", path))?;
    let corrupt = |reason: String| SessionError::Corrupt {
        path: path.into(),
        reason,
    };
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| corrupt(format!("not JSON ({e})")))?;
    // The version first: a newer format may have other fields.
    let found = value
        .get("format")
        .and_then(serde_json::Value::as_u64)
        .ok_or_else(|| corrupt("no format version".into()))?;
    if !(u64::from(OLDEST_FORMAT)..=u64::from(FORMAT_VERSION)).contains(&found) {
        return Err(SessionError::UnknownVersion {
            path: path.into(),
            found,
            supported: FORMAT_VERSION,
        });
    }
    serde_json::from_value(value).map_err(|e| corrupt(e.to_string()))
}

/// A shot path from the journal is only ever `shots/<digits>.png`: a crafted
/// journal must not make an export read other files.
fn shot_path(dir: &Path, rel: &str) -> Option<PathBuf> {
    let name = rel.strip_prefix(SHOTS_DIR)?.strip_prefix('/')?;
    let stem = name.strip_suffix(".png")?;
    let stem = stem.strip_suffix(".som").unwrap_or(stem);
    (!stem.is_empty() && stem.bytes().all(|b| b.is_ascii_digit())).then(|| dir.join(rel))
}

/// A line's head: the rest of the line is checked to be JSON and skipped.
#[derive(Deserialize)]
struct Head<'a> {
    n: u64,
    t_ms: u64,
    /// The event's step (format 2).
    #[serde(default)]
    step: Option<u32>,
    #[serde(default, borrow)]
    shot: Option<Cow<'a, str>>,
    #[serde(default, borrow)]
    som_shot: Option<Cow<'a, str>>,
    #[serde(borrow)]
    event: EventHead<'a>,
}

#[derive(Deserialize)]
struct EventHead<'a> {
    #[serde(borrow)]
    kind: Cow<'a, str>,
    /// `observed` has its page's step here (`imagined` has an object).
    #[serde(default)]
    step: StepNumber,
    /// `step_ended` has its step in the report.
    #[serde(default)]
    report: StepNumber,
    /// `judged` has the judged step in the judgement.
    #[serde(default)]
    judgement: StepNumber,
}

/// A step number where there is one: the number itself, or an object's
/// own `step` field; anything else is no step.
#[derive(Default)]
struct StepNumber(Option<u32>);

impl<'de> Deserialize<'de> for StepNumber {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = StepNumber;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a step number or an object")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<StepNumber, E> {
                Ok(StepNumber(u32::try_from(v).ok()))
            }
            fn visit_i64<E>(self, _: i64) -> Result<StepNumber, E> {
                Ok(StepNumber(None))
            }
            fn visit_f64<E>(self, _: f64) -> Result<StepNumber, E> {
                Ok(StepNumber(None))
            }
            fn visit_bool<E>(self, _: bool) -> Result<StepNumber, E> {
                Ok(StepNumber(None))
            }
            fn visit_str<E>(self, _: &str) -> Result<StepNumber, E> {
                Ok(StepNumber(None))
            }
            fn visit_unit<E>(self) -> Result<StepNumber, E> {
                Ok(StepNumber(None))
            }
            fn visit_none<E>(self) -> Result<StepNumber, E> {
                Ok(StepNumber(None))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<StepNumber, A::Error> {
                while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {}
                Ok(StepNumber(None))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<StepNumber, A::Error> {
                let mut step = None;
                while let Some(key) = map.next_key::<Cow<'de, str>>()? {
                    if key == "step" {
                        step = map.next_value::<StepNumber>()?.0;
                    } else {
                        map.next_value::<serde::de::IgnoredAny>()?;
                    }
                }
                Ok(StepNumber(step))
            }
        }
        d.deserialize_any(Visit)
    }
}

/// One line of a batch: (1-based number, offset, bytes, ended by a newline).
type RawLine = (usize, u64, Vec<u8>, bool);

/// Reads the journal in batches of whole lines (never held whole) and reads
/// the heads of each batch on two threads.
fn index_lines(
    dir: &Path,
    path: &Path,
    file: std::fs::File,
) -> Result<(Vec<LineHead>, Option<Truncation>), SessionError> {
    use std::io::BufRead as _;
    const BATCH_BYTES: usize = 4 << 20;
    let mut reader = std::io::BufReader::with_capacity(1 << 20, file);
    let mut heads = Vec::new();
    let mut truncated = None;
    let mut line_no = 0usize;
    let mut offset = 0u64;
    loop {
        let mut batch: Vec<RawLine> = Vec::new();
        let mut size = 0;
        while size < BATCH_BYTES {
            let mut buf = Vec::new();
            let n = reader
                .read_until(b'\n', &mut buf)
                .map_err(SessionError::io("read", path))?;
            if n == 0 {
                break;
            }
            line_no += 1;
            let at = offset;
            offset += n as u64;
            let ended = buf.last() == Some(&b'\n');
            if ended {
                buf.pop();
            }
            size += buf.len();
            batch.push((line_no, at, buf, ended));
        }
        if batch.is_empty() {
            break;
        }
        let half = batch.len().div_ceil(2);
        let (a, b) = batch.split_at(half);
        let read = |lines: &[RawLine]| -> Vec<Result<Option<LineHead>, (usize, bool, String)>> {
            lines.iter().map(|l| head_of(dir, l)).collect()
        };
        let (ra, rb) = std::thread::scope(|s| {
            let hb = s.spawn(|| read(b));
            let ra = read(a);
            (ra, hb.join())
        });
        let rb = rb.map_err(|_| SessionError::Corrupt {
            path: path.into(),
            reason: "a line could not be read".into(),
        })?;
        for read in ra.into_iter().chain(rb) {
            match read {
                Ok(Some(head)) => heads.push(head),
                Ok(None) => {}
                // Only the very last line can be cut short.
                Err((no, false, _)) => {
                    truncated = Some(Truncation {
                        line: no,
                        bytes: batch.last().map_or(0, |(_, _, l, _)| l.len()),
                    });
                }
                Err((no, true, reason)) => {
                    return Err(SessionError::Corrupt {
                        path: path.into(),
                        reason: format!("line {no}: {reason}"),
                    });
                }
            }
        }
    }
    Ok((heads, truncated))
}

/// The head of one line (`None` for a blank line), or why it is unreadable.
fn head_of(
    dir: &Path,
    (no, offset, bytes, ended): &RawLine,
) -> Result<Option<LineHead>, (usize, bool, String)> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Ok(None);
    }
    let head: Head = serde_json::from_slice(bytes).map_err(|e| (*no, *ended, e.to_string()))?;
    let shot = match head.shot {
        Some(rel) => Some(shot_path(dir, &rel).ok_or_else(|| {
            (
                *no,
                true,
                format!("the screenshot path {rel:?} is not shots/<n>.png"),
            )
        })?),
        None => None,
    };
    let som_shot = match head.som_shot {
        Some(rel) => Some(
            shot_path(dir, &rel)
                .filter(|_| rel.ends_with(".som.png"))
                .ok_or_else(|| {
                    (
                        *no,
                        true,
                        format!("the Set-of-Mark screenshot path {rel:?} is not shots/<n>.som.png"),
                    )
                })?,
        ),
        None => None,
    };
    let kind = head.event.kind;
    let named = match &*kind {
        "observed" => head.event.step.0,
        "step_ended" => head.event.report.0,
        "judged" => head.event.judgement.0,
        _ => None,
    };
    Ok(Some(LineHead {
        offset: *offset,
        len: bytes.len(),
        line: *no,
        n: head.n,
        t_ms: head.t_ms,
        shot,
        som_shot,
        kind: kind.into(),
        step: head.step.unwrap_or(0),
        named,
        stamped: head.step.is_some(),
    }))
}

/// Format 1 wrote no step on its lines: each line's step is inferred from
/// the order the run loop wrote them in, as format-1 readers did. A step's
/// lines run from its planning to its `step_ended` (the page observed after
/// its action comes before that, numbered for the next step by its own
/// `step` field); a judgement belongs to the step it names, the run's end and
/// what was appended after it to the last step that ended.
fn infer_steps_of_format_1(lines: &mut [LineHead]) {
    let mut step = 1u32;
    let mut ended = 0u32;
    let mut over = false;
    for h in lines {
        h.step = match &*h.kind {
            "observed" | "judged" => h.named.unwrap_or(step),
            "step_ended" => {
                let k = h.named.unwrap_or(step);
                (ended, step) = (k, k + 1);
                k
            }
            "run_ended" => {
                over = true;
                ended
            }
            _ if over => ended,
            _ => step,
        };
    }
}

/// Groups the lines into steps by the step each belongs to, whatever their
/// order. A step is a number with more than pages, judgements and the run's
/// end (the page after the last step's action is no step, nor is a run that
/// ended before its first). A step without a page of its own (the one before
/// it executed nothing: its proposals were unreadable) planned on the page
/// of the step before.
fn index_steps(lines: &[LineHead]) -> Vec<StepIndex> {
    let mut by_step: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, h) in lines.iter().enumerate() {
        by_step.entry(h.step).or_default().push(i);
    }
    let page_of = |ids: &[usize]| ids.iter().rev().copied().find(|&i| lines[i].is("observed"));
    let mut steps = Vec::new();
    let mut page = None;
    for (&step, ids) in &by_step {
        page = page_of(ids).or(page);
        let planned = ids.iter().any(|&i| {
            !matches!(
                &*lines[i].kind,
                "observed" | "judged" | "run_ended" | "verdict"
            )
        });
        if step == 0 || !planned {
            continue;
        }
        steps.push(StepIndex {
            step,
            observation: page,
            after: by_step.get(&(step + 1)).and_then(|ids| page_of(ids)),
            events: ids.clone(),
            report: ids
                .iter()
                .rev()
                .copied()
                .find(|&i| lines[i].is("step_ended")),
        });
    }
    steps
}

impl Session {
    /// What outlives its step, for the inspector's prefix: a step's report
    /// comes without its candidates, gate verdict and comparison (the
    /// history line needs none of them, and decoding a thousand candidate
    /// lists is most of a long journal's prefix).
    fn carried(&self, range: Range<usize>) -> Vec<(usize, StepEvent)> {
        use crate::app::replay::STEP_LOCAL;
        let end = range.end.min(self.lines.len());
        let wanted: Vec<usize> = (range.start.min(end)..end)
            .filter(|&i| !STEP_LOCAL.contains(&&*self.lines[i].kind))
            .collect();
        let decode = |ids: &[usize]| -> Vec<(usize, StepEvent)> {
            let Ok(mut file) = std::fs::File::open(&self.events_path) else {
                return Vec::new();
            };
            let mut buf = Vec::new();
            ids.iter()
                .filter_map(|&i| {
                    let h = &self.lines[i];
                    buf.resize(h.len, 0);
                    file.seek(std::io::SeekFrom::Start(h.offset))
                        .and_then(|_| file.read_exact(&mut buf))
                        .ok()?;
                    let event = if h.is("step_ended") {
                        let l: Line<Summary> = serde_json::from_slice(&buf).ok()?;
                        l.event.into_event()
                    } else {
                        serde_json::from_slice::<Line<PlanEvent>>(&buf).ok()?.event
                    };
                    Some((
                        i,
                        StepEvent {
                            step: h.step,
                            event,
                        },
                    ))
                })
                .collect()
        };
        if wanted.len() < 256 {
            return decode(&wanted);
        }
        let (a, b) = wanted.split_at(wanted.len() / 2);
        std::thread::scope(|s| {
            let hb = s.spawn(|| decode(b));
            let mut da = decode(a);
            da.extend(hb.join().unwrap_or_default());
            da
        })
    }
}

/// A `step_ended` event's record without its candidates.
#[derive(Deserialize)]
struct Summary {
    report: ReportSummary,
}

#[derive(Deserialize)]
struct ReportSummary {
    step: u32,
    url: String,
    chosen: Option<crate::domain::Action>,
    #[serde(default)]
    target: Option<crate::domain::Target>,
    decided_by: Option<crate::domain::DecidedBy>,
    executed: bool,
    error: Option<String>,
    timing_ms: crate::planner::report::StepTiming,
    llm: crate::planner::report::LlmTotals,
    #[serde(default)]
    llm_by_role: std::collections::BTreeMap<String, crate::planner::report::LlmTotals>,
}

impl Summary {
    fn into_event(self) -> PlanEvent {
        let r = self.report;
        PlanEvent::StepEnded {
            report: Box::new(StepReport {
                step: r.step,
                url: r.url,
                candidates: Vec::new(),
                chosen: r.chosen,
                target: r.target,
                decided_by: r.decided_by,
                gate: None,
                executed: r.executed,
                error: r.error,
                timing_ms: r.timing_ms,
                comparison: None,
                llm: r.llm,
                llm_by_role: r.llm_by_role,
            }),
        }
    }
}

/// The inspector reads a session through its index.
impl crate::app::replay::Journal for Session {
    fn len(&self) -> usize {
        self.lines.len()
    }

    fn pages(&self) -> Vec<(usize, u32)> {
        self.lines
            .iter()
            .enumerate()
            .filter(|(_, h)| h.is("observed"))
            .map(|(i, h)| (i, h.step))
            .collect()
    }

    fn events(&self, range: Range<usize>, carried: bool) -> Vec<(usize, StepEvent)> {
        if carried {
            return self.carried(range);
        }
        let decoded = self.decode(range.clone());
        range
            .zip(decoded)
            .filter_map(|(i, e)| Some((i, e?.into())))
            .collect()
    }
}
