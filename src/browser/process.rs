//! Chromium as a child process that cannot outlive dreamscope.
//!
//! A browser left running after dreamscope is killed holds memory, a
//! profile full of the run's cookies, and sometimes a signed-in session. Three
//! things make sure that does not happen, each covering what the others miss:
//!
//! - The parent-death signal (Linux): Chromium's main process gets SIGKILL
//!   from the kernel the moment the thread that started it ends. That thread
//!   is [`launcher`], which lives as long as the process.
//! - The reaper: a tiny `sh` started before Chromium, blocked reading a pipe
//!   whose write end only dreamscope holds. However dreamscope ends (return,
//!   panic, `kill -9`), the kernel closes that end and the read returns; the
//!   reaper then kills Chromium's whole process group (zygote and renderers
//!   do not get the parent-death signal) and removes the profile folder,
//!   which dreamscope can no longer do itself.
//! - The start-up sweep ([`super::profile::sweep_stale_profiles`]): removes
//!   the profiles of owners that died in a way that took the reaper too (the
//!   machine lost power, the whole cgroup was killed).

use std::io::{BufRead as _, BufReader, Write as _};
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use crate::lock::lock;

use tokio::sync::oneshot;

use super::profile::ProfileDir;

/// What [`OwnedChromium::start`] needs: the executable, its flags (without
/// `--user-data-dir`, which is added for the fresh profile), where profiles
/// go, and how long Chromium may take to open its DevTools port.
#[derive(Debug, Clone)]
pub struct Launch {
    pub executable: PathBuf,
    pub args: Vec<String>,
    pub profiles_in: PathBuf,
    pub timeout: Duration,
}

/// A Chromium we started: its process (the leader of its own process
/// group), its profile, and the reaper that cleans up if we cannot.
pub struct OwnedChromium {
    child: Child,
    /// Chromium's process group: its pid, as it leads the group.
    group: libc::pid_t,
    /// The leader was reaped: its pid, and so the group id, may belong to
    /// another process now, and the group is not signalled any more.
    reaped: bool,
    profile: Option<ProfileDir>,
    reaper: Option<Reaper>,
}

impl OwnedChromium {
    /// Starts Chromium and waits for its DevTools address (`ws://...`).
    /// On failure nothing is left running and the profile is removed; the
    /// error is the reason, with the end of Chromium's stderr.
    pub async fn start(launch: Launch) -> Result<(OwnedChromium, String), String> {
        let path = ProfileDir::choose(&launch.profiles_in);
        // The reaper first: from the moment the folder exists, someone
        // will remove it whatever happens to us.
        let mut reaper = match Reaper::spawn(&path) {
            Ok(r) => Some(r),
            Err(e) => {
                // Chromium still dies with us; only the folder may stay, for
                // the next start-up sweep.
                tracing::warn!("cannot start the browser's reaper: {e}");
                None
            }
        };
        let profile = match ProfileDir::create(path) {
            Ok(p) => p,
            Err(e) => {
                if let Some(r) = reaper {
                    r.dismiss().await;
                }
                return Err(format!("cannot create a temporary profile: {e}"));
            }
        };
        let mut args = launch.args;
        args.push(format!("--user-data-dir={}", profile.path().display()));

        let executable = launch.executable.clone();
        let spawned = on_launcher(
            move || spawn_dying_with_us(&executable, &args),
            end_unclaimed,
        )
        .await
        .map_err(str::to_string)
        .and_then(|r| r.map_err(|e| e.to_string()));
        let mut child = match spawned {
            Ok(c) => c,
            Err(e) => {
                drop(profile);
                if let Some(r) = reaper {
                    r.dismiss().await;
                }
                return Err(e);
            }
        };
        // A pid is a positive pid_t; the std API only widens it to u32.
        let group = child.id() as libc::pid_t;
        if let Some(r) = reaper.as_mut() {
            r.watch(group);
        }
        let stderr = child.stderr.take();
        let mut owned = OwnedChromium {
            child,
            group,
            reaped: false,
            profile: Some(profile),
            reaper,
        };
        let Some(stderr) = stderr else {
            owned.shut_down(Duration::ZERO).await;
            return Err("its stderr was not captured".into());
        };
        let (address, tail) = read_stderr(stderr);
        let outcome = tokio::time::timeout(launch.timeout, address).await;
        match outcome {
            Ok(Ok(ws)) => Ok((owned, ws)),
            Ok(Err(_)) => {
                // stderr ended without an address: Chromium exited. Its
                // helpers may not have: the group is killed while the
                // unreaped leader still holds its id, and only then reaped.
                owned.wait_exited(Duration::from_secs(1)).await;
                owned.kill_group();
                let status = owned.exit_status(Duration::from_secs(1)).await;
                owned.shut_down(Duration::ZERO).await;
                Err(format!("it exited ({status}): {}", tail.text()))
            }
            Err(_) => {
                owned.shut_down(Duration::ZERO).await;
                Err(format!(
                    "it did not open its DevTools port in time: {}",
                    tail.text()
                ))
            }
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Ends the browser: gives it `grace` to exit by itself (it was asked
    /// to close over DevTools), then kills what is left of its process
    /// group, reaps it, removes the profile and dismisses the reaper.
    pub async fn shut_down(mut self, grace: Duration) {
        self.wait_exited(grace).await;
        // Before reaping: until the leader is reaped its pid, and so the
        // group id, cannot be given to another process.
        self.kill_group();
        let _ = self.exit_status(Duration::from_secs(2)).await;
        // Helpers killed a moment ago may still be finishing a write into
        // the profile; the removal retries for that.
        if let Some(profile) = self.profile.take() {
            let _ = tokio::task::spawn_blocking(move || drop(profile)).await;
        }
        if let Some(reaper) = self.reaper.take() {
            reaper.dismiss().await;
        }
    }

    /// Waits up to `bound` for the leader to exit, without reaping it.
    async fn wait_exited(&self, bound: Duration) {
        let deadline = Instant::now() + bound;
        while !self.has_exited() && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Whether the leader has exited, without reaping it.
    fn has_exited(&self) -> bool {
        if self.reaped {
            return true;
        }
        let Ok(pid) = libc::id_t::try_from(self.group) else {
            return true;
        };
        // SAFETY: a zeroed siginfo_t is a valid out-parameter, and WNOWAIT
        // leaves the child to be reaped by `Child::wait`.
        unsafe {
            let mut info: libc::siginfo_t = std::mem::zeroed();
            let rc = libc::waitid(
                libc::P_PID,
                pid,
                &mut info,
                libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
            );
            // ECHILD: already reaped.
            rc != 0 || info.si_pid() != 0
        }
    }

    fn kill_group(&self) {
        if self.reaped {
            // The id may be another process group's by now.
            return;
        }
        // SAFETY: a plain syscall. Chromium leads its own group, so this
        // reaches its helpers and nothing of ours.
        unsafe {
            libc::kill(-self.group, libc::SIGKILL);
        }
    }

    /// Reaps the leader, waiting up to `bound`.
    async fn exit_status(&mut self, bound: Duration) -> String {
        let deadline = Instant::now() + bound;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    self.reaped = true;
                    return status.to_string();
                }
                Ok(None) if Instant::now() < deadline => {
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
                Ok(None) => return "still running".into(),
                Err(e) => {
                    // ECHILD: someone reaped it; its id is not ours to signal.
                    self.reaped = true;
                    return format!("unknown status: {e}");
                }
            }
        }
    }
}

impl Drop for OwnedChromium {
    /// Dropped without [`OwnedChromium::shut_down`] (a cancelled task, a
    /// runtime shutting down): kill the group now, while the unreaped
    /// leader still holds its id, then tell the reaper the browser is
    /// closed, as its id is about to be free (the reaper then only removes
    /// what is left of the profile). The leader and the reaper are reaped
    /// on a thread of their own, as neither may have exited yet and a drop
    /// must not block; otherwise both would stay zombies for as long as
    /// dreamscope runs.
    fn drop(&mut self) {
        if self.profile.is_none() {
            return;
        }
        self.kill_group();
        let mut pids = Vec::new();
        if !self.reaped {
            pids.push(self.group);
        }
        if let Some(mut reaper) = self.reaper.take() {
            reaper.close();
            if let Ok(pid) = libc::pid_t::try_from(reaper.child.id()) {
                pids.push(pid);
            }
        }
        reap_in_background(pids);
    }
}

/// Waits for each of `pids` (our children, already told or made to end) on
/// a thread, so that none stays a zombie.
fn reap_in_background(pids: Vec<libc::pid_t>) {
    if pids.is_empty() {
        return;
    }
    let spawned = std::thread::Builder::new()
        .name("chromium-reap".into())
        .spawn(move || {
            for pid in pids {
                // SAFETY: a plain syscall on a child of ours; a null status
                // pointer is allowed.
                unsafe {
                    libc::waitpid(pid, std::ptr::null_mut(), 0);
                }
            }
        });
    if let Err(e) = spawned {
        tracing::warn!("cannot reap the dropped browser: {e}");
    }
}

/// A Chromium spawned for a launch that was cancelled meanwhile (its start
/// future dropped): nobody will own it, so it is ended and reaped here. It
/// is still unreaped, so its group id is still its own.
fn end_unclaimed(spawned: std::io::Result<Child>) {
    let Ok(mut child) = spawned else {
        return;
    };
    if let Ok(group) = libc::pid_t::try_from(child.id()) {
        // SAFETY: a plain syscall; the child leads its own group.
        unsafe {
            libc::kill(-group, libc::SIGKILL);
        }
    }
    let _ = child.wait();
}

/// Spawns Chromium so that it dies with us: the parent-death signal is set
/// in the child between fork and exec, and it leads a new process group so
/// that its helpers can be ended together (and a Ctrl-C in the terminal
/// reaches dreamscope, which closes the browser properly, not the browser).
/// Must run on [`launcher`]: the signal fires when the forking *thread* ends.
fn spawn_dying_with_us(executable: &Path, args: &[String]) -> std::io::Result<Child> {
    let mut command = Command::new(executable);
    command
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .process_group(0);
    #[cfg(target_os = "linux")]
    {
        let parent = libc::pid_t::try_from(std::process::id()).unwrap_or(0);
        // SAFETY: the closure runs in the forked child and calls only
        // async-signal-safe functions (prctl, getppid); it allocates nothing.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // We may have died between fork and prctl: then the signal
                // will never come, and the child must not start at all.
                if libc::getppid() != parent {
                    return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
                }
                Ok(())
            });
        }
    }
    command.spawn()
}

type Job = Box<dyn FnOnce() + Send>;

/// The thread every Chromium is forked from. It waits for jobs on a channel
/// whose sender lives in a static, so it never ends before the process does,
/// unlike tokio's blocking-pool threads, which end after a few idle seconds
/// and would take every browser they started with them.
fn launcher() -> Option<&'static mpsc::Sender<Job>> {
    static LAUNCHER: OnceLock<Option<mpsc::Sender<Job>>> = OnceLock::new();
    LAUNCHER
        .get_or_init(|| {
            let (tx, rx) = mpsc::channel::<Job>();
            std::thread::Builder::new()
                .name("chromium-launcher".into())
                .spawn(move || {
                    for job in rx {
                        // A panicking job must not end the thread: that
                        // would kill every browser it started.
                        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(job));
                    }
                })
                .ok()
                .map(|_| tx)
        })
        .as_ref()
}

/// Runs `job` on [`launcher`]. Its result goes to `unclaimed` instead when
/// the caller stopped waiting (its future was dropped) meanwhile, so that a
/// process it started is not left running with no owner.
async fn on_launcher<T: Send + 'static>(
    job: impl FnOnce() -> T + Send + 'static,
    unclaimed: impl FnOnce(T) + Send + 'static,
) -> Result<T, &'static str> {
    const NO_THREAD: &str = "cannot start the thread that launches browsers";
    let sender = launcher().ok_or(NO_THREAD)?;
    let (tx, rx) = oneshot::channel();
    sender
        .send(Box::new(move || {
            if let Err(result) = tx.send(job()) {
                unclaimed(result);
            }
        }))
        .map_err(|_| NO_THREAD)?;
    rx.await.map_err(|_| NO_THREAD)
}

/// The last part of Chromium's stderr, for launch errors.
#[derive(Clone, Default)]
struct Tail(Arc<Mutex<String>>);

impl Tail {
    const KEEP: usize = 2000;

    fn push(&self, line: &str) {
        let mut text = lock(&self.0);
        text.push_str(line);
        text.push('\n');
        if text.len() > 2 * Self::KEEP {
            let mut cut = text.len() - Self::KEEP;
            while !text.is_char_boundary(cut) {
                cut += 1;
            }
            text.drain(..cut);
        }
    }

    /// The last 400 characters, on one line.
    fn text(&self) -> String {
        let text = lock(&self.0).clone();
        let text = text.trim().replace('\n', " | ");
        let count = text.chars().count();
        let start = text
            .char_indices()
            .nth(count.saturating_sub(400))
            .map(|(i, _)| i)
            .unwrap_or(0);
        text[start..].to_string()
    }
}

/// Reads Chromium's stderr on a thread of its own until it ends: the
/// DevTools address goes to the receiver, every line to the log and the
/// tail. Reading on after the address matters: a full pipe would block
/// Chromium's next write to stderr, and with it the browser.
fn read_stderr(stderr: std::process::ChildStderr) -> (oneshot::Receiver<String>, Tail) {
    let (tx, rx) = oneshot::channel();
    let tail = Tail::default();
    let kept = tail.clone();
    let spawned = std::thread::Builder::new()
        .name("chromium-stderr".into())
        .spawn(move || {
            let mut tx = Some(tx);
            let mut reader = BufReader::new(stderr);
            let mut raw = Vec::new();
            while reader.read_until(b'\n', &mut raw).is_ok_and(|n| n > 0) {
                let line = String::from_utf8_lossy(&raw);
                let line = line.trim_end();
                tracing::debug!(target: "chromium", "{line}");
                kept.push(line);
                if let Some(ws) = devtools_address(line)
                    && let Some(tx) = tx.take()
                {
                    let _ = tx.send(ws);
                }
                raw.clear();
            }
        });
    if let Err(e) = spawned {
        // The receiver sees a closed channel, reported as an exit.
        tail.push(&format!("cannot read Chromium's stderr: {e}"));
    }
    (rx, tail)
}

/// The address in Chromium's "DevTools listening on ws://..." line.
fn devtools_address(line: &str) -> Option<String> {
    let rest = line.split_once("DevTools listening on ")?.1;
    let ws = rest.trim();
    ws.starts_with("ws://").then(|| ws.to_string())
}

/// The process that removes a profile and kills its browser's group once
/// dreamscope is gone. Its stdin is a pipe; it reads Chromium's group id
/// from it, then blocks on a second line that only comes as "closed" when
/// dreamscope shut the browser down itself. Anything else (end of file:
/// dreamscope died and the kernel closed the pipe) means clean up.
///
/// The write end is close-on-exec (std creates every pipe that way), so
/// Chromium, started later, never holds it: the reaper sees end of file
/// the moment dreamscope's last copy closes, not when the browser ends.
/// It leads its own process group and ignores SIGHUP and SIGINT, so a
/// Ctrl-C or a closed terminal that ends dreamscope does not end it first.
/// It gets no parent-death signal: outliving us is its job.
struct Reaper {
    child: Child,
    stdin: Option<ChildStdin>,
    /// Whether the group id line was sent.
    watching: bool,
}

/// `$1` is the profile folder. `kill -9 -G` (no `--`: dash rejects it)
/// signals the whole group G. The removal is tried a few times because
/// helpers killed a moment ago may still be finishing a write.
const REAPER_SCRIPT: &str = r#"trap '' HUP INT
read -r group
read -r word
if [ "$word" != closed ] && [ -n "$group" ]; then kill -9 "-$group" 2>/dev/null; fi
n=0
while [ -e "$1" ] && [ "$n" -lt 20 ]; do
  rm -rf -- "$1" 2>/dev/null
  [ -e "$1" ] && sleep 0.1
  n=$((n+1))
done
"#;

impl Reaper {
    fn spawn(profile: &Path) -> std::io::Result<Reaper> {
        let mut child = Command::new("/bin/sh")
            .arg("-c")
            .arg(REAPER_SCRIPT)
            .arg("dreamscope-reaper")
            .arg(profile)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .current_dir("/")
            .process_group(0)
            .spawn()?;
        let stdin = child.stdin.take();
        Ok(Reaper {
            child,
            stdin,
            watching: false,
        })
    }

    /// Tells the reaper the browser is closed (it only removes what is left
    /// of the profile then) and closes the pipe; it exits by itself.
    fn close(&mut self) {
        // An empty group line first when `watch` never ran (a failed launch).
        let lines = if self.watching {
            "closed\n"
        } else {
            "\nclosed\n"
        };
        self.say(lines);
        self.stdin = None;
    }

    /// Tells the reaper which process group to kill if we die.
    fn watch(&mut self, group: libc::pid_t) {
        self.say(&format!("{group}\n"));
        self.watching = true;
    }

    fn say(&mut self, line: &str) {
        if let Some(stdin) = self.stdin.as_mut()
            && let Err(e) = stdin.write_all(line.as_bytes())
        {
            tracing::warn!("the browser's reaper is gone: {e}");
        }
    }

    /// The browser was shut down and its profile removed: the reaper only
    /// checks the folder is gone and exits. Reaped here, so a long session
    /// that launches many browsers collects no zombies.
    async fn dismiss(mut self) {
        self.close();
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if !matches!(self.child.try_wait(), Ok(None)) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_devtools_address_is_read_from_its_line() {
        assert_eq!(
            devtools_address(
                "\nDevTools listening on ws://127.0.0.1:4567/devtools/browser/ab-cd\n"
            ),
            Some("ws://127.0.0.1:4567/devtools/browser/ab-cd".into())
        );
        assert_eq!(devtools_address("[0101/ERROR:gpu] failed"), None);
    }

    /// A stand-in for Chromium: `sh` running `script`, as Chromium is run.
    fn fake_browser(profiles: &Path, script: &str) -> Launch {
        Launch {
            executable: "/bin/sh".into(),
            // The `--user-data-dir` added after these becomes the script's $0.
            args: vec!["-c".into(), script.into()],
            profiles_in: profiles.to_path_buf(),
            timeout: Duration::from_secs(10),
        }
    }

    /// Whether `pid` is still a process, a zombie included.
    fn exists(pid: u32) -> bool {
        Path::new(&format!("/proc/{pid}")).exists()
    }

    #[tokio::test]
    async fn a_dropped_browser_is_killed_and_reaped_and_its_profile_removed() {
        let profiles = tempfile::tempdir().expect("a temp dir");
        let launch = fake_browser(
            profiles.path(),
            "echo 'DevTools listening on ws://127.0.0.1:9/devtools/browser/t' >&2; exec sleep 30",
        );
        let (owned, ws) = OwnedChromium::start(launch).await.expect("started");
        assert!(ws.starts_with("ws://127.0.0.1:9/"), "{ws}");
        let pid = owned.pid();
        drop(owned);
        let deadline = Instant::now() + Duration::from_secs(5);
        while exists(pid) && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        assert!(!exists(pid), "the leader is neither killed nor reaped");
        while std::fs::read_dir(profiles.path()).is_ok_and(|mut d| d.next().is_some())
            && Instant::now() < deadline
        {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        assert_eq!(
            std::fs::read_dir(profiles.path()).expect("listed").count(),
            0,
            "the profile is removed"
        );
    }

    #[tokio::test]
    async fn a_browser_that_exits_at_launch_says_how_with_its_stderr() {
        let profiles = tempfile::tempdir().expect("a temp dir");
        let launch = fake_browser(profiles.path(), "echo 'no display' >&2; exit 3");
        let Err(error) = OwnedChromium::start(launch).await else {
            panic!("a launch that exits is an error");
        };
        assert!(
            error.contains("exit status: 3") && error.contains("no display"),
            "{error}"
        );
    }

    #[tokio::test]
    async fn a_result_nobody_waits_for_any_more_goes_to_unclaimed() {
        let (release_tx, release_rx) = std::sync::mpsc::channel::<()>();
        let (unclaimed_tx, unclaimed_rx) = std::sync::mpsc::channel::<u32>();
        let mut launch = Box::pin(on_launcher(
            move || {
                let _ = release_rx.recv_timeout(Duration::from_secs(5));
                7_u32
            },
            move |n| {
                let _ = unclaimed_tx.send(n);
            },
        ));
        // Polled once, the job is on the launcher; then the caller gives up.
        assert!(futures::poll!(launch.as_mut()).is_pending());
        drop(launch);
        release_tx.send(()).expect("the job waits");
        assert_eq!(
            unclaimed_rx.recv_timeout(Duration::from_secs(5)),
            Ok(7),
            "the job's result is handed to `unclaimed`"
        );
    }

    #[test]
    fn the_tail_keeps_the_end_on_one_line() {
        let tail = Tail::default();
        for i in 0..1000 {
            tail.push(&format!("line {i}"));
        }
        let text = tail.text();
        assert!(text.ends_with("line 999"), "{text}");
        assert!(text.chars().count() <= 400);
        assert!(text.contains(" | "));
    }
}
