//! The integration tests that read the inspector's screen in a private tmux server, beside
//! real Chromium: `tui` all through, `dialogs` and `tree` in one test each (their other tests
//! need only Chromium). Without tmux those tests say they skipped, unless
//! `DREAMSCOPE_REQUIRE_TMUX=1` (then they fail).
//!
//! Each module is the file of that name in tests/ (`cargo test --test terminal tui::` runs
//! one).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

mod common;

mod dialogs;
mod tree;
mod tui;
