//! The browser dies with dreamscope: after a `kill -9` of the real binary no
//! Chromium of that run is left and its profile folder is gone, and profiles
//! of owners that are gone are swept at the next launch. Real Chromium, the
//! real binary, the sandbox shop; nothing else is killed than what the run
//! itself started.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::io::{BufRead as _, BufReader};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::{RunProcesses, dreamscope, stderr};
use dreamscope::browser::profile::{Owner, ProfileDir, folder_prefix};

fn start_run(session_dir: &std::path::Path) -> Child {
    common::offline_shop_run(session_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the binary starts")
}

/// When to kill a run: a delay after its start, or after its first step line.
#[derive(Debug, Clone, Copy)]
enum Moment {
    AfterStart(Duration),
    AfterFirstStep(Duration),
}

/// Ten moments: five spread over the start-up (before, during and after the
/// browser launch, one in each fifth of the first 1.5 s), five in the middle
/// of a step. The seed is printed so that a failure can be replayed.
fn moments(seed: u64) -> Vec<Moment> {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut out: Vec<Moment> = (0..5)
        .map(|i| Moment::AfterStart(Duration::from_millis(i * 300 + rng.u64(0..300))))
        .collect();
    out.extend((0..5).map(|_| Moment::AfterFirstStep(Duration::from_millis(rng.u64(0..600)))));
    out
}

#[test]
fn kill_9_at_ten_moments_leaves_no_browser_and_no_profile() {
    let seed = std::env::var("DREAMSCOPE_KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| fastrand::u64(..));
    eprintln!("kill moments seed: {seed} (set DREAMSCOPE_KILL_SEED to replay)");
    let tmp = tempfile::tempdir().unwrap();
    let mut with_browser = 0;
    for (k, moment) in moments(seed).into_iter().enumerate() {
        let mut child = start_run(&tmp.path().join(format!("k{k}")));
        let started = Instant::now();
        // Read the run's stdout on a thread: it must never block on a full
        // pipe, and the first step line tells when a step is under way.
        let stdout = child.stdout.take().unwrap();
        let (first_step, step_seen) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut first = Some(first_step);
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if line.contains("\"step\":1")
                    && let Some(tx) = first.take()
                {
                    let _ = tx.send(());
                }
            }
        });
        match moment {
            Moment::AfterStart(delay) => std::thread::sleep(delay),
            Moment::AfterFirstStep(delay) => {
                step_seen
                    .recv_timeout(Duration::from_secs(60))
                    .expect("the run finishes its first step");
                std::thread::sleep(delay);
            }
        }
        // Recorded just before the kill: the browser's process tree and groups.
        let run = RunProcesses::record(child.id());
        let at = started.elapsed();
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        std::thread::sleep(Duration::from_secs(2));
        let survivors = run.survivors();
        let profiles = run.profiles();
        eprintln!(
            "kill {k} at {moment:?} ({at:?} after start): browser up {}, {} processes recorded",
            run.had_a_browser(),
            run.recorded.len()
        );
        if !survivors.is_empty() || !profiles.is_empty() {
            run.clean_up(&survivors);
            panic!(
                "kill {k} at {moment:?} (seed {seed}): 2 s later still running {survivors:#?}, profiles left {profiles:?}"
            );
        }
        with_browser += usize::from(run.had_a_browser());
    }
    // The mid-step kills at least hit a running browser: otherwise the test
    // proved nothing about it.
    assert!(
        with_browser >= 5,
        "{with_browser} kills hit a running browser"
    );
}

/// A profile whose owner is gone is removed when the next browser launches;
/// one whose owner runs (this test) is kept.
#[test]
fn a_launch_sweeps_profiles_of_dead_owners_and_keeps_live_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let mut ended = std::process::Command::new("true").spawn().unwrap();
    let dead = Owner {
        pid: ended.id(),
        start: 1,
    };
    ended.wait().unwrap();
    let stale = tmp
        .path()
        .join(format!("{}0123456789", folder_prefix(dead)));
    std::fs::create_dir_all(stale.join("Default")).unwrap();
    std::fs::write(stale.join("Default/Cookies"), b"session=1").unwrap();
    let live = ProfileDir::create(ProfileDir::choose(tmp.path())).unwrap();

    let out = dreamscope()
        .env("TMPDIR", tmp.path())
        .args(["observe", "--site", "shop"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!stale.exists(), "the dead owner's profile was swept");
    assert!(live.path().is_dir(), "a live owner's profile is kept");
    // And the run removed its own profile on a normal close.
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p != live.path()
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("dreamscope-profile-"))
        })
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The parent-death signal fires when the *thread* that started Chromium
/// ends. tokio's blocking threads end after 10 s idle; a browser must not
/// go with one of them.
#[tokio::test(flavor = "multi_thread")]
async fn a_browser_outlives_the_runtimes_idle_threads() {
    use dreamscope::browser::{Browser, ObserveOptions};
    let browser = common::launch().await;
    let pid = browser.process_id().expect("a launched browser has a pid");
    // Past tokio's keep-alive for idle blocking threads (10 s).
    tokio::time::sleep(Duration::from_secs(12)).await;
    assert!(
        std::path::Path::new(&format!("/proc/{pid}")).exists(),
        "Chromium {pid} is still running"
    );
    browser.goto("about:blank").await.unwrap();
    let (obs, _) = browser.observe(ObserveOptions::default()).await.unwrap();
    assert_eq!(obs.url, "about:blank");
    browser.close().await.unwrap();
}
