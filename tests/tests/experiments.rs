//! The paper's experiments (`scenarios/`), each through the real processes in lockstep, asserting
//! the qualitative outcome that `supervisor reproduce` tabulates. Sensor bias, drift and noise
//! are on in every scenario.

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use common::{run_cli, scratch, supervisor_exe};
use shared_types::schema::{
    load_task_file, Action, PushMode, PushParams, ReachParams, ResolvedTask, TranslateParams,
};
use supervisor::reproduce::Outcome;
use supervisor::summary::Summary;

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("scenarios")
}

fn scenario(file: &str) -> (PathBuf, ResolvedTask) {
    let path = scenarios_dir().join(file);
    let task = load_task_file(&path).unwrap_or_else(|e| panic!("{e}"));
    (path, task)
}

/// Run one scenario; its summary and the outcome the table would show.
fn run(file: &str) -> (Summary, Outcome) {
    let (path, task) = scenario(file);
    let dir = scratch(&format!("experiment-{file}"));
    let cli = run_cli(&dir, Some(&path), &["--quiet"]);
    assert!(
        matches!(cli.code(), Some(0 | 1)),
        "{file} did not run: {}\n{}",
        cli.stdout(),
        cli.stderr()
    );
    let summary: Summary = serde_json::from_value(cli.summary.clone().expect("summary written"))
        .expect("summary parses");
    let outcome = Outcome::of(&summary, &task);
    std::fs::remove_dir_all(&dir).ok();
    (summary, outcome)
}

fn assert_delivered(file: &str) -> Summary {
    let (summary, outcome) = run(file);
    assert_eq!(outcome, Outcome::Delivered, "{file}: {summary:#?}");
    summary
}

fn assert_contact_lost(file: &str) -> Summary {
    let (summary, outcome) = run(file);
    assert!(
        matches!(outcome, Outcome::ContactLost { .. }),
        "{file}: {outcome} {summary:#?}"
    );
    summary
}

fn assert_pushed_off_goal(file: &str, at_least: f64) -> Summary {
    let (summary, outcome) = run(file);
    let Outcome::OffGoal { error_m } = outcome else {
        panic!("{file}: {outcome} {summary:#?}")
    };
    assert!(error_m < 0.1, "{file}: {error_m}");
    assert!(
        summary.object_position[1] > at_least,
        "{file}: {summary:#?}"
    );
    summary
}

// 3.2: the line gripper in simulation, closed loop.

#[test]
fn line_pushes_and_aligns_the_heavy_block() {
    let s = assert_delivered("3.2a-heavy-block.toml");
    assert!(s.yaw_change_deg.abs() < 2.0, "{s:#?}");
}

/// The largest |tau_z| felt while pushing, N·m.
fn push_torque(summary: &Summary) -> f64 {
    summary
        .phases
        .iter()
        .filter(|p| p.action == "push")
        .map(|p| p.max_torque_z)
        .fold(0.0, f64::max)
}

#[test]
fn line_pushes_the_slab_with_a_fraction_of_the_heavy_blocks_torque() {
    // The same 2 cm off-centre contact: a tenth of the mass resists with a fraction of the
    // force, so the slab's torque about the contact is a fraction of the heavy block's.
    let slab = assert_delivered("3.2b-slab.toml");
    let (heavy, _) = run("3.2a-heavy-block.toml");
    let (slab_torque, heavy_torque) = (push_torque(&slab), push_torque(&heavy));
    assert!(heavy_torque > 0.0, "{heavy:#?}");
    assert!(
        slab_torque < 0.3 * heavy_torque,
        "slab {slab_torque} N·m against the heavy block's {heavy_torque} N·m"
    );
    assert!(slab.max_force < heavy.max_force, "{slab:#?}\n{heavy:#?}");
}

#[test]
fn line_keeps_the_disc_the_paper_lost() {
    // The paper's line pusher lost the disc (and so did this stack's until loss was judged on
    // a faded force with the tool running on): the disc drifts along the face, the force fades
    // while the regulation holds the push, and the push now closes in again instead of
    // failing. The table marks the disagreement with the paper.
    assert_delivered("3.2c-disc-line.toml");
}

#[test]
fn line_turns_the_corner_contact_block_flat_and_pushes_it() {
    let s = assert_delivered("3.2d-block-corner.toml");
    // It started 30° off and ends flat against the gripper.
    assert!((s.yaw_change_deg + 30.0).abs() < 3.0, "{s:#?}");
}

// 3.3: single point, line and two point on the paper's objects.

#[test]
fn point_pushes_the_tissue_pack() {
    assert_delivered("3.3a-point-tissue.toml");
}

#[test]
fn point_drags_the_wide_board_to_the_goal_turning_it_about_the_contact() {
    // As the paper reports: the board reaches the goal but turns about the sponge on the way.
    let s = assert_delivered("3.3b-point-board.toml");
    assert!(s.yaw_change_deg.abs() > 10.0, "{s:#?}");
}

#[test]
fn point_pushes_the_small_box() {
    assert_delivered("3.3c-point-box.toml");
}

#[test]
fn point_pushes_the_hollow_cylinder() {
    assert_delivered("3.3d-point-cylinder.toml");
}

#[test]
fn point_slips_off_the_paper_bundle_which_stays() {
    let s = assert_contact_lost("3.3e-point-paper-bundle.toml");
    assert!(s.object_position[1].abs() < 0.02, "{s:#?}");
}

#[test]
fn line_pushes_a_paper_bundle_on_a_board() {
    let s = assert_delivered("3.3f-line-bundle-on-board.toml");
    assert_eq!((s.delivered, s.objects.len()), (2, 2));
}

#[test]
fn line_pushes_two_paper_bundles_on_a_board() {
    let s = assert_delivered("3.3g-line-two-bundles-on-board.toml");
    assert_eq!((s.delivered, s.objects.len()), (3, 3));
    // The heavier stack needs the larger force.
    assert!(s.max_force > 15.0, "{s:#?}");
}

#[test]
fn line_pushes_the_tape_roll() {
    assert_delivered("3.3h-line-tape-roll.toml");
}

#[test]
fn two_point_pushes_the_disc_to_the_goal() {
    // As the paper reports. Before contact loss was judged on a faded force with the tool
    // running on, the disc was carried 4 cm sideways and ended off the goal.
    assert_delivered("3.3i-two-point-disc.toml");
}

#[test]
fn two_point_takes_a_spinner_weight_between_the_fingers() {
    // The weight facing the gripper slides between the fingers: the spinner is pushed along,
    // nearer the gripper than when contact began, so it stops short of the goal.
    assert_pushed_off_goal("3.3j-two-point-spinner-convex.toml", 0.2);
}

#[test]
fn two_point_pushes_the_spinner_by_its_concave_side() {
    assert_delivered("3.3k-two-point-spinner-concave.toml");
}

// 3.4: open and closed loop.

#[test]
fn open_loop_turned_block_aligns_passively() {
    assert_delivered("3.4a-open-loop-disoriented-block.toml");
}

#[test]
fn closed_loop_turned_block_is_delivered() {
    assert_delivered("3.4b-closed-loop-disoriented-block.toml");
}

#[test]
fn open_loop_oscillation_loses_buttons() {
    let (s, outcome) = run("3.4c-open-loop-buttons.toml");
    assert!(
        matches!(outcome, Outcome::PartlyDelivered { of: 3, .. }),
        "{outcome}"
    );
    assert!(s.delivered < 3, "{s:#?}");
}

#[test]
fn closed_loop_yaw_delivers_more_buttons_than_the_open_loop_oscillation() {
    // The same pile and push; only the yaw law differs. Turning with the felt torque keeps
    // buttons on the gripper that the open-loop oscillation lets escape.
    let (closed, outcome) = run("3.4d-closed-loop-buttons.toml");
    assert!(
        matches!(
            outcome,
            Outcome::PartlyDelivered { of: 3, .. } | Outcome::Delivered
        ),
        "{outcome}"
    );
    let (open, _) = run("3.4c-open-loop-buttons.toml");
    assert!(
        closed.delivered > open.delivered,
        "closed loop {} of 3, open loop {} of 3",
        closed.delivered,
        open.delivered
    );
}

#[test]
fn open_loop_half_contact_turns_the_stack_away() {
    let (s, outcome) = run("3.4e-open-loop-stack-half-contact.toml");
    assert!(matches!(outcome, Outcome::TurnedAway { .. }), "{outcome}");
    assert_eq!(s.delivered, 0);
}

#[test]
fn open_loop_near_centre_stack_aligns_passively() {
    assert_delivered("3.4f-open-loop-stack-near-centre.toml");
}

#[test]
fn closed_loop_half_contact_stack_is_delivered() {
    let s = assert_delivered("3.4g-closed-loop-stack-half-contact.toml");
    assert!(s.yaw_change_deg.abs() < 5.0, "{s:#?}");
}

#[test]
fn closed_loop_edge_contact_stack_is_delivered() {
    assert_delivered("3.4h-closed-loop-stack-edge-contact.toml");
}

// The scenario set as a whole.

/// The gains of an action, as text, or None for actions without gains.
fn gains(action: &Action) -> Option<String> {
    match action {
        Action::Push(PushParams {
            push_force,
            push_damping,
            max_speed,
            align_gain,
            align_rate,
            align_deadband,
            regulation_lever,
            align_speed_limit,
            support_force,
            support_damping,
            mode,
            yaw_amplitude,
            yaw_frequency,
            yaw_gain,
            ..
        }) => Some(format!(
            "push {mode:?}: F {push_force} D {push_damping} v {max_speed} k {align_gain} rate {align_rate} \
             band {align_deadband} lever {regulation_lever} valign {align_speed_limit} \
             support {support_force}/{support_damping} yaw {yaw_amplitude}/{yaw_frequency}/{yaw_gain}"
        )),
        Action::Translate(TranslateParams {
            speed,
            contact_force,
            support_force,
            support_damping,
            calibrate,
            ..
        }) => Some(format!(
            "translate: v {speed} F {contact_force} support {support_force}/{support_damping} \
             calibrate {calibrate}"
        )),
        Action::Reach(ReachParams {
            speed,
            contact_force,
            calibrate,
            ..
        }) => Some(format!(
            "reach: v {speed} F {contact_force} calibrate {calibrate}"
        )),
        _ => None,
    }
}

#[test]
fn one_set_of_gains_per_end_effector_and_sensor_errors_on_everywhere() {
    let mut sets: BTreeMap<(String, String), std::collections::BTreeSet<String>> = BTreeMap::new();
    let mut count = 0;
    for entry in std::fs::read_dir(scenarios_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        count += 1;
        let task = load_task_file(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(task.task.experiment.is_some(), "{}", path.display());
        let scene = task.scene();
        let errors = &scene.sensor.errors;
        assert!(
            errors.noise.iter().all(|n| *n > 0.0)
                && errors.bias.iter().any(|b| *b != 0.0)
                && errors.drift.iter().any(|d| *d != 0.0),
            "{}: sensor bias, drift and noise must be on",
            path.display()
        );
        assert!(
            task.task.sensing.wrench_filter_hz > 0.0,
            "{}",
            path.display()
        );
        for action in &task.task.actions {
            if let Some(g) = gains(action) {
                let kind = match action {
                    Action::Push(PushParams {
                        mode: PushMode::Drag,
                        ..
                    }) => "drag",
                    Action::Push(_) => "push",
                    Action::Reach(_) => "reach",
                    _ => "translate",
                };
                sets.entry((scene.end_effector.name.clone(), kind.to_string()))
                    .or_default()
                    .insert(g);
            }
        }
    }
    assert!(count >= 20, "only {count} scenarios");
    for ((end_effector, kind), set) in &sets {
        assert_eq!(set.len(), 1, "{end_effector} {kind}: {set:#?}");
    }
    let end_effectors: std::collections::BTreeSet<_> = sets.keys().map(|k| &k.0).collect();
    assert_eq!(end_effectors.len(), 3, "{end_effectors:?}");
}

#[test]
fn reproduce_writes_the_table_as_markdown_and_json() {
    let dir = scratch("reproduce");
    let output = std::process::Command::new(supervisor_exe())
        .arg("reproduce")
        .arg("--scenarios")
        .arg(scenarios_dir())
        .arg("--out")
        .arg(&dir)
        .args(["--only", "3.2a", "--only", "3.3e"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stdout}\n{stderr}");
    // Progress per scenario, then the table.
    assert!(
        stderr.contains("[ 1/2]") && stderr.contains("[ 2/2]"),
        "{stderr}"
    );
    let md = std::fs::read_to_string(dir.join("reproduce.md")).unwrap();
    assert!(md.starts_with("| exp. | § |"), "{md}");
    assert!(
        md.contains("| 3.2a | 3.2 |") && md.contains("| delivered | yes |"),
        "{md}"
    );
    assert!(
        md.contains("| 3.3e | 3.3 |") && md.contains("contact lost at"),
        "{md}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reproduce.json")).unwrap())
            .unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["outcome"]["kind"], "delivered");
    assert_eq!(rows[1]["outcome"]["kind"], "contact_lost");
    assert!(rows[1]["summary"]["contact_lost_s"].as_f64().unwrap() > 2.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_prints_its_report_as_one_json_document_when_asked() {
    let dir = scratch("reproduce-json");
    let output = std::process::Command::new(supervisor_exe())
        .arg("reproduce")
        .arg("--scenarios")
        .arg(scenarios_dir())
        .arg("--out")
        .arg(&dir)
        .args(["--only", "3.2a", "--json"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let printed: serde_json::Value = serde_json::from_str(&stdout).expect("stdout is JSON");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reproduce.json")).unwrap())
            .unwrap();
    assert_eq!(printed, written);
    assert_eq!(printed["rows"][0]["outcome"]["kind"], "delivered");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_refuses_a_folder_without_scenarios() {
    let dir = scratch("reproduce-empty");
    let output = std::process::Command::new(supervisor_exe())
        .arg("reproduce")
        .arg("--scenarios")
        .arg(&dir)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("no experiment scenarios"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_fourth_end_effector_needs_only_scene_data() {
    // A round bumper the controller has never heard of: the same actions push the block.
    let dir = scratch("bumper");
    let task = common::default_task_with(&[
        ("name = \"line\"", "name = \"bumper\""),
        (
            "shapes = [{ shape = \"box\", size = [0.15, 0.02, 0.04], offset = [0.0, 0.0, 0.02] }]",
            "shapes = [{ shape = \"cylinder\", radius = 0.03, height = 0.04, offset = [0.0, 0.0, 0.02] }]",
        ),
        ("start_position = [0.04, -0.125, 0.03]", "start_position = [0.0, -0.125, 0.03]"),
    ]);
    let path = dir.join("bumper.toml");
    std::fs::write(&path, task).unwrap();
    let cli = run_cli(&dir, Some(&path), &["--quiet"]);
    assert_eq!(cli.code(), Some(0), "{}\n{}", cli.stdout(), cli.stderr());
    std::fs::remove_dir_all(&dir).ok();
}
