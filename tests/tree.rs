//! The tree-search baseline on the real sandbox shop in a real Chromium,
//! with the models replaced by the scripted server on loopback: the value
//! function prefers a decoy branch, so the search must back off it, reset
//! the site and replay the other prefix to reach the goal; nodes are valued
//! lazily, within each search's budget; a search commits its best sequence
//! and the next one starts from there.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use async_trait::async_trait;
use dreamscope::browser::Browser;
use dreamscope::domain::{Action, Observation};
use dreamscope::llm::scripted::{Rule, Script, ScriptedRequest, ScriptedServer};
use dreamscope::planner::PlanEvent;
use dreamscope::planner::Roles;
use dreamscope::planner::gate::Autonomy;
use dreamscope::planner::roles::TaskType;
use dreamscope::planner::tree::record::{NodeState, TreeRecord};
use dreamscope::planner::tree::{
    Resettable, TaskTypeSource, TreeError, TreeEvent, TreeOutcome, TreeSettings, TreeStatus,
    TreeTask, tree_run,
};
use dreamscope::planner::{Emitter, StepEvent};
use dreamscope::sandbox::reset::SandboxSite;
use dreamscope::sandbox::{SandboxServer, Site};

fn roles(server: &ScriptedServer) -> Roles {
    common::scripted_roles(server, Duration::from_secs(10))
}

/// The page the request is about: its `Title:` line.
fn title(r: &ScriptedRequest) -> String {
    r.text
        .lines()
        .find_map(|l| l.strip_prefix("Title: "))
        .unwrap_or_default()
        .to_string()
}

/// The id of the first element of `role` whose name starts with `name`, in
/// the page text of the prompt (`[5] [link] [Cart]`).
fn id_of(r: &ScriptedRequest, role: &str, name: &str) -> Option<u32> {
    let marker = format!("] [{role}] [{name}");
    r.text.lines().find_map(|l| {
        let rest = l.strip_prefix('[')?;
        let (id, _) = rest.split_once(']')?;
        l.contains(&marker).then(|| id.parse().ok()).flatten()
    })
}

fn answer(action: &str) -> String {
    format!("In summary, the next action I will perform is ```{action}```")
}

fn judgement(status: &str, on_track: &str) -> String {
    format!(
        "Thoughts: scripted.\nStatus: \"{status}\"\nOn the right track to success: \"{on_track}\""
    )
}

/// On the home page the policy mostly wants a search for "Sonique" (the
/// decoy), sometimes the right one; on a results page it clicks the first
/// product of the brand it searched for.
fn policy(r: &ScriptedRequest) -> Vec<String> {
    let page = title(r);
    let n = r.n.max(1) as usize;
    if page.starts_with("Home") {
        let search = id_of(r, "combobox", "Search").unwrap_or(2);
        let decoy = answer(&format!("type [{search}] [Sonique] [1]"));
        let right = answer(&format!("type [{search}] [Voltra Portable Charger] [1]"));
        return (0..n)
            .map(|i| {
                if i % 3 == 2 {
                    right.clone()
                } else {
                    decoy.clone()
                }
            })
            .collect();
    }
    let brand = if page.to_lowercase().contains("voltra") {
        "Voltra Portable Charger"
    } else {
        "Sonique"
    };
    match id_of(r, "link", brand) {
        Some(id) => vec![answer(&format!("click [{id}]")); n],
        None => vec![answer("go_back"); n],
    }
}

/// The value function: the decoy's results look promising (0.5), the right
/// results less so (0.25), a Sonique product is a dead end (0), and the
/// charger's own page is the goal (1).
fn value(r: &ScriptedRequest) -> Vec<String> {
    let page = title(r).to_lowercase();
    let n = r.n.max(1) as usize;
    let (a, b) = if page.starts_with("voltra portable charger") {
        (judgement("success", "yes"), judgement("success", "yes"))
    } else if page.contains("results") && page.contains("sonique") {
        (judgement("failure", "yes"), judgement("failure", "yes"))
    } else if page.contains("results") && page.contains("voltra") {
        (judgement("failure", "yes"), judgement("failure", "no"))
    } else {
        (judgement("failure", "no"), judgement("failure", "no"))
    };
    (0..n)
        .map(|i| if i % 2 == 0 { a.clone() } else { b.clone() })
        .collect()
}

fn task(intent: &str, task_type: Option<TaskType>) -> TreeTask {
    TreeTask {
        intent: intent.into(),
        task_type,
        task_type_from: if task_type.is_some() {
            TaskTypeSource::Suite
        } else {
            TaskTypeSource::Model
        },
        allowed_domains: Vec::new(),
        autonomy: Autonomy::Auto,
    }
}

fn settings(budget: usize, max_steps: usize) -> TreeSettings {
    TreeSettings {
        branching: 2,
        max_depth: 3,
        budget,
        proposals: 6,
        value_samples: 2,
        earlier_screenshots: 2,
        max_steps,
    }
}

/// Runs the search and collects its tree events.
async fn run(
    site: &dyn Resettable,
    roles: &Roles,
    task: &TreeTask,
    settings: TreeSettings,
) -> (TreeOutcome, Vec<PlanEvent>) {
    let (outcome, stamped) = run_stamped(site, roles, task, settings).await;
    (outcome, stamped.into_iter().map(|e| e.event).collect())
}

/// [`run`], with each event's step stamp.
async fn run_stamped(
    site: &dyn Resettable,
    roles: &Roles,
    task: &TreeTask,
    settings: TreeSettings,
) -> (TreeOutcome, Vec<StepEvent>) {
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let outcome = tree_run(site, roles, task, settings, Emitter::new(tx)).await;
    let mut events = Vec::new();
    while let Ok(e) = rx.try_recv() {
        events.push(e);
    }
    (outcome, events)
}

/// The valued nodes' action sequences, in the order they were valued.
fn valued(events: &[PlanEvent]) -> Vec<(u32, Vec<String>, f64)> {
    events
        .iter()
        .filter_map(|e| match e {
            PlanEvent::Tree {
                event:
                    TreeEvent::Valued {
                        search,
                        actions,
                        value,
                        ..
                    },
            } => Some((*search, actions.clone(), *value)),
            _ => None,
        })
        .collect()
}

struct Setup {
    shop: SandboxServer,
    server: ScriptedServer,
    browser: dreamscope::browser::CdpBrowser,
}

async fn setup(script: Script) -> Setup {
    Setup {
        shop: SandboxServer::start(Site::Shop, 0).await.unwrap(),
        server: ScriptedServer::start(script).await.unwrap(),
        browser: common::launch().await,
    }
}

impl Setup {
    async fn end(self) {
        let _ = self.browser.close().await;
        self.server.shutdown().await;
        self.shop.shutdown().await;
    }
}

fn shop_script() -> Script {
    Script::new()
        .rule(Rule::role("policy").reply_with(policy))
        .rule(Rule::role("reward").reply_with(value))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn nodes_are_valued_lazily_and_a_value_of_one_ends_the_search() {
    let s = setup(shop_script()).await;
    let site = SandboxSite::new(&s.browser, s.shop.url()).unwrap();
    let roles = roles(&s.server);
    let t = task(
        "Find the page of the Voltra Portable Charger",
        Some(TaskType::Navigation),
    );
    let (outcome, events) = run(&site, &roles, &t, settings(20, 10)).await;

    assert_eq!(outcome.status, TreeStatus::Solved, "{outcome:#?}");
    // Lazy: the decoy's child is valued before the root's second child,
    // which waited in the frontier at the root's default; eager valuation
    // would have valued both root children first.
    let order: Vec<String> = valued(&events)
        .iter()
        .map(|(_, a, v)| format!("{} = {v}", a.join(" / ")))
        .collect();
    assert_eq!(order.len(), 4, "{order:#?}");
    assert!(
        order[0].contains("Sonique") && order[0].ends_with("= 0.5"),
        "{order:#?}"
    );
    assert!(
        order[1].contains("Sonique") && order[1].contains("click") && order[1].ends_with("= 0"),
        "{order:#?}"
    );
    assert!(
        order[2].contains("Voltra") && !order[2].contains("click") && order[2].ends_with("= 0.25"),
        "{order:#?}"
    );
    assert!(
        order[3].contains("Voltra") && order[3].contains("click") && order[3].ends_with("= 1"),
        "{order:#?}"
    );
    // The value 1.0 ended the search at 4 of its 20 and the run: one search,
    // its best sequence committed.
    assert_eq!(outcome.stats.searches, 1);
    assert_eq!(outcome.stats.nodes_valued, 4);
    assert_eq!(outcome.steps, 2, "the committed path's executed actions");
    assert!(
        outcome.committed[0].contains("Voltra Portable Charger"),
        "{:?}",
        outcome.committed
    );
    // Going back to the root's second child took a reset and a replay.
    assert!(outcome.stats.replays >= 1, "{:?}", outcome.stats);
    assert_eq!(outcome.stats.diverged, 0);
    let (page, _) = s.browser.observe(Default::default()).await.unwrap();
    assert!(
        page.title.starts_with("Voltra Portable Charger"),
        "{}",
        page.title
    );
    // The value prompt says which kind of task it is, and the nodes valued
    // below the root get the earlier pages' screenshots.
    let rewards: Vec<ScriptedRequest> = s
        .server
        .requests()
        .into_iter()
        .filter(|r| r.role.as_deref() == Some("reward"))
        .collect();
    assert_eq!(rewards.len(), 4, "one value call per valued node");
    assert!(
        rewards
            .iter()
            .all(|r| r.text.contains("TASK TYPE: navigation task"))
    );
    assert!(
        rewards[1]
            .text
            .contains("picture(s) show the pages the agent passed through")
    );
    let record = TreeRecord::from_events(&events).unwrap();
    let committed: Vec<&str> = record.searches[0]
        .nodes
        .iter()
        .filter(|n| n.committed && n.state == NodeState::Valued)
        .map(|n| n.action.as_str())
        .collect();
    assert_eq!(committed.len(), 2, "{committed:?}");
    s.end().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_search_keeps_to_its_budget_then_commits_and_the_next_starts_there() {
    let s = setup(shop_script()).await;
    let site = SandboxSite::new(&s.browser, s.shop.url()).unwrap();
    let roles = roles(&s.server);
    let t = task("Find the page of the Voltra Portable Charger", None);
    let (outcome, stamped) = run_stamped(&site, &roles, &t, settings(2, 3)).await;
    // Every event of a search, its commit included, is stamped with the step
    // that search chooses: one past the actions committed before it.
    let mut searching = 0;
    for e in &stamped {
        if let PlanEvent::Tree {
            event: TreeEvent::SearchBegan { committed, .. },
        } = &e.event
        {
            searching = *committed as u32 + 1;
        }
        if matches!(e.event, PlanEvent::Tree { .. }) && searching > 0 {
            assert_eq!(e.step, searching, "{:?}", e.event);
        }
    }
    let events: Vec<PlanEvent> = stamped.into_iter().map(|e| e.event).collect();

    let mut per_search = std::collections::BTreeMap::<u32, usize>::new();
    for (search, _, _) in valued(&events) {
        *per_search.entry(search).or_default() += 1;
    }
    assert!(per_search.len() >= 2, "searched again: {per_search:?}");
    assert!(per_search.values().all(|&n| n <= 2), "{per_search:?}");
    assert_eq!(outcome.stats.max_nodes_per_search, 2);
    assert_eq!(outcome.stats.budget, 2);
    // The first search's best was the decoy's results (0.5): committed, and
    // the second search began there, after one committed action.
    let begun: Vec<(usize, String)> = events
        .iter()
        .filter_map(|e| match e {
            PlanEvent::Tree {
                event: TreeEvent::SearchBegan { committed, url, .. },
            } => Some((*committed, url.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(begun[0].0, 0);
    assert_eq!(begun[1].0, 1, "{begun:?}");
    assert!(begun[1].1.to_lowercase().contains("sonique"), "{begun:?}");
    assert!(
        outcome.committed[0].contains("Sonique"),
        "{:?}",
        outcome.committed
    );
    let commits = events
        .iter()
        .filter(|e| {
            matches!(
                e,
                PlanEvent::Tree {
                    event: TreeEvent::Committed { .. }
                }
            )
        })
        .count();
    assert_eq!(commits as u32, outcome.stats.searches);
    assert!(outcome.steps <= 3, "the step limit holds: {outcome:#?}");
    // No kind given: the value model is told to read it from the task.
    let reward = s
        .server
        .requests()
        .into_iter()
        .find(|r| r.role.as_deref() == Some("reward"))
        .unwrap();
    assert!(
        reward.text.contains("TASK TYPE: not given"),
        "{}",
        reward.text
    );
    s.end().await;
}

/// The charger's price task of the built-in suite: the policy, on the
/// product page, answers; the value function, told it is an information
/// task, judges the page itself on the right track and only the stop with
/// the price a success.
fn info_value(r: &ScriptedRequest) -> Vec<String> {
    let n = r.n.max(1) as usize;
    let page = title(r).to_lowercase();
    let verdict = if r
        .text
        .contains("THE AGENT'S ANSWER TO THE USER: stop [$63.99]")
    {
        judgement("success", "yes")
    } else if page.starts_with("voltra portable charger") || page.contains("voltra") {
        judgement("failure", "yes")
    } else {
        judgement("failure", "no")
    };
    vec![verdict; n]
}

fn info_policy(r: &ScriptedRequest) -> Vec<String> {
    if title(r).starts_with("Voltra Portable Charger") {
        let n = r.n.max(1) as usize;
        return (0..n)
            .map(|i| {
                if i % 2 == 0 {
                    answer("stop [$63.99]")
                } else {
                    answer("scroll [down]")
                }
            })
            .collect();
    }
    policy(r)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_information_task_ends_with_a_stop_carrying_the_answer_and_passes_its_evaluator() {
    let suite = dreamscope::bench::Suite::builtin().unwrap();
    let spec = suite.get("shop-info-charger-price").unwrap().clone();
    let s = setup(
        Script::new()
            .rule(Rule::role("policy").reply_with(info_policy))
            .rule(Rule::role("reward").reply_with(info_value)),
    )
    .await;
    let site = SandboxSite::new(&s.browser, s.shop.url()).unwrap();
    let roles = roles(&s.server);
    let t = task(&spec.intent, Some(TaskType::Info));
    let (outcome, events) = run(&site, &roles, &t, settings(20, 10)).await;

    assert_eq!(outcome.status, TreeStatus::Stopped, "{outcome:#?}");
    assert_eq!(outcome.answer.as_deref(), Some("$63.99"));
    assert!(
        outcome.committed.last().unwrap().starts_with("stop"),
        "{:?}",
        outcome.committed
    );
    // The product page alone was not a success: only the stop was.
    let values = valued(&events);
    assert!(
        values
            .iter()
            .any(|(_, a, v)| !a.last().unwrap().starts_with("stop") && *v == 0.5),
        "{values:#?}"
    );
    let (page, _) = s.browser.observe(Default::default()).await.unwrap();
    let state = reqwest::get(format!("{}__state", s.shop.url()))
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let verdict = dreamscope::bench::evaluate(
        &spec.evaluator,
        &dreamscope::bench::Outcome {
            answer: outcome.answer.clone(),
            final_url: page.url,
            state,
        },
    );
    assert!(verdict.pass, "{}", verdict.reason);
    s.end().await;
}

/// The shop, except that the second time the decoy search is typed (a
/// replay) it lands on another page: a site that does not replay the same.
struct Flaky<'a> {
    inner: SandboxSite<'a>,
    origin: String,
    decoys: AtomicUsize,
}

#[async_trait]
impl Resettable for Flaky<'_> {
    async fn reset(&self) -> Result<Observation, TreeError> {
        self.inner.reset().await
    }

    async fn act(&self, action: &Action) -> Result<Observation, TreeError> {
        if action.to_string().contains("Sonique") && self.decoys.fetch_add(1, Ordering::SeqCst) == 1
        {
            let elsewhere = Action::Goto {
                url: format!("{}category/shoes", self.origin),
            };
            return self.inner.act(&elsewhere).await;
        }
        self.inner.act(action).await
    }
}

/// The decoy's results look worse (0.25) than the root's other child's
/// level start, so the search tries the other branch (0) before coming back.
fn diverging_value(r: &ScriptedRequest) -> Vec<String> {
    let page = title(r).to_lowercase();
    let n = r.n.max(1) as usize;
    let (a, b) = if page.starts_with("voltra portable charger") {
        (judgement("success", "yes"), judgement("success", "yes"))
    } else if page.contains("results") && page.contains("sonique") {
        (judgement("failure", "yes"), judgement("failure", "no"))
    } else {
        (judgement("failure", "no"), judgement("failure", "no"))
    };
    (0..n)
        .map(|i| if i % 2 == 0 { a.clone() } else { b.clone() })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_replay_that_diverges_drops_its_branch() {
    let s = setup(
        Script::new()
            .rule(Rule::role("policy").reply_with(policy))
            .rule(Rule::role("reward").reply_with(diverging_value)),
    )
    .await;
    let site = Flaky {
        inner: SandboxSite::new(&s.browser, s.shop.url()).unwrap(),
        origin: s.shop.url().to_string(),
        decoys: AtomicUsize::new(0),
    };
    let roles = roles(&s.server);
    let t = task(
        "Find the page of the Voltra Portable Charger",
        Some(TaskType::Navigation),
    );
    let (outcome, events) = run(&site, &roles, &t, settings(20, 10)).await;

    let diverged: Vec<(usize, String)> = events
        .iter()
        .filter_map(|e| match e {
            PlanEvent::Tree {
                event: TreeEvent::Diverged { node, reached, .. },
            } => Some((*node, reached.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(diverged.len(), 1, "{events:#?}");
    assert!(diverged[0].1.contains("/category/shoes"), "{diverged:?}");
    assert_eq!(outcome.stats.diverged, 1);
    // The decoy's product, queued under the diverged node, was never
    // executed or valued; the other branch still reached the goal.
    let values = valued(&events);
    assert!(
        !values
            .iter()
            .any(|(_, a, _)| a.len() == 2 && a[0].contains("Sonique")),
        "{values:#?}"
    );
    assert_eq!(outcome.status, TreeStatus::Solved, "{outcome:#?}");
    let record = TreeRecord::from_events(&events).unwrap();
    let dropped = record.searches[0]
        .nodes
        .iter()
        .find(|n| n.id == diverged[0].0)
        .unwrap();
    assert_eq!(dropped.state, NodeState::Dropped);
    assert!(
        record
            .text()
            .join("\n")
            .contains("dropped: the replay reached")
    );
    s.end().await;
}

/// The search executes with no one to ask, so it acts as `auto` would: proposals the
/// gate refuses outright (a local file, a browser page, another site) are skipped and
/// recorded, never executed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tree_search_skips_what_the_gate_refuses_under_auto() {
    let refused = [
        "goto [file:///etc/passwd]",
        "goto [chrome://settings]",
        "goto [https://elsewhere.example/]",
    ];
    let s = setup(
        Script::new()
            .rule(Rule::role("policy").reply_with(move |r: &ScriptedRequest| {
                let n = r.n.max(1) as usize;
                (0..n).map(|i| answer(refused[i % 3])).collect()
            }))
            .rule(Rule::role("reward").reply_with(|r: &ScriptedRequest| {
                vec![judgement("failure", "no"); r.n.max(1) as usize]
            })),
    )
    .await;
    let site = SandboxSite::new(&s.browser, s.shop.url()).unwrap();
    let mut few = settings(4, 3);
    few.branching = 3;
    let (outcome, events) = run(
        &site,
        &roles(&s.server),
        &task("Open the settings", None),
        few,
    )
    .await;

    let refusals: Vec<String> = events
        .iter()
        .filter_map(|e| match e {
            PlanEvent::Tree {
                event: TreeEvent::Expanded { refused, .. },
            } => Some(refused.iter().map(|r| r.action.clone())),
            _ => None,
        })
        .flatten()
        .collect();
    assert_eq!(refusals.len(), 3, "{events:#?}");
    for url in [
        "file:///etc/passwd",
        "chrome://settings",
        "elsewhere.example",
    ] {
        assert!(refusals.iter().any(|a| a.contains(url)), "{refusals:?}");
    }
    assert!(valued(&events).is_empty(), "nothing executed or valued");
    assert_eq!(outcome.status, TreeStatus::NoProgress);
    assert_eq!(outcome.steps, 0);
    let (page, _) = s.browser.observe(Default::default()).await.unwrap();
    assert!(page.url.starts_with(s.shop.url()), "{}", page.url);
    s.end().await;
}

fn dreamscope(dir: &std::path::Path) -> std::process::Command {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_dreamscope"));
    cmd.env("XDG_STATE_HOME", dir.join("state"))
        .env_remove("OPENAI_API_KEY");
    cmd
}

/// `run --planner tree` on the sandbox is a session: `replay --no-tui`
/// prints its searched tree and summary, the HTML report includes the tree,
/// and the inspector shows it (in tmux, when tmux is there).
#[test]
fn a_tree_run_is_a_session_that_replays_exports_and_opens_in_the_inspector() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let server = runtime
        .block_on(ScriptedServer::start(shop_script()))
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\n",
            server.base_url()
        ),
    )
    .unwrap();
    let sessions = dir.path().join("sessions");
    let out = dreamscope(dir.path())
        .args([
            "run",
            "--site",
            "shop",
            "--planner",
            "tree",
            "--task",
            "Find the page of the Voltra Portable Charger",
            "--task-kind",
            "navigation",
            "--tree-branching",
            "2",
            "--value-samples",
            "2",
            "--no-tui",
        ])
        .arg("--models")
        .arg(&models)
        .arg("--session-dir")
        .arg(&sessions)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let summary: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(summary["status"], "stopped", "{summary}");
    assert_eq!(summary["steps"], 2, "{summary}");
    assert!(
        summary["llm"]["requests"].as_u64().unwrap() > 0,
        "{summary}"
    );
    assert!(stderr.contains("committed"), "{stderr}");
    let session = summary["session"].as_str().unwrap().to_string();

    let replay = dreamscope(dir.path())
        .args(["replay", "--no-tui", &session])
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let text = String::from_utf8_lossy(&replay.stdout);
    assert!(text.contains("task type: navigation (given)"), "{text}");
    assert!(
        text.contains("search 1 after 0 committed action(s): 4 valued"),
        "{text}"
    );
    assert!(
        text.contains("* click ["),
        "the committed path is marked: {text}"
    );
    assert!(
        text.contains("queued at"),
        "never-valued nodes are shown: {text}"
    );
    assert!(
        text.contains("ended solved after 2 executed action(s)"),
        "{text}"
    );
    let replayed: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(replayed["status"], "stopped");

    let html = dir.path().join("tree.html");
    let export = dreamscope(dir.path())
        .args(["export", &session, "--format", "html", "--output"])
        .arg(&html)
        .output()
        .unwrap();
    assert!(
        export.status.success(),
        "{}",
        String::from_utf8_lossy(&export.stderr)
    );
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(
        page.contains("<h2>Tree search</h2>") && page.contains("class=\"chosen\""),
        "{page}"
    );
    assert!(
        !page.contains("did not finish"),
        "no planning steps for a tree run"
    );

    if common::tmux::Tmux::available_or_skip() {
        let script = common::tmux::script(dir.path(), &format!("replay '{session}'"));
        let tmux = common::tmux::Tmux::start("tree", 140, 40, &script);
        let screen = tmux.wait_text("q quit", Duration::from_secs(20));
        assert!(screen.contains("search 1 after 0 committed"), "{screen}");
        assert!(screen.contains("* = committed"), "{screen}");
        tmux.keys(&["G"]);
        tmux.wait_text("ended solved", Duration::from_secs(10));
        tmux.keys(&["q"]);
        tmux.wait_text("exit=0", Duration::from_secs(10));
    }
    runtime.block_on(server.shutdown());
}

#[test]
fn tree_search_refuses_a_site_it_cannot_reset() {
    let dir = tempfile::tempdir().unwrap();
    let out = dreamscope(dir.path())
        .args([
            "run",
            "--url",
            "http://127.0.0.1:9/",
            "--planner",
            "tree",
            "--task",
            "Open the settings",
            "--offline",
            "--no-tui",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("only on a site it can reset") && stderr.contains("--reset-command CMD"),
        "{stderr}"
    );
}

/// Off the sandbox, `--reset-command` is what puts the site back: the
/// search runs it on every reset (here it only counts them).
#[test]
fn off_the_sandbox_the_reset_command_is_run_on_every_reset() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let fixtures = runtime.block_on(common::fixture_server());
    let dir = tempfile::tempdir().unwrap();
    let resets = dir.path().join("resets");
    let out = dreamscope(dir.path())
        .args([
            "run",
            "--url",
            &fixtures.url("/fixtures/chain.html"),
            "--planner",
            "tree",
            "--task",
            "Follow the chain to the next page",
            "--offline",
            "--no-tui",
            "--tree-budget",
            "2",
            "--max-steps",
            "1",
            "--reset-command",
        ])
        .arg(format!("echo reset >> '{}'", resets.display()))
        .arg("--session-dir")
        .arg(dir.path().join("sessions"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(2), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().last().unwrap())
            .unwrap_or_else(|e| panic!("{e}: {stderr}"));
    assert!(summary["session"].is_string(), "{summary}");
    let count = std::fs::read_to_string(&resets)
        .unwrap_or_default()
        .lines()
        .count();
    assert!(
        count >= 1,
        "the command ran on each reset: {count}; {stderr}"
    );
}

/// The id of the first element of `role` named `name` on `obs`.
fn element(obs: &Observation, role: &str, name: &str) -> dreamscope::domain::ElementId {
    obs.elements
        .iter()
        .find(|e| e.role == role && e.name.starts_with(name))
        .and_then(|e| e.id)
        .unwrap_or_else(|| panic!("no {role} {name:?} on {obs:#?}"))
}

/// A branch that leaves a confirm open, or a page that asks before it is
/// left, does not break the next reset: the confirm is dismissed (nothing
/// deleted), the reset's own navigation leaves the page with unsaved text.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reset_answers_the_dialogs_a_branch_left_open() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let browser = common::launch().await;
    let start = format!("{}__lab/dialogs/listing", shop.url());
    let site = SandboxSite::new(&browser, &start).unwrap();

    let listing = site.reset().await.unwrap();
    let down = element(&listing, "button", "Take down");
    let held = site.act(&Action::Click { id: down }).await.unwrap();
    assert!(held.dialog.is_some(), "the confirm is open: {held:#?}");
    let back = site.reset().await.unwrap();
    assert_eq!(back.url, start);
    assert!(back.dialog.is_none(), "{back:#?}");
    assert!(
        back.elements
            .iter()
            .any(|e| e.name.starts_with("Take down")),
        "the listing was kept: {back:#?}"
    );

    let draft = site
        .act(&Action::Goto {
            url: format!("{}__lab/dialogs/draft", shop.url()),
        })
        .await
        .unwrap();
    let message = element(&draft, "textbox", "Message");
    site.act(&Action::Type {
        id: message,
        text: "an unsent note".into(),
        enter: false,
    })
    .await
    .unwrap();
    let back = site.reset().await.unwrap();
    assert_eq!(back.url, start, "the reset left the draft: {back:#?}");
    assert!(back.dialog.is_none(), "{back:#?}");
    let _ = browser.close().await;
    shop.shutdown().await;
}
