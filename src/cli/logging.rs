//! Logs go to a file, never to the terminal (the TUI owns it).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use dreamscope::lock::lock;

use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::MakeWriter;

use dreamscope::session::mask::Masker;

/// The log file behind the masker: each formatted event is gathered whole
/// and masked before it is written, at every level (trace logs carry
/// DevTools messages and URLs, which may hold what was typed or credentials).
struct MaskedLog {
    file: Arc<Mutex<File>>,
    masker: Masker,
}

impl<'a> MakeWriter<'a> for MaskedLog {
    type Writer = MaskedEvent;

    fn make_writer(&'a self) -> MaskedEvent {
        MaskedEvent {
            text: Vec::new(),
            file: Arc::clone(&self.file),
            masker: self.masker.clone(),
        }
    }
}

/// One event's text, written masked when the formatter is done with it.
struct MaskedEvent {
    text: Vec<u8>,
    file: Arc<Mutex<File>>,
    masker: Masker,
}

impl Write for MaskedEvent {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.text.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for MaskedEvent {
    fn drop(&mut self) {
        if self.text.is_empty() {
            return;
        }
        let text = String::from_utf8_lossy(&self.text);
        self.masker.learn(&text);
        let masked = self.masker.scrub(&text);
        // A poisoned lock only means another writer panicked mid-line.
        let mut file = lock(&self.file);
        let _ = file.write_all(masked.as_bytes());
    }
}

/// The default log file: `$XDG_STATE_HOME/dreamscope/dreamscope.log`, or
/// `~/.local/state/...`, or the temporary directory.
fn default_path() -> PathBuf {
    let state = std::env::var_os("XDG_STATE_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/state")))
        .unwrap_or_else(std::env::temp_dir);
    state.join("dreamscope").join("dreamscope.log")
}

/// Starts logging at the level `DREAMSCOPE_LOG` names (default `info`), every
/// line through `masker`. A log that cannot be opened is not worth failing a
/// run for: logging is then off.
pub fn init(path: Option<&Path>, masker: Masker) {
    let path = path.map(Path::to_path_buf).unwrap_or_else(default_path);
    if let Some(dir) = path.parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    let Ok(file) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
    else {
        return;
    };
    let filter = EnvFilter::try_from_env("DREAMSCOPE_LOG")
        .unwrap_or_else(|_| EnvFilter::new("info,chromiumoxide=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(false)
        .with_writer(MaskedLog {
            file: Arc::new(Mutex::new(file)),
            masker,
        })
        .try_init();
}
