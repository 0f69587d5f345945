//! What a bench tells the person running it while it runs. The runner only says it; the
//! caller decides where it goes (the command line prints it on stderr under a progress
//! bar, a test keeps it), so the library never writes to the terminal.

/// Where a bench's notes and per-run lines go. Called from the runs' tasks, so shared.
pub trait Progress: Send + Sync {
    /// Something to know before or beside the runs: what is skipped and why, how many
    /// runs there are, a session that could not be written completely.
    fn note(&self, text: &str);

    /// A run ended: its line, and how many of `total` runs have ended.
    fn ran(&self, line: &str, done: usize, total: usize);
}

/// Tells nobody.
pub struct Quiet;

impl Progress for Quiet {
    fn note(&self, _: &str) {}
    fn ran(&self, _: &str, _: usize, _: usize) {}
}
