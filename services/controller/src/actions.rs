//! Execution of one atomic action: the twist it commands for each state and the sub-goal that
//! ends it. The end conditions are evaluated here, where the state arrives, from the same data
//! the command is computed from; the supervisor confirms by sending the next action. This
//! keeps the lockstep trace deterministic with no extra hop per cycle.

use nalgebra::{UnitQuaternion, Vector3};
use shared_types::{
    ActionKind, ActionOrder, ActionOutcome, ActionSpec, ActionStatus, EndReason, Frame, PushMode,
    PushParams, RobotState, Twist, YawMode,
};

use crate::filter::WrenchFilter;
use crate::laws::{admittance, alignment, oscillation, regulated_push_speed, yaw_feedback};

/// What one action does with one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Command this twist (tool frame).
    Move(Twist),
    /// The action is over.
    End(ActionOutcome, EndReason),
}

/// Where the action started, fixed at its first state.
#[derive(Debug, Clone, Copy)]
struct Start {
    stamp_ns: u64,
    position: Vector3<f64>,
    /// The push direction (tool y) in the world at the start, projected on the table plane.
    push_direction: Vector3<f64>,
    /// Yaw of the tool about world z at the start, rad.
    yaw: f64,
}

fn yaw_of(rotation: &UnitQuaternion<f64>) -> f64 {
    rotation.euler_angles().2
}

/// Wrap an angle to (-pi, pi].
fn wrap_angle(angle: f64) -> f64 {
    let a = angle.rem_euclid(std::f64::consts::TAU);
    if a > std::f64::consts::PI {
        a - std::f64::consts::TAU
    } else {
        a
    }
}

/// Consecutive states a contact condition must hold before it ends an action: one noisy
/// sample must not end a reach.
pub const CONTACT_CONFIRM: u32 = 3;

/// Time over which a translate ramps up to its speed, s. The sensor also feels the tool's own
/// inertia: a step to 3 cm/s reads as a 2.5 N push back, which would end a translate that looks
/// for a light object's 0.2 N at once. Ramped, the inertial force stays near 0.03 N.
pub const TRANSLATE_RAMP_S: f64 = 0.5;

/// Smallest contact force the lever arm `tau_z / F_y` is divided by, N: without contact the
/// ratio means nothing, and must not become infinite.
const LEVER_FORCE_FLOOR: f64 = 0.1;

/// Sums of the wrench over a calibration window.
#[derive(Debug, Clone, Default)]
struct Window {
    sum: [f64; 6],
    samples: u32,
}

/// One action in progress.
#[derive(Debug, Clone)]
pub struct ActionRunner {
    order: ActionOrder,
    start: Option<Start>,
    lost_since_ns: Option<u64>,
    confirmed: u32,
    window: Option<Window>,
    calibration: Option<[f64; 6]>,
    filter: WrenchFilter,
    max_force: f64,
    max_torque_z: f64,
    travelled: f64,
}

fn orientation(state: &RobotState) -> UnitQuaternion<f64> {
    let [x, y, z, w] = state.tcp_pose.orientation;
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
}

/// Check that a state can be acted on; names the first bad field.
pub fn validate_state(state: &RobotState) -> Result<(), &'static str> {
    let groups: [(&'static str, &[f64]); 6] = [
        ("tcp_pose.position", &state.tcp_pose.position),
        ("tcp_pose.orientation", &state.tcp_pose.orientation),
        ("tcp_twist.linear", &state.tcp_twist.linear),
        ("tcp_twist.angular", &state.tcp_twist.angular),
        ("wrench.force", &state.wrench.force),
        ("wrench.torque", &state.wrench.torque),
    ];
    for (name, values) in groups {
        if values.iter().any(|v| !v.is_finite()) {
            return Err(name);
        }
    }
    let norm: f64 = state
        .tcp_pose
        .orientation
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err("tcp_pose.orientation");
    }
    if state.wrench_frame != Frame::Tool as u32 {
        return Err("wrench_frame");
    }
    Ok(())
}

impl ActionRunner {
    /// Prepare an action.
    pub fn new(order: ActionOrder) -> Self {
        Self {
            order,
            start: None,
            lost_since_ns: None,
            confirmed: 0,
            window: (calibration_time(&order.action) > 0.0).then(Window::default),
            calibration: None,
            filter: WrenchFilter::new(order.wrench_filter_hz),
            max_force: 0.0,
            max_torque_z: 0.0,
            travelled: 0.0,
        }
    }

    /// The sensor offsets measured by this action's calibration, once (to be subtracted from
    /// every later measurement).
    pub fn take_calibration(&mut self) -> Option<[f64; 6]> {
        self.calibration.take()
    }

    /// Whether a contact condition has now held for [`CONTACT_CONFIRM`] states in a row.
    fn confirm(&mut self, holds: bool) -> bool {
        self.confirmed = if holds { self.confirmed + 1 } else { 0 };
        self.confirmed >= CONTACT_CONFIRM
    }

    /// During the calibration window at the start of a reach or translate: accumulate and hold
    /// still (a translate keeps pressing on the support). Returns the twist while the window
    /// lasts, None once it is over.
    fn calibrate(&mut self, state: &RobotState, elapsed: f64) -> Option<Twist> {
        let press = match self.order.action {
            ActionSpec::Translate(t) => Some(t),
            _ => None,
        };
        let window = self.window.as_mut()?;
        let w = &state.wrench;
        let values = w.components();
        if elapsed < calibration_time(&self.order.action) {
            for (sum, v) in window.sum.iter_mut().zip(values) {
                *sum += v;
            }
            window.samples += 1;
            let mut twist = Twist::default();
            if let Some(t) = press {
                twist.linear[2] =
                    admittance(w.force[2], t.support_force, t.support_damping, t.speed);
            }
            return Some(twist);
        }
        let window = self.window.take()?;
        if window.samples > 0 {
            let n = window.samples as f64;
            let mut offsets = window.sum.map(|s| s / n);
            if press.is_some() {
                // On the support only the torque about z is known to be zero: the support
                // pushes up and rubs, so the forces stay as measured.
                offsets = [0.0, 0.0, 0.0, 0.0, 0.0, offsets[5]];
            }
            self.calibration = Some(offsets);
        }
        None
    }

    /// The action's kind.
    pub fn kind(&self) -> ActionKind {
        self.order.action.kind()
    }

    /// The action's sequence number.
    pub fn seq(&self) -> u64 {
        self.order.seq
    }

    /// A report on this action at `state_seq`.
    pub fn report(
        &self,
        state_seq: u64,
        outcome: ActionOutcome,
        reason: EndReason,
    ) -> ActionStatus {
        ActionStatus {
            action_seq: self.order.seq,
            state_seq,
            outcome: outcome as u32,
            reason: reason as u32,
            max_force: self.max_force,
            max_torque_z: self.max_torque_z,
            travelled: self.travelled,
            detail: [0; 32],
        }
    }

    /// The twist for this (validated) state, or the end of the action.
    pub fn step(&mut self, state: &RobotState) -> Step {
        let state = &self.filter.apply(state);
        let rotation = orientation(state);
        let position = Vector3::from(state.tcp_pose.position);
        let start = *self.start.get_or_insert_with(|| {
            let mut push = rotation * Vector3::y();
            push.z = 0.0;
            Start {
                stamp_ns: state.stamp_ns,
                position,
                push_direction: push.try_normalize(1e-9).unwrap_or_else(Vector3::y),
                yaw: yaw_of(&rotation),
            }
        });
        let force = Vector3::from(state.wrench.force);
        let torque_z = state.wrench.torque[2];
        self.max_force = self.max_force.max(force.norm());
        self.max_torque_z = self.max_torque_z.max(torque_z.abs());
        let moved = position - start.position;
        self.travelled = (moved.x * moved.x + moved.y * moved.y).sqrt();
        let elapsed = state.stamp_ns.saturating_sub(start.stamp_ns) as f64 * 1e-9;
        if self
            .order
            .action
            .timeout()
            .is_some_and(|timeout| elapsed >= timeout)
        {
            return Step::End(ActionOutcome::Failed, EndReason::Timeout);
        }
        if let Some(twist) = self.calibrate(state, elapsed) {
            return Step::Move(twist);
        }
        let mut twist = Twist::default();
        match self.order.action {
            ActionSpec::Idle => {}
            ActionSpec::Reach(r) => {
                if self.confirm(force.z >= r.contact_force) {
                    return Step::End(ActionOutcome::Done, EndReason::SupportContact);
                }
                twist.linear[2] = -r.speed;
            }
            ActionSpec::Translate(t) => {
                if self.confirm(-force.y >= t.contact_force) {
                    return Step::End(ActionOutcome::Done, EndReason::ObjectContact);
                }
                let moving_for = elapsed - t.calibrate.max(0.0);
                twist.linear[1] = t.speed * (moving_for / TRANSLATE_RAMP_S).clamp(0.0, 1.0);
                twist.linear[2] = admittance(force.z, t.support_force, t.support_damping, t.speed);
            }
            ActionSpec::Push(p) => {
                if moved.dot(&start.push_direction) >= p.distance {
                    return Step::End(ActionOutcome::Done, EndReason::DistanceReached);
                }
                if self.contact_lost(&p, state.stamp_ns, &force) {
                    return Step::End(ActionOutcome::Failed, EndReason::ContactLost);
                }
                twist = push_twist(&p, &force, torque_z, elapsed);
            }
            ActionSpec::Raise(r) => {
                if position.z - start.position.z >= r.height {
                    return Step::End(ActionOutcome::Done, EndReason::HeightReached);
                }
                twist.linear[2] = r.speed;
            }
            ActionSpec::Reorient(r) => {
                let turned = wrap_angle(yaw_of(&rotation) - start.yaw);
                if turned.abs() >= r.angle.abs() {
                    return Step::End(ActionOutcome::Done, EndReason::AngleReached);
                }
                twist.angular[2] = r.rate.copysign(r.angle);
            }
            ActionSpec::Disconnect(d) => {
                let risen = position.z - start.position.z;
                let released = force.norm() < d.release_force;
                if risen >= d.height && released {
                    return Step::End(ActionOutcome::Done, EndReason::ContactReleased);
                }
                // Back away from the object while still touching it, so the tool does not
                // rub up its face; rise throughout.
                if !released {
                    twist.linear[1] = -d.speed;
                }
                twist.linear[2] = d.speed;
            }
        }
        Step::Move(twist)
    }

    /// Whether object contact has stayed below the push's `lost_force` for its `lost_time`.
    fn contact_lost(&mut self, p: &PushParams, stamp_ns: u64, force: &Vector3<f64>) -> bool {
        // A push feels the object against its face; a drag feels it under the tool.
        let contact = match p.mode {
            PushMode::Push => -force.y,
            PushMode::Drag => force.z,
        };
        // lost_force 0: the objects are too light to be felt, so loss is not judged.
        if p.lost_force > 0.0 && contact < p.lost_force {
            let since = *self.lost_since_ns.get_or_insert(stamp_ns);
            (stamp_ns - since) as f64 * 1e-9 >= p.lost_time
        } else {
            self.lost_since_ns = None;
            false
        }
    }
}

/// The seconds of sensor calibration an action starts with (0: none).
fn calibration_time(action: &ActionSpec) -> f64 {
    match action {
        ActionSpec::Reach(r) => r.calibrate,
        ActionSpec::Translate(t) => t.calibrate,
        _ => 0.0,
    }
}

/// The twist of a push (or drag) in contact, `elapsed` s after it started.
fn push_twist(p: &PushParams, force: &Vector3<f64>, torque_z: f64, elapsed: f64) -> Twist {
    let mut twist = Twist::default();
    match p.mode {
        PushMode::Drag => twist.linear[1] = p.max_speed,
        PushMode::Push => {
            // The contact's lever arm about the tool centre, |tau_z / F_y|: what the torque
            // says about the offset, independent of how hard the object resists.
            let lever = torque_z / (-force.y).max(p.lost_force).max(LEVER_FORCE_FLOOR);
            let speed_limit = if p.align {
                regulated_push_speed(p.max_speed, lever, p.regulation_lever)
            } else {
                p.max_speed
            };
            twist.linear[1] = admittance(force.y, -p.push_force, p.push_damping, speed_limit);
            if p.align {
                let band = p.align_deadband * (-force.y).max(0.0);
                twist.linear[0] = alignment(torque_z, p.align_gain, band, p.align_speed_limit);
            }
        }
    }
    twist.angular[2] = match p.yaw {
        YawMode::None => 0.0,
        YawMode::Oscillate => oscillation(p.yaw_amplitude, p.yaw_frequency, elapsed),
        YawMode::Torque => yaw_feedback(torque_z, p.yaw_gain, p.yaw_amplitude),
    };
    twist.linear[2] = admittance(force.z, p.support_force, p.support_damping, p.max_speed);
    twist
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{
        DisconnectParams, RaiseParams, ReachParams, ReorientParams, TranslateParams,
    };

    fn state(seq: u64, position: [f64; 3], force: [f64; 3], torque_z: f64) -> RobotState {
        let mut s = RobotState {
            seq,
            stamp_ns: seq * 1_000_000,
            wrench_frame: Frame::Tool as u32,
            ..Default::default()
        };
        s.tcp_pose.position = position;
        s.wrench.force = force;
        s.wrench.torque[2] = torque_z;
        s
    }

    fn order(action: ActionSpec, wrench_filter_hz: f64) -> ActionOrder {
        ActionOrder {
            seq: 1,
            action,
            wrench_filter_hz,
        }
    }

    fn runner(action: ActionSpec) -> ActionRunner {
        ActionRunner::new(order(action, 0.0))
    }

    fn reach() -> ReachParams {
        ReachParams {
            speed: 0.02,
            contact_force: 2.0,
            calibrate: 0.0,
            timeout: 10.0,
        }
    }

    fn translate() -> TranslateParams {
        TranslateParams {
            speed: 0.02,
            contact_force: 2.0,
            support_force: 2.0,
            support_damping: 400.0,
            calibrate: 0.0,
            timeout: 10.0,
        }
    }

    /// A push without alignment or yaw motion.
    fn push() -> PushParams {
        PushParams {
            distance: 0.1,
            push_force: 15.0,
            push_damping: 200.0,
            max_speed: 0.02,
            align: false,
            align_gain: 0.2,
            align_deadband: 0.0,
            regulation_lever: 0.0,
            align_speed_limit: 0.05,
            support_force: 2.0,
            support_damping: 400.0,
            lost_force: 1.0,
            lost_time: 0.5,
            mode: PushMode::Push,
            yaw: YawMode::None,
            yaw_amplitude: 0.2,
            yaw_frequency: 1.0 / std::f64::consts::TAU,
            yaw_gain: 2.0,
            timeout: 10.0,
        }
    }

    #[test]
    fn filtered_reach_ignores_a_short_spike_but_not_lasting_contact() {
        let filtered = || ActionRunner::new(order(ActionSpec::Reach(reach()), 20.0));
        let spike = |r: &mut ActionRunner| {
            r.step(&state(0, [0.0; 3], [0.0; 3], 0.0));
            (1..=5)
                .map(|ms| r.step(&state(ms, [0.0; 3], [0.0, 0.0, 5.0], 0.0)))
                .any(|s| matches!(s, Step::End(..)))
        };
        // Five 1 ms samples of 5 N: a noise burst to a filtered reach, contact to a raw one.
        assert!(!spike(&mut filtered()));
        assert!(spike(&mut runner(ActionSpec::Reach(reach()))));
        // Contact that lasts ends the filtered reach too, within a few time constants.
        let mut r = filtered();
        r.step(&state(0, [0.0; 3], [0.0; 3], 0.0));
        let ended = (1..=100).find(|ms| {
            matches!(
                r.step(&state(*ms, [0.0; 3], [0.0, 0.0, 5.0], 0.0)),
                Step::End(..)
            )
        });
        assert!(matches!(ended, Some(5..=40)), "{ended:?}");
    }

    #[test]
    fn reach_descends_until_support_force() {
        let mut r = runner(ActionSpec::Reach(reach()));
        let Step::Move(t) = r.step(&state(0, [0.0; 3], [0.0; 3], 0.0)) else {
            panic!()
        };
        assert_eq!(t.linear, [0.0, 0.0, -0.02]);
        // One sample over the threshold is not yet contact; three in a row are.
        assert!(matches!(
            r.step(&state(1, [0.0; 3], [0.0, 0.0, 2.5], 0.0)),
            Step::Move(_)
        ));
        assert!(matches!(
            r.step(&state(2, [0.0; 3], [0.0, 0.0, 0.5], 0.0)),
            Step::Move(_)
        ));
        assert!(matches!(
            r.step(&state(3, [0.0; 3], [0.0, 0.0, 2.5], 0.0)),
            Step::Move(_)
        ));
        assert!(matches!(
            r.step(&state(4, [0.0; 3], [0.0, 0.0, 2.5], 0.0)),
            Step::Move(_)
        ));
        assert_eq!(
            r.step(&state(5, [0.0; 3], [0.0, 0.0, 2.5], 0.0)),
            Step::End(ActionOutcome::Done, EndReason::SupportContact)
        );
    }

    #[test]
    fn translate_ends_on_object_contact() {
        let mut r = runner(ActionSpec::Translate(translate()));
        // The speed ramps up over TRANSLATE_RAMP_S (0.5 s), so that the tool's inertia does
        // not read as contact.
        for (ms, speed) in [(0, 0.0), (250, 0.01), (600, 0.02)] {
            let Step::Move(t) = r.step(&state(ms, [0.0; 3], [0.0, -0.1, 2.0], 0.0)) else {
                panic!()
            };
            assert!(
                (t.linear[1] - speed).abs() < 1e-12,
                "{ms} ms: {:?}",
                t.linear
            );
        }
        r.step(&state(601, [0.0; 3], [0.0, -3.0, 2.0], 0.0));
        r.step(&state(602, [0.0; 3], [0.0, -3.0, 2.0], 0.0));
        assert_eq!(
            r.step(&state(603, [0.0; 3], [0.0, -3.0, 2.0], 0.0)),
            Step::End(ActionOutcome::Done, EndReason::ObjectContact)
        );
    }

    #[test]
    fn push_aligns_only_when_asked_and_ends_at_distance() {
        let mut aligned = runner(ActionSpec::Push(PushParams {
            align: true,
            ..push()
        }));
        let mut blind = runner(ActionSpec::Push(push()));
        let s = state(0, [0.0; 3], [0.0, -10.0, 2.0], -0.5);
        let Step::Move(a) = aligned.step(&s) else {
            panic!()
        };
        let Step::Move(b) = blind.step(&s) else {
            panic!()
        };
        assert!(a.linear[0] > 0.0);
        assert_eq!(b.linear[0], 0.0);
        assert!((a.linear[1] - 0.02).abs() < 1e-12, "{:?}", a.linear);
        assert_eq!(
            aligned.step(&state(1, [0.0, 0.1, 0.0], [0.0, -10.0, 2.0], 0.0)),
            Step::End(ActionOutcome::Done, EndReason::DistanceReached)
        );
    }

    #[test]
    fn push_distance_is_measured_along_the_initial_push_direction() {
        // The push starts along world +y (tool y), then the tool turns 90° about z, so that
        // its y axis points along world -x.
        let turned = |seq, position| {
            let mut s = state(seq, position, [0.0, -10.0, 2.0], 0.0);
            let q = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
            s.tcp_pose.orientation = [q.i, q.j, q.k, q.w];
            s
        };
        let start = state(0, [0.0; 3], [0.0, -10.0, 2.0], 0.0);
        // 0.2 m along the turned tool's y: not along the initial push direction.
        let mut r = runner(ActionSpec::Push(push()));
        r.step(&start);
        assert!(matches!(
            r.step(&turned(1, [-0.2, 0.0, 0.0])),
            Step::Move(_)
        ));
        // 0.1 m along world +y, sideways to the turned tool: the distance is reached.
        let mut r = runner(ActionSpec::Push(push()));
        r.step(&start);
        assert_eq!(
            r.step(&turned(1, [0.0, 0.1, 0.0])),
            Step::End(ActionOutcome::Done, EndReason::DistanceReached)
        );
    }

    #[test]
    fn push_fails_when_contact_stays_lost() {
        let mut r = runner(ActionSpec::Push(push()));
        r.step(&state(0, [0.0; 3], [0.0, -10.0, 2.0], 0.0));
        assert!(matches!(
            r.step(&state(100, [0.0; 3], [0.0, -0.2, 2.0], 0.0)),
            Step::Move(_)
        ));
        assert!(matches!(
            r.step(&state(500, [0.0; 3], [0.0, -0.2, 2.0], 0.0)),
            Step::Move(_)
        ));
        assert_eq!(
            r.step(&state(600, [0.0; 3], [0.0, -0.2, 2.0], 0.0)),
            Step::End(ActionOutcome::Failed, EndReason::ContactLost)
        );
    }

    #[test]
    fn disconnect_needs_height_and_release() {
        let mut r = runner(ActionSpec::Disconnect(DisconnectParams {
            speed: 0.02,
            height: 0.1,
            release_force: 2.0,
            timeout: 10.0,
        }));
        r.step(&state(0, [0.0; 3], [0.0, -5.0, 2.0], 0.0));
        assert!(matches!(
            r.step(&state(1, [0.0, 0.0, 0.2], [0.0, -5.0, 0.0], 0.0)),
            Step::Move(_)
        ));
        assert!(matches!(
            r.step(&state(2, [0.0, 0.0, 0.05], [0.0; 3], 0.0)),
            Step::Move(_)
        ));
        assert_eq!(
            r.step(&state(3, [0.0, 0.0, 0.1], [0.0; 3], 0.0)),
            Step::End(ActionOutcome::Done, EndReason::ContactReleased)
        );
    }

    #[test]
    fn drag_advances_at_speed_and_holds_the_pressing_force() {
        let mut r = runner(ActionSpec::Push(PushParams {
            support_force: 5.0,
            mode: PushMode::Drag,
            ..push()
        }));
        // Pressing 3 N on top of the object: keep advancing, press harder.
        let Step::Move(t) = r.step(&state(0, [0.0; 3], [0.0, 2.0, 3.0], 0.0)) else {
            panic!()
        };
        assert_eq!(t.linear[1], 0.02);
        assert!(t.linear[2] < 0.0);
        // Nothing under the tool for longer than lost_time: the point slipped off.
        r.step(&state(1, [0.0; 3], [0.0, 0.0, 0.0], 0.0));
        assert_eq!(
            r.step(&state(700, [0.0; 3], [0.0, 0.0, 0.0], 0.0)),
            Step::End(ActionOutcome::Failed, EndReason::ContactLost)
        );
    }

    #[test]
    fn push_oscillates_open_loop_or_turns_by_torque() {
        let s0 = state(0, [0.0; 3], [0.0, -5.0, 2.0], -0.1);
        let mut open = runner(ActionSpec::Push(PushParams {
            yaw: YawMode::Oscillate,
            ..push()
        }));
        open.step(&s0);
        let quarter = (std::f64::consts::FRAC_PI_2 * 1000.0) as u64;
        let Step::Move(t) = open.step(&state(quarter, [0.0; 3], [0.0, -5.0, 2.0], -0.1)) else {
            panic!()
        };
        assert!((t.angular[2] - 0.2).abs() < 1e-3, "{:?}", t.angular);
        let mut closed = runner(ActionSpec::Push(PushParams {
            yaw: YawMode::Torque,
            ..push()
        }));
        let Step::Move(t) = closed.step(&s0) else {
            panic!()
        };
        assert!((t.angular[2] - 0.2).abs() < 1e-12, "{:?}", t.angular);
    }

    #[test]
    fn raise_ends_at_height() {
        let mut r = runner(ActionSpec::Raise(RaiseParams {
            speed: 0.02,
            height: 0.05,
            timeout: 10.0,
        }));
        let Step::Move(t) = r.step(&state(0, [0.0; 3], [0.0, -5.0, 3.0], 0.0)) else {
            panic!()
        };
        assert_eq!(t.linear[2], 0.02);
        assert_eq!(
            r.step(&state(1, [0.0, 0.0, 0.05], [0.0, -5.0, 3.0], 0.0)),
            Step::End(ActionOutcome::Done, EndReason::HeightReached)
        );
    }

    #[test]
    fn reorient_turns_by_the_angle_in_its_direction() {
        let mut r = runner(ActionSpec::Reorient(ReorientParams {
            rate: 0.2,
            angle: -0.5,
            timeout: 10.0,
        }));
        let Step::Move(t) = r.step(&state(0, [0.0; 3], [0.0; 3], 0.0)) else {
            panic!()
        };
        assert_eq!(t.angular[2], -0.2);
        let mut turned = state(1, [0.0; 3], [0.0; 3], 0.0);
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -0.5);
        turned.tcp_pose.orientation = [q.i, q.j, q.k, q.w];
        assert_eq!(
            r.step(&turned),
            Step::End(ActionOutcome::Done, EndReason::AngleReached)
        );
    }

    #[test]
    fn reach_calibrates_all_offsets_in_free_air_before_descending() {
        let mut r = runner(ActionSpec::Reach(ReachParams {
            calibrate: 0.1,
            ..reach()
        }));
        let biased = |seq| {
            let mut s = state(seq, [0.0; 3], [0.3, -0.2, 1.0], 0.05);
            s.wrench.torque[0] = 0.01;
            s
        };
        for seq in 0..100 {
            assert_eq!(
                r.step(&biased(seq)),
                Step::Move(Twist::default()),
                "holds still"
            );
        }
        assert!(r.take_calibration().is_none(), "not before the window ends");
        let Step::Move(t) = r.step(&biased(100)) else {
            panic!()
        };
        assert_eq!(t.linear[2], -0.02, "then descends");
        let offsets = r.take_calibration().expect("offsets measured");
        let expected = [0.3, -0.2, 1.0, 0.01, 0.0, 0.05];
        for (o, e) in offsets.iter().zip(expected) {
            assert!((o - e).abs() < 1e-12, "{offsets:?}");
        }
        assert!(r.take_calibration().is_none(), "taken once");
    }

    #[test]
    fn translate_zeroes_only_the_torque_about_z_on_the_support() {
        let mut r = runner(ActionSpec::Translate(TranslateParams {
            calibrate: 0.05,
            ..translate()
        }));
        for seq in 0..50 {
            let Step::Move(t) = r.step(&state(seq, [0.0; 3], [0.2, 0.4, 2.0], 0.03)) else {
                panic!()
            };
            assert_eq!(t.linear[1], 0.0, "no sliding while calibrating");
        }
        r.step(&state(50, [0.0; 3], [0.2, 0.4, 2.0], 0.03));
        let offsets = r.take_calibration().unwrap();
        assert_eq!(&offsets[..5], &[0.0; 5]);
        assert!((offsets[5] - 0.03).abs() < 1e-12);
    }

    #[test]
    fn timeout_fails_the_action() {
        let mut r = runner(ActionSpec::Reach(reach()));
        r.step(&state(0, [0.0; 3], [0.0; 3], 0.0));
        assert_eq!(
            r.step(&state(10_000, [0.0; 3], [0.0; 3], 0.0)),
            Step::End(ActionOutcome::Failed, EndReason::Timeout)
        );
    }

    #[test]
    fn invalid_states_name_the_field() {
        let mut s = state(0, [0.0; 3], [0.0; 3], 0.0);
        assert_eq!(validate_state(&s), Ok(()));
        s.wrench.torque[1] = f64::NAN;
        assert_eq!(validate_state(&s), Err("wrench.torque"));
        let mut s = state(0, [f64::INFINITY, 0.0, 0.0], [0.0; 3], 0.0);
        assert_eq!(validate_state(&s), Err("tcp_pose.position"));
        s.tcp_pose.position = [0.0; 3];
        s.tcp_pose.orientation = [0.0; 4];
        assert_eq!(validate_state(&s), Err("tcp_pose.orientation"));
    }
}
