//! `shac probe`, end to end: the binary reads one JSON object on stdin and answers on stdout;
//! bad input is a clear message on stderr with exit code 2.

use std::io::Write;
use std::process::{Command, Stdio};

use serde_json::{json, Value};

/// Runs `shac probe <kind>` on `input`; returns (exit code, stdout, stderr).
fn probe(kind: &str, input: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_shac"))
        .args(["probe", kind])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot start the shac binary");
    child.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// The hand-checked two-step window of `proptests/loss.rs`, with a second environment that
/// terminates at step 0 (termination and truncation both set: termination wins).
fn actor_loss_input() -> Value {
    json!({
        "gamma": 0.5, "lambda": 0.25, "weights": [0.5, 0.5],
        "rewards": [[1.0, 2.0], [1.0, 2.0]],
        "next_values": [[3.0, 5.0], [100.0, 5.0]],
        "terminated": [[false, false], [true, false]],
        "truncated": [[false, false], [true, false]]
    })
}

fn assert_error(kind: &str, input: &str, needle: &str) {
    let (code, stdout, stderr) = probe(kind, input);
    assert_eq!(code, 2, "input {input}: expected exit code 2, stderr: {stderr}");
    assert!(stdout.is_empty(), "no output on error, got {stdout}");
    assert!(stderr.contains(needle), "stderr should mention `{needle}`: {stderr}");
}

#[test]
fn actor_loss_probe_answers() {
    let (code, stdout, stderr) = probe("actor-loss", &actor_loss_input().to_string());
    assert_eq!(code, 0, "{stderr}");
    let out: Value = serde_json::from_str(&stdout).unwrap();
    // Environment 0 as in `two_step_window_by_hand`: targets (2.6875, 4.5), segment return 3.25.
    // Environment 1: segment [0] terminated (y = 1), segment [1] bootstrapped (y = 2 + 2.5).
    // Sums: L₀ = −(3.25 + 1 + 4.5)/4, L_λ = −(2.6875 + 1 + 4.5)/4.
    assert_eq!(out["critic_targets"], json!([[2.6875, 4.5], [1.0, 4.5]]));
    assert_eq!(out["l0"], json!(-8.75 / 4.0));
    assert_eq!(out["l_lambda"], json!(-8.1875 / 4.0));
    assert_eq!(out["loss"], json!(0.5 * (-8.75 / 4.0) + 0.5 * (-8.1875 / 4.0)));
    // The terminated step's value is unused, so its gradient is 0.
    assert_eq!(out["d_next_values"][1][0], json!(0.0));
    assert_eq!(out["d_rewards"].as_array().unwrap().len(), 2);
}

#[test]
fn aobg_probe_answers() {
    let input = json!({
        "fobg_samples": [[1.0, 2.0], [1.5, 2.0]],
        "zobg_samples": [[0.0, 2.0], [3.0, 4.0], [1.0, 1.0]],
        "gamma": 1.0, "epsilon": 0.1
    });
    let (code, stdout, stderr) = probe("aobg", &input.to_string());
    assert_eq!(code, 0, "{stderr}");
    let out: Value = serde_json::from_str(&stdout).unwrap();
    // ḡ₁ = (1.25, 2), σ̂₁² = 2·0.25²/1 = 0.125; ḡ₀ = (4/3, 7/3), σ̂₀² = (14/3 + ...) computed:
    // Σ‖gᵢ − ḡ₀‖² = (16/9 + 1/9) + (25/9 + 25/9) + (1/9 + 16/9) = 84/9, /2 = 14/3.
    let (s0, s1) = (14.0 / 3.0, 0.125);
    // The rule weighs the variances of the means, σ̂₀²/M and σ̂₁²/N (M = 3, N = 2).
    let alpha_inf = (s0 / 3.0) / (s0 / 3.0 + s1 / 2.0);
    let b = ((1.25f64 - 4.0 / 3.0).powi(2) + (2.0f64 - 7.0 / 3.0).powi(2)).sqrt();
    // α∞·B ≈ 0.335 ≤ γ − ε = 0.9: α = α∞.
    let close = |v: &Value, x: f64| (v.as_f64().unwrap() - x).abs() <= 1e-14 * (1.0 + x.abs());
    assert!(close(&out["sigma0_sq"], s0) && close(&out["sigma1_sq"], s1), "{out}");
    assert!(close(&out["alpha_inf"], alpha_inf) && close(&out["alpha"], alpha_inf), "{out}");
    assert!(close(&out["bias_norm"], b), "{out}");
    assert!(close(&out["gradient"][0], alpha_inf * 1.25 + (1.0 - alpha_inf) * 4.0 / 3.0), "{out}");
    // With a tight budget the clip binds: α = (γ − ε)/B.
    let tight = json!({"fobg_samples": input["fobg_samples"], "zobg_samples": input["zobg_samples"],
                       "gamma": 0.2, "epsilon": 0.1});
    let out: Value = serde_json::from_str(&probe("aobg", &tight.to_string()).1).unwrap();
    assert!(close(&out["alpha"], 0.1 / b), "{out}");
}

#[test]
fn actor_loss_probe_rejects_bad_input() {
    let with = |key: &str, v: Value| {
        let mut x = actor_loss_input();
        x[key] = v;
        x.to_string()
    };
    let mut unknown = actor_loss_input();
    unknown["alpha"] = json!(0.5);
    assert_error("actor-loss", &unknown.to_string(), "unknown field `alpha`");
    let mut missing = actor_loss_input();
    missing.as_object_mut().unwrap().remove("truncated");
    assert_error("actor-loss", &missing.to_string(), "missing field `truncated`");
    assert_error("actor-loss", &with("rewards", json!([[1.0, 2.0], [1.0]])), "ragged");
    assert_error("actor-loss", &with("rewards", json!([])), "non-empty");
    assert_error("actor-loss", &with("rewards", json!([[], []])), "non-empty");
    assert_error("actor-loss", &with("next_values", json!([[1.0, 2.0]])), "expected 2 × 2");
    assert_error("actor-loss", &with("terminated", json!([[0, 1], [0, 0]])), "expected a boolean");
    assert_error("actor-loss", &with("lambda", json!(1.5)), "`lambda` = 1.5 lies outside [0, 1]");
    assert_error("actor-loss", &with("gamma", json!(-0.1)), "`gamma`");
    assert_error("actor-loss", &with("weights", json!([1.0])), "weights");
    assert_error("actor-loss", "{\"gamma\": 0.5", "invalid input");
    assert_error("actor-loss", &format!("{} {}", actor_loss_input(), actor_loss_input()), "trailing");
}

#[test]
fn aobg_probe_rejects_bad_input() {
    let base = json!({"fobg_samples": [[1.0], [2.0]], "zobg_samples": [[1.0], [3.0]], "gamma": 1.0, "epsilon": 0.0});
    let with = |key: &str, v: Value| {
        let mut x = base.clone();
        x[key] = v;
        x.to_string()
    };
    assert_eq!(probe("aobg", &base.to_string()).0, 0);
    let mut unknown = base.clone();
    unknown["delta"] = json!(0.05);
    assert_error("aobg", &unknown.to_string(), "unknown field `delta`");
    let mut missing = base.clone();
    missing.as_object_mut().unwrap().remove("epsilon");
    assert_error("aobg", &missing.to_string(), "missing field `epsilon`");
    assert_error("aobg", &with("zobg_samples", json!([[1.0, 2.0], [3.0, 4.0]])), "dimension of `fobg_samples`");
    assert_error("aobg", &with("fobg_samples", json!([[1.0], [2.0, 3.0]])), "ragged");
    assert_error("aobg", &with("fobg_samples", json!([[1.0]])), "at least 2");
    assert_error("aobg", &with("zobg_samples", json!([])), "non-empty");
    assert_error("aobg", &with("epsilon", json!(-1.0)), "`epsilon`");
}
