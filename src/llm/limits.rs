//! One concurrency limit per provider, shared by every role that talks to it.
//!
//! The policy, reward and world model often use the same endpoint; their calls run
//! concurrently, so the limit belongs to the endpoint, not to one adapter.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use crate::lock::lock;

use tokio::sync::Semaphore;

/// Requests in flight per provider unless the configuration says otherwise.
pub use super::config::DEFAULT_MAX_CONCURRENCY as DEFAULT_CONCURRENCY;

/// A provider's semaphore with the number of permits it was created with.
type Limit = (Arc<Semaphore>, usize);

/// Hands out one semaphore per provider, keyed by base URL. Clones share the registry.
#[derive(Debug, Clone, Default)]
pub struct ProviderLimits {
    by_endpoint: Arc<Mutex<HashMap<String, Limit>>>,
}

impl ProviderLimits {
    pub fn new() -> ProviderLimits {
        ProviderLimits::default()
    }

    /// The limiter for `base_url`: whatever an earlier role set, else `DEFAULT_CONCURRENCY`.
    pub fn limiter(&self, base_url: &str) -> Arc<Semaphore> {
        self.get(base_url, None)
    }

    /// The limiter for `base_url`, created with `max_in_flight` permits (at least one) on
    /// first use. The first caller decides: a later, different number is ignored with a
    /// warning, because shrinking a semaphore other callers hold permits of is not possible.
    pub fn limiter_with(&self, base_url: &str, max_in_flight: usize) -> Arc<Semaphore> {
        self.get(base_url, Some(max_in_flight))
    }

    fn get(&self, base_url: &str, max_in_flight: Option<usize>) -> Arc<Semaphore> {
        let key = endpoint_key(base_url);
        let wanted = max_in_flight
            .unwrap_or(DEFAULT_CONCURRENCY)
            .clamp(1, Semaphore::MAX_PERMITS);
        // A poisoned lock only means another thread panicked while inserting; the map is intact.
        let mut map = lock(&self.by_endpoint);
        let (semaphore, permits) = map
            .entry(key)
            .or_insert_with(|| (Arc::new(Semaphore::new(wanted)), wanted));
        if max_in_flight.is_some() && *permits != wanted {
            tracing::warn!(
                base_url,
                asked = wanted,
                kept = *permits,
                "another role already set this provider's concurrency limit; keeping the first"
            );
        }
        Arc::clone(semaphore)
    }
}

/// Base URLs that differ only in case of scheme and host or a trailing slash name one provider.
fn endpoint_key(base_url: &str) -> String {
    let trimmed = base_url.trim().trim_end_matches('/');
    match url::Url::parse(trimmed) {
        Ok(u) => u.as_str().trim_end_matches('/').to_string(),
        Err(_) => trimmed.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_on_the_same_base_url_share_one_semaphore() {
        let limits = ProviderLimits::new();
        let a = limits.limiter_with("http://127.0.0.1:8000/v1", 2);
        let b = limits.limiter("HTTP://127.0.0.1:8000/v1/");
        assert!(Arc::ptr_eq(&a, &b));
        assert_eq!(b.available_permits(), 2, "the first caller's limit holds");
    }

    #[test]
    fn different_providers_get_different_limits() {
        let limits = ProviderLimits::new();
        let a = limits.limiter("https://api.openai.com/v1");
        let b = limits.limiter("https://api.anthropic.com");
        assert!(!Arc::ptr_eq(&a, &b));
        assert_eq!(a.available_permits(), DEFAULT_CONCURRENCY);
    }

    #[test]
    fn a_zero_limit_becomes_one_so_calls_cannot_deadlock() {
        let limits = ProviderLimits::new();
        assert_eq!(limits.limiter_with("http://x/v1", 0).available_permits(), 1);
    }

    #[test]
    fn clones_share_the_registry() {
        let limits = ProviderLimits::new();
        let copy = limits.clone();
        assert!(Arc::ptr_eq(
            &limits.limiter("http://x/v1"),
            &copy.limiter("http://x/v1")
        ));
    }
}
