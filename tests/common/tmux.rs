//! A real terminal for the inspector's tests: a private tmux server running
//! the real binary, driven by keys and read back from the screen.

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

pub struct Tmux {
    socket: String,
    session: String,
}

impl Tmux {
    pub fn available() -> bool {
        Command::new("tmux")
            .arg("-V")
            .output()
            .is_ok_and(|o| o.status.success())
    }

    /// Whether a tmux test can run: without tmux it says it skipped, or,
    /// under `DREAMSCOPE_REQUIRE_TMUX=1` (CI), fails, so a machine that lost
    /// tmux cannot pass the terminal tests by skipping them.
    pub fn available_or_skip() -> bool {
        if Tmux::available() {
            return true;
        }
        if std::env::var("DREAMSCOPE_REQUIRE_TMUX").as_deref() == Ok("1") {
            panic!(
                "DREAMSCOPE_REQUIRE_TMUX=1 but tmux is not installed (sudo apt-get install -y tmux)"
            );
        }
        eprintln!("SKIPPED: tmux is not installed (sudo apt-get install -y tmux)");
        false
    }

    /// A private tmux server (its own socket), so the session gets this
    /// process's environment and no user configuration. The socket is
    /// numbered: tests of several files share one test process, and two of
    /// them may pick the same name.
    pub fn start(name: &str, width: u16, height: u16, script: &std::path::Path) -> Tmux {
        static SERVERS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = SERVERS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmux = Tmux {
            socket: format!("dreamscope-test-{}-{n}-{name}", std::process::id()),
            session: name.to_string(),
        };
        let ok = tmux
            .cmd()
            .args(["-f", "/dev/null", "new-session", "-d", "-s", name])
            .args(["-x", &width.to_string(), "-y", &height.to_string()])
            .arg(format!("sh {}", script.display()))
            .status()
            .unwrap();
        assert!(ok.success(), "tmux new-session failed");
        tmux
    }

    pub fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.args(["-L", &self.socket]);
        c
    }

    pub fn screen(&self) -> String {
        let out = self
            .cmd()
            .args(["capture-pane", "-p", "-t", &self.session])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    pub fn keys(&self, keys: &[&str]) {
        let ok = self
            .cmd()
            .args(["send-keys", "-t", &self.session])
            .args(keys)
            .status()
            .unwrap();
        assert!(ok.success());
    }

    pub fn text(&self, text: &str) {
        let ok = self
            .cmd()
            .args(["send-keys", "-t", &self.session, "-l", text])
            .status()
            .unwrap();
        assert!(ok.success());
    }

    /// Polls the screen until `pred` holds, or fails with the last screen.
    pub fn wait_for(&self, what: &str, timeout: Duration, pred: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let screen = self.screen();
            if pred(&screen) {
                return screen;
            }
            if Instant::now() > deadline {
                panic!("timed out waiting for {what}; the screen:\n{screen}");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    pub fn wait_text(&self, text: &str, timeout: Duration) -> String {
        self.wait_for(&format!("`{text}`"), timeout, |s| s.contains(text))
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd().arg("kill-server").status();
    }
}

pub fn script(dir: &std::path::Path, args: &str) -> PathBuf {
    let bin = env!("CARGO_BIN_EXE_dreamscope");
    let log = dir.join("dreamscope.log");
    let path = dir.join("run.sh");
    std::fs::write(
        &path,
        format!(
            // In the temporary folder: a run's default ./sessions lands there.
            "cd '{}' || exit 1\n'{bin}' --log '{}' {args}\necho \"exit=$?\"\nsleep 600\n",
            dir.display(),
            log.display()
        ),
    )
    .unwrap();
    path
}
