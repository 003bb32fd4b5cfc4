//! Command mode, and following (or not following) the controller's twist.

use std::time::Duration;

use fri_driver::codec::InterfaceState;
use fri_driver::driver::Mode;
use fri_driver::protocol::Strategy;
use shared_types::status;

use crate::harness::{distance, driver_options, instance, lenient_config, realtime, Probe, Stack};

/// Drives at 5 cm/s along the tool's y axis for 0.5 s and checks where the TCP went.
fn follows_a_push(mode: Mode) {
    let _slot = realtime();
    let name = instance(match mode {
        Mode::Cartesian => "follow-cart",
        Mode::Joint => "follow-joint",
    });
    let mut probe = Probe::open(&name);
    let options = fri_driver::driver::DriverOptions {
        mode,
        ..driver_options(&name)
    };
    let stack = Stack::start(options, lenient_config(), 20_000);
    probe.until_commanding();
    probe.listen(Duration::from_millis(20));
    let start = probe.position();
    let driven = probe.drive([0.0, 0.05, 0.0], Duration::from_millis(500));
    // Let the motion ramp down and settle.
    probe.listen(Duration::from_millis(100));
    let end = probe.position();

    // The default mounting yaws the tool by 0 in the world: tool y is world +y.
    let moved = [end[0] - start[0], end[1] - start[1], end[2] - start[2]];
    // 500 states were published; a loaded machine makes the probe miss some, and a late
    // answer is a hold.
    assert!(driven.answered > 200, "{driven:?}");
    assert!(driven.applied * 2 > driven.answered, "{driven:?}");
    assert!(driven.fastest_y > 0.045, "{driven:?}");
    // Without real-time scheduling a loaded machine holds for some of the 500 ms: the bound
    // below is the direction and the order of the motion, not its timing.
    assert!(
        (0.010..0.032).contains(&moved[1]),
        "{mode:?}: moved {moved:?} for 25 mm along +y"
    );
    assert!(
        moved[0].abs() < 1e-3 && moved[2].abs() < 1e-3,
        "{mode:?}: {moved:?}"
    );

    let snapshot = stack.snapshot();
    let ended = stack.stop(Duration::from_secs(3));
    let summary = ended.driver.expect("a clean stop");
    assert_eq!(ended.emulator.counters().command_entries, 1);
    assert!(
        ended.emulator.fallbacks().is_empty(),
        "{:?}",
        ended.emulator.fallbacks()
    );
    let expected = match mode {
        Mode::Cartesian => Strategy::CartesianImpedance,
        Mode::Joint => Strategy::JointPosition,
    };
    assert_eq!(ended.emulator.strategy(), expected);
    // About 600 cycles of wall clock; a shared machine's stalls take some of them, and the
    // motion itself is checked above.
    assert!(summary.commanded_cycles > 300, "{summary:?}");
    assert_eq!(summary.rejected, 0);
    assert_eq!(summary.malformed, 0);
    assert!(snapshot.counters.answers > 300, "{snapshot:?}");
}

#[test]
fn cartesian_mode_reaches_command_mode_and_follows_a_twist() {
    follows_a_push(Mode::Cartesian);
}

#[test]
fn joint_mode_follows_a_twist_through_the_measured_jacobian() {
    follows_a_push(Mode::Joint);
}

/// Joint mode, driving at 5 cm/s for `duration` with the robot file's joint speed cap at
/// `cap_deg_s`: the fastest joint setpoint change the emulator saw, deg/s, and how far the TCP
/// moved along +y.
fn fastest_joint_under_a_cap(cap_deg_s: f64, duration: Duration) -> (f64, f64) {
    let name = instance("joint-cap");
    let mut probe = Probe::open(&name);
    let mut options = fri_driver::driver::DriverOptions {
        mode: Mode::Joint,
        ..driver_options(&name)
    };
    options.protective.max_joint_speed_deg_s = cap_deg_s;
    let stack = Stack::start(options, lenient_config(), 20_000);
    probe.until_commanding();
    probe.listen(Duration::from_millis(20));
    let start = probe.position();
    probe.drive([0.0, 0.05, 0.0], duration);
    probe.listen(Duration::from_millis(100));
    let moved = probe.position()[1] - start[1];
    let fastest = stack.snapshot().fastest_joint_deg_s;
    stack.stop(Duration::from_secs(3));
    (fastest, moved)
}

#[test]
fn the_joint_speed_cap_of_the_robot_file_bounds_every_joint_step() {
    let _slot = realtime();
    // Uncapped (the ceiling), the push turns some joint faster than 2 deg/s; capped at 1 deg/s
    // no joint setpoint moves faster, whatever the twist asks, and the TCP covers less ground.
    let (free, moved_free) = fastest_joint_under_a_cap(110.0, Duration::from_millis(500));
    let (capped, moved_capped) = fastest_joint_under_a_cap(1.0, Duration::from_millis(500));
    assert!(free > 2.0, "uncapped: fastest joint {free} deg/s");
    // The setpoint travels as f32: a few ulps of a radian per cycle on top of the cap.
    assert!(
        capped <= 1.02,
        "capped at 1 deg/s: fastest joint {capped} deg/s"
    );
    assert!(
        moved_capped > 0.0 && moved_capped < moved_free,
        "moved {moved_capped} m capped, {moved_free} m free"
    );
}

#[test]
fn a_stale_controller_makes_the_driver_hold_while_it_keeps_answering() {
    let _slot = realtime();
    let name = instance("stale");
    let mut probe = Probe::open(&name);
    let stack = Stack::start(driver_options(&name), lenient_config(), 20_000);
    probe.until_commanding();
    probe.drive([0.0, 0.05, 0.0], Duration::from_millis(300));
    let before = probe.last_diagnostics.expect("diagnostics");
    // The controller falls silent. Three cycles later the gate holds; the motion ramps down
    // within 5 ms at the default acceleration limit.
    probe.listen(Duration::from_millis(150));
    let held_at = probe.position();
    let then = stack.snapshot().counters;
    probe.listen(Duration::from_millis(300));
    let held = probe.last_state.expect("a state");
    let after = probe.last_diagnostics.expect("diagnostics");

    assert!(
        distance(held_at, held.tcp_pose.position) < 1e-5,
        "the TCP moved while holding: {held_at:?} -> {:?}",
        held.tcp_pose.position
    );
    assert_eq!(
        held.status & (status::HOLDING | status::COMMAND_STALE),
        status::HOLDING | status::COMMAND_STALE,
        "{held:?}"
    );
    assert_eq!(held.tcp_twist.linear, [0.0; 3]);
    // Every cycle since the silence (but the first three) held for want of a command.
    assert!(
        after.commands_missed + 10 >= before.commands_missed + (after.seq - before.seq),
        "missed {} -> {} over cycles {} -> {}",
        before.commands_missed,
        after.commands_missed,
        before.seq,
        after.seq
    );
    // Still commanding, still answered: the robot is held, not dropped.
    assert_eq!(after.state, 2);
    let now = stack.snapshot();
    assert_eq!(now.state, Some(InterfaceState::Command));
    let (sent, answered) = (
        now.counters.measurements - then.measurements,
        now.counters.answers - then.answers,
    );
    assert!(
        sent >= 100 && answered * 10 >= sent * 8,
        "{answered} of {sent} measurements answered while holding"
    );
    let ended = stack.stop(Duration::from_secs(3));
    ended.driver.expect("a clean stop");
    assert!(ended.emulator.fallbacks().is_empty());
}

#[test]
fn drives_off_in_command_mode_are_mirrored_and_commanding_resumes_from_the_measured_pose() {
    let _slot = realtime();
    let name = instance("power");
    let mut probe = Probe::open(&name);
    // An enabling switch let go for 0.3 s in the middle of a push: the KRC stays in command
    // mode and reports the drives off.
    let config = krc_emulator::KrcConfig {
        faults: krc_emulator::FaultConfig {
            drives_off: Some(krc_emulator::PowerCut {
                start_cycle: 600,
                cycles: 300,
            }),
            ..krc_emulator::FaultConfig::default()
        },
        ..lenient_config()
    };
    let stack = Stack::start(driver_options(&name), config, 20_000);
    probe.until_commanding();
    let mut returned_at = None;
    let deadline = std::time::Instant::now() + Duration::from_secs(4);
    while std::time::Instant::now() < deadline {
        probe.drive([0.0, 0.05, 0.0], Duration::from_millis(20));
        let returns = stack.snapshot().counters.power_returns;
        match returned_at {
            None if returns > 0 => returned_at = Some(probe.position()),
            // Half a second of pushing after the power came back.
            Some(_) if stack.snapshot().counters.measurements > 1_500 => break,
            _ => {}
        }
    }
    let end = probe.position();
    let ended = stack.stop(Duration::from_secs(3));
    ended.driver.expect("a clean stop");
    let counters = ended.emulator.counters();
    assert_eq!(counters.power_returns, 1, "{counters:?}");
    // The driver went on answering while the drives were off.
    assert!(counters.unpowered_answers > 100, "{counters:?}");
    let steps = ended.emulator.power_on_steps();
    assert_eq!(steps.len(), 1, "{steps:?}");
    let step = steps[0];
    assert!(
        step.position_m < 1e-4 && step.rotation_rad < 0.1_f64.to_radians(),
        "the first command after the power's return is {:.3} mm / {:.4}° from the arm",
        step.position_m * 1e3,
        step.rotation_rad.to_degrees()
    );
    assert!(
        ended.emulator.fallbacks().is_empty(),
        "{:?}",
        ended.emulator.fallbacks()
    );
    // And the push went on after it.
    let resumed = end[1] - returned_at.expect("the power came back")[1];
    assert!(
        resumed > 0.005,
        "moved {resumed} m after the power came back"
    );
}
