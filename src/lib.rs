//! dreamscope: a terminal inspector for web agents that plan by imagination.
//!
//! The crate is a pure core (`domain`) with adapters around it (`browser`,
//! `sandbox`);
//! see ARCHITECTURE.md (Code map) for the layout and the direction of dependencies.

pub mod app;
pub mod bench;
pub mod browser;
pub mod domain;
pub mod explore;
pub mod fnv;
pub mod judge;
pub mod llm;
pub mod lock;
pub mod planner;
pub mod png;
pub mod sandbox;
pub mod session;
pub mod shard;
pub mod splitmix;
pub mod tui;

/// Chooses rustls' ring backend for every HTTPS client in the process.
///
/// reqwest is built without a default TLS provider (so aws-lc's C build is not
/// needed); call this once before building a client. Calling it again is harmless.
#[allow(deprecated)] // ring lacks post-quantum key exchange; aws-lc would add a long C build.
pub fn install_crypto_provider() {
    // Err only means a provider is already installed, which is what we want.
    let _ = rustls::crypto::ring::default_provider().install_default();
}
