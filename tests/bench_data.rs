//! The suite tests on the published benchmark files (MiniWoB++, WebArena, VisualWebArena)
//! that `scripts/setup --tests` unpacks under `$DREAMSCOPE_CACHE/data`, run in real
//! Chromium on loopback. Without the files they say they skipped, unless
//! `DREAMSCOPE_REQUIRE_BENCH_DATA=1` (then they fail).
//!
//! Each module is the file of that name in tests/ (`cargo test --test bench_data
//! bench_miniwob::` runs one).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

mod common;

mod bench_miniwob;
mod bench_webarena;
