//! The integration tests that need no Chromium, no tmux and no model: the sandbox sites,
//! the model adapters and the cassette over HTTP on loopback, the built-in suite's
//! self-checks, sessions read back, the set-up script on a pretend machine. One test binary
//! for all of them, since each binary links the whole crate (most of the wait on two cores).
//!
//! Each module is the file of that name in tests/ (`cargo test --test offline llm::` runs
//! one). This root also checks that every test file belongs to a test binary.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

mod common;

mod bench_suite;
mod cassette;
mod lazy_replay;
mod llm;
mod prompts;
mod sandbox;
mod setup_script;

mod layout;
