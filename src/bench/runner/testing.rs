//! What the runner's tests share: a progress that keeps what it is told, and a bench on
//! the offline models that no test lets reach a browser.

use std::sync::Mutex;

use super::{Bench, Planner, Progress, RunSettings};
use crate::browser::BrowserOptions;
use crate::planner::tree::TreeSettings;

/// Keeps every note and line it is told: notes with counts 0 of 0.
#[derive(Default)]
pub struct Kept(pub Mutex<Vec<(String, usize, usize)>>);

impl Kept {
    pub fn texts(&self) -> Vec<String> {
        self.0.lock().unwrap().iter().map(|l| l.0.clone()).collect()
    }
}

impl Progress for Kept {
    fn note(&self, text: &str) {
        self.0.lock().unwrap().push((text.to_string(), 0, 0));
    }
    fn ran(&self, line: &str, done: usize, total: usize) {
        self.0.lock().unwrap().push((line.to_string(), done, total));
    }
}

/// A bench of `planners` on the offline models, its sessions under `session_dir`.
pub fn offline_bench(planners: &[Planner], session_dir: &std::path::Path) -> Bench {
    Bench {
        roles: crate::planner::offline::roles().unwrap(),
        masker: crate::session::mask::Masker::new(),
        options: BrowserOptions::default(),
        settings: RunSettings {
            max_steps: 3,
            candidates: 2,
            sims: 1,
            samples: 2,
            horizon: 1,
            tree: TreeSettings::default(),
            session_dir: session_dir.to_path_buf(),
        },
        planners: planners.to_vec(),
        jobs: 2,
    }
}
