//! The temporary Chromium profile of one run, and the sweep that removes the
//! profiles of runs that died without removing their own.
//!
//! A profile's folder name says which process owns it:
//! `dreamscope-profile-<pid>-<start>-<random>`, where `<start>` is the owner's
//! start time (clock ticks since boot, from /proc; 0 where unknown). The
//! start time tells a dead owner from a new process that was given the same
//! pid later, so a sweep never takes the folder of a live run and never keeps
//! one forever because its pid came back.

use std::io;
use std::path::{Path, PathBuf};

/// Every profile folder name starts with this.
pub const PROFILE_PREFIX: &str = "dreamscope-profile-";

/// Who created a profile folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Owner {
    pub pid: u32,
    /// Start time in clock ticks since boot; 0 when it could not be read.
    pub start: u64,
}

impl Owner {
    /// This process.
    pub fn current() -> Owner {
        let pid = std::process::id();
        Owner {
            pid,
            start: start_time(pid).unwrap_or(0),
        }
    }

    /// Whether the owner still runs: the pid exists, is not a zombie and,
    /// when both start times are known, started when the owner did.
    pub fn is_alive(&self) -> bool {
        if cfg!(target_os = "linux") {
            match read_stat(self.pid) {
                Some(stat) => stat.state != 'Z' && (self.start == 0 || stat.start == self.start),
                None => false,
            }
        } else {
            signal_zero(self.pid)
        }
    }
}

/// The folder name prefix a profile of `owner` gets (a random part follows).
pub fn folder_prefix(owner: Owner) -> String {
    format!("{PROFILE_PREFIX}{}-{}-", owner.pid, owner.start)
}

/// The owner encoded in a profile folder's name; `None` for names that are
/// not ours or that come from a version that did not record the owner.
pub fn owner_of(name: &str) -> Option<Owner> {
    let rest = name.strip_prefix(PROFILE_PREFIX)?;
    let mut parts = rest.splitn(3, '-');
    let pid = parts.next()?.parse().ok()?;
    let start = parts.next()?.parse().ok()?;
    // The random part must be there: a bare `<pid>-<start>` is not ours.
    parts.next().filter(|r| !r.is_empty())?;
    Some(Owner { pid, start })
}

/// A profile folder; removed when dropped.
#[derive(Debug)]
pub struct ProfileDir {
    path: PathBuf,
}

impl ProfileDir {
    /// A fresh name for a profile of this process under `parent`; nothing is
    /// created yet, so the reaper can be told the path before the folder
    /// exists (and a kill in between leaves nothing behind).
    pub fn choose(parent: &Path) -> PathBuf {
        let prefix = folder_prefix(Owner::current());
        let random: String = std::iter::repeat_with(fastrand::alphanumeric)
            .take(10)
            .collect();
        parent.join(format!("{prefix}{random}"))
    }

    /// Creates the folder at `path` (from [`ProfileDir::choose`]), readable by
    /// this user only: the profile holds the run's cookies.
    pub fn create(path: PathBuf) -> io::Result<ProfileDir> {
        let mut builder = std::fs::DirBuilder::new();
        #[cfg(unix)]
        {
            use std::os::unix::fs::DirBuilderExt;
            builder.mode(0o700);
        }
        builder.create(&path)?;
        Ok(ProfileDir { path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for ProfileDir {
    fn drop(&mut self) {
        remove_profile(&self.path);
    }
}

/// Removes a profile folder. A Chromium helper that was killed a moment ago
/// may still be finishing a write, which makes one removal fail with "not
/// empty"; a few tries cover that.
pub fn remove_profile(path: &Path) {
    for attempt in 0..5 {
        match std::fs::remove_dir_all(path) {
            Ok(()) => return,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return,
            Err(e) if attempt == 4 => {
                tracing::warn!("cannot remove the profile {}: {e}", path.display());
            }
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(50)),
        }
    }
}

/// Removes the profile folders under `dir` whose owner is gone, and returns
/// them. Folders of live owners and folders whose name records no owner are
/// kept: they may belong to a run that is still going.
pub fn sweep_stale_profiles(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(owner) = name.to_str().and_then(owner_of) else {
            continue;
        };
        // Only real folders: never follow a link somebody placed in /tmp.
        if !entry.file_type().is_ok_and(|t| t.is_dir()) || owner.is_alive() {
            continue;
        }
        let path = entry.path();
        remove_profile(&path);
        if !path.exists() {
            tracing::debug!("removed the stale profile {}", path.display());
            removed.push(path);
        }
    }
    removed
}

struct Stat {
    state: char,
    start: u64,
}

/// Fields 3 (state) and 22 (start time) of /proc/PID/stat.
fn read_stat(pid: u32) -> Option<Stat> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    parse_stat(&stat)
}

fn parse_stat(stat: &str) -> Option<Stat> {
    // The command name is in parentheses and may itself hold ") ".
    let after = stat.rsplit_once(')')?.1;
    let mut fields = after.split_whitespace();
    let state = fields.next()?.chars().next()?;
    // After the state come fields 4..; the start time is field 22.
    let start = fields.nth(22 - 4)?.parse().ok()?;
    Some(Stat { state, start })
}

/// The start time of process `pid`, where /proc has it.
pub fn start_time(pid: u32) -> Option<u64> {
    read_stat(pid).map(|s| s.start)
}

fn signal_zero(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: signal 0 only checks that the process exists.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_names_record_their_owner() {
        let owner = Owner {
            pid: 4242,
            start: 987654,
        };
        let name = format!("{}abcXYZ0123", folder_prefix(owner));
        assert_eq!(owner_of(&name), Some(owner));
    }

    #[test]
    fn names_without_an_owner_are_not_claimed() {
        // The names older versions gave their profiles (tempfile's random part).
        assert_eq!(owner_of("dreamscope-profile-Ab3xYz"), None);
        assert_eq!(owner_of("dreamscope-profile-12-34-"), None);
        assert_eq!(owner_of("chromiumoxide-runner"), None);
        assert_eq!(owner_of("dreamscope-profile-x-34-abc"), None);
    }

    #[test]
    fn stat_lines_with_odd_command_names_parse() {
        let line = "77 (a) b (c)) S 1 77 77 0 -1 4194560 100 0 0 0 1 2 0 0 20 0 1 0 123456 1000 10";
        let stat = parse_stat(line).unwrap();
        assert_eq!(stat.state, 'S');
        assert_eq!(stat.start, 123456);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn this_process_is_alive_and_a_reused_pid_is_not_the_owner() {
        let me = Owner::current();
        assert!(me.start > 0, "the start time is read from /proc");
        assert!(me.is_alive());
        let impostor = Owner {
            pid: me.pid,
            start: me.start + 1,
        };
        assert!(!impostor.is_alive(), "same pid, other start: not the owner");
    }

    #[test]
    fn the_sweep_removes_profiles_of_dead_owners_and_keeps_live_ones() {
        let tmp = tempfile::tempdir().unwrap();
        // A process that has ended and been reaped: its pid names no one.
        let mut done = std::process::Command::new("true").spawn().unwrap();
        let dead_pid = done.id();
        done.wait().unwrap();
        let dead = Owner {
            pid: dead_pid,
            start: 1,
        };
        let stale = tmp
            .path()
            .join(format!("{}stale00001", folder_prefix(dead)));
        std::fs::create_dir_all(stale.join("Default/Cache")).unwrap();
        std::fs::write(stale.join("Default/Cookies"), b"x").unwrap();

        let live = ProfileDir::create(ProfileDir::choose(tmp.path())).unwrap();
        let legacy = tmp.path().join("dreamscope-profile-Ab3xYz");
        std::fs::create_dir(&legacy).unwrap();
        let other = tmp.path().join("unrelated");
        std::fs::create_dir(&other).unwrap();

        let removed = sweep_stale_profiles(tmp.path());
        assert_eq!(removed, vec![stale.clone()]);
        assert!(!stale.exists());
        assert!(live.path().is_dir(), "a live owner's profile is kept");
        assert!(legacy.is_dir(), "no recorded owner: kept");
        assert!(other.is_dir());
    }

    #[test]
    fn a_dropped_profile_is_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let profile = ProfileDir::create(ProfileDir::choose(tmp.path())).unwrap();
        let path = profile.path().to_path_buf();
        std::fs::write(path.join("Local State"), b"{}").unwrap();
        drop(profile);
        assert!(!path.exists());
    }
}
