//! VisualWebArena's input images (`image`): a task's local image file, named relative to
//! the task file, reaches the policy's request as a picture after the objective; a task
//! whose image cannot be read fails with the reason instead of running without it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use base64::Engine;
use serde_json::{Value, json};

use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::sandbox::{SandboxServer, Site};

fn stop(answer: &str) -> String {
    format!(
        "The page answers it. In summary, the next action I will perform is ```stop [{answer}]```"
    )
}

fn entry<'a>(report: &'a Value, id: &str) -> &'a Value {
    report["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["task"] == id)
        .unwrap_or_else(|| panic!("{id} is not in {report}"))
}

#[tokio::test]
async fn a_visualwebarena_task_s_image_file_reaches_the_policy_after_the_objective() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cat = b"\x89PNG\r\n\x1a\n a picture of a charger".to_vec();
    std::fs::create_dir(dir.path().join("images")).unwrap();
    std::fs::write(dir.path().join("images/charger.png"), &cat).unwrap();
    let tasks = dir.path().join("test_raw.json");
    std::fs::write(
        &tasks,
        json!([
            {"task_id": 1, "sites": ["shopping"], "start_url": "__SHOPPING__/",
             "intent": "Find the product in this image.", "image": "images/charger.png",
             "eval": {"eval_types": ["string_match"], "reference_answers": {"must_include": ["Voltra"]}}},
            {"task_id": 2, "sites": ["shopping"], "start_url": "__SHOPPING__/",
             "intent": "Find the product in the other image.", "image": ["images/missing.png"],
             "eval": {"eval_types": ["string_match"], "reference_answers": {"must_include": ["Voltra"]}}}
        ])
        .to_string(),
    )
    .unwrap();
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply([stop("Voltra Portable Charger")]))
            .rule(Rule::any().reply(["Verdict: correct"])),
    )
    .await
    .unwrap();
    let models = dir.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\n",
            server.base_url()
        ),
    )
    .unwrap();
    let out = dir.path().join("report.json");
    let mut cmd = common::dreamscope();
    cmd.args([
        "bench",
        "--planner",
        "reactive",
        "--candidates",
        "1",
        "--max-steps",
        "2",
        "--suite",
    ])
    .arg(format!("visualwebarena:{}", tasks.display()))
    .arg("--models")
    .arg(&models)
    .arg("--site")
    .arg(format!("shopping={}", shop.url()))
    .arg("--session-dir")
    .arg(dir.path().join("sessions"))
    .arg("--out")
    .arg(&out);
    let done = tokio::task::spawn_blocking(move || cmd.output().unwrap())
        .await
        .unwrap();
    let stderr = common::stderr(&done);
    assert!(done.status.success(), "{stderr}");
    assert!(
        !stderr.contains("not shown yet"),
        "the old warning is gone: {stderr}"
    );

    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(entry(&report, "visualwebarena.1")["pass"], true);
    let refused = entry(&report, "visualwebarena.2");
    assert_eq!(refused["pass"], false, "{refused}");
    assert!(
        refused.to_string().contains("missing.png"),
        "the unreadable image is named: {refused}"
    );

    let encoded = base64::engine::general_purpose::STANDARD.encode(&cat);
    let policy: Vec<_> = server
        .requests()
        .into_iter()
        .filter(|q| q.role.as_deref() == Some("policy"))
        .collect();
    let asked = policy
        .iter()
        .find(|q| q.text.contains("Find the product in this image."))
        .expect("the first task's policy request");
    assert!(asked.images >= 2, "the screenshot and the task's image");
    let body = asked.body.to_string();
    let (objective, image) = (
        body.find("Find the product in this image.").unwrap(),
        body.find(&encoded)
            .expect("the task's image is in the request"),
    );
    assert!(objective < image, "the image comes after the objective");
    assert!(
        asked.text.contains("part of the task"),
        "a line says the image belongs to the task: {}",
        asked.text
    );
    assert!(
        policy
            .iter()
            .all(|q| !q.text.contains("Find the product in the other image.")),
        "the task whose image is missing never ran"
    );
    server.shutdown().await;
    shop.shutdown().await;
}
