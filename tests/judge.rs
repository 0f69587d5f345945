//! The judge on recorded sessions: judged claims in the journal, the
//! inspector and the HTML report; the scorecard over them in Chromium;
//! re-simulation with a second world model scored beside the first. The
//! judge and the models are the scripted OpenAI-compatible server on
//! loopback; the sessions are the committed example and runs recorded here
//! on the sandbox.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::path::{Path, PathBuf};

use common::{dreamscope, stderr};
use dreamscope::app::replay::ReplayIndex;
use dreamscope::judge::Label;
use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::session::Session;
use dreamscope::session::judged::judgements;
use dreamscope::session::judged_replay::JudgedBeside;

const EXAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/sessions/example-offline-shop");

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let target = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &target);
        } else {
            std::fs::copy(&p, &target).unwrap();
        }
    }
}

/// The committed example, copied so judging it leaves the checkout alone.
fn example(tmp: &Path) -> PathBuf {
    let dir = tmp.join("example");
    copy_dir(Path::new(EXAMPLE), &dir);
    dir
}

const JUDGED: &str = "Claim: a product page opens\nLabel: supported\nReason: the URL changed to the product\nClaim: a \"Checkout\" button appears\nLabel: contradicted\nReason: no such button appeared after the click\nClaim: the footer is unchanged\nLabel: unverifiable\nReason: the footer is not listed\nMissed: 2";

fn models(dir: &Path, base_url: &str, judge_model: &str) -> PathBuf {
    let path = dir.join(format!("{judge_model}.toml"));
    std::fs::write(
        &path,
        format!(
            "[default]\nprovider = \"offline\"\n[judge]\nprovider = \"openai\"\nbase_url = \"{base_url}\"\nmodel = \"{judge_model}\"\nmax_retries = 0\n"
        ),
    )
    .unwrap();
    path
}

fn judge(session: &Path, models: Option<&Path>) -> std::process::Output {
    let mut cmd = dreamscope();
    cmd.arg("judge").arg(session);
    match models {
        Some(m) => cmd.arg("--models").arg(m),
        None => cmd.arg("--offline"),
    };
    cmd.output().unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn judged_claims_land_in_the_journal_and_a_second_judging_keeps_both() {
    let server = ScriptedServer::start(Script::new().rule(Rule::role("judge").reply([JUDGED])))
        .await
        .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let dir = example(tmp.path());
    let before = Session::open(&dir).unwrap().len();

    let out = judge(
        &dir,
        Some(&models(tmp.path(), server.base_url(), "judge-a")),
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let asked = server.requests();
    assert!(!asked.is_empty(), "the judge was asked");
    assert!(asked.iter().all(|r| r.text.contains("Real changes:")));
    let session = Session::open(&dir).unwrap();
    let first = judgements(&session);
    assert!(!first.is_empty());
    assert_eq!(
        session.len(),
        before + first.len(),
        "appended, nothing rewritten"
    );
    for j in &first {
        assert!(j.judge.contains("judge-a"), "{}", j.judge);
        assert!(!j.lexical);
        assert_eq!(j.world_model, "offline", "the example's world model");
        assert_eq!(j.count(Label::Contradicted), j.predictions.len());
        assert!(j.predictions.iter().all(|p| p.missed.len() <= 1));
    }
    // The session still reads as it did: the same steps, the same summary.
    assert_eq!(
        session.step_count(),
        Session::open(Path::new(EXAMPLE)).unwrap().step_count()
    );
    assert!(session.summary().is_some());

    // Judged again, offline: both judgements stay, each with its judge.
    let out = judge(&dir, None);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stderr(&out).contains("OFFLINE"), "{}", stderr(&out));
    let session = Session::open(&dir).unwrap();
    let both = judgements(&session);
    assert_eq!(both.len(), first.len() * 2);
    assert!(
        both[..first.len()]
            .iter()
            .all(|j| j.judge.contains("judge-a"))
    );
    assert!(
        both[first.len()..]
            .iter()
            .all(|j| j.lexical && j.judge.starts_with("offline"))
    );
    assert!(
        both[first.len()..]
            .iter()
            .flat_map(|j| &j.predictions)
            .flat_map(|p| &p.claims)
            .all(|c| c.reason.starts_with("[offline] lexical"))
    );

    // An intrinsic state of this step would carry the latest judgement.
    let outcome = dreamscope::session::judged::outcome(&session, first[0].step).unwrap();
    assert!(outcome.lexical && outcome.judge.starts_with("offline"));
    assert_eq!(
        outcome.claims.len(),
        outcome.supported + outcome.contradicted + outcome.unverifiable
    );

    // The HTML report shows the claims coloured by label, reasons folded.
    let html_file = tmp.path().join("report.html");
    let out = dreamscope()
        .arg("export")
        .arg(&dir)
        .args(["--format", "html", "-o"])
        .arg(&html_file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let html = std::fs::read_to_string(&html_file).unwrap();
    assert!(html.contains("<details class=\"claim claim-contradicted\" data-label=\"contradicted\"><summary>contradicted: a &quot;Checkout&quot; button appears</summary><div>no such button appeared after the click</div></details>"));
    assert!(html.contains("claim-supported") && html.contains("claim-unverifiable"));
    assert!(html.contains("Judged by openai:judge-a"));
    assert!(html.contains("(lexical, no language model)"));

    // The inspector's comparison tab shows them at the judged step.
    let step = first[0].step;
    let session = Session::open(&dir).unwrap();
    let config = dreamscope::app::Config {
        task: session.meta.task.clone(),
        gate: dreamscope::planner::gate::GateRules::for_start(
            dreamscope::planner::gate::Autonomy::Manual,
            &session.meta.start_url,
            &[],
        ),
        settings: session.meta.settings.into(),
        models: (&session.meta.models).into(),
        keymap: dreamscope::app::Keymap::default(),
        read_only: true,
    };
    let mut book = ReplayIndex::new(JudgedBeside::new(session));
    let mut state = book.state_at(config, step + 1, None, None);
    assert_eq!(state.comparison.as_ref().map(|c| c.0), Some(step));
    assert_eq!(state.judged.len(), 2, "both judgements of step {step}");
    use dreamscope::app::{Msg, update};
    update(
        &mut state,
        Msg::Resize {
            width: 220,
            height: 60,
        },
    );
    let key = |state: &mut dreamscope::app::State| {
        let input = ratatui_textarea::Input {
            key: ratatui_textarea::Key::Char('3'),
            ..Default::default()
        };
        update(state, Msg::Key(input));
    };
    key(&mut state);
    let screen = render(&state);
    for needle in [
        "judged by openai:judge-a",
        "✓ supported: a product page opens",
        "✗ contradicted: a \"Checkout\" button",
        "? unverifiable: the footer",
        "missed: the title changed",
        "judged by offline",
    ] {
        assert!(
            screen.contains(needle),
            "{needle:?} not on the screen:\n{screen}"
        );
    }
    assert!(
        !screen.contains("because no such"),
        "reasons wait to be asked for"
    );
    key(&mut state);
    let screen = render(&state);
    assert!(screen.contains("because no such"), "{screen}");
}

fn render(state: &dreamscope::app::State) -> String {
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    let theme = dreamscope::tui::theme::Theme::default();
    let highlighter = dreamscope::tui::highlight::Highlighter::plain();
    let look = dreamscope::tui::view::ViewContext {
        theme: &theme,
        highlighter: &highlighter,
        images: false,
    };
    let mut terminal = Terminal::new(TestBackend::new(220, 60)).unwrap();
    terminal
        .draw(|f| dreamscope::tui::view::render(f, state, &look))
        .unwrap();
    let buffer = terminal.backend().buffer().clone();
    let mut out = String::new();
    for y in 0..buffer.area.height {
        for x in 0..buffer.area.width {
            out.push_str(buffer[(x, y)].symbol());
        }
        out.push('\n');
    }
    out
}

/// The scripted judge finds the second world model's prediction right and
/// the recorded (offline) one wrong; the scorecard ranks the second first,
/// and its HTML opens in Chromium with no request and one bar per model.
#[tokio::test(flavor = "multi_thread")]
async fn a_world_model_right_where_the_first_was_wrong_ranks_higher() {
    let right = "the page of the product opens, with its price";
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("world_model").reply([format!("State changes: {right}")]))
            .rule(
                Rule::role("judge")
                    .and_containing(right)
                    .reply(["Claim: the product page opens\nLabel: supported\nReason: the URL is the product's\nMissed: none"]),
            )
            .rule(Rule::role("judge").reply(["Claim: the predicted page opens\nLabel: contradicted\nReason: another page opened\nMissed: 1"])),
    )
    .await
    .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let dir = example(tmp.path());
    let m = tmp.path().join("other.toml");
    std::fs::write(
        &m,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"dreamer-b\"\nmax_retries = 0\n",
            server.base_url()
        ),
    )
    .unwrap();
    let out = dreamscope()
        .args(["replay", "--resimulate", "--judge", "--models"])
        .arg(&m)
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("resimulated step"),
        "{}",
        stderr(&out)
    );

    let html_file = tmp.path().join("card.html");
    let out = dreamscope()
        .arg("scorecard")
        .arg(&dir)
        .args(["--json", "--html"])
        .arg(&html_file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let card: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let groups = card["groups"].as_array().unwrap();
    let keys: Vec<&str> = groups.iter().map(|g| g["key"].as_str().unwrap()).collect();
    assert_eq!(keys.len(), 2, "{keys:?}");
    assert!(
        keys[0].contains("dreamer-b") && keys[0].ends_with("(re-simulated)"),
        "{keys:?}"
    );
    assert_eq!(keys[1], "offline");
    assert_eq!(groups[0]["precision"], 1.0);
    assert_eq!(groups[1]["precision"], 0.0);
    assert_eq!(
        groups[0]["steps"].as_array().unwrap().len(),
        groups[1]["steps"].as_array().unwrap().len()
    );

    let browser = dreamscope::browser::CdpBrowser::launch(&dreamscope::browser::BrowserOptions {
        local_only: true,
        ..common::test_options()
    })
    .await
    .unwrap();
    use dreamscope::browser::Browser as _;
    browser
        .goto(&format!("file://{}", html_file.display()))
        .await
        .unwrap();
    let requests = browser
        .evaluate_in_page("performance.getEntriesByType('resource').length")
        .await
        .unwrap();
    let bars = browser
        .evaluate_in_page("[...document.querySelectorAll('svg.chart')].map(s => [s.id, s.querySelectorAll('rect.bar').length])")
        .await
        .unwrap();
    let linked = browser
        .evaluate_in_page("[...document.querySelectorAll('#chart-model a')].every(a => document.getElementById(a.getAttribute('href').slice(1)) !== null)")
        .await
        .unwrap();
    let _ = browser.close().await;
    assert_eq!(requests, 0, "the page fetched nothing");
    let by_action = dreamscope()
        .arg("scorecard")
        .arg(&dir)
        .args(["--json", "--by", "action"])
        .output()
        .unwrap();
    let by_action: serde_json::Value = serde_json::from_slice(&by_action.stdout).unwrap();
    let kinds = by_action["groups"].as_array().unwrap().len();
    assert!(kinds >= 2, "the example types, clicks and scrolls");
    assert_eq!(
        bars,
        serde_json::json!([
            ["chart-model", 2],
            ["chart-action", kinds],
            ["chart-precision", 10]
        ]),
        "one bar per model, per action kind, per tenth"
    );
    assert_eq!(linked, true, "each model bar links to its steps");
}

/// `run --judge` judges each step as it completes: the offline judge's
/// lexical judgements are in the session the run recorded.
#[test]
fn a_run_with_judge_records_a_judgement_per_executed_step() {
    let tmp = tempfile::tempdir().unwrap();
    let out = common::offline_shop_run(tmp.path())
        .arg("--judge")
        .output()
        .unwrap();
    assert!(out.status.code().is_some(), "{}", stderr(&out));
    let dir = std::fs::read_dir(tmp.path())
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let session = Session::open(&dir).unwrap();
    let executed = session
        .reports()
        .filter(|r| {
            r.executed
                && r.comparison
                    .as_ref()
                    .is_some_and(|c| !c.predicted.is_empty())
        })
        .count();
    let judged = judgements(&session);
    assert!(executed > 0, "{}", stderr(&out));
    assert_eq!(judged.len(), executed, "{}", stderr(&out));
    assert!(
        judged
            .iter()
            .all(|j| j.lexical && j.judge == "offline (the reward's model: no [judge] section)")
    );
    // The session reads as a finished run, its judgements beside it.
    assert!(session.summary().is_some());
    assert_eq!(session.step_count(), session.reports().count());
}
