//! Progress on stderr: a line per finished unit of work, and on a terminal
//! a bar under the lines that is redrawn in place until [`finish`].

use std::io::{IsTerminal as _, Write as _};

const WIDTH: usize = 30;

/// Prints `line` (if any) and, on a terminal, redraws the bar at
/// `done`/`total` `unit`s. Off a terminal only lines are printed, so logs
/// of batch jobs stay readable.
pub fn report(line: Option<&str>, done: usize, total: usize, unit: &str) {
    let masked = line.map(|l| super::output::masker().scrub(l));
    let line = masked.as_deref();
    let mut err = std::io::stderr().lock();
    if !err.is_terminal() {
        if let Some(line) = line {
            let _ = writeln!(err, "{line}");
        }
        return;
    }
    let filled = (done * WIDTH / total.max(1)).min(WIDTH);
    let _ = write!(err, "\r\x1b[2K");
    if let Some(line) = line {
        let _ = writeln!(err, "{line}");
    }
    let _ = write!(
        err,
        "[{}{}] {done}/{total} {unit}",
        "#".repeat(filled),
        "-".repeat(WIDTH - filled)
    );
    let _ = err.flush();
}

/// Ends the bar's line on a terminal, for whatever is printed next (a bar
/// may stop short of its total: walks end early).
pub fn finish() {
    let mut err = std::io::stderr().lock();
    if err.is_terminal() {
        let _ = writeln!(err);
    }
}

/// A bench's (or a recorded run's) notes on stderr after the program's name, its per-run
/// lines above the bar.
pub struct Stderr;

impl dreamscope::bench::runner::Progress for Stderr {
    fn note(&self, text: &str) {
        super::output::errln!("dreamscope: {text}");
    }

    fn ran(&self, line: &str, done: usize, total: usize) {
        report(Some(line), done, total, "runs");
    }
}
