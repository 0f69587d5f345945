//! What the planner sends to servers of every kind (issue 15): text-only
//! roles, Set-of-Mark screenshots, a server that refuses images, and the
//! parameters of OpenAI's reasoning models. Scripted server on loopback, and
//! real Chromium on the sandbox shop for the marks.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::sync::Arc;
use std::time::Duration;

use common::visit::Visit;
use dreamscope::app::picture;
use dreamscope::browser::{Browser, ObserveOptions};
use dreamscope::domain::{Element, ElementId, Observation, Screenshot};
use dreamscope::llm::config::{ModelsConfig, RoleName};
use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::llm::{
    ChatModel, ChatRequest, ImageDetail, LlmError, Message, OpenAiCompatible, OpenAiConfig, Part,
    Png,
};
use dreamscope::planner::StepContext;
use dreamscope::planner::llm_roles::{LlmPolicy, LlmRole};
use dreamscope::planner::prompts::{Prompts, Sight};
use dreamscope::planner::roles::Policy;
use dreamscope::sandbox::Site;

const LLAMA_CPP_REFUSAL: &str = r#"{"error":{"message":"can only concatenate str (not \"list\") to str","type":"internal_server_error","param":null,"code":null}}"#;

fn config(server: &ScriptedServer, model: &str, retries: u32) -> OpenAiConfig {
    let mut c = OpenAiConfig::new(server.base_url(), model);
    c.timeout = Duration::from_secs(5);
    c.max_retries = retries;
    c
}

fn ctx(som: Option<Vec<u8>>) -> StepContext {
    StepContext {
        task: "Open the hats".into(),
        observation: Arc::new(Observation {
            url: "http://shop/".into(),
            title: "Shop".into(),
            elements: vec![Element {
                id: Some(ElementId(4)),
                role: "link".into(),
                name: "Hats".into(),
                ..Element::default()
            }],
            som_screenshot: som.map(|png| Screenshot { png }),
            ..Observation::default()
        }),
        screenshot: Some(Png(Arc::new(b"\x89PNG plain".to_vec()))),
        history: Vec::new(),
        task_images: Arc::default(),
    }
}

fn policy(server: &ScriptedServer, sight: Sight) -> LlmPolicy {
    let model = Arc::new(OpenAiCompatible::new(config(server, "scripted", 0)).expect("a client"));
    let mut role = LlmRole::new(model, Arc::new(Prompts::default()));
    role.sight = sight;
    LlmPolicy(role)
}

fn proposal() -> &'static str {
    "In summary, the next action I will perform is ```click [4]```"
}

#[tokio::test]
async fn a_text_only_role_sends_string_content_without_the_screenshot() {
    let server = ScriptedServer::start(Script::new().rule(Rule::any().reply([proposal()])))
        .await
        .expect("server");
    let (proposals, calls) = policy(&server, Sight::TextOnly)
        .propose(&ctx(None), 2)
        .await
        .expect("proposals");
    assert_eq!(proposals.len(), 2);
    assert_eq!(calls[0].images, 0);
    let requests = server.requests();
    assert!(!requests.is_empty());
    for r in &requests {
        assert_eq!(r.images, 0, "no screenshot");
        let content = &r.body["messages"][0]["content"];
        let text = content
            .as_str()
            .unwrap_or_else(|| panic!("a string: {content}"));
        assert!(text.contains("THE PAGE IS GIVEN AS TEXT ONLY"), "{text}");
        assert!(text.contains("[4] [link] [Hats]"), "{text}");
        assert!(!text.contains("{{"), "{text}");
    }

    // The same role with vision sends typed parts with the screenshot.
    let server = ScriptedServer::start(Script::new().rule(Rule::any().reply([proposal()])))
        .await
        .expect("server");
    policy(&server, Sight::Screenshot)
        .propose(&ctx(None), 1)
        .await
        .expect("proposals");
    let r = &server.requests()[0];
    assert_eq!(r.images, 1);
    assert!(r.body["messages"][0]["content"].is_array());
}

#[tokio::test]
async fn a_set_of_mark_role_sends_the_marked_screenshot_and_explains_it() {
    let server = ScriptedServer::start(Script::new().rule(Rule::any().reply([proposal()])))
        .await
        .expect("server");
    let marked = b"\x89PNG marked".to_vec();
    policy(&server, Sight::SetOfMark)
        .propose(&ctx(Some(marked.clone())), 1)
        .await
        .expect("proposals");
    let r = &server.requests()[0];
    assert_eq!(r.images, 1);
    let parts = r.body["messages"][0]["content"].as_array().expect("parts");
    let url = parts[1]["image_url"]["url"].as_str().unwrap_or_default();
    assert_eq!(
        url,
        dreamscope_data_url(&marked),
        "the marked picture, not the plain one"
    );
    assert!(r.text.contains("Set-of-Mark"), "{}", r.text);
}

fn dreamscope_data_url(png: &[u8]) -> String {
    use base64::Engine as _;
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

fn image_request() -> ChatRequest {
    let mut req = ChatRequest::new(
        "policy",
        vec![Message::user(vec![
            Part::Text("look".into()),
            Part::Image {
                png: Png(Arc::new(b"\x89PNG".to_vec())),
                detail: ImageDetail::Auto,
            },
        ])],
    );
    req.n = 3;
    req
}

#[tokio::test]
async fn a_server_refusing_list_content_like_llama_cpp_is_one_request_and_names_the_fix() {
    let server = ScriptedServer::start(
        Script::new()
            .n_supported(false)
            .rule(Rule::any().status(500, LLAMA_CPP_REFUSAL)),
    )
    .await
    .expect("server");
    let model = OpenAiCompatible::new(config(&server, "smollm2", 3)).expect("a client");
    let err = model.complete(&image_request()).await.expect_err("refused");
    assert!(
        matches!(err, LlmError::VisionRefused { status: 500, .. }),
        "{err:?}"
    );
    let message = err.to_string();
    assert!(
        message.starts_with("policy: ")
            && message.contains("can only concatenate str")
            && message.contains("write vision = false in [policy]"),
        "{message}"
    );
    assert_eq!(server.requests().len(), 1, "no retry loop, no fan-out");

    // The same 500 to a text-only request is an ordinary, retried server error.
    let mut text = ChatRequest::new("reward", vec![Message::user(vec![Part::Text("t".into())])]);
    text.n = 1;
    let err = model.complete(&text).await.expect_err("a 500");
    assert!(
        matches!(err, LlmError::Status { status: 500, .. }),
        "{err:?}"
    );
    assert_eq!(server.requests().len(), 1 + 4, "retried three times");
}

#[tokio::test]
async fn reasoning_models_get_max_completion_tokens_and_no_sampling_parameters() {
    let server = ScriptedServer::start(Script::new().rule(Rule::any().reply(["ok"])))
        .await
        .expect("server");
    let mut req = ChatRequest::new("reward", vec![Message::user(vec![Part::Text("t".into())])]);
    req.temperature = Some(0.0);
    req.top_p = Some(0.95);
    req.max_tokens = Some(300);
    for model in ["o3-mini", "gpt-5-mini", "o1"] {
        OpenAiCompatible::new(config(&server, model, 0))
            .expect("a client")
            .complete(&req)
            .await
            .expect("answered");
    }
    OpenAiCompatible::new(config(&server, "gpt-4o", 0))
        .expect("a client")
        .complete(&req)
        .await
        .expect("answered");
    let bodies: Vec<_> = server.requests().into_iter().map(|r| r.body).collect();
    for body in &bodies[..3] {
        assert_eq!(body["max_completion_tokens"], 300, "{body}");
        for absent in ["max_tokens", "temperature", "top_p"] {
            assert!(body.get(absent).is_none(), "{absent} in {body}");
        }
    }
    let chat = &bodies[3];
    assert_eq!(chat["max_tokens"], 300);
    assert_eq!(chat["temperature"], 0.0);
    assert!(chat.get("max_completion_tokens").is_none());

    // models.toml decides over the name: a proxy's alias for a reasoning model.
    let toml = format!(
        "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"house-reasoner\"\ntoken_limit_param = \"max_completion_tokens\"\nsend_temperature = false\n",
        server.base_url()
    );
    let cfg = ModelsConfig::from_toml(&toml, std::path::Path::new("models.toml"), &|_| None)
        .expect("valid");
    let spec = cfg.role(RoleName::Reward).expect("reward");
    let mut c = config(&server, "house-reasoner", 0);
    c.params = dreamscope::llm::params::RequestParams::resolve(
        &c.model,
        spec.token_limit_param,
        spec.send_temperature,
    );
    OpenAiCompatible::new(c)
        .expect("a client")
        .complete(&req)
        .await
        .expect("answered");
    let sent = server.requests();
    let body = &sent.last().expect("sent").body;
    assert_eq!(body["max_completion_tokens"], 300, "{body}");
    assert!(body.get("temperature").is_none(), "{body}");
}

#[test]
fn a_dreamer_world_model_without_vision_is_a_config_error() {
    let toml = "[default]\nprovider = \"openai\"\nbase_url = \"http://127.0.0.1:8000/v1\"\nmodel = \"m\"\n[world_model]\nmodel = \"osunlp/Dreamer-7B\"\nprompt = \"dreamer\"\nvision = false\n";
    let err = ModelsConfig::from_toml(toml, std::path::Path::new("models.toml"), &|_| None)
        .expect_err("refused");
    let msg = err.to_string();
    assert!(
        msg.contains("models.toml:8: [world_model] has prompt = \"dreamer\" but vision = false"),
        "{msg}"
    );
}

/// The PNG's own width (IHDR), to map element boxes onto the shrunk picture.
fn png_width(png: &[u8]) -> usize {
    u32::from_be_bytes([png[16], png[17], png[18], png[19]]) as usize
}

#[tokio::test]
async fn set_of_mark_screenshots_differ_where_elements_are_and_label_each_id_in_its_colour() {
    let visit = Visit::start(Site::Shop).await;
    visit.open("/").await;
    let (obs, _) = visit
        .browser
        .observe(ObserveOptions {
            screenshot: true,
            som: true,
        })
        .await
        .expect("observed");
    let plain_png = &obs.screenshot.as_ref().expect("plain").png;
    let som_png = &obs.som_screenshot.as_ref().expect("marked").png;
    let plain = picture::decode(plain_png).expect("decodes");
    let som = picture::decode(som_png).expect("decodes");
    assert_eq!((plain.width, plain.height), (som.width, som.height));
    let scale = plain.width as f64 / png_width(plain_png) as f64;
    let differs = |x: f64, y: f64| {
        let (px, py) = ((x * scale) as usize, (y * scale) as usize);
        let (a, b) = (plain.pixel(px, py), som.pixel(px, py));
        a.iter().zip(b).any(|(p, q)| p.abs_diff(q) > 12)
    };
    // Every element in view: its box's top-left corner (border and label) changed.
    let in_view: Vec<&Element> = obs
        .elements
        .iter()
        .filter(|e| {
            e.id.is_some()
                && e.bbox.width > 20.0
                && e.bbox.height > 12.0
                && e.bbox.x >= 0.0
                && e.bbox.y >= 16.0
                && (e.bbox.y + e.bbox.height) * scale < plain.height as f64
        })
        .collect();
    assert!(
        in_view.len() >= 5,
        "{} elements in view of {}x{} (scale {scale}): {:?}",
        in_view.len(),
        plain.width,
        plain.height,
        obs.elements
            .iter()
            .take(3)
            .map(|e| &e.bbox)
            .collect::<Vec<_>>()
    );
    let marked = in_view
        .iter()
        .filter(|e| {
            differs(e.bbox.x + 1.0, e.bbox.y + e.bbox.height / 2.0)
                || differs(e.bbox.x + 4.0, e.bbox.y - 8.0)
        })
        .count();
    assert!(
        marked * 10 >= in_view.len() * 9,
        "{marked} of {} element boxes are marked",
        in_view.len()
    );
    // Far from every element the two pictures agree.
    let near = |x: f64, y: f64| {
        obs.elements.iter().any(|e| {
            x > e.bbox.x - 30.0
                && x < e.bbox.x + e.bbox.width + 30.0
                && y > e.bbox.y - 40.0
                && y < e.bbox.y + e.bbox.height + 30.0
        })
    };
    let mut far = 0;
    let mut far_differs = 0;
    let css_w = png_width(plain_png) as f64;
    let css_h = plain.height as f64 / scale;
    for gy in 1..20 {
        for gx in 1..20 {
            let (x, y) = (css_w * gx as f64 / 20.0, css_h * gy as f64 / 20.0);
            if !near(x, y) {
                far += 1;
                far_differs += usize::from(differs(x, y));
            }
        }
    }
    assert!(far > 0, "some of the page is far from any element");
    assert_eq!(far_differs, 0, "{far_differs} of {far} far points changed");

    // Each label has its element's colour (the colours cycle with the id),
    // so the marks say which id is which.
    let colours: [[u8; 3]; 8] = [
        [0xe6, 0x19, 0x4b],
        [0x3c, 0xb4, 0x4b],
        [0x43, 0x63, 0xd8],
        [0xf5, 0x82, 0x31],
        [0x91, 0x1e, 0xb4],
        [0x00, 0x80, 0x80],
        [0x9a, 0x63, 0x24],
        [0x80, 0x00, 0x00],
    ];
    let decoded_full = picture::decode(som_png).expect("decodes");
    let mut matched = 0;
    for e in &in_view {
        let id = e.id.expect("an id").0 as usize;
        let want = colours[id % colours.len()];
        // The label sits above the box's top-left corner.
        let (px, py) = (
            ((e.bbox.x + 1.0) * scale) as usize,
            ((e.bbox.y - 9.0) * scale) as usize,
        );
        let got = decoded_full.pixel(px, py);
        let close = got.iter().zip(want).all(|(g, w)| g.abs_diff(w) < 90);
        matched += usize::from(close);
    }
    assert!(
        matched * 2 >= in_view.len(),
        "{matched} of {} labels have their id's colour",
        in_view.len()
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn run_som_plans_on_marked_screenshots_and_the_session_keeps_them() {
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply([
                "The marks show the search box. In summary, the next action I will perform is ```scroll [down]```",
            ]))
            .rule(Rule::role("refiner").reply(["Selected actions: 0"]))
            .rule(Rule::role("world_model").reply(["State changes: the page moves down"]))
            .rule(Rule::role("reward").reply([
                "Thoughts: fine\nStatus: \"failure\"\nOn the right track to success: \"yes\"",
            ])),
    )
    .await
    .expect("server");
    let tmp = tempfile::tempdir().expect("a temp dir");
    let models = tmp.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\n[reward]\nvision = false\n",
            server.base_url()
        ),
    )
    .expect("models.toml");
    let sessions = tmp.path().join("sessions");
    let out = tokio::task::spawn_blocking(move || {
        common::dreamscope()
            .args([
                "run",
                "--site",
                "shop",
                "--no-tui",
                "--som",
                "--autonomy",
                "auto",
                "--max-steps",
                "1",
                "--candidates",
                "1",
                "--sims",
                "1",
                "--samples",
                "1",
                "--task",
                "Find the page of the Voltra Portable Charger",
                "--models",
            ])
            .arg(&models)
            .arg("--session-dir")
            .arg(&sessions)
            .output()
            .expect("dreamscope runs")
    })
    .await
    .expect("joined");
    let err = common::stderr(&out);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let summary: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).unwrap_or_default();
    assert_eq!(summary["status"], "max_steps", "{summary}\n{err}");

    // The roles with vision saw the marked picture and its explanation; the
    // text-only reward saw neither.
    let requests = server.requests();
    for r in &requests {
        let role = r.role.as_deref().unwrap_or_default();
        if role == "reward" {
            assert_eq!(r.images, 0, "{role}");
            assert!(r.text.contains("TEXT ONLY"), "{role}");
        } else {
            assert_eq!(r.images, 1, "{role}");
            assert!(r.text.contains("Set-of-Mark"), "{role}: {}", r.text);
        }
    }
    assert!(requests.iter().any(|r| r.role.as_deref() == Some("reward")));

    // The session keeps the marked screenshot beside the plain one, and the
    // picture sent is the marked one.
    let dir = summary["session"].as_str().expect("a session");
    let session = dreamscope::session::Session::open(std::path::Path::new(dir))
        .unwrap_or_else(|e| panic!("{e}"));
    let step = session.steps().next().expect("a step");
    let plain = std::fs::read(step.shot().expect("plain shot")).expect("read");
    let marked_path = step.som_shot().expect("marked shot");
    assert!(marked_path.to_string_lossy().ends_with(".som.png"));
    let marked = std::fs::read(marked_path).expect("read");
    assert_ne!(plain, marked);
    let policy = requests
        .iter()
        .find(|r| r.role.as_deref() == Some("policy"))
        .expect("a policy request");
    let url = policy.body["messages"][0]["content"][1]["image_url"]["url"]
        .as_str()
        .unwrap_or_default();
    assert_eq!(url, dreamscope_data_url(&marked));
}
