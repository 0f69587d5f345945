//! The tree-search baseline on the real sandbox shop in a real Chromium,
//! with the models replaced by the scripted server on loopback: the value
//! function prefers a decoy branch, so the search must back off it, reset
//! the site and replay the other prefix to reach the goal.

mod common;

use std::time::Duration;

use dreamscope::browser::Browser;
use dreamscope::llm::scripted::{Rule, Script, ScriptedRequest, ScriptedServer};
use dreamscope::planner::Roles;
use dreamscope::planner::tree::{TreeSettings, tree_search};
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tree_search_backtracks_from_a_promising_dead_end_by_reset_and_replay() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply_with(policy))
            .rule(Rule::role("reward").reply_with(value)),
    )
    .await
    .unwrap();
    let browser = common::launch().await;
    let site = SandboxSite::new(&browser, shop.url()).unwrap();
    let settings = TreeSettings {
        branching: 2,
        max_depth: 3,
        budget: 12,
        proposals: 6,
        value_samples: 2,
    };
    let roles = roles(&server);
    let outcome = tree_search(
        &site,
        &roles,
        "Find the page of the Voltra Portable Charger",
        settings,
    )
    .await
    .unwrap();

    assert!(outcome.solved, "{outcome:#?}");
    assert_eq!(outcome.best.len(), 2, "{:?}", outcome.best);
    assert!(
        outcome.best[0].contains("Voltra Portable Charger"),
        "{:?}",
        outcome.best
    );
    assert!(outcome.best[1].starts_with("click"), "{:?}", outcome.best);
    assert_eq!(outcome.best_value, Some(1.0));
    // The decoy was explored first, down to its dead end, before the search
    // went back: a reset and a replay of the other prefix.
    let position = |f: &dyn Fn(&str) -> bool| {
        outcome
            .nodes
            .iter()
            .position(|n| n.actions.len() == 2 && f(&n.actions[0]))
            .unwrap_or_else(|| panic!("{:#?}", outcome.nodes))
    };
    let dead_end = position(&|a: &str| a.contains("Sonique"));
    let goal = position(&|a: &str| a.contains("Voltra"));
    assert!(dead_end < goal, "{:#?}", outcome.nodes);
    assert_eq!(outcome.nodes[dead_end].value, Some(0.0));
    assert!(
        outcome.resets >= 3,
        "root, the second child, the backtrack: {}",
        outcome.resets
    );
    // The browser is left on the goal page, and the site was really reset:
    // the search's own typing left no trace in its state.
    let (page, _) = browser.observe(Default::default()).await.unwrap();
    assert!(
        page.title.starts_with("Voltra Portable Charger"),
        "{}",
        page.title
    );
    assert!(outcome.calls.iter().any(|c| c.role == "reward"));
    let _ = browser.close().await;
    server.shutdown().await;
    shop.shutdown().await;
}

/// The search executes with no one to ask, so it acts as `auto` would: proposals the
/// gate refuses outright (a local file, a browser page, another site) are skipped and
/// recorded, never executed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tree_search_skips_what_the_gate_refuses_under_auto() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let refused = [
        "goto [file:///etc/passwd]",
        "goto [chrome://settings]",
        "goto [https://elsewhere.example/]",
    ];
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply_with(move |r: &ScriptedRequest| {
                let n = r.n.max(1) as usize;
                (0..n).map(|i| answer(refused[i % 3])).collect()
            }))
            .rule(Rule::role("reward").reply_with(|r: &ScriptedRequest| {
                vec![judgement("failure", "no"); r.n.max(1) as usize]
            })),
    )
    .await
    .unwrap();
    let browser = common::launch().await;
    let site = SandboxSite::new(&browser, shop.url()).unwrap();
    let settings = TreeSettings {
        branching: 3,
        max_depth: 1,
        budget: 4,
        proposals: 3,
        value_samples: 1,
    };
    let outcome = tree_search(&site, &roles(&server), "Open the settings", settings)
        .await
        .unwrap();

    let skipped: Vec<&str> = outcome
        .skipped
        .iter()
        .map(|s| s.actions[0].as_str())
        .collect();
    assert_eq!(skipped.len(), 3, "{outcome:#?}");
    for url in [
        "file:///etc/passwd",
        "chrome://settings",
        "elsewhere.example",
    ] {
        assert!(skipped.iter().any(|a| a.contains(url)), "{skipped:?}");
    }
    assert_eq!(outcome.actions_executed, 0, "{outcome:#?}");
    assert_eq!(
        outcome.nodes.len(),
        1,
        "only the root: {:#?}",
        outcome.nodes
    );
    let (page, _) = browser.observe(Default::default()).await.unwrap();
    assert!(page.url.starts_with(shop.url()), "{}", page.url);
    let _ = browser.close().await;
    server.shutdown().await;
    shop.shutdown().await;
}
