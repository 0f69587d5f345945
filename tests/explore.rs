//! `dreamscope explore`, the real binary on the real sandbox in real
//! Chromium: the instances it writes, resuming after `kill -9`, shards,
//! pages that block automation, the describer and policy models (a
//! scripted server on loopback) and bad input.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::{dreamscope, stderr};

use std::collections::{BTreeSet, HashSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::sandbox::{SandboxServer, Site};

fn seeds_file(dir: &Path, urls: &[&str]) -> PathBuf {
    let path = dir.join("seeds.txt");
    let text: String = urls.iter().map(|u| format!("{u}\n")).collect();
    std::fs::write(&path, format!("# test seeds\n{text}")).unwrap();
    path
}

fn explore(seeds: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut cmd = dreamscope();
    cmd.arg("explore")
        .arg("--seeds")
        .arg(seeds)
        .arg("--out")
        .arg(out)
        .args(["--page-timeout", "10"])
        .args(extra);
    cmd
}

fn jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn is_png(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
}

fn host(url: &str) -> String {
    url::Url::parse(url)
        .unwrap()
        .host_str()
        .unwrap()
        .to_string()
}

/// Every instance of the folder is well formed and its images exist.
fn check_instances(out: &Path) -> (Vec<Value>, Vec<Value>) {
    let train = jsonl(&out.join("train.jsonl"));
    let records = jsonl(&out.join("transitions.jsonl"));
    assert_eq!(train.len(), records.len());
    for (t, r) in train.iter().zip(&records) {
        let keys: BTreeSet<&str> = t.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            BTreeSet::from(["prompt", "image", "response", "action"]),
            "the public Dreamer data's fields, no others"
        );
        let prompt = t["prompt"].as_str().unwrap();
        assert_eq!(prompt.matches("<image>").count(), 1, "{prompt}");
        assert!(!t["response"].as_str().unwrap().trim().is_empty());
        assert!(
            ["CLICK", "HOVER", "TYPE", "SELECT"].contains(&t["action"].as_str().unwrap()),
            "{t}"
        );
        assert_eq!(t["image"], r["before"]["image"]);
        assert!(is_png(&out.join(t["image"].as_str().unwrap())), "{t}");
        assert!(
            is_png(&out.join(r["after"]["image"].as_str().unwrap())),
            "{r}"
        );
        // The walk stays on its seed's site.
        assert_eq!(
            host(r["after"]["observation"]["url"].as_str().unwrap()),
            host(r["seed_url"].as_str().unwrap())
        );
        // The element acted on is on the page before, and the action names it.
        let id = r["element"]["id"].as_u64().unwrap();
        assert!(
            r["action"].as_str().unwrap().contains(&format!("[{id}]")),
            "{r}"
        );
    }
    (train, records)
}

/// `explore` with `extra` flags on a fresh sandbox shop; the run's output
/// and its folder (alive as long as the returned tempdir).
async fn explore_the_shop(extra: &[&str]) -> (Output, PathBuf, tempfile::TempDir) {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let seeds = seeds_file(tmp.path(), &[shop.url()]);
    let out = tmp.path().join("data");
    let run = explore(&seeds, &out, extra).output().unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    shop.shutdown().await;
    (run, out, tmp)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_walk_of_n_steps_yields_n_valid_instances_whose_images_exist() {
    let (run, out, _tmp) =
        explore_the_shop(&["--steps", "6", "--offline", "--rng-seed", "3"]).await;
    let (train, records) = check_instances(&out);
    assert_eq!(train.len(), 6);
    let steps: Vec<u64> = records
        .iter()
        .map(|r| r["step"].as_u64().unwrap())
        .collect();
    assert_eq!(steps, [0, 1, 2, 3, 4, 5]);
    // A page after that is the next transition's page before is one file.
    let shared = records
        .windows(2)
        .filter(|p| p[0]["after"]["image"] == p[1]["before"]["image"])
        .count();
    assert!(shared >= 1, "{records:?}");
    // The summary on stdout and in the folder agree with the journal.
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["instances"], 6);
    assert_eq!(summary["walk_ends"]["done"], 1);
    let by: u64 = summary["by_interaction"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(by, 6);
    assert_eq!(summary["positions"].as_array().unwrap().len(), 6);
    let saved: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(saved, summary);
    assert!(
        stderr(&run).contains("by position in the walk"),
        "{}",
        stderr(&run)
    );
    assert!(!out.join(".lock").exists(), "the lock goes with the run");
}

/// Waits until the journal holds at least `lines` transitions.
fn wait_for_lines(path: &Path, lines: usize) {
    let start = Instant::now();
    while std::fs::read_to_string(path)
        .map(|t| t.lines().count())
        .unwrap_or(0)
        < lines
    {
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "no {lines} transitions in {}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_killed_run_resumes_without_duplicates() {
    let forum = SandboxServer::start(Site::Forum, 0).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let seeds = seeds_file(tmp.path(), &[forum.url()]);
    let out = tmp.path().join("data");
    let args = ["--steps", "6", "--walks", "2", "--offline"];
    // Killed twice: once in the first walk, once in the second.
    for at in [2, 8] {
        let mut child = explore(&seeds, &out, &args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        wait_for_lines(&out.join("transitions.jsonl"), at);
        common::kill_9_expecting_its_browsers_to_die(&mut child);
    }
    let before_resume = jsonl(&out.join("transitions.jsonl")).len();
    assert!(before_resume >= 8, "{before_resume}");
    let run = explore(&seeds, &out, &args).output().unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(stderr(&run).contains("continuing"), "{}", stderr(&run));
    let (train, records) = check_instances(&out);
    assert_eq!(train.len(), 12);
    let ids: HashSet<&str> = records.iter().map(|r| r["id"].as_str().unwrap()).collect();
    assert_eq!(ids.len(), 12, "no transition twice");
    let walks: BTreeSet<(u64, u64)> = records
        .iter()
        .map(|r| (r["walk"].as_u64().unwrap(), r["step"].as_u64().unwrap()))
        .collect();
    let expected: BTreeSet<(u64, u64)> = (0..2).flat_map(|w| (0..6).map(move |s| (w, s))).collect();
    assert_eq!(walks, expected);
    let ends = jsonl(&out.join("walks.jsonl"));
    assert_eq!(ends.len(), 2, "{ends:?}");
    assert!(
        ends.iter()
            .all(|e| e["end"] == "done" && e["instances"] == 6)
    );
    // A run of a finished folder does nothing more.
    let again = explore(&seeds, &out, &args).output().unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(jsonl(&out.join("transitions.jsonl")).len(), 12);
    forum.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn shards_split_the_seeds_and_ids_stay_unique_across_them() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let board = SandboxServer::start(Site::Classifieds, 0).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let seeds = seeds_file(tmp.path(), &[shop.url(), board.url()]);
    let mut all = HashSet::new();
    for (shard, seed_url) in [("1/2", shop.url()), ("2/2", board.url())] {
        let out = tmp.path().join(shard.replace('/', "-of-"));
        let run = explore(
            &seeds,
            &out,
            &["--steps", "2", "--offline", "--shard", shard],
        )
        .output()
        .unwrap();
        assert!(run.status.success(), "{}", stderr(&run));
        let (_, records) = check_instances(&out);
        assert_eq!(records.len(), 2);
        for r in &records {
            assert_eq!(r["seed_url"], seed_url, "shard {shard}");
            assert!(all.insert(r["id"].as_str().unwrap().to_string()));
        }
    }
    shop.shutdown().await;
    board.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_page_that_blocks_automation_yields_nothing_and_ends_the_walk() {
    let server = common::fixture_server().await;
    let tmp = tempfile::tempdir().unwrap();
    let seeds = seeds_file(tmp.path(), &[&server.url("/fixtures/gate.html")]);
    let out = tmp.path().join("data");
    let run = explore(
        &seeds,
        &out,
        &["--steps", "3", "--offline", "--mix", "click=1"],
    )
    .output()
    .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["instances"], 0, "{summary}");
    assert_eq!(summary["walk_ends"]["blocked"], 1, "{summary}");
    assert_eq!(summary["dropped"]["blocked"], 1, "{summary}");
    let ends = jsonl(&out.join("walks.jsonl"));
    assert!(
        ends[0]["reason"]
            .as_str()
            .unwrap()
            .contains("just a moment"),
        "{ends:?}"
    );
}

fn models_toml(dir: &Path, server: &ScriptedServer) -> PathBuf {
    let path = dir.join("models.toml");
    std::fs::write(
        &path,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\ntimeout_secs = 30\n",
            server.base_url()
        ),
    )
    .unwrap();
    path
}

/// The element request and the change request answer apart, as a
/// describer model would be asked.
fn describer_rules(script: Script) -> Script {
    script
        .rule(
            Rule::role("describer")
                .and_containing("referring expression")
                .reply(["**Element:** the search box at the top"]),
        )
        .rule(
            Rule::role("describer")
                .and_containing("The page after the interaction")
                .reply(["**Change:** Results for the query are listed."]),
        )
}

/// The PNGs a request carried, in order.
fn request_images(body: &Value) -> Vec<Vec<u8>> {
    use base64::Engine as _;
    let mut out = Vec::new();
    for message in body["messages"].as_array().unwrap() {
        for part in message["content"].as_array().into_iter().flatten() {
            if let Some(url) = part["image_url"]["url"].as_str() {
                let data = url.strip_prefix("data:image/png;base64,").unwrap();
                out.push(
                    base64::engine::general_purpose::STANDARD
                        .decode(data)
                        .unwrap(),
                );
            }
        }
    }
    out
}

/// `boxed` is `plain` with exactly the line of a red box around the
/// record's element painted red, and nothing else changed.
fn assert_boxed(boxed: &[u8], plain: &[u8], record: &Value) {
    use dreamscope::explore::mark::{RED, decode, pixel_box};
    let (boxed, plain) = (decode(boxed).unwrap(), decode(plain).unwrap());
    assert_eq!((boxed.width, boxed.height), (plain.width, plain.height));
    let bbox: dreamscope::domain::Rect =
        serde_json::from_value(record["element"]["bbox"].clone()).unwrap();
    let viewport = record["before"]["observation"]["scroll"]["viewport_width"]
        .as_f64()
        .unwrap();
    let line = pixel_box(&bbox, viewport, plain.width, plain.height)
        .unwrap_or_else(|| panic!("the element is in the picture: {bbox:?}"));
    let mut red = 0;
    for y in 0..plain.height {
        for x in 0..plain.width {
            if line.on_line(x, y) {
                assert_eq!(
                    boxed.rgb(x, y),
                    RED,
                    "({x}, {y}) on the box around {bbox:?}"
                );
                red += 1;
            } else {
                assert_eq!(
                    boxed.rgb(x, y),
                    plain.rgb(x, y),
                    "({x}, {y}) is off the box around {bbox:?}"
                );
            }
        }
    }
    assert!(red >= 4 * line.line, "a box of {red} pixels");
}

#[tokio::test(flavor = "multi_thread")]
async fn the_describer_names_the_boxed_element_and_the_change_in_separate_requests() {
    let script = describer_rules(Script::new())
        .rule(Rule::role("policy").reply(["I would search for \"trail shoes\"."]));
    let llm = ScriptedServer::start(script).await.unwrap();
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let seeds = seeds_file(tmp.path(), &[shop.url()]);
    let out = tmp.path().join("data");
    let models = models_toml(tmp.path(), &llm);
    // A prompt directory replaces the change request's instructions.
    let prompts = tmp.path().join("prompts");
    std::fs::create_dir(&prompts).unwrap();
    std::fs::write(
        prompts.join("describer_change.txt"),
        "HOUSE STYLE: describe the change. {{action}}",
    )
    .unwrap();
    let run = explore(
        &seeds,
        &out,
        &["--steps", "3", "--mix", "type=1", "--models"],
    )
    .arg(&models)
    .arg("--prompts")
    .arg(&prompts)
    .output()
    .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let (train, records) = check_instances(&out);
    assert_eq!(train.len(), 3, "{}", stderr(&run));
    for (t, r) in train.iter().zip(&records) {
        assert_eq!(t["action"], "TYPE");
        assert_eq!(t["response"], "Results for the query are listed.");
        assert_eq!(r["description"]["element"], "the search box at the top");
        assert!(
            t["prompt"]
                .as_str()
                .unwrap()
                .contains("\" into the search box at the top"),
            "{t}"
        );
        assert_eq!(r["described_by"], "model");
    }
    // The model's query first; then, as the field holds it already, the
    // page's own words (typing the same text again would change nothing).
    assert_eq!(records[0]["text"], "trail shoes");
    assert!(
        train[0]["prompt"]
            .as_str()
            .unwrap()
            .contains("typing \"trail shoes\" into the search box at the top")
    );
    assert_ne!(records[1]["text"], "trail shoes");
    let requests = llm.requests();
    let of = |needle: &str| -> Vec<_> {
        requests
            .iter()
            .filter(|r| r.role.as_deref() == Some("describer") && r.text.contains(needle))
            .collect()
    };
    let (named, changed) = (of("referring expression"), of("HOUSE STYLE"));
    let roles: Vec<_> = requests
        .iter()
        .map(|r| (r.role.clone(), r.images))
        .collect();
    assert_eq!(
        named.len(),
        3,
        "one element request per instance: {roles:?}"
    );
    assert_eq!(
        changed.len(),
        3,
        "one change request per instance: {roles:?}"
    );
    for r in &named {
        assert_eq!(r.images, 1, "the page before, boxed");
        assert!(r.text.contains("Interaction: type ["), "{}", r.text);
        assert!(!r.text.contains("HOUSE STYLE"), "{}", r.text);
    }
    for r in &changed {
        assert_eq!(r.images, 2, "before (boxed) and after");
        assert!(r.text.contains("type ["), "{}", r.text);
        assert!(!r.text.contains("referring expression"), "{}", r.text);
    }
    // Instances are described in order, one at a time: the n-th of each
    // kind of request belongs to the n-th record.
    for ((element, change), record) in named.iter().zip(&changed).zip(&records) {
        let plain = std::fs::read(out.join(record["before"]["image"].as_str().unwrap())).unwrap();
        let boxed = request_images(&element.body);
        assert_boxed(&boxed[0], &plain, record);
        let pictures = request_images(&change.body);
        assert_eq!(
            pictures[0], boxed[0],
            "both requests see the same boxed page"
        );
        let after = std::fs::read(out.join(record["after"]["image"].as_str().unwrap())).unwrap();
        assert_eq!(pictures[1], after, "the page after goes plain");
    }
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert!(
        summary["llm"]["requests"].as_u64().unwrap() >= 9,
        "{summary}"
    );
    llm.shutdown().await;
    shop.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_default_mix_keeps_mostly_clicks_as_the_papers_data() {
    // A describer that sees pixels keeps hovers that only change the
    // picture, as a real one would; offline they are mostly dropped.
    let llm = ScriptedServer::start(describer_rules(Script::new()))
        .await
        .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let models = tmp.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\n\n[policy]\nprovider = \"offline\"\n",
            llm.base_url()
        ),
    )
    .unwrap();
    let out = tmp.path().join("data");
    let run = dreamscope()
        .args(["explore", "--site", "all", "--steps", "10", "--walks", "3"])
        .args(["--rng-seed", "0", "--page-timeout", "10", "--models"])
        .arg(&models)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    let by = summary["by_interaction"].as_object().unwrap();
    let count = |k: &str| by.get(k).and_then(Value::as_u64).unwrap_or(0) as f64;
    let total: f64 = ["click", "hover", "type", "select"]
        .iter()
        .map(|k| count(k))
        .sum();
    assert_eq!(total, 90.0, "{summary}");
    let share = |k: &str| count(k) / total;
    // Reported for whoever tunes the mix (the paper's data: 84 % click,
    // 7.6 hover, 6.9 type, 1.5 select).
    eprintln!(
        "kept: click {:.1} %, hover {:.1} %, type {:.1} %, select {:.1} % of {total}",
        100.0 * share("click"),
        100.0 * share("hover"),
        100.0 * share("type"),
        100.0 * share("select"),
    );
    assert!(share("click") >= 0.7, "{summary}");
    assert!(share("hover") > 0.0 && share("type") > 0.0, "{summary}");
    assert!(share("hover") <= 0.2 && share("type") <= 0.2, "{summary}");
    llm.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn embed_images_puts_the_screenshot_itself_into_train_jsonl() {
    use base64::Engine as _;
    let (_, out, _tmp) = explore_the_shop(&["--steps", "2", "--offline", "--embed-images"]).await;
    let train = jsonl(&out.join("train.jsonl"));
    let records = jsonl(&out.join("transitions.jsonl"));
    assert_eq!(train.len(), 2);
    for (t, r) in train.iter().zip(&records) {
        let png = base64::engine::general_purpose::STANDARD
            .decode(t["image"].as_str().unwrap())
            .unwrap();
        let file = std::fs::read(out.join(r["before"]["image"].as_str().unwrap())).unwrap();
        assert_eq!(png, file);
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_describer_that_keeps_failing_ends_the_run_with_a_clear_message() {
    let script = Script::new().rule(Rule::role("describer").status(500, "the GPU caught fire"));
    let llm = ScriptedServer::start(script).await.unwrap();
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let seeds = seeds_file(tmp.path(), &[shop.url()]);
    let out = tmp.path().join("data");
    let models = models_toml(tmp.path(), &llm);
    let run = explore(
        &seeds,
        &out,
        &["--steps", "3", "--mix", "click=1", "--models"],
    )
    .arg(&models)
    .output()
    .unwrap();
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    let err = stderr(&run);
    assert!(
        err.contains("the describer failed 3 times in a row"),
        "{err}"
    );
    assert!(err.contains("the GPU caught fire"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // What there is stays readable: the folder opens again.
    assert!(out.join("explore.json").exists());
    assert!(!out.join(".lock").exists());
    llm.shutdown().await;
    shop.shutdown().await;
}

/// Exit 2, the message names the cause, no panic.
fn assert_refused(out: &Output, needle: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "expected {needle:?} in {err:?}");
    assert!(!err.contains("panicked"), "{err}");
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_input_is_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let run = |mut cmd: Command| cmd.output().unwrap();
    assert_refused(
        &run(explore(&tmp.path().join("missing.txt"), &out, &[])),
        "cannot read the seed file",
    );
    let bad = tmp.path().join("bad.txt");
    std::fs::write(&bad, "http://127.0.0.1:1/\nftp://files.example/\n").unwrap();
    assert_refused(&run(explore(&bad, &out, &[])), "bad.txt, line 2");
    let seeds = seeds_file(tmp.path(), &["http://127.0.0.1:1/"]);
    assert_refused(
        &run(explore(&seeds, &out, &["--mix", "click=1,jump=2"])),
        "`jump` in --mix is not an interaction",
    );
    assert_refused(&run(explore(&seeds, &out, &["--steps", "0"])), "--steps");
    assert_refused(
        &run(explore(&seeds, &out, &["--shard", "3/2"])),
        "not a shard",
    );
    assert!(!out.exists(), "nothing written for bad input");
    assert_refused(
        &run({
            let mut cmd = dreamscope();
            cmd.arg("explore");
            cmd
        }),
        "--seeds",
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn a_folder_is_continued_only_with_the_settings_it_was_made_with() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let seeds = seeds_file(tmp.path(), &[shop.url()]);
    let out = tmp.path().join("data");
    let first = explore(&seeds, &out, &["--steps", "1", "--offline"])
        .output()
        .unwrap();
    assert!(first.status.success(), "{}", stderr(&first));
    let other = explore(&seeds, &out, &["--steps", "2", "--offline"])
        .output()
        .unwrap();
    assert_refused(&other, "--steps 1 then, 2 now");
    assert_eq!(jsonl(&out.join("train.jsonl")).len(), 1, "nothing lost");
    shop.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn parallel_walks_share_the_folder_and_the_site_budget() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let books = format!("{}category/books", shop.url());
    let seeds = seeds_file(tmp.path(), &[shop.url(), &books]);
    let out = tmp.path().join("data");
    let run = explore(
        &seeds,
        &out,
        &[
            "--steps",
            "4",
            "--walks",
            "2",
            "--jobs",
            "2",
            "--max-per-site",
            "6",
            "--offline",
        ],
    )
    .output()
    .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let (_, records) = check_instances(&out);
    // Two workers check the budget apart: one instance over at most.
    assert!((6..=7).contains(&records.len()), "{}", records.len());
    let ids: HashSet<&str> = records.iter().map(|r| r["id"].as_str().unwrap()).collect();
    assert_eq!(ids.len(), records.len());
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["walks_ended"], 4, "{summary}");
    assert!(
        summary["walk_ends"]["site_budget"].as_u64().unwrap() >= 1,
        "{summary}"
    );
    shop.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn walks_scroll_to_reach_what_is_below_the_fold() {
    let (run, out, _tmp) =
        explore_the_shop(&["--steps", "3", "--scroll-chance", "1", "--offline"]).await;
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert!(summary["scrolls"].as_u64().unwrap() >= 1, "{summary}");
    // Scrolls are not instances, and what they reach is acted on.
    let (train, records) = check_instances(&out);
    assert_eq!(train.len(), 3);
    let scrolled = records
        .iter()
        .any(|r| r["before"]["observation"]["scroll"]["y"].as_f64().unwrap() > 0.0);
    assert!(scrolled, "an interaction below the fold");
}
