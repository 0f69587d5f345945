//! Performance budgets (ARCHITECTURE.md, Budgets), measured (never asserted): prints tables.
//!
//! `cargo bench --bench perf` runs every section; `cargo bench --bench perf -- observe`
//! runs one. Sections:
//! - `observe`: elements + screenshot over ../shared/pages (needs Chromium).
//! - `plan`: one dreamer step (K=5, S=3, N=10; H=1, H=2, and deepening H=1 to 2
//!   with `expand_depth`) against the scripted OpenAI-compatible server, every
//!   model call answered after 200 ms: wall time vs the critical path, planner
//!   CPU per step (at 0 ms), screenshots sent vs the reference schedule, and
//!   the world-model and reward input that lies in a shared prefix. No browser.
//! - `replay`: load and replay of a generated 1,000-step session.
//! - `frame`: one inspector frame with 5,000 elements and 50 candidates.
//! - `act`: act + settle (`Browser::execute`) over ordinary actions on the sandbox
//!   sites and on the saved pages, with the default quiet period and with the old
//!   fixed 300 ms one (needs Chromium).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use dreamscope::browser::{Browser, BrowserOptions, CdpBrowser, ObserveOptions};
use dreamscope::domain::{Element, ElementId, Observation, Rect, Tab};
use dreamscope::llm::limits::DEFAULT_CONCURRENCY;
use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::llm::{OpenAiCompatible, OpenAiConfig, Png};
use dreamscope::planner::llm_roles::{LlmPolicy, LlmRefiner, LlmReward, LlmRole, LlmWorldModel};
use dreamscope::planner::prompts::Prompts;
use dreamscope::planner::{
    RoleDescriptions, Roles, Settings, StepContext, expand_depth, plan_step,
};

fn pages_dir() -> PathBuf {
    std::env::var_os("DREAMSCOPE_PAGES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/pages"))
}

fn percentile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    // Nearest rank: the smallest value with at least p of the samples at or below it.
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Observation of every saved page, the browser already running and the
/// page loaded: only `observe` (one extraction + one screenshot) is timed.
async fn observe_bench(repeats: usize) -> Result<(), Box<dyn std::error::Error>> {
    let dir = pages_dir();
    let mut pages: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{}: {e} (set DREAMSCOPE_PAGES)", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "html"))
        .collect();
    pages.sort();
    let browser = CdpBrowser::launch(&BrowserOptions {
        local_only: true,
        navigation_timeout: Duration::from_secs(5),
        ..BrowserOptions::default()
    })
    .await?;
    println!(
        "observe: {} pages x {repeats} observations, {}",
        pages.len(),
        browser.version().await?
    );
    println!(
        "{:<24} {:>6} {:>9} {:>9} {:>9} {:>9}",
        "page", "elems", "extract", "shot", "total", "max"
    );
    let mut all = Vec::new();
    let mut extract_all = Vec::new();
    let mut shot_all = Vec::new();
    for page in &pages {
        let url = url::Url::from_file_path(page.canonicalize()?).map_err(|()| "bad path")?;
        browser.goto(url.as_str()).await?;
        let mut totals = Vec::new();
        let mut elems = 0;
        let (mut ex, mut sh) = (Vec::new(), Vec::new());
        for _ in 0..repeats {
            let (obs, t) = browser.observe(ObserveOptions::with_screenshot()).await?;
            elems = obs.elements.len();
            totals.push(t.total);
            ex.push(t.extract);
            sh.push(t.screenshot);
        }
        totals.sort_unstable();
        ex.sort_unstable();
        sh.sort_unstable();
        let name = page
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        println!(
            "{:<24} {:>6} {:>7}ms {:>7}ms {:>7}ms {:>7}ms",
            name,
            elems,
            percentile(&ex, 50.0),
            percentile(&sh, 50.0),
            percentile(&totals, 50.0),
            totals.last().copied().unwrap_or(0)
        );
        all.extend(totals);
        extract_all.extend(ex);
        shot_all.extend(sh);
    }
    browser.close().await?;
    for v in [&mut all, &mut extract_all, &mut shot_all] {
        v.sort_unstable();
    }
    println!();
    println!("{:<10} {:>6} {:>6} {:>6}", "", "p50", "p95", "max");
    for (label, v) in [
        ("extract", &extract_all),
        ("screenshot", &shot_all),
        ("total", &all),
    ] {
        println!(
            "{:<10} {:>4}ms {:>4}ms {:>4}ms",
            label,
            percentile(v, 50.0),
            percentile(v, 95.0),
            v.last().copied().unwrap_or(0)
        );
    }
    println!("budget: total p95 <= 100 ms");
    Ok(())
}

// ---------------------------------------------------------------------------
// plan: one WebDreamer step against the scripted OpenAI-compatible server.
// ---------------------------------------------------------------------------

/// Every model call of the `plan` section takes this long.
const LATENCY: Duration = Duration::from_millis(200);

/// Interactive elements and static text on the benchmark page.
const ELEMENTS: u32 = 150;

/// Bytes of the fake screenshot (incompressible, like a real PNG).
const SCREENSHOT_BYTES: usize = 100 * 1024;

fn plan_roles(server: &ScriptedServer) -> Roles {
    let mut config = OpenAiConfig::new(server.base_url(), "scripted");
    config.timeout = Duration::from_secs(30);
    config.max_retries = 0;
    let model = Arc::new(OpenAiCompatible::new(config).expect("a valid model config"));
    let role = LlmRole::new(model, Arc::new(Prompts::default()));
    Roles {
        policy: Arc::new(LlmPolicy(role.clone())),
        refiner: Arc::new(LlmRefiner(role.clone())),
        world_model: Arc::new(LlmWorldModel(role.clone())),
        reward: Arc::new(LlmReward(role.clone())),
        judge: Arc::new(dreamscope::judge::LlmJudge::new(role)),
        describe: RoleDescriptions::default(),
        som: false,
    }
}

/// A shop page of `ELEMENTS` lines (links, buttons, fields, text) and a
/// screenshot of `SCREENSHOT_BYTES`.
fn plan_context() -> StepContext {
    let mut rng = fastrand::Rng::with_seed(7);
    let elements = (0..ELEMENTS)
        .map(|i| {
            let (role, name) = match i % 6 {
                0 => ("link", format!("Category {i}: hats, caps and beanies")),
                1 => ("button", format!("Add item {i} to cart")),
                2 => ("textbox", format!("Search field {i}")),
                3 => (
                    "StaticText",
                    format!("Product {i} - wool, one size, 19.99 USD"),
                ),
                4 => ("link", format!("Product {i} details and reviews")),
                _ => ("checkbox", format!("Filter {i}: in stock only")),
            };
            Element {
                id: (role != "StaticText").then_some(ElementId(i + 1)),
                role: role.into(),
                name,
                bbox: Rect {
                    x: f64::from(i % 4) * 300.0,
                    y: f64::from(i / 4) * 24.0,
                    width: 280.0,
                    height: 20.0,
                },
                ..Element::default()
            }
        })
        .collect();
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend((png.len()..SCREENSHOT_BYTES).map(|_| rng.u8(..)));
    StepContext {
        task: "Find a red wool hat under 25 USD and add it to the cart".into(),
        observation: Arc::new(Observation {
            url: "http://shop.example/hats?page=1".into(),
            title: "Hats - Example Shop".into(),
            tabs: vec![Tab {
                index: 0,
                url: "http://shop.example/hats?page=1".into(),
                title: "Hats - Example Shop".into(),
                active: true,
            }],
            elements,
            ..Observation::default()
        }),
        screenshot: Some(Png(Arc::new(png))),
        history: vec!["click [1]".into(), "type [3] [red wool hat] [1]".into()],
        task_images: Arc::default(),
    }
}

fn policy_answer(action: &str) -> String {
    format!(
        "The page lists hats; the objective needs a red wool one. In summary, the next action I will perform is ```{action}```"
    )
}

/// FNV-1a, to derive scripted answers from the request they answer.
fn fnv(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Proposals spread over seven actions (so K = 5 survive), a refiner that
/// keeps everything, a world model whose S samples differ from each other
/// (`distinct`, as sampling at temperature 1 does) or repeat, and rewards in
/// the contract's format. Every answer comes after `latency`.
fn plan_script(latency: Duration, distinct: bool) -> Script {
    const PROPOSED: [(&str, usize); 7] = [
        ("click [5]", 6),
        ("click [11]", 4),
        ("type [3] [red wool hat] [1]", 3),
        ("click [2]", 3),
        ("scroll [down]", 2),
        ("click [17]", 1),
        ("go_back", 1),
    ];
    Script::new()
        .rule(
            Rule::role("policy")
                .reply_with(|r| {
                    if r.text.contains("IMAGINED SO FAR") {
                        // The imagined policy: an action that depends on the chain.
                        let id = 1 + fnv(&r.text) % u64::from(ELEMENTS);
                        vec![policy_answer(&format!("click [{id}]")); r.n as usize]
                    } else {
                        PROPOSED
                            .iter()
                            .flat_map(|&(a, k)| std::iter::repeat_n(policy_answer(a), k))
                            .cycle()
                            .take(r.n as usize)
                            .collect()
                    }
                })
                .latency(latency),
        )
        .rule(
            Rule::role("refiner")
                .reply_with(|_| {
                    vec![
                        "0: plausible\n1: plausible\n2: plausible\n3: plausible\n4: plausible\nSelected actions: 0;1;2;3;4"
                            .to_string(),
                    ]
                })
                .latency(latency),
        )
        .rule(
            Rule::role("world_model")
                .reply_with(move |r| {
                    let h = fnv(&r.text) % 1000;
                    (0..r.n)
                        .map(|i| {
                            let variant = if distinct { i } else { 0 };
                            format!(
                                "State changes: a product page opens (page {h}, variant {variant}) showing a red wool hat for 19.99 USD, \
                                 an Add to cart button and three reviews; the search field and the category list disappear."
                            )
                        })
                        .collect()
                })
                .latency(latency),
        )
        .rule(
            Rule::role("reward")
                .reply_with(|r| {
                    (0..r.n)
                        .map(|i| {
                            let (status, track) = match i % 3 {
                                0 => ("success", "yes"),
                                1 => ("failure", "yes"),
                                _ => ("failure", "no"),
                            };
                            format!(
                                "Thoughts: the imagined page shows a red wool hat under 25 USD.\nStatus: \"{status}\"\nOn the right track to success: \"{track}\""
                            )
                        })
                        .collect()
                })
                .latency(latency),
        )
}

/// One piece of a serialized request, in order: a message boundary (its
/// speaker), a text part, or an image (its data URL).
#[derive(PartialEq)]
enum Piece {
    Speaker(String),
    Text(String),
    Image(String),
}

fn pieces(body: &serde_json::Value) -> Vec<Piece> {
    let mut out = Vec::new();
    for m in body
        .get("messages")
        .and_then(|m| m.as_array())
        .into_iter()
        .flatten()
    {
        let speaker = m.get("role").and_then(|r| r.as_str()).unwrap_or_default();
        out.push(Piece::Speaker(speaker.to_string()));
        match m.get("content") {
            Some(serde_json::Value::String(s)) => out.push(Piece::Text(s.clone())),
            Some(serde_json::Value::Array(parts)) => {
                for p in parts {
                    if let Some(t) = p.get("text").and_then(|t| t.as_str()) {
                        out.push(Piece::Text(t.to_string()));
                    } else if let Some(u) = p.pointer("/image_url/url").and_then(|u| u.as_str()) {
                        out.push(Piece::Image(u.to_string()));
                    }
                }
            }
            _ => {}
        }
    }
    out
}

/// Text characters of a request.
fn text_chars(p: &[Piece]) -> usize {
    p.iter()
        .map(|x| match x {
            Piece::Text(t) => t.chars().count(),
            _ => 0,
        })
        .sum()
}

/// Text characters of `a` in a prefix it shares with `b`: pieces must match
/// in order (an image only if it is the same image); the first differing
/// text piece contributes its common leading characters.
fn shared_prefix(a: &[Piece], b: &[Piece]) -> usize {
    let mut chars = 0;
    for (x, y) in a.iter().zip(b) {
        match (x, y) {
            _ if x == y => {
                if let Piece::Text(t) = x {
                    chars += t.chars().count();
                }
            }
            (Piece::Text(s), Piece::Text(t)) => {
                chars += s.chars().zip(t.chars()).take_while(|(c, d)| c == d).count();
                break;
            }
            _ => break,
        }
    }
    chars
}

/// What one step (or one expansion) cost, from the server's log.
#[derive(Default)]
struct StepCost {
    wall: Duration,
    requests: usize,
    images: usize,
    /// World-model and reward input characters, and those in a shared prefix.
    wm_reward_chars: usize,
    shared_chars: usize,
    max_in_flight: usize,
}

/// Reads the requests from `from` on; earlier ones count as earlier requests
/// of the step for the shared prefix.
fn step_cost(server: &ScriptedServer, from: usize, wall: Duration) -> StepCost {
    let requests = server.requests();
    let all: Vec<Vec<Piece>> = requests.iter().map(|r| pieces(&r.body)).collect();
    let mut cost = StepCost {
        wall,
        max_in_flight: server.max_in_flight(),
        ..StepCost::default()
    };
    for (i, r) in requests.iter().enumerate().skip(from) {
        cost.requests += 1;
        cost.images += r.images;
        if matches!(r.role.as_deref(), Some("world_model" | "reward")) {
            cost.wm_reward_chars += text_chars(&all[i]);
            cost.shared_chars += all[..i]
                .iter()
                .map(|earlier| shared_prefix(&all[i], earlier))
                .max()
                .unwrap_or(0);
        }
    }
    cost
}

/// CPU time of this process's threads in nanoseconds (per-thread
/// `schedstat`; threads that exited are not counted): ours, and the scripted
/// server's (its runtime's threads are named `SERVER_THREADS`).
fn cpu_ns() -> (u64, u64) {
    let (mut ours, mut server) = (0, 0);
    for t in std::fs::read_dir("/proc/self/task")
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
    {
        let comm = std::fs::read_to_string(t.path().join("comm")).unwrap_or_default();
        let ns = std::fs::read_to_string(t.path().join("schedstat"))
            .ok()
            .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
            .unwrap_or(0);
        if comm.trim().starts_with(SERVER_THREADS) {
            server += ns;
        } else {
            ours += ns;
        }
    }
    (ours, server)
}

const SERVER_THREADS: &str = "scripted-srv";

#[derive(Clone, Copy)]
enum Shape {
    /// plan_step at this H.
    Step(u32),
    /// plan_step at H = 1, then expand_depth to H = 2 (only the expansion measured).
    Expand,
}

impl Shape {
    fn label(self) -> String {
        match self {
            Shape::Step(h) => format!("H={h}"),
            Shape::Expand => "H=1->2 expand".into(),
        }
    }

    /// Model calls one after another on the longest chain (the step-time budget):
    /// propose, refine, H world-model calls, H-1 imagined proposals, score.
    fn chained_calls(self) -> u32 {
        match self {
            Shape::Step(h) => 2 + h + (h - 1) + 1,
            // One imagined proposal, one world-model call, one score.
            Shape::Expand => 3,
        }
    }

    /// Screenshots of the reference schedule: one request per trajectory
    /// step (world model, imagined proposal) and per scored trajectory, each
    /// with the screenshot, plus propose and refine.
    fn reference_images(self, s: &Settings) -> usize {
        let ks = s.candidates * s.sims as usize;
        match self {
            Shape::Step(h) => {
                let h = h as usize;
                ks * h + ks * (h - 1) + ks + 2
            }
            Shape::Expand => 3 * ks,
        }
    }
}

/// Runs one measured step on `server`; the planner's work runs on the
/// current runtime.
async fn one_step(
    server: &ScriptedServer,
    shape: Shape,
    ctx: &StepContext,
) -> (StepCost, (u64, u64)) {
    let roles = plan_roles(server);
    let mut settings = Settings::default();
    match shape {
        Shape::Step(h) => {
            settings.horizon = h;
            let cpu = cpu_ns();
            let started = Instant::now();
            let plan =
                plan_step(&roles, &settings, ctx, dreamscope::planner::Emitter::none()).await;
            let wall = started.elapsed();
            let cpu = since(cpu);
            check_plan(plan.as_ref().ok());
            (step_cost(server, 0, wall), cpu)
        }
        Shape::Expand => {
            let mut plan = plan_step(&roles, &settings, ctx, dreamscope::planner::Emitter::none())
                .await
                .expect("the H = 1 step plans");
            let from = server.requests().len();
            let cpu = cpu_ns();
            let started = Instant::now();
            expand_depth(
                &roles,
                &settings,
                ctx,
                &mut plan,
                None,
                dreamscope::planner::Emitter::none(),
            )
            .await;
            let wall = started.elapsed();
            let cpu = since(cpu);
            check_plan(Some(&plan));
            (step_cost(server, from, wall), cpu)
        }
    }
}

fn since((ours, server): (u64, u64)) -> (u64, u64) {
    let (o, s) = cpu_ns();
    (o.saturating_sub(ours), s.saturating_sub(server))
}

/// A benchmark of a planner that silently failed would measure nothing.
fn check_plan(plan: Option<&dreamscope::planner::StepPlan>) {
    let plan = plan.expect("the step plans");
    let scored = plan
        .candidates
        .iter()
        .filter(|c| c.value().is_some())
        .count();
    assert_eq!(scored, 5, "every candidate is simulated and scored");
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

/// Wall time, screenshots and shared prefix at `LATENCY`; CPU at zero latency.
fn plan_bench(
    planner: &tokio::runtime::Runtime,
    repeats: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let server_rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name(SERVER_THREADS)
        .enable_all()
        .build()?;
    let settings = Settings::default();
    let ctx = plan_context();
    println!(
        "plan: dreamer, K={} S={} N={}, every model call {} ms, {} elements, {} KB screenshot, {repeats} repeats (CPU: {} at 0 ms)",
        settings.candidates,
        settings.sims,
        settings.samples,
        LATENCY.as_millis(),
        ELEMENTS,
        SCREENSHOT_BYTES / 1024,
        repeats * 4,
    );
    println!(
        "{:<15} {:<8} {:>8} {:>8} {:>6} {:>5} {:>6} {:>5} {:>6} {:>7} {:>8} {:>8} {:>8}",
        "shape",
        "samples",
        "wall",
        "critical",
        "ratio",
        "reqs",
        "images",
        "ref",
        "img%",
        "prefix%",
        "cpu/step",
        "srv cpu",
        "inflight"
    );
    for shape in [Shape::Step(1), Shape::Step(2), Shape::Expand] {
        for distinct in [true, false] {
            let mut walls = Vec::new();
            let mut last = StepCost::default();
            let mut in_flight = 0;
            for _ in 0..repeats {
                let server =
                    server_rt.block_on(ScriptedServer::start(plan_script(LATENCY, distinct)))?;
                let (cost, _) = planner.block_on(one_step(&server, shape, &ctx));
                walls.push(cost.wall.as_secs_f64() * 1000.0);
                in_flight = in_flight.max(cost.max_in_flight);
                last = cost;
                server_rt.block_on(server.shutdown());
            }
            // CPU with answers at once: only our own work takes time.
            let (mut cpus, mut server_cpus) = (Vec::new(), Vec::new());
            for _ in 0..repeats * 4 {
                let server = server_rt
                    .block_on(ScriptedServer::start(plan_script(Duration::ZERO, distinct)))?;
                let (_, (ours, theirs)) = planner.block_on(one_step(&server, shape, &ctx));
                cpus.push(ours as f64 / 1e6);
                server_cpus.push(theirs as f64 / 1e6);
                server_rt.block_on(server.shutdown());
            }
            let wall = mean(&walls);
            let critical = f64::from(shape.chained_calls()) * LATENCY.as_secs_f64() * 1000.0;
            let reference = shape.reference_images(&settings);
            println!(
                "{:<15} {:<8} {:>6.0}ms {:>6.0}ms {:>6.3} {:>5} {:>6} {:>5} {:>5.1}% {:>6.1}% {:>6.1}ms {:>6.1}ms {:>8}",
                shape.label(),
                if distinct { "distinct" } else { "repeated" },
                wall,
                critical,
                wall / critical,
                last.requests,
                last.images,
                reference,
                100.0 * last.images as f64 / reference as f64,
                100.0 * last.shared_chars as f64 / last.wm_reward_chars.max(1) as f64,
                mean(&cpus),
                mean(&server_cpus),
                in_flight,
            );
        }
    }
    println!(
        "critical = latency x (propose + refine + H world-model + (H-1) imagined proposals + score); \
         expand = latency x 3"
    );
    println!(
        "ref = K*S*H + K*S*(H-1) + K*S + 2 screenshots (expand: 3*K*S); prefix% = world-model and reward \
         text chars in a prefix shared with an earlier request of the step"
    );
    println!(
        "cpu/step = CPU of every thread but the scripted server's (HTTP client, JSON and base64 encoding included), \
         at 0 ms latency; srv cpu = the scripted server's threads, excluded"
    );
    println!(
        "budgets: ratio <= 1.15, cpu <= 20 ms, img% <= 70 %, prefix% >= 80 %; provider limit {DEFAULT_CONCURRENCY} in flight"
    );
    Ok(())
}

/// Replay of a generated 1,000-step session (budget: load ≤ 300 ms,
/// resident memory ≤ 150 MB). The session is written with the real
/// recorder; loading and replaying run in a fresh child process so its
/// VmHWM is the replay's alone.
fn replay_bench() -> Result<(), Box<dyn std::error::Error>> {
    use dreamscope::domain::diff::ObservationDiff;
    use dreamscope::domain::{
        Action, Candidate, DecidedBy, Element, ElementId, ImaginedStep, Observation, ScoreSample,
        Screenshot, TrajectoryState, Verdict,
    };
    use dreamscope::planner::CallRecord;
    use dreamscope::planner::PlanEvent;
    use dreamscope::planner::decide::Decision;
    use dreamscope::planner::report::{
        CandidateReport, Comparison, LlmTotals, RunStatus, RunSummary, StepReport, StepTiming,
        TrajectoryReport,
    };
    use dreamscope::session::{Recorder, Session};

    fn status_kb(field: &str) -> u64 {
        std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with(field))
                    .and_then(|l| l.split_whitespace().nth(1))
                    .and_then(|v| v.parse().ok())
            })
            .unwrap_or(0)
    }

    if let Ok(dir) = std::env::var("DREAMSCOPE_BENCH_REPLAY") {
        // The child: load, replay as `replay --no-tui` does, report.
        let started = std::time::Instant::now();
        let session = Session::open(std::path::Path::new(&dir))?;
        let load = started.elapsed();
        let mut sink = std::io::sink();
        let mut bytes = 0usize;
        for report in session.reports() {
            let line = serde_json::to_string(&report)?;
            bytes += line.len();
            std::io::Write::write_all(&mut sink, line.as_bytes())?;
        }
        let steps = session.steps().count();
        let total = started.elapsed();
        // The inspector's replay: what showing the last step costs (the
        // worst key press: every event before it is applied).
        let mut book = dreamscope::app::replay::ReplayIndex::new(session);
        let config = dreamscope::app::Config {
            task: "Buy the cheapest red running shoes in size 42".into(),
            gate: dreamscope::planner::gate::GateRules::for_start(
                dreamscope::planner::gate::Autonomy::Auto,
                "http://127.0.0.1:9/",
                &[],
            ),
            settings: dreamscope::planner::Settings::default(),
            models: Default::default(),
            keymap: Default::default(),
            read_only: true,
        };
        let shown = std::time::Instant::now();
        let last = book.last();
        let state = book.state_at(config.clone(), last, None, None);
        let last_step = shown.elapsed();
        let shown = std::time::Instant::now();
        let back = book.last() - 1;
        let state = book.state_at(config, back, None, Some(&state));
        let back_one = shown.elapsed();
        std::hint::black_box(&state);
        println!(
            "{} {} {} {} {} {} {} {}",
            load.as_micros(),
            total.as_micros(),
            status_kb("VmHWM:"),
            status_kb("VmRSS:"),
            steps,
            bytes,
            last_step.as_micros(),
            back_one.as_micros()
        );
        return Ok(());
    }

    let tmp = tempfile::tempdir()?;
    let dir = tmp.path().join("s");
    let meta = dreamscope::session::SessionMeta {
        format: dreamscope::session::FORMAT_VERSION,
        dreamscope: "bench".into(),
        created: "2025-01-01T00:00:00Z".into(),
        task: "Buy the cheapest red running shoes in size 42".into(),
        start_url: "http://127.0.0.1:9/".into(),
        settings: dreamscope::planner::Settings::default().into(),
        max_steps: 1000,
        autonomy: "auto".into(),
        models: Default::default(),
        offline: false,
        browser: None,
        note: None,
    };
    let mut rec = Recorder::create(&dir, &meta)?;
    // A page of 80 elements; 5 candidates x 3 trajectories x 10 samples; four
    // model calls with 3 KB prompts: about what a default dreamer step records.
    let obs = |step: u32| Observation {
        url: format!("http://127.0.0.1:9/page/{step}"),
        title: format!("Page {step}"),
        elements: (0..80)
            .map(|i| Element {
                id: (i % 4 != 0).then_some(ElementId(i)),
                role: if i % 4 == 0 { "StaticText" } else { "link" }.into(),
                name: format!("Element number {i} with a realistic name"),
                ..Element::default()
            })
            .collect(),
        screenshot: Some(Screenshot {
            png: vec![0x89; 64],
        }),
        ..Observation::default()
    };
    let sample = |i: usize| {
        ScoreSample {
        verdict: Some(if i.is_multiple_of(3) { Verdict::Success } else { Verdict::Failure }),
        on_track: Some(i.is_multiple_of(2)),
        reasoning: "The imagined page shows the product list filtered by colour; the next step is to pick a size.".into(),
        counts_zero: false,
    }
    };
    let change = "State changes: the page navigates to the product list filtered by red; a size selector appears; the cart count stays 0.".to_string();
    let prompt = "x".repeat(3000);
    for step in 1..=1000u32 {
        let actions: Vec<Action> = (1..=5)
            .map(|i| Action::Click { id: ElementId(i) })
            .collect();
        rec.record_at(
            step,
            &PlanEvent::Observed {
                step,
                observation: Box::new(obs(step)),
            },
        )?;
        for role in ["policy", "refiner", "world_model", "reward"] {
            rec.record_at(
                step,
                &PlanEvent::Call {
                    call: CallRecord {
                        role: role.into(),
                        model: "gpt-4o".into(),
                        prompt: prompt.clone(),
                        responses: vec![change.clone(); 3],
                        input_tokens: 1000,
                        output_tokens: 100,
                        cost_usd: Some(0.01),
                        requests: 1,
                        images: 1,
                        prompt_chars: 2000,
                        latency_ms: 800,
                        error: None,
                    },
                },
            )?;
        }
        let candidates: Vec<Candidate> = actions
            .iter()
            .enumerate()
            .map(|(i, a)| Candidate {
                action: a.clone(),
                count: 4,
                prior: 0.2,
                first_seen: i,
                refined_out: false,
                trajectories: Vec::new(),
                direct_samples: Vec::new(),
            })
            .collect();
        rec.record_at(
            step,
            &PlanEvent::Proposed {
                candidates,
                samples: 20,
                unreadable: 0,
            },
        )?;
        rec.record_at(
            step,
            &PlanEvent::Refined {
                kept: vec![0, 1, 2, 3, 4],
                readable: true,
            },
        )?;
        for (c, action) in actions.iter().enumerate() {
            for t in 0..3 {
                rec.record_at(
                    step,
                    &PlanEvent::Imagined {
                        candidate: c,
                        trajectory: t,
                        step: ImaginedStep {
                            action: Some(action.clone()),
                            said: None,
                            change: change.clone(),
                        },
                    },
                )?;
                rec.record_at(
                    step,
                    &PlanEvent::Scored {
                        candidate: c,
                        trajectory: Some(t),
                        samples: (0..10).map(sample).collect(),
                    },
                )?;
            }
        }
        rec.record_at(
            step,
            &PlanEvent::Chosen {
                chosen: 0,
                action: actions[0].clone(),
                decided_by: DecidedBy::Value,
                value: Some(0.6),
            },
        )?;
        rec.record_at(
            step,
            &PlanEvent::Decision {
                step,
                decision: Decision::Execute {
                    action: actions[0].clone(),
                    decided_by: DecidedBy::Value,
                    reason: "planner: highest value 0.60".into(),
                },
            },
        )?;
        rec.record_at(
            step,
            &PlanEvent::Executed {
                action: actions[0].clone(),
                error: None,
            },
        )?;
        rec.record_at(
            step + 1,
            &PlanEvent::Observed {
                step: step + 1,
                observation: Box::new(obs(step + 1)),
            },
        )?;
        let comparison = Comparison {
            predicted: vec![change.clone(); 3],
            actual: ObservationDiff {
                added: vec!["[link] [Size 42]".into(); 5],
                ..ObservationDiff::default()
            },
            unsupported: vec!["cart count".into()],
        };
        rec.record_at(
            step,
            &PlanEvent::Compared {
                comparison: comparison.clone(),
            },
        )?;
        let report = StepReport {
            step,
            url: format!("http://127.0.0.1:9/page/{step}"),
            candidates: actions
                .iter()
                .map(|a| CandidateReport {
                    action: a.clone(),
                    prior: 0.2,
                    count: 4,
                    value: Some(0.6),
                    refined_out: false,
                    trajectories: (0..3)
                        .map(|_| TrajectoryReport {
                            steps: vec![ImaginedStep {
                                action: Some(a.clone()),
                                said: None,
                                change: change.clone(),
                            }],
                            score: Some(0.6),
                            samples: (0..10).map(sample).collect(),
                            state: TrajectoryState::Scored,
                            error: None,
                        })
                        .collect(),
                    direct_samples: Vec::new(),
                })
                .collect(),
            chosen: Some(actions[0].clone()),
            target: None,
            decided_by: Some(DecidedBy::Value),
            gate: None,
            executed: true,
            error: None,
            timing_ms: StepTiming {
                observe: 50,
                plan: 3000,
                execute: 200,
            },
            comparison: Some(comparison),
            llm: LlmTotals::default(),
            llm_by_role: Default::default(),
        };
        rec.record_at(
            step,
            &PlanEvent::StepEnded {
                report: Box::new(report),
            },
        )?;
    }
    rec.record_at(
        1000,
        &PlanEvent::RunEnded {
            summary: RunSummary {
                blind_steps: 0,
                status: RunStatus::MaxSteps,
                steps: 1000,
                answer: None,
                session: None,
                llm: LlmTotals::default(),
                llm_by_role: Default::default(),
                error: None,
            },
        },
    )?;
    let events = rec.len();
    drop(rec);
    let size = std::fs::metadata(dir.join("events.jsonl"))?.len();
    let mut loads = Vec::new();
    let mut last = String::new();
    for _ in 0..5 {
        let out = std::process::Command::new(std::env::current_exe()?)
            .arg("replay")
            .env("DREAMSCOPE_BENCH_REPLAY", &dir)
            .output()?;
        last = String::from_utf8_lossy(&out.stdout).trim().to_string();
        let load: u64 = last
            .split(' ')
            .next()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
        loads.push(load);
    }
    loads.sort_unstable();
    let f: Vec<u64> = last.split(' ').filter_map(|v| v.parse().ok()).collect();
    println!(
        "replay: a 1,000-step session, {events} events, events.jsonl {:.1} MB",
        size as f64 / 1e6
    );
    println!(
        "  load (Session::open) over 5 runs: median {:.0} ms, max {:.0} ms (budget <= 300 ms)",
        loads[loads.len() / 2] as f64 / 1000.0,
        *loads.last().unwrap_or(&0) as f64 / 1000.0
    );
    if f.len() == 8 {
        println!(
            "  load + replay of every step: {:.0} ms; {} steps",
            f[1] as f64 / 1000.0,
            f[4]
        );
        println!(
            "  inspector: show the last step {:.0} ms, then one step back {:.0} ms",
            f[6] as f64 / 1000.0,
            f[7] as f64 / 1000.0
        );
        println!(
            "  VmHWM {:.1} MB, VmRSS {:.1} MB after all of it (budget <= 150 MB)",
            f[2] as f64 / 1024.0,
            f[3] as f64 / 1024.0
        );
    }
    Ok(())
}

/// One inspector frame (budget: <= 8 ms) with 5,000 elements and 50
/// candidates of 3 scored trajectories each, rendered into a TestBackend:
/// the whole view code, without the terminal's own output.
fn frame_bench(frames: usize) -> Result<(), Box<dyn std::error::Error>> {
    use dreamscope::app::{self, Keymap, Msg, State};
    use dreamscope::domain::{
        Action, Candidate, DecidedBy, Element, ElementId, ImaginedStep, Observation, ScoreSample,
        Screenshot, Trajectory, TrajectoryState, Verdict,
    };
    use dreamscope::planner::PlanEvent;
    use dreamscope::planner::gate::{Autonomy, GateRules};
    use dreamscope::tui::highlight::Highlighter;
    use dreamscope::tui::theme::Theme;
    use dreamscope::tui::view::{ViewContext, render};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use ratatui_textarea::{Input, Key};

    let elements: Vec<Element> = (0..5000u32)
        .map(|i| Element {
            id: (i % 3 != 0).then_some(ElementId(i)),
            role: if i % 3 == 0 { "StaticText" } else { "link" }.into(),
            name: format!("Product number {i} with a reasonably long accessible name"),
            ..Element::default()
        })
        .collect();
    let observation = Observation {
        url: "http://127.0.0.1:1/search?q=charger".into(),
        title: "Results · Marketly".into(),
        elements,
        screenshot: Some(Screenshot {
            png: dreamscope::app::picture::solid_png(1280, 720, [240, 240, 240]),
        }),
        ..Observation::default()
    };
    let sample = |i: u32| ScoreSample {
        verdict: Some(if i.is_multiple_of(2) {
            Verdict::Success
        } else {
            Verdict::Failure
        }),
        on_track: Some(i.is_multiple_of(3)),
        reasoning: format!("sample {i}: the imagined page shows what the task asks for"),
        counts_zero: false,
    };
    let candidates: Vec<Candidate> = (0..50u32)
        .map(|c| Candidate {
            action: Action::Click {
                id: ElementId(c * 97 + 1),
            },
            count: 50 - c,
            prior: f64::from(50 - c) / 1275.0,
            first_seen: c as usize,
            refined_out: c % 10 == 9,
            trajectories: (0..3)
                .map(|t| Trajectory {
                    steps: vec![ImaginedStep {
                        action: Some(Action::Click {
                            id: ElementId(c * 97 + 1),
                        }),
                        said: None,
                        change: format!("State changes: page {c}.{t} opens with \"Add to cart\""),
                    }],
                    samples: (0..10).map(|i| sample(c + t + i)).collect(),
                    state: TrajectoryState::Scored,
                    error: None,
                })
                .collect(),
            direct_samples: Vec::new(),
        })
        .collect();
    let config = app::Config {
        task: "Find the page of the Voltra Portable Charger".into(),
        gate: GateRules::for_start(Autonomy::Manual, "http://127.0.0.1:1/", &[]),
        settings: dreamscope::planner::Settings::default(),
        models: dreamscope::planner::RoleDescriptions::default(),
        keymap: Keymap::default(),
        read_only: false,
    };
    let mut state = State::new(config);
    for (step, event) in [
        PlanEvent::Observed {
            step: 1,
            observation: Box::new(observation),
        },
        PlanEvent::Proposed {
            candidates,
            samples: 100,
            unreadable: 0,
        },
        PlanEvent::Chosen {
            chosen: 0,
            action: Action::Click { id: ElementId(1) },
            decided_by: DecidedBy::Value,
            value: Some(0.7),
        },
    ]
    .into_iter()
    .map(|e| (1, e))
    {
        app::update(&mut state, Msg::Plan { step, event });
    }
    let (width, height) = (120, 40);
    app::update(&mut state, Msg::Resize { width, height });
    let theme = Theme::default();
    let highlighter = Highlighter::new(theme.syntax.as_deref());
    let look = ViewContext {
        theme: &theme,
        highlighter: &highlighter,
        images: false,
    };
    let mut terminal = Terminal::new(TestBackend::new(width, height))?;
    println!(
        "frame: {width}x{height}, 5000 elements, 50 candidates x 3 trajectories x 10 samples, {frames} frames"
    );
    println!("{:<28} {:>8} {:>8} {:>8}", "", "p50", "p95", "max");
    let key = |c: char| {
        Msg::Key(Input {
            key: Key::Char(c),
            ..Input::default()
        })
    };
    for (label, setup) in [
        ("elements + candidates", None),
        ("with the screenshot", Some('v')),
    ] {
        if let Some(c) = setup {
            app::update(&mut state, key(c));
        }
        let mut micros = Vec::with_capacity(frames);
        for i in 0..frames {
            // Move the selection each frame, so the element list follows it.
            app::update(&mut state, key(if i % 20 < 10 { 'j' } else { 'k' }));
            let started = std::time::Instant::now();
            terminal.draw(|f| render(f, &state, &look))?;
            micros.push(started.elapsed().as_micros() as u64);
        }
        micros.sort_unstable();
        let ms = |us: u64| format!("{:.2}ms", us as f64 / 1000.0);
        println!(
            "{label:<28} {:>8} {:>8} {:>8}",
            ms(percentile(&micros, 50.0)),
            ms(percentile(&micros, 95.0)),
            ms(micros.last().copied().unwrap_or(0))
        );
    }
    println!("budget: p95 <= 8 ms");
    Ok(())
}

// ---------------------------------------------------------------------------
// act: what one action costs, act + settle.
// ---------------------------------------------------------------------------

/// Times of `Browser::execute` in ms, how many ended at the deadline, and
/// how many failed (not timed; the first failure is kept to print).
#[derive(Default)]
struct ActTimes {
    ms: Vec<u64>,
    deadlines: usize,
    failed: usize,
    first_failure: Option<String>,
}

impl ActTimes {
    async fn time(
        &mut self,
        browser: &CdpBrowser,
        action: dreamscope::domain::Action,
    ) -> Result<(), Box<dyn std::error::Error>> {
        let started = Instant::now();
        let done = match browser.execute(&action).await {
            Ok(done) => done,
            Err(e) => {
                self.failed += 1;
                self.first_failure
                    .get_or_insert_with(|| format!("{action}: {e}"));
                return Ok(());
            }
        };
        self.ms.push(started.elapsed().as_millis() as u64);
        if done.settle == dreamscope::browser::Settle::Deadline {
            self.deadlines += 1;
        }
        Ok(())
    }

    fn print(&mut self, label: &str) {
        self.ms.sort_unstable();
        println!(
            "{:<34} {:>5} {:>6}ms {:>6}ms {:>6}ms {:>9} {:>6}",
            label,
            self.ms.len(),
            percentile(&self.ms, 50.0),
            percentile(&self.ms, 95.0),
            self.ms.last().copied().unwrap_or(0),
            self.deadlines,
            self.failed
        );
        if let Some(f) = &self.first_failure {
            println!("  first failure: {f}");
        }
    }
}

/// On each sandbox site: open the home page, scroll down and up, hover and
/// type into the search box (its autocomplete fetches after a 150 ms
/// pause), then follow up to 6 of the home page's links, going back after
/// each.
async fn act_on_sandbox(
    browser: &CdpBrowser,
    times: &mut ActTimes,
) -> Result<(), Box<dyn std::error::Error>> {
    use dreamscope::domain::{Action, ScrollDirection};
    use dreamscope::sandbox::{SandboxServer, Site};
    for site in Site::ALL {
        let server = SandboxServer::start(site, 0).await?;
        times
            .time(
                browser,
                Action::Goto {
                    url: server.url().to_string(),
                },
            )
            .await?;
        // An agent observes before it acts; the scroll script runs in the
        // observation's world.
        browser.observe(ObserveOptions::default()).await?;
        for direction in [ScrollDirection::Down, ScrollDirection::Up] {
            times.time(browser, Action::Scroll { direction }).await?;
        }
        let (obs, _) = browser.observe(ObserveOptions::default()).await?;
        let search = obs
            .elements
            .iter()
            .find(|e| e.id.is_some() && matches!(e.role.as_str(), "searchbox" | "combobox"))
            .and_then(|e| e.id);
        if let Some(id) = search {
            times.time(browser, Action::Hover { id }).await?;
            // An action forgets the observation's ids; the search box keeps its place.
            browser.observe(ObserveOptions::default()).await?;
            let (typed, enter) = ("ab".to_string(), false);
            times
                .time(
                    browser,
                    Action::Type {
                        id,
                        text: typed,
                        enter,
                    },
                )
                .await?;
        }
        let links: Vec<String> = obs
            .elements
            .iter()
            .filter(|e| e.id.is_some() && e.role == "link")
            .filter_map(|e| e.href.clone())
            .filter(|h| h.starts_with(server.url()) && !h.contains('#') && !h.contains("signin"))
            .take(6)
            .collect();
        for href in links {
            // Ids change with every observation: find the link again.
            let (obs, _) = browser.observe(ObserveOptions::default()).await?;
            let Some(id) = obs
                .elements
                .iter()
                .find(|e| e.id.is_some() && e.href.as_deref() == Some(href.as_str()))
                .and_then(|e| e.id)
            else {
                continue;
            };
            times.time(browser, Action::Click { id }).await?;
            times.time(browser, Action::GoBack).await?;
        }
        server.shutdown().await;
    }
    Ok(())
}

/// On each saved page: open it, scroll down twice and up once, hover its
/// first control.
async fn act_on_pages(
    browser: &CdpBrowser,
    pages: &[PathBuf],
    times: &mut ActTimes,
) -> Result<(), Box<dyn std::error::Error>> {
    use dreamscope::domain::{Action, ScrollDirection};
    for page in pages {
        let url = url::Url::from_file_path(page.canonicalize()?).map_err(|()| "bad path")?;
        times
            .time(
                browser,
                Action::Goto {
                    url: url.to_string(),
                },
            )
            .await?;
        // A page that failed to open is still observed as it stands.
        let _ = browser.observe(ObserveOptions::default()).await;
        for direction in [
            ScrollDirection::Down,
            ScrollDirection::Down,
            ScrollDirection::Up,
        ] {
            times.time(browser, Action::Scroll { direction }).await?;
        }
        let Ok((obs, _)) = browser.observe(ObserveOptions::default()).await else {
            continue;
        };
        if let Some(id) = obs.ids().next() {
            times.time(browser, Action::Hover { id }).await?;
        }
    }
    Ok(())
}

async fn act_bench() -> Result<(), Box<dyn std::error::Error>> {
    let dir = pages_dir();
    let pages: Option<Vec<PathBuf>> = std::fs::read_dir(&dir).ok().map(|entries| {
        let mut pages: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "html"))
            .collect();
        pages.sort();
        pages
    });
    let old = Duration::from_millis(300);
    let default = BrowserOptions::default().quiet_period;
    println!(
        "act: act + settle per action (Browser::execute), {} ms quiet period vs the old fixed {} ms",
        default.as_millis(),
        old.as_millis()
    );
    println!(
        "{:<34} {:>5} {:>8} {:>8} {:>8} {:>9} {:>6}",
        "", "n", "p50", "p95", "max", "deadlines", "failed"
    );
    for quiet in [default, old] {
        let browser = CdpBrowser::launch(&BrowserOptions {
            local_only: true,
            navigation_timeout: Duration::from_secs(5),
            quiet_period: quiet,
            ..BrowserOptions::default()
        })
        .await?;
        let q = quiet.as_millis();
        let mut sandbox = ActTimes::default();
        act_on_sandbox(&browser, &mut sandbox).await?;
        let mut saved = ActTimes::default();
        match &pages {
            Some(pages) if !pages.is_empty() => act_on_pages(&browser, pages, &mut saved).await?,
            _ => {}
        }
        browser.close().await?;
        let mut all = ActTimes {
            ms: sandbox.ms.iter().chain(&saved.ms).copied().collect(),
            deadlines: sandbox.deadlines + saved.deadlines,
            failed: sandbox.failed + saved.failed,
            first_failure: None,
        };
        sandbox.print(&format!("sandbox, quiet {q} ms"));
        if !saved.ms.is_empty() {
            saved.print(&format!("saved pages, quiet {q} ms"));
            all.print(&format!("all, quiet {q} ms"));
        }
    }
    if pages.as_ref().is_none_or(|p| p.is_empty()) {
        println!(
            "saved pages skipped: no .html pages in {} (set DREAMSCOPE_PAGES)",
            dir.display()
        );
    }
    println!("budget: p50 <= 100 ms with the default quiet period");
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // `cargo bench` passes `--bench`; any other argument selects sections.
    let wanted: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let runs = |name: &str| wanted.is_empty() || wanted.iter().any(|w| w == name);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .thread_name("dreamscope")
        .enable_all()
        .build()?;
    if runs("frame") {
        frame_bench(300)?;
    }
    if runs("observe") {
        runtime.block_on(observe_bench(5))?;
    }
    if runs("plan") {
        plan_bench(&runtime, 5)?;
    }
    if runs("replay") {
        replay_bench()?;
    }
    if runs("act") {
        runtime.block_on(act_bench())?;
    }
    Ok(())
}
