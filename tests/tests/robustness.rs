//! The controller off the tuned point, through the real processes with the default task's
//! gains: a light block, a block that starts turned, a push whose force fades after the
//! impact; and the robustness sweep (repeatable, and strict about its file).

mod common;

use common::{default_task_with, read_trace, run_cli, scratch, supervisor_exe};

/// Run a variant of the default task; its summary.
fn run_default_with(name: &str, replacements: &[(&str, &str)]) -> (serde_json::Value, String) {
    let dir = scratch(name);
    let task = dir.join("task.toml");
    std::fs::write(&task, default_task_with(replacements)).unwrap();
    let run = run_cli(&dir, Some(&task), &[]);
    let text = format!("{}\n{}", run.stdout(), run.stderr());
    (run.summary.clone().expect("summary written"), text)
}

#[test]
fn a_light_block_is_felt_and_pushed_with_the_default_gains() {
    // 0.5 kg: its ~1.7 N of sliding friction is below the translate's 3 N contact force; the
    // rise over the free-motion force is what ends the approach.
    let (summary, text) = run_default_with("light", &[("mass = 2.0", "mass = 0.5")]);
    assert_eq!(summary["success"], true, "{text}");
    assert_eq!(summary["phases"][1]["reason"], "object contact", "{text}");
    assert!(summary["position_error"].as_f64().unwrap() < 0.02, "{text}");
    let switches = summary["align_switches"].as_u64().unwrap();
    assert!(
        switches < 100,
        "the alignment chattered: {switches} switches\n{text}"
    );
}

#[test]
fn a_block_that_starts_turned_is_delivered_square() {
    // Turned 5°; the goal's yaw is 0 in the world.
    let (summary, text) = run_default_with(
        "turned",
        &[(
            "yaw_deg = 0.0\nshapes = [{ shape = \"box\", size = [0.2, 0.15, 0.1]",
            "yaw_deg = 5.0\nshapes = [{ shape = \"box\", size = [0.2, 0.15, 0.1]",
        )],
    );
    assert_eq!(summary["success"], true, "{text}");
    let change = summary["yaw_change_deg"].as_f64().unwrap();
    let error = summary["yaw_error_deg"].as_f64().unwrap();
    assert!(
        (change + 5.0).abs() < 2.0,
        "it turned square: {change}°\n{text}"
    );
    assert!(error.abs() < 2.0, "{error}°\n{text}");
}

#[test]
fn a_push_whose_force_fades_after_the_impact_does_not_fail() {
    // A 0.3 kg block met 7 cm off the pusher's centre: the impact knocks it ahead and the
    // regulation holds the advance, so the force stays below lost_force (1 N) for longer than
    // lost_time (0.5 s) while the tool is still at the object.
    let dir = scratch("dip");
    let task = dir.join("task.toml");
    std::fs::write(
        &task,
        default_task_with(&[
            ("mass = 2.0", "mass = 0.3"),
            ("start_position = [0.04,", "start_position = [0.07,"),
        ]),
    )
    .unwrap();
    let trace = dir.join("trace.csv");
    let run = run_cli(&dir, Some(&task), &["--trace", trace.to_str().unwrap()]);
    let summary = run.summary.clone().expect("summary");
    assert_eq!(summary["success"], true, "{}", run.stdout());
    let push = &summary["phases"][2];
    assert_eq!(push["action"], "push");
    let dt = shared_types::schema::default_task().scene().physics.dt;
    let (start, end) = (
        (push["start_s"].as_f64().unwrap() / dt) as u64,
        (push["end_s"].as_f64().unwrap() / dt) as u64,
    );
    let (mut longest, mut current) = (0u64, 0u64);
    for row in read_trace(&trace)
        .iter()
        .filter(|r| (start..end).contains(&r.cycle))
    {
        current = if -row.force[1] < 1.0 { current + 1 } else { 0 };
        longest = longest.max(current);
    }
    assert!(
        longest as f64 * dt > 0.5,
        "the force never stayed below 1 N for 0.5 s ({longest} cycles): the test shows nothing"
    );
}

const SMALL_SWEEP: &str = r#"name = "small"
task = "TASK"
samples = 2
seed = 5
strategies = ["closed-loop", "open-loop"]
map = ["offset", "mass"]

[parameters]
mass = { min = 0.5, max = 3.0 }
offset = { min = -0.04, max = 0.04 }
noise_seed = { min = 1, max = 100 }
"#;

fn sweep_json(dir: &std::path::Path, file: &std::path::Path, out: &str) -> serde_json::Value {
    let output = std::process::Command::new(supervisor_exe())
        .arg("sweep")
        .arg(file)
        .args(["--jobs", "2", "--quiet", "--out"])
        .arg(dir.join(out))
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json = dir.join(out).join("small.json");
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

#[test]
fn a_small_sweep_is_complete_and_repeatable() {
    let dir = scratch("sweep");
    let scenario = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/3.2a-heavy-block.toml");
    let file = dir.join("small.toml");
    std::fs::write(
        &file,
        SMALL_SWEEP.replace("TASK", scenario.to_str().unwrap()),
    )
    .unwrap();
    let mut first = sweep_json(&dir, &file, "a");
    let mut second = sweep_json(&dir, &file, "b");
    // Every strategy on every sample, each with its verdict and measures.
    let trials = first["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 4);
    for trial in trials {
        for field in [
            "sample",
            "strategy",
            "values",
            "success",
            "class",
            "position_error_m",
        ] {
            assert!(trial.get(field).is_some(), "no `{field}` in {trial}");
        }
        assert_eq!(trial["values"].as_object().unwrap().len(), 3, "{trial}");
    }
    let strategies = first["strategies"].as_array().unwrap();
    assert_eq!(strategies.len(), 2);
    for s in strategies {
        assert_eq!(s["trials"], 2);
        let [low, high] = [&s["wilson_95"][0], &s["wilson_95"][1]].map(|v| v.as_f64().unwrap());
        let rate = s["rate"].as_f64().unwrap();
        assert!(low <= rate && rate <= high, "{s}");
        assert_eq!(s["failures"].as_object().unwrap().len(), 6, "{s}");
    }
    let png = std::fs::read(dir.join("a").join("small-map.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // The same seed, the same results: everything but the timing. The verdicts, classes,
    // counts and plant times are equal; the final poses agree to 0.1 % (the ground truth the
    // supervisor holds last may be a cycle apart on a settling object: micrometres, and a few
    // millionths of a degree).
    first.as_object_mut().unwrap().remove("timing");
    second.as_object_mut().unwrap().remove("timing");
    assert!(same(&first, &second), "{first}\n{second}");
}

/// Equal JSON, numbers within 0.1 % (or 1e-4 absolute near zero).
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 1e-4 + 1e-3 * x.abs().max(y.abs())
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn a_bad_sweep_file_is_refused_with_file_line_and_field() {
    let dir = scratch("bad-sweep");
    let good = SMALL_SWEEP.replace("task = \"TASK\"\n", "");
    for (name, from, to, expected) in [
        ("unknown", "mass = {", "weight = {", ":8: field `weight`"),
        (
            "empty",
            "max = 3.0",
            "max = 0.1",
            ":8: field `parameters.mass.max`: the range is empty",
        ),
        ("zero", "samples = 2", "samples = 0", ":2: field `samples`"),
    ] {
        let file = dir.join(format!("{name}.toml"));
        assert!(good.contains(from));
        std::fs::write(&file, good.replacen(from, to, 1)).unwrap();
        let output = std::process::Command::new(supervisor_exe())
            .arg("sweep")
            .arg(&file)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{name}: {stderr}");
        assert!(
            stderr.contains(&format!("{}{expected}", file.display())),
            "{name}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}
