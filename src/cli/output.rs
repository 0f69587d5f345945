//! stdout and stderr through the process's masker: every line the command
//! line prints passes [`Masker::scrub`] first, so a key, a typed password or
//! URL credentials never reach the terminal or a pipe.

use std::fmt;
use std::io::Write as _;
use std::sync::OnceLock;

use dreamscope::session::mask::Masker;

static MASKER: OnceLock<Masker> = OnceLock::new();

/// The process's masker: created on first use, shared by every clone (the
/// logger, the journal, the inspector and these two streams hold the same).
pub fn masker() -> Masker {
    MASKER.get_or_init(Masker::new).clone()
}

/// One line on stdout, masked.
pub fn out(args: fmt::Arguments<'_>) {
    let line = masker().scrub(&args.to_string());
    let mut stdout = std::io::stdout().lock();
    // A closed pipe (`| head`) is not worth a panic.
    let _ = writeln!(stdout, "{line}");
}

/// One line on stderr, masked.
pub fn err(args: fmt::Arguments<'_>) {
    let line = masker().scrub(&args.to_string());
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}

/// `println!` through the masker.
macro_rules! outln {
    ($($arg:tt)*) => { $crate::cli::output::out(format_args!($($arg)*)) };
}

/// `eprintln!` through the masker.
macro_rules! errln {
    ($($arg:tt)*) => { $crate::cli::output::err(format_args!($($arg)*)) };
}

pub(crate) use {errln, outln};

/// Text on stdout as it is (it brings its own line ends), masked.
pub fn out_text(text: &str) {
    let _ = std::io::stdout()
        .lock()
        .write_all(masker().scrub(text).as_bytes());
}

/// Text on stderr as it is (it brings its own line ends), masked.
pub fn err_text(text: &str) {
    let _ = std::io::stderr()
        .lock()
        .write_all(masker().scrub(text).as_bytes());
}
