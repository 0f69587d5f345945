//! The integration tests that drive a real Chromium, launched by the test or by the real
//! binary, on the sandbox sites and fixture pages over loopback, with the scripted model
//! server or the offline models. `pages` also reads the saved real-world pages
//! (`$DREAMSCOPE_PAGES`). One test binary for all of them, since each binary links the whole
//! crate (most of the wait on two cores).
//!
//! Each module is the file of that name in tests/ (`cargo test --test chromium session::`
//! runs one). `tree_bench` is ignored by default (minutes of wall time).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

mod common;

mod bench;
mod bench_mind2web;
mod bench_task_images;
mod browser;
mod browser_lifetime;
mod cli;
mod explore;
mod foreign_widgets;
mod judge;
mod method_rules;
mod model_faults;
mod model_servers;
mod pages;
mod planning;
mod safety_gate;
mod sandbox_browser;
mod secrets;
mod session;
mod settle;
mod tree_bench;
