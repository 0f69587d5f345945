//! Every test file in tests/ is built and run. Cargo.toml turns cargo's discovery of test
//! binaries off (`autotests = false`) and names a few group roots instead, each declaring its
//! member files as modules (`mod session;`): a file that no root declares would never be
//! compiled nor run, and nothing else would say so.

use std::collections::BTreeMap;
use std::path::PathBuf;

fn package() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `path` of every `[[test]]` in Cargo.toml, as written there (`tests/offline.rs`).
fn test_binaries() -> Vec<String> {
    let text = std::fs::read_to_string(package().join("Cargo.toml")).unwrap();
    let manifest: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(
        manifest["package"].get("autotests"),
        Some(&toml::Value::Boolean(false)),
        "Cargo.toml's [package] is expected to say autotests = false (the test binaries are the [[test]] entries)"
    );
    manifest["test"]
        .as_array()
        .expect("Cargo.toml has [[test]] entries")
        .iter()
        .map(|t| {
            t.get("path")
                .and_then(toml::Value::as_str)
                .unwrap_or_else(|| panic!("a [[test]] without a path: {t:?}"))
                .to_string()
        })
        .collect()
}

/// The files a group root declares as modules: its `mod NAME;` lines, as `tests/NAME.rs`.
fn members(root: &str) -> Vec<String> {
    let text = std::fs::read_to_string(package().join(root)).unwrap();
    text.lines()
        .filter_map(|l| l.trim().strip_prefix("mod ")?.strip_suffix(';'))
        .map(|name| format!("tests/{name}.rs"))
        .collect()
}

/// What cargo would have built by itself: `tests/*.rs` and `tests/*/main.rs`.
fn test_files() -> Vec<String> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(package().join("tests")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.extension().is_some_and(|x| x == "rs") {
            files.push(format!("tests/{name}"));
        } else if path.join("main.rs").is_file() {
            files.push(format!("tests/{name}/main.rs"));
        }
    }
    files.sort();
    files
}

#[test]
fn every_test_file_is_a_test_binary_or_a_module_of_exactly_one() {
    // File -> the binaries that build it.
    let mut built_by: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for root in test_binaries() {
        built_by.entry(root.clone()).or_default().push(root.clone());
        for member in members(&root) {
            built_by.entry(member).or_default().push(root.clone());
        }
    }
    let files = test_files();
    let orphans: Vec<&String> = files
        .iter()
        .filter(|f| !built_by.contains_key(*f))
        .collect();
    assert!(
        orphans.is_empty(),
        "{orphans:?}: no test binary builds these, so their tests never run. Add `mod NAME;` to \
         the group root whose needs the file shares (tests/offline.rs: nothing; \
         tests/chromium.rs: Chromium; tests/terminal.rs: Chromium and tmux; \
         tests/bench_data.rs: the published benchmark files), with `use crate::common;` in \
         place of the file's `mod common;`, or give it a [[test]] of its own in Cargo.toml"
    );
    let twice: Vec<(&String, &Vec<String>)> = built_by
        .iter()
        .filter(|(file, by)| files.contains(file) && by.len() > 1)
        .collect();
    assert!(
        twice.is_empty(),
        "built into more than one test binary, so their tests run more than once: {twice:?}"
    );
}
