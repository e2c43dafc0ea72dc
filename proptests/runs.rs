//! Run folders that lose nothing and never load something silently wrong: checkpoint integrity
//! under thousands of mutations, the run-folder lock, checkpoints on signals and errors, configs
//! completed from presets, constraints checked before the folder exists, provenance, and the
//! command line's messages.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

use shac::train::checkpoint::{self, decode, sha256_hex, CheckpointError};
use shac::train::config::TrainConfig;
use shac::train::presets::preset;
use shac::train::run::{self, TrainOptions};
use shac::train::Algo;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shac-folders-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn shac(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shac")).args(args).output().unwrap()
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_shac")).args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A tiny CartPole configuration (2 environments × 4 steps, 8-wide networks), `epochs` epochs.
fn tiny(epochs: usize, extra: &[&str]) -> TrainConfig {
    let o: Vec<String> = ["num_envs=2", "horizon=4", "actor_hidden=[8]", "critic_hidden=[8]", "critic_iterations=1", "num_batch=1", "save_interval=1000"]
        .iter()
        .map(|s| s.to_string())
        .chain([format!("epochs={epochs}")])
        .chain(extra.iter().map(|s| s.to_string()))
        .collect();
    TrainConfig::from_toml(preset("cartpole", Algo::Shac).unwrap(), Path::new("tiny"), &o).unwrap()
}

/// A finished tiny run of `epochs` epochs in a fresh temporary folder `name`.
fn tiny_run(name: &str, epochs: usize) -> PathBuf {
    let dir = temp(name);
    run::train(tiny(epochs, &[]), &dir, &TrainOptions::default()).unwrap();
    dir
}

/// The metrics rows without the wall-time column.
fn rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let wall = text.lines().next().unwrap().split(',').position(|c| c == "wall_seconds").expect("a wall_seconds column");
    text.lines().map(|l| l.split(',').enumerate().filter(|(i, _)| *i != wall).map(|(_, c)| c).collect::<Vec<_>>().join(",")).collect()
}

mod integrity {
    //! A checkpoint mutated in any way either fails to load with a typed error or is the very
    //! checkpoint written; nothing panics, nothing loads silently.

    use std::sync::OnceLock;

    use proptest::prelude::*;
    use serde_json::Value;

    use super::*;

    /// A real checkpoint (3 epochs of the tiny run, episodes finished), its bytes and its state
    /// as JSON.
    fn real() -> &'static (Vec<u8>, Value) {
        static REAL: OnceLock<(Vec<u8>, Value)> = OnceLock::new();
        REAL.get_or_init(|| {
            let dir = tiny_run("integrity", 3);
            let bytes = std::fs::read(dir.join(checkpoint::FILE_NAME)).unwrap();
            let state = serde_json::to_value(checkpoint::load_verified(&dir.join(checkpoint::FILE_NAME)).unwrap().state).unwrap();
            std::fs::remove_dir_all(dir).unwrap();
            (bytes, state)
        })
    }

    /// The checkpoint file around the state text `state` with a correct hash (what a forger,
    /// or a bug writing the right hash over a wrong state, would produce).
    fn forge(state: &str) -> Vec<u8> {
        let config = serde_json::from_str::<Value>(state).ok().and_then(|v| serde_json::from_value::<TrainConfig>(v["learner"]["config"].clone()).ok());
        format!(
            r#"{{"format":"shac-checkpoint","version":1,"sha256":"{}","config_sha256":"{}","state":{state}}}"#,
            sha256_hex(state.as_bytes()),
            sha256_hex(checkpoint::config_text(&config.unwrap_or_default()).as_bytes()),
        )
        .into_bytes()
    }

    fn rehashed(state: &Value) -> Vec<u8> {
        forge(&serde_json::to_string(state).unwrap())
    }

    /// Every JSON pointer to an array in `v` whose length the configuration fixes (the episode
    /// tracker's finished returns vary in length; they are left out).
    fn arrays(v: &Value, at: String, out: &mut Vec<String>) {
        match v {
            Value::Array(a) => {
                if !at.ends_with("/finished") {
                    out.push(at.clone());
                }
                for (i, x) in a.iter().enumerate() {
                    arrays(x, format!("{at}/{i}"), out);
                }
            }
            Value::Object(o) => o.iter().for_each(|(k, x)| arrays(x, format!("{at}/{k}"), out)),
            _ => {}
        }
    }

    fn load(bytes: &[u8]) -> Result<(), CheckpointError> {
        decode(bytes, Path::new("mutated/checkpoint.json")).map(|_| ())
    }

    /// The unmutated checkpoint loads, and its state round-trips through the rehashing helper.
    #[test]
    fn the_real_checkpoint_loads() {
        let (bytes, state) = real();
        load(bytes).unwrap();
        load(&rehashed(state)).unwrap();
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

        /// Any one byte changed (anywhere: envelope, hash, state) is refused.
        #[test]
        fn a_changed_byte_is_refused(pos in any::<prop::sample::Index>(), flip in 1u8..=255) {
            let mut bytes = real().0.clone();
            let i = pos.index(bytes.len() - 1); // the final newline is whitespace
            bytes[i] ^= flip;
            prop_assert!(load(&bytes).is_err(), "byte {i} ^ {flip:#x} loaded");
        }

        /// Any truncation that cuts into the JSON is refused, as truncated or malformed.
        #[test]
        fn a_truncated_file_is_refused(pos in any::<prop::sample::Index>()) {
            let bytes = &real().0;
            let len = pos.index(bytes.len() - 1);
            let err = load(&bytes[..len]).unwrap_err();
            prop_assert!(matches!(err, CheckpointError::Truncated { .. } | CheckpointError::Malformed { .. }), "{err}");
        }

        /// An array one entry short or long, with a correct hash, is refused with an error that
        /// names a field.
        #[test]
        fn a_wrong_shape_is_refused(pick in any::<prop::sample::Index>(), grow in any::<bool>()) {
            let mut state = real().1.clone();
            let mut paths = Vec::new();
            arrays(&state, String::new(), &mut paths);
            let path = &paths[pick.index(paths.len())];
            let a = state.pointer_mut(path).unwrap().as_array_mut().unwrap();
            if grow || a.is_empty() { let last = a.last().cloned().unwrap_or(Value::from(0)); a.push(last); } else { a.pop(); }
            let err = load(&rehashed(&state)).unwrap_err();
            prop_assert!(matches!(err, CheckpointError::State { .. } | CheckpointError::Malformed { .. }), "{path}: {err}");
            prop_assert!(err.to_string().contains('`'), "{path}: the error names no field: {err}");
        }

        /// A number out of its range (negative variance or second moment, zero count, an epoch
        /// past the budget, counters that disagree with the epoch, an episode counter past the
        /// episode, a non-numeric stream position, a value JSON cannot hold), with a correct
        /// hash, is refused.
        #[test]
        fn an_out_of_range_number_is_refused(which in 0usize..12, k in 1u64..1000, j in any::<prop::sample::Index>()) {
            let mut state = real().1.clone();
            let l = &mut state["learner"];
            let epochs = l["config"]["epochs"].as_u64().unwrap();
            let dim = l["obs_rms"]["var"].as_array().unwrap().len();
            let (p, m) = (l["actor"]["params"].as_array().unwrap().len(), j.index(dim));
            match which {
                0 => l["epoch"] = Value::from(epochs + k),
                1 => l["env_steps"] = Value::from(l["env_steps"].as_u64().unwrap() + k),
                2 => l["obs_rms"]["var"][m] = Value::from(-(k as f64)),
                3 => l["obs_rms"]["count"] = Value::from(-(k as f64) + 1.0),
                4 => l["actor_opt"]["v"][j.index(p)] = Value::from(-(k as f64) * 1e-9),
                5 => l["actor_opt"]["step"] = Value::from(l["actor_opt"]["step"].as_u64().unwrap() + k),
                6 => l["config"]["gamma"] = Value::from(1.0 + k as f64),
                7 => l["config"]["num_envs"] = Value::from(2 + k),
                8 => state["envs"]["progress"][j.index(2)] = Value::from(1_000_000 + k),
                9 => state["rng"]["word_pos"] = Value::from(format!("{k}x")),
                10 => state["metrics"][j.index(3)]["epoch"] = Value::from(3 + k),
                _ => l["critic_opt"]["step"] = Value::from(0),
            }
            let err = match load(&rehashed(&state)) {
                // The episode counter is checked against the task's episode length on restore.
                Ok(()) if which == 8 => {
                    let s: shac::train::TrainerState = serde_json::from_value(state).unwrap();
                    shac::train::Trainer::from_state(shac::envs::CartPole, s).err().expect("restore refuses").to_string()
                }
                Ok(()) => return Err(TestCaseError::fail(format!("mutation {which} loaded"))),
                Err(e) => e.to_string(),
            };
            prop_assert!(err.contains('`'), "mutation {which}: {err}");
        }
    }

    /// A number too large for a double, and `null` where a number belongs (what serde_json
    /// writes for ±∞), are refused with the field's path, even under a correct hash.
    #[test]
    fn unrepresentable_numbers_are_refused() {
        let state = serde_json::to_string(&real().1).unwrap();
        let at = state.find(r#""count":"#).unwrap() + 8;
        let end = at + state[at..].find([',', '}']).unwrap();
        for bad in ["1e400", "null"] {
            let err = load(&forge(&format!("{}{bad}{}", &state[..at], &state[end..]))).unwrap_err().to_string();
            assert!(err.contains("`state.learner.obs_rms"), "{bad}: {err}");
        }
    }
}

mod saving {
    use super::*;
    use shac::train::Trainer;

    /// A state with a non-finite number is never written: the previous checkpoint stays, byte
    /// for byte, and the error names the field.
    #[test]
    fn a_non_finite_state_is_not_saved() {
        let dir = tiny_run("nonfinite", 2);
        let state = run::load_checkpoint(&dir).unwrap();
        let path = dir.join(checkpoint::FILE_NAME);
        let before = std::fs::read(&path).unwrap();
        let mut bad = state.clone();
        bad.metrics[1].policy_sigma = f64::INFINITY;
        let err = checkpoint::save(&path, &bad, "0").unwrap_err().to_string();
        assert!(err.contains("metrics[1].policy_sigma") && err.contains("inf"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), before);
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        assert!(!names.iter().any(|n| n.ends_with(".tmp")), "a temporary file was left: {names:?}");
        // A missing environment stream names the field (not "64 environments … this batch has 64").
        let mut short = state.clone();
        short.envs.rngs.pop();
        let err = Trainer::from_state(shac::envs::CartPole, short).err().unwrap().to_string();
        assert!(err.contains("`envs.rngs`") && err.contains("has 1 entries where the configuration needs 2"), "{err}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// A run that diverges (a learning rate that grows to 1e6) stops with an error, and the
    /// checkpoint it leaves is its last good (finite) state, which `eval` reads.
    #[test]
    fn a_diverging_run_keeps_a_readable_checkpoint() {
        let dir = temp("p2");
        let d = dir.to_str().unwrap();
        let o = shac(&["train", "--epochs", "60", "--set", "lr_end=1e6", "--set", "save_interval=2", "--stop-after", "1", "--quiet", "--out", d]);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = shac(&["train", "--resume", d, "--quiet"]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let msg = stderr(&o);
        assert!(msg.contains("holds the last good state"), "{msg}");
        let o = shac(&["eval", d, "--episodes", "2"]);
        assert!(o.status.success(), "eval after the diverging run: {}", stderr(&o));
        let state = run::load_checkpoint(&dir).unwrap();
        assert_eq!(state.metrics.len(), state.learner.epoch);
        std::fs::remove_dir_all(dir).unwrap();
    }
}

mod folders {
    use super::*;

    /// Two trainers on one --out: one refuses (naming the folder and, when it found the other
    /// running, its pid), the other finishes with exactly its own rows (epochs 0…N−1 once,
    /// the checkpoint's metrics equal to the CSV's).
    #[test]
    fn two_trainers_on_one_folder() {
        let dir = temp("shared");
        let d = dir.to_str().unwrap();
        let args = |seed: &'static str| ["train", "--epochs", "40", "--seed", seed, "--set", "save_interval=1", "--set", "num_envs=8", "--quiet", "--out", d];
        let (a, b) = (spawn(&args("0")), spawn(&args("1")));
        let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        assert!(a.status.success() != b.status.success(), "exactly one must refuse:\n{}\n{}", stderr(&a), stderr(&b));
        let loser = if a.status.success() { &b } else { &a };
        let msg = stderr(loser);
        assert!(msg.contains(d) && (msg.contains("pid") || msg.contains("not empty") || msg.contains("already holds")), "{msg}");
        let state = run::load_checkpoint(&dir).unwrap();
        let csv = rows(&dir);
        assert_eq!(csv.len(), 41);
        for (i, row) in csv[1..].iter().enumerate() {
            assert!(row.starts_with(&format!("{i},")), "row {i}: {row}");
        }
        assert_eq!(state.metrics.len(), 40);
        assert_eq!(state.learner.config.seed, if a.status.success() { 0 } else { 1 });
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// --out refuses a non-empty folder unless --force, and never one holding a checkpoint.
    #[test]
    fn out_refuses_used_folders() {
        let dir = temp("used");
        std::fs::create_dir_all(dir.join("seed0")).unwrap();
        let err = run::train(tiny(1, &[]), &dir, &TrainOptions::default()).unwrap_err().to_string();
        assert!(err.contains("is not empty") && err.contains("--force"), "{err}");
        let forced = TrainOptions { force: true, ..TrainOptions::default() };
        run::train(tiny(1, &[]), &dir, &forced).unwrap();
        let err = run::train(tiny(1, &[]), &dir, &forced).unwrap_err().to_string();
        assert!(err.contains("already holds a run") && err.contains("--resume"), "{err}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// Every constraint is checked before the folder exists: variant-specific sizes, an
    /// overflowing window, and sizes the machine's memory cannot hold (refused with the figure).
    #[test]
    fn constraints_are_checked_before_the_folder_exists() {
        let dir = temp("never");
        for (algo, set, key) in [
            (Algo::AobgTheo, "num_envs=1", "num_envs"),
            (Algo::ZobgEmp, "cgsg_queries=1", "cgsg_queries"),
            (Algo::Shac, "horizon=9223372036854775807", "overflows"),
        ] {
            let err = TrainConfig::from_toml(preset("cartpole", algo).unwrap(), Path::new("c"), &[set.to_string()]).unwrap_err().to_string();
            assert!(err.contains(key), "{set}: {err}");
        }
        for set in ["actor_hidden=[100000000000]", "horizon=100000000"] {
            let cfg = TrainConfig::from_toml(preset("cartpole", Algo::Shac).unwrap(), Path::new("c"), &[set.to_string()]).unwrap();
            let err = run::train(cfg, &dir, &TrainOptions::default()).unwrap_err().to_string();
            assert!(err.contains("GiB") && err.contains("more than this machine's"), "{set}: {err}");
            assert!(!dir.exists(), "{set}");
        }
    }
}

mod signals {
    use super::*;

    fn wait_for_rows(dir: &Path, n: usize, child: &mut Child) {
        let start = std::time::Instant::now();
        while std::fs::read_to_string(dir.join("metrics.csv")).map_or(0, |t| t.lines().count()) < n + 1 {
            assert!(child.try_wait().unwrap().is_none(), "the run ended before epoch {n}");
            assert!(start.elapsed().as_secs() < 300, "no epoch {n} after 300 s");
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }

    /// SIGINT at epoch 30 of a CartPole run whose save_interval (100) is never reached: exit
    /// 130 with a checkpoint, and --resume gives the metrics of an uninterrupted run.
    #[test]
    fn sigint_checkpoints_and_resume_matches() {
        let (a, b) = (temp("sigint-full"), temp("sigint-cut"));
        let args = |d: &Path| -> Vec<String> {
            ["train", "--epochs", "300", "--set", "save_interval=100", "--quiet", "--out", d.to_str().unwrap()].map(String::from).to_vec()
        };
        let run_all = |d: &Path| Command::new(env!("CARGO_BIN_EXE_shac")).args(args(d)).output().unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_shac")).args(args(&b)).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        wait_for_rows(&b, 30, &mut child);
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
        let cut = run::load_checkpoint(&b).unwrap().learner.epoch;
        assert!((30..300).contains(&cut), "stopped at {cut}");
        let o = shac(&["train", "--resume", b.to_str().unwrap(), "--quiet"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let full = run_all(&a);
        assert!(full.status.success(), "{}", stderr(&full));
        assert_eq!(rows(&a), rows(&b));
        let p = shac::train::provenance::read(&b).unwrap();
        let status: Vec<_> = p.sessions.iter().map(|s| s.end.as_ref().unwrap().status.clone()).collect();
        assert_eq!(status, ["interrupted", "finished"]);
        for d in [a, b] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }

    /// With checkpoint_minutes tiny and save_interval never reached, `kill -9` loses only the
    /// epochs since the last wall-time checkpoint (one exists, and resumes).
    #[test]
    fn wall_time_checkpoints_survive_kill_9() {
        let dir = temp("kill9");
        let d = dir.to_str().unwrap();
        let mut child = spawn(&["train", "--epochs", "400", "--set", "save_interval=1000", "--set", "checkpoint_minutes=1e-6", "--quiet", "--out", d]);
        wait_for_rows(&dir, 20, &mut child);
        child.kill().unwrap();
        child.wait().unwrap();
        let state = run::load_checkpoint(&dir).unwrap();
        assert!(state.learner.epoch >= 19, "last checkpoint at epoch {}", state.learner.epoch);
        std::fs::remove_dir_all(dir).unwrap();
    }
}

mod tampering {
    use super::*;

    /// One changed byte of checkpoint.json, or an edited config.toml, makes --resume, eval and
    /// render refuse with a message that names the file.
    #[test]
    fn resume_eval_render_refuse_a_tampered_run() {
        let dir = tiny_run("tamper", 2);
        let d = dir.to_str().unwrap();
        let ck = dir.join(checkpoint::FILE_NAME);
        let good = std::fs::read(&ck).unwrap();
        let mut bytes = good.clone();
        let i = bytes.len() - 40 + bytes[bytes.len() - 40..].iter().position(u8::is_ascii_digit).unwrap();
        bytes[i] = if bytes[i] == b'7' { b'8' } else { b'7' };
        std::fs::write(&ck, &bytes).unwrap();
        let gif = dir.join("r.gif");
        for args in [vec!["train", "--resume", d, "--quiet"], vec!["eval", d], vec!["render", d, "--out", gif.to_str().unwrap()]] {
            let o = shac(&args);
            let msg = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {msg}");
            assert!(msg.contains(ck.to_str().unwrap()) && msg.contains("integrity"), "{args:?}: {msg}");
        }
        std::fs::write(&ck, &good).unwrap();
        let config = dir.join("config.toml");
        let text = std::fs::read_to_string(&config).unwrap();
        std::fs::write(&config, text.replace("epochs = 2", "epochs = 3")).unwrap();
        let o = shac(&["train", "--resume", d, "--quiet"]);
        assert!(stderr(&o).contains("config.toml was edited"), "{}", stderr(&o));
        std::fs::write(&config, text).unwrap();
        assert!(shac(&["eval", d]).status.success());
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// A run folder an older build wrote, before the key `critic_precision` existed: neither its
    /// config.toml nor its checkpoint's configuration has the key (which then takes its
    /// default), and the checkpoint records that file's hash. It verifies, evaluates, and
    /// resumes to the metrics of the uninterrupted run; an edit that changes the parsed
    /// configuration but keeps the recorded hash is still refused.
    #[test]
    fn a_run_from_before_a_new_key_resumes() {
        let full = tiny_run("compat_full", 4);
        let dir = temp("compat");
        let d = dir.to_str().unwrap();
        let stop = TrainOptions { stop_after: Some(2), ..TrainOptions::default() };
        run::train(tiny(4, &[]), &dir, &stop).unwrap();
        // What the older build would have left: the key gone from both, the hashes its own.
        let config = dir.join("config.toml");
        let old_text: String = std::fs::read_to_string(&config).unwrap().lines().filter(|l| !l.starts_with("critic_precision")).map(|l| format!("{l}\n")).collect();
        std::fs::write(&config, &old_text).unwrap();
        let ck = dir.join(checkpoint::FILE_NAME);
        let mut envelope: serde_json::Value = serde_json::from_slice(&std::fs::read(&ck).unwrap()).unwrap();
        envelope["state"]["learner"]["config"].as_object_mut().unwrap().remove("critic_precision").unwrap();
        let state = serde_json::to_string(&envelope["state"]).unwrap();
        let file = format!(
            r#"{{"format":"shac-checkpoint","version":1,"sha256":"{}","config_sha256":"{}","state":{state}}}"#,
            sha256_hex(state.as_bytes()),
            sha256_hex(old_text.as_bytes())
        );
        std::fs::write(&ck, file).unwrap();
        assert!(shac(&["eval", d, "--episodes", "1"]).status.success());
        let o = shac(&["train", "--resume", d, "--quiet"]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(rows(&dir), rows(&full));
        assert_eq!(checkpoint::verify(&dir).unwrap().config_sha256, sha256_hex(old_text.as_bytes()));
        // A key whose value differs from the checkpoint's, under a forged matching hash.
        let edited = format!("{old_text}critic_precision = \"f32\"\n");
        let file = std::fs::read_to_string(&ck).unwrap().replace(&sha256_hex(old_text.as_bytes()), &sha256_hex(edited.as_bytes()));
        std::fs::write(&ck, file).unwrap();
        std::fs::write(&config, edited).unwrap();
        let err = checkpoint::verify(&dir).unwrap_err().to_string();
        assert!(err.contains("does not match the configuration inside checkpoint"), "{err}");
        std::fs::remove_dir_all(dir).unwrap();
        std::fs::remove_dir_all(full).unwrap();
    }

    /// provenance.json records the build, the machine, the config's hash (that of config.toml),
    /// the model files and every session's end.
    #[test]
    fn provenance_is_written() {
        let dir = temp("prov");
        let cfg = TrainConfig::from_toml(preset("hopper", Algo::Shac).unwrap(), Path::new("h"), &["num_envs=2", "horizon=2", "epochs=1", "actor_hidden=[4]", "critic_hidden=[4]", "critic_iterations=1", "num_batch=1"].map(String::from)).unwrap();
        run::train(cfg, &dir, &TrainOptions::default()).unwrap();
        let p = shac::train::provenance::read(&dir).unwrap();
        assert_eq!(p.config_sha256, sha256_hex(&std::fs::read(dir.join("config.toml")).unwrap()));
        assert_eq!(p.model_files.len(), 1);
        assert_eq!(p.model_files[0].name, "models/hopper.xml");
        let s = &p.sessions[0];
        assert_eq!(s.build.crate_version, env!("CARGO_PKG_VERSION"));
        assert!(!s.build.rustc.is_empty() && !s.build.target.is_empty() && s.host.threads >= 1);
        let end = s.end.as_ref().unwrap();
        assert_eq!((end.epochs_done, end.status.as_str()), (1, "finished"));
        assert!(end.final_metrics.is_some());
        std::fs::remove_dir_all(dir).unwrap();
    }
}

mod configs {
    use super::*;

    /// A config naming only `env` takes every other key from that task's preset; so does
    /// `--set env=…`; `algo` picks the variant's preset; a file without `env` is refused.
    #[test]
    fn partial_configs_take_their_tasks_preset() {
        let ant = TrainConfig::from_toml(preset("ant", Algo::Shac).unwrap(), Path::new("ant"), &[]).unwrap();
        let alone = TrainConfig::from_toml("env = \"ant\"\n", Path::new("a.toml"), &[]).unwrap();
        assert_eq!(alone, ant);
        assert_eq!((alone.actor_lr, alone.actor_hidden.clone()), (2e-3, vec![128, 64, 32]));
        let set = TrainConfig::from_toml("env = \"cartpole\"\nalgo = \"shac\"\n", Path::new("--env"), &["env=ant".into()]).unwrap();
        assert_eq!(set, ant);
        let td = TrainConfig::from_toml("env = \"hopper\"\nalgo = \"shac-td\"\nseed = 3\n", Path::new("t"), &[]).unwrap();
        let hopper_td = TrainConfig::from_toml(preset("hopper", Algo::ShacTd).unwrap(), Path::new("h"), &["seed=3".into()]).unwrap();
        assert_eq!(td, hopper_td);
        for text in ["", "seed = 1\n"] {
            let err = TrainConfig::from_toml(text, Path::new("empty.toml"), &[]).unwrap_err().to_string();
            assert!(err.contains("empty.toml") && err.contains("names no `env`"), "{err}");
        }
    }

    /// `shac train --config a.toml` with `env = "ant"` alone resolves to Ant's preset (the
    /// config.toml it would write); checked without training through the refusal of a used
    /// folder, which comes after the config is resolved.
    #[test]
    fn the_command_line_resolves_a_partial_config() {
        let dir = temp("cli-ant");
        std::fs::create_dir_all(dir.join("x")).unwrap();
        let a = dir.join("a.toml");
        std::fs::write(&a, "env = \"ant\"\n").unwrap();
        let o = shac(&["train", "--config", a.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
        assert!(stderr(&o).contains("is not empty"), "{}", stderr(&o));
        std::fs::write(&a, "").unwrap();
        let o = shac(&["train", "--config", a.to_str().unwrap(), "--out", dir.join("y").to_str().unwrap()]);
        assert!(stderr(&o).contains("names no `env`"), "{}", stderr(&o));
        std::fs::remove_dir_all(dir).unwrap();
    }
}

mod messages {
    use super::*;

    /// Each message names what is wrong and what to do, in a sentence, never Rust's Debug text.
    #[test]
    fn command_line_messages_are_sentences() {
        let dir = tiny_run("msgs", 1);
        let d = dir.to_str().unwrap();
        let cases: [(Vec<&str>, &str); 6] = [
            (vec!["plot", d, "--out", d], "is a folder; give a file name ending in .png"),
            (vec!["plot", d, "--out", "/tmp/curve.jpg"], "only .png files can be written"),
            (vec!["render", d, "--out", d], "is a folder; give a file name ending in .html or .gif"),
            (vec!["render", d, "--out", "/nonexistent/dir/r.gif"], "does not exist; create it first"),
            (vec!["train", "--resume", d, "--env", "ant", "--out", "x"], "--resume continues"),
            (vec!["eval", d, "--episodes", "0"], "--episodes is 0"),
        ];
        for (args, want) in cases {
            let o = shac(&args);
            let msg = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {msg}");
            assert!(msg.contains(want), "{args:?}: {msg}");
            assert!(!msg.contains("Os {") && !msg.contains("ImageError") && !msg.contains("config key"), "{args:?}: {msg}");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}

mod mjcf_messages {
    /// An MJCF axis whose length overflows is reported as such (not as "zero length"), with
    /// what to write instead; a zero axis still reads "zero length".
    #[test]
    fn an_overflowing_axis_is_named_as_such() {
        let xml = |axis: &str| format!(r#"<mujoco><worldbody><body name="b"><joint name="j" type="hinge" axis="{axis}"/><geom type="sphere" size="0.1" mass="1"/></body></worldbody></mujoco>"#);
        let err = shac::sim::mjcf::load_str(&xml("1e200 1e200 0"), "big.xml").unwrap_err().to_string();
        assert!(err.contains("overflows") && !err.contains("zero length") && err.contains("big.xml"), "{err}");
        let err = shac::sim::mjcf::load_str(&xml("0 0 0"), "zero.xml").unwrap_err().to_string();
        assert!(err.contains("zero length") && err.contains("0 0 1"), "{err}");
    }
}
