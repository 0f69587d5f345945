//! How a walk ended and why an interaction tried on the way was not kept.
//!
//! Both are written by name into `walks.jsonl` and counted by name in
//! `summary.json`, so each is a closed set of known names plus `Other`: a
//! folder written by another version of dreamscope (an end or a reason this
//! build does not know) still opens, resumes and is summarized under the
//! name it was written with, instead of being reported as damaged. A custom
//! (de)serialization as a plain string keeps today's files and reports
//! letter for letter, and lets the names serve as JSON map keys.

use std::cmp::Ordering;
use std::fmt;
use std::hash::{Hash, Hasher};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// An enum of outcomes named in snake_case, with `Other` for a name it does
/// not know. Equality, order and hashing go by the name, so maps keyed by it
/// keep the alphabetical order the files always had, and `Other("done")`
/// (made by hand) is the same key as `Done`.
macro_rules! named_outcomes {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $($(#[$vmeta:meta])* $variant:ident = $text:literal,)*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone)]
        pub enum $name {
            $($(#[$vmeta])* $variant,)*
            /// A name this build does not know, kept as it was read.
            Other(String),
        }

        impl $name {
            /// Every known outcome, in the order they are declared.
            pub const KNOWN: &[$name] = &[$($name::$variant),*];

            /// The name written into files and printed.
            pub fn as_str(&self) -> &str {
                match self {
                    $($name::$variant => $text,)*
                    $name::Other(name) => name,
                }
            }
        }

        impl From<&str> for $name {
            fn from(name: &str) -> $name {
                match name {
                    $($text => $name::$variant,)*
                    other => $name::Other(other.to_string()),
                }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl PartialEq for $name {
            fn eq(&self, other: &$name) -> bool {
                self.as_str() == other.as_str()
            }
        }

        impl Eq for $name {}

        impl PartialOrd for $name {
            fn partial_cmp(&self, other: &$name) -> Option<Ordering> {
                Some(self.cmp(other))
            }
        }

        impl Ord for $name {
            fn cmp(&self, other: &$name) -> Ordering {
                self.as_str().cmp(other.as_str())
            }
        }

        impl Hash for $name {
            fn hash<H: Hasher>(&self, state: &mut H) {
                self.as_str().hash(state);
            }
        }

        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.as_str())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<$name, D::Error> {
                let name = std::borrow::Cow::<'de, str>::deserialize(deserializer)?;
                Ok($name::from(name.as_ref()))
            }
        }
    };
}

named_outcomes! {
    /// How a walk ended.
    pub enum WalkEnding {
        /// It collected all its steps.
        Done = "done",
        /// Too many interactions were dropped for the instances it kept.
        Attempts = "attempts",
        /// The site showed a captcha or a block page.
        Blocked = "blocked",
        /// The site already holds as many instances as a site may.
        SiteBudget = "site_budget",
        /// Its page could not be opened (again).
        Failed = "failed",
    }
}

/// A walk nobody stopped ran all its steps.
impl Default for WalkEnding {
    fn default() -> WalkEnding {
        WalkEnding::Done
    }
}

named_outcomes! {
    /// Why an interaction a walk tried was not kept as an instance.
    pub enum DropReason {
        /// Nothing on the page was safe to touch: the walk went back to its seed.
        NoSafeControl = "no_safe_control",
        /// The action, or observing after it, failed.
        Failed = "failed",
        /// A dialog opened and was dismissed: what follows is not the action's doing.
        Dialog = "dialog",
        /// The page after it was a captcha or a block page.
        Blocked = "blocked",
        /// It led off the seed's site.
        OffSite = "off_site",
        /// Nothing changed.
        NoChange = "no_change",
        /// The describer failed on it.
        DescriberFailed = "describer_failed",
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    fn round_trip<T: Serialize + for<'de> Deserialize<'de>>(value: &T) -> T {
        let json = serde_json::to_string(value).unwrap();
        serde_json::from_str(&json).unwrap()
    }

    #[test]
    fn every_walk_ending_is_written_by_its_name_and_read_back() {
        let names = ["done", "attempts", "blocked", "site_budget", "failed"];
        assert_eq!(WalkEnding::KNOWN.len(), names.len());
        for (end, name) in WalkEnding::KNOWN.iter().zip(names) {
            assert_eq!(serde_json::to_string(end).unwrap(), format!("\"{name}\""));
            assert_eq!(end.to_string(), name);
            let back = round_trip(end);
            assert_eq!(&back, end);
            assert!(!matches!(back, WalkEnding::Other(_)), "{name} is known");
        }
    }

    #[test]
    fn every_drop_reason_is_written_by_its_name_and_read_back() {
        let names = [
            "no_safe_control",
            "failed",
            "dialog",
            "blocked",
            "off_site",
            "no_change",
            "describer_failed",
        ];
        assert_eq!(DropReason::KNOWN.len(), names.len());
        for (why, name) in DropReason::KNOWN.iter().zip(names) {
            assert_eq!(serde_json::to_string(why).unwrap(), format!("\"{name}\""));
            assert_eq!(why.to_string(), name);
            let back = round_trip(why);
            assert_eq!(&back, why);
            assert!(!matches!(back, DropReason::Other(_)), "{name} is known");
        }
    }

    #[test]
    fn an_unknown_name_from_another_version_is_kept_as_it_was() {
        let end: WalkEnding = serde_json::from_str("\"out_of_time\"").unwrap();
        assert_eq!(end, WalkEnding::Other("out_of_time".into()));
        assert_eq!(end.to_string(), "out_of_time");
        assert_eq!(serde_json::to_string(&end).unwrap(), "\"out_of_time\"");
        let why: DropReason = serde_json::from_str("\"too_slow\"").unwrap();
        assert_eq!(round_trip(&why), DropReason::Other("too_slow".into()));
        // A name is one key however it was made.
        assert_eq!(WalkEnding::Other("done".into()), WalkEnding::Done);
    }

    #[test]
    fn counts_keyed_by_reason_keep_the_files_alphabetical_map() {
        let old = r#"{"describer_failed":1,"no_change":3,"off_site":2,"z_new":4}"#;
        let counts: BTreeMap<DropReason, u64> = serde_json::from_str(old).unwrap();
        assert_eq!(counts[&DropReason::NoChange], 3);
        assert_eq!(counts[&DropReason::Other("z_new".into())], 4);
        assert_eq!(serde_json::to_string(&counts).unwrap(), old);
    }
}
