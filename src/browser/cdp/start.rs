//! Starting a Chromium of our own and keeping its DevTools connection driven.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use chromiumoxide::browser::Browser as Chromium;
use chromiumoxide::handler::HandlerConfig;
use chromiumoxide::handler::viewport::Viewport;
use futures::StreamExt;

use crate::browser::BrowserError;
use crate::browser::launch::{BrowserOptions, chromium_args, find_chromium};
use crate::browser::process::{Launch, OwnedChromium};
use crate::browser::profile::sweep_stale_profiles;

fn running_as_root() -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata("/proc/self")
            .map(|m| m.uid() == 0)
            .unwrap_or(false)
    }
    #[cfg(not(unix))]
    {
        false
    }
}

/// Starts Chromium as a child that dies with us (see [`OwnedChromium`]) and
/// connects to its DevTools address.
pub(super) async fn start_chromium(
    options: &BrowserOptions,
) -> Result<(Chromium, chromiumoxide::Handler, OwnedChromium), BrowserError> {
    let path = match &options.executable {
        Some(p) => p.clone(),
        None => find_chromium()?,
    };
    let launch_error = |reason: String| BrowserError::Launch {
        path: path.display().to_string(),
        reason,
    };
    let profiles_in = std::env::temp_dir();
    // Profiles of runs that died without their reaper (a killed cgroup, a
    // power cut), removed while Chromium starts; awaited so that the sweep
    // is done when the launch is, whichever way it ends.
    let sweep_in = profiles_in.clone();
    let sweep = tokio::task::spawn_blocking(move || sweep_stale_profiles(&sweep_in));
    let launch = Launch {
        executable: path.clone(),
        args: chromium_args(options, running_as_root()),
        profiles_in,
        timeout: options.call_timeout * 3,
    };
    let started = OwnedChromium::start(launch).await;
    let _ = sweep.await;
    let (owned, ws) = started.map_err(launch_error)?;
    let (w, h) = options.viewport;
    let config = HandlerConfig {
        viewport: Some(Viewport {
            width: w,
            height: h,
            device_scale_factor: Some(1.0),
            emulating_mobile: false,
            is_landscape: true,
            has_touch: false,
        }),
        // Our own timeouts fire first; this only reclaims forgotten requests.
        request_timeout: options.call_timeout + Duration::from_secs(5),
        ..HandlerConfig::default()
    };
    let connected = tokio::time::timeout(
        options.call_timeout,
        Chromium::connect_with_config(ws.clone(), config),
    )
    .await;
    match connected {
        Ok(Ok((chromium, handler))) => Ok((chromium, handler, owned)),
        failed => {
            owned.shut_down(Duration::ZERO).await;
            let reason = match failed {
                Ok(Err(e)) => e.to_string(),
                _ => format!("no answer within {}s", options.call_timeout.as_secs_f64()),
            };
            Err(launch_error(format!(
                "cannot connect to its DevTools address {ws}: {reason}"
            )))
        }
    }
}

/// Drives chromiumoxide's connection; when it ends, the browser is gone.
pub(super) fn spawn_handler(mut handler: chromiumoxide::Handler, alive: Arc<AtomicBool>) {
    tokio::spawn(async move {
        while let Some(event) = handler.next().await {
            // Invalid messages are skipped inside chromiumoxide; any error
            // that reaches us is the connection failing.
            if let Err(e) = event {
                tracing::warn!("browser connection failed: {e}");
                break;
            }
        }
        alive.store(false, Ordering::SeqCst);
    });
}
