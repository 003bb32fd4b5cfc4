//! The plant's canonical pushes against an independent engine: the same open-loop pushes of
//! the default task's block by its flat pusher, at offsets inside and outside the span where
//! the push is stable and with two pusher frictions, run by the plant's own world and by
//! MuJoCo (`tests/python/mujoco_push.py`, scene rebuilt from the same task file).
//!
//! Tolerances, and why:
//! - stable pushes (the contact spans the centre): both engines keep the block square to
//!   within a degree and to within half a degree of each other (what yaw there is comes from
//!   the sensor's yaw spring, modelled in both), and its drift across the push agrees within
//!   5 mm;
//! - rotating pushes: the same sense of turn, final yaws within 40 %, drift of the same sign
//!   and within a factor of two.
//!
//! Where the engines differ, the difference grows with the pusher's face friction (yaw 2–8 %
//! apart at µ 0.1, 13–36 % at µ 0.4; the plant's block drifts 25–45 % less): the face friction
//! is Rapier's in the plant, whose friction direction leans away from the slip at an off-centre
//! contact, the bias the plant corrects for the table but not for the pusher. The README's
//! physics section has the table.

mod common;

use serde_json::{json, Value};
use sim_plant::validation::{push, PushCase, PushOutcome, PushProtocol};
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

const OFFSETS: [f64; 4] = [0.0, 0.05, 0.09, 0.11];
const PUSHER_FRICTIONS: [f64; 2] = [0.1, 0.4];
/// Half the pusher's width: beyond it the contact no longer spans the block's centre.
const STABLE_SPAN: f64 = 0.075;

fn cases() -> Vec<PushCase> {
    PUSHER_FRICTIONS
        .iter()
        .flat_map(|&pusher_friction| {
            OFFSETS.iter().map(move |&offset| PushCase {
                offset,
                pusher_friction,
            })
        })
        .collect()
}

fn mujoco(task: &Path, protocol: &PushProtocol, cases: &[PushCase]) -> Vec<Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/mujoco_push.py");
    let mut child = Command::new(common::python::interpreter())
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the MuJoCo script");
    let request = json!({ "task": task, "protocol": protocol, "cases": cases });
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(request.to_string().as_bytes())
        .expect("write the request");
    let output = child.wait_with_output().expect("MuJoCo script");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("MuJoCo outcomes")
}

#[test]
fn canonical_pushes_agree_with_mujoco() {
    let task_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared-types/src/default_task.toml");
    let task = shared_types::schema::load_task_file(&task_path).expect("default task");
    let protocol = PushProtocol::default();
    let cases = cases();
    let theirs = mujoco(&task_path, &protocol, &cases);
    let ours: Vec<PushOutcome> = cases
        .iter()
        .map(|case| push(task.scene(), *case, &protocol))
        .collect();

    println!("| offset, pusher µ | plant: yaw, drift | MuJoCo: yaw, drift |\n|---|---|---|");
    for (o, t) in ours.iter().zip(&theirs) {
        println!(
            "| {:.0} cm, {} | {:.2}°, {:.1} mm | {:.2}°, {:.1} mm |",
            o.case.offset * 100.0,
            o.case.pusher_friction,
            o.yaw_deg,
            o.lateral_drift * 1e3,
            t["yaw_deg"].as_f64().unwrap(),
            t["lateral_drift"].as_f64().unwrap() * 1e3
        );
    }
    for (o, t) in ours.iter().zip(&theirs) {
        let (yaw, drift) = (
            t["yaw_deg"].as_f64().expect("yaw"),
            t["lateral_drift"].as_f64().expect("drift"),
        );
        let case = format!("{:?}: plant {o:?}, MuJoCo {t}", o.case);
        assert!(o.advance > 0.1, "{case}");
        if o.case.offset < STABLE_SPAN {
            assert!((o.yaw_deg - yaw).abs() < 0.5, "{case}");
            assert!(o.yaw_deg.abs() < 1.0 && yaw.abs() < 1.0, "{case}");
            assert!((o.lateral_drift - drift).abs() < 0.005, "{case}");
        } else {
            assert!(o.yaw_deg.signum() == yaw.signum(), "{case}");
            assert!((o.yaw_deg - yaw).abs() < 0.4 * yaw.abs(), "{case}");
            assert!(o.lateral_drift.signum() == drift.signum(), "{case}");
            let ratio = o.lateral_drift / drift;
            assert!((0.5..2.0).contains(&ratio), "{case}");
        }
    }
}
