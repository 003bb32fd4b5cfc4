//! Execution of one atomic action: the twist it commands for each state and the sub-goal that
//! ends it. The end conditions are evaluated here, where the state arrives, from the same data
//! the command is computed from; the supervisor confirms by sending the next action. This
//! keeps the lockstep trace deterministic with no extra hop per cycle.

use nalgebra::{UnitQuaternion, Vector3};
use shared_types::{
    status, ActionKind, ActionOrder, ActionOutcome, ActionSpec, ActionStatus, EndReason, Frame,
    PushMode, PushParams, RobotState, Twist, YawMode,
};

use crate::filter::WrenchFilter;
use crate::laws::{
    admittance, alignment, alignment_engaged, alignment_gain, loss_threshold, oscillation,
    regulated_push_speed, touching_speed_limit, yaw_feedback, FreeMotion,
};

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

/// How long after a cycle in which the robot held still instead of following the command (a
/// missed command: [`status::HOLDING`], [`status::ANSWER_MISSED`]) the push-axis force is not
/// taken as evidence of contact, s. The tool stops for that cycle and catches up in the next,
/// and the sensor feels the jolt: in the emulated KRC, at 3 cm/s, about +2.4 N then -4 N, with
/// a ring of near 1 N for up to 17 ms, more than the free-motion rise (0.1 N and up) that
/// tells a light object. The absolute `contact_force` still ends a translate meanwhile.
pub const JOLT_SETTLE_S: f64 = 0.02;

/// Time over which a translate ramps up to its speed, s. The sensor also feels the tool's own
/// inertia: a step to 3 cm/s reads as a 2.5 N push back, which would end a translate that looks
/// for a light object's 0.2 N at once. Ramped, the inertial force stays near 0.03 N.
pub const TRANSLATE_RAMP_S: f64 = 0.5;

/// How long a translate, once at speed, measures the free-motion force before it judges
/// contact by the rise over it, s. At 3 cm/s that is 6 mm of travel, well within the approach
/// a task gives; a contact within it is still caught by the translate's absolute
/// `contact_force`.
pub const FREE_MOTION_WINDOW_S: f64 = 0.2;

/// How far the tool must advance, with the object's force below the loss threshold for the
/// push's `lost_time`, before the contact counts as lost, m. A lost object lets the tool run
/// on freely; a force that only faded while the push was held (by the regulation, or by an
/// object that bounced ahead after the impact) does not, and is not a loss.
pub const LOST_ADVANCE: f64 = 0.01;

/// A push whose force has faded below this multiple of the loss threshold may advance at
/// [`TOUCH_SPEED_SHARE`] of its speed whatever the regulation says, to touch the object
/// again.
pub const TOUCH_FORCE_FACTOR: f64 = 2.0;

/// Share of a push's `max_speed` at which it closes in on an object it no longer presses.
pub const TOUCH_SPEED_SHARE: f64 = 0.25;

/// Cut-off of the low-pass on the wrench from which a push judges the contact's lever arm for
/// the alignment gate and the speed regulation, Hz. The force of a light object's contact
/// bounces between pushes (a 0.3 kg block: -3 N to +1 N from one 10 ms to the next), and a
/// lever taken sample by sample switched the gate a thousand times in one push; the law itself
/// still acts on the torque as measured.
pub const LEVER_FILTER_HZ: f64 = 2.0;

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
    confirmed: u32,
    window: Option<Window>,
    calibration: Option<[f64; 6]>,
    filter: WrenchFilter,
    /// The slow wrench the contact's lever arm is judged from ([`LEVER_FILTER_HZ`]).
    lever_filter: WrenchFilter,
    /// The free-motion force known when the action started (measured by an earlier
    /// translate), against which a push judges loss.
    free: Option<FreeMotion>,
    /// A translate's samples of the free-motion force, then what they showed.
    free_samples: Vec<f64>,
    measured_free: Option<FreeMotion>,
    /// Whether the push's alignment acted on the previous state, and how often that changed.
    aligning: bool,
    align_switches: u32,
    /// Since when (stamp, advance along the push) the push has felt less than the loss
    /// threshold.
    low_since: Option<(u64, f64)>,
    /// The stamp of the last state the robot came to after holding still for a cycle.
    jolted_at_ns: Option<u64>,
    /// The `seq` and `commands_missed` of the state before.
    previous: Option<(u64, u64)>,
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
            confirmed: 0,
            window: (calibration_time(&order.action) > 0.0).then(Window::default),
            calibration: None,
            filter: WrenchFilter::new(order.wrench_filter_hz),
            lever_filter: WrenchFilter::new(LEVER_FILTER_HZ),
            free: None,
            free_samples: Vec::new(),
            measured_free: None,
            aligning: false,
            align_switches: 0,
            low_since: None,
            jolted_at_ns: None,
            previous: None,
            max_force: 0.0,
            max_torque_z: 0.0,
            travelled: 0.0,
        }
    }

    /// The action, knowing the free-motion force an earlier translate measured (if any).
    pub fn with_free_motion(mut self, free: Option<FreeMotion>) -> Self {
        self.free = free;
        self
    }

    /// The free-motion force this translate measured, once (for the actions after it).
    pub fn take_free_motion(&mut self) -> Option<FreeMotion> {
        self.measured_free.take()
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
            align_switches: self.align_switches,
            detail: [0; 32],
            ..Default::default()
        }
    }

    /// The twist for this (validated) state, or the end of the action.
    pub fn step(&mut self, state: &RobotState) -> Step {
        let state = &self.filter.apply(state);
        let slow = self.lever_filter.apply(state).wrench;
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
        let settling = self.settling(state);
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
                let moving_for = elapsed - t.calibrate.max(0.0);
                let resisting = -force.y;
                let felt = self.free_motion_shows_contact(resisting, moving_for, settling);
                if self.confirm(resisting >= t.contact_force || felt) {
                    return Step::End(ActionOutcome::Done, EndReason::ObjectContact);
                }
                twist.linear[1] = t.speed * (moving_for / TRANSLATE_RAMP_S).clamp(0.0, 1.0);
                twist.linear[2] = admittance(force.z, t.support_force, t.support_damping, t.speed);
            }
            ActionSpec::Push(p) => {
                if moved.dot(&start.push_direction) >= p.distance {
                    return Step::End(ActionOutcome::Done, EndReason::DistanceReached);
                }
                // A push feels the object against its face; a drag feels it under the tool,
                // where the free motion along the push axis says nothing.
                let (contact, threshold) = match p.mode {
                    PushMode::Push => (-force.y, loss_threshold(p.lost_force, self.free)),
                    PushMode::Drag => (force.z, p.lost_force),
                };
                let advanced = moved.dot(&start.push_direction);
                if self.contact_lost(&p, state.stamp_ns, contact, threshold, advanced) {
                    return Step::End(ActionOutcome::Failed, EndReason::ContactLost);
                }
                let was_aligning = self.aligning;
                let levers = Levers {
                    now: contact_lever(torque_z, -force.y, threshold),
                    slow: contact_lever(slow.torque[2], -slow.force[1], threshold),
                    slow_force: -slow.force[1],
                };
                twist = push_twist(
                    &p,
                    &force,
                    torque_z,
                    levers,
                    elapsed,
                    threshold,
                    &mut self.aligning,
                );
                self.align_switches += u32::from(self.aligning != was_aligning);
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

    /// Whether `state` comes within [`JOLT_SETTLE_S`] of a cycle the robot held still in. A
    /// late controller answers only the newest state, so the state that carried a hold may
    /// never be seen: a rise of the plant's count of held cycles, or a skipped state, counts as
    /// a hold too.
    fn settling(&mut self, state: &RobotState) -> bool {
        let flagged = state.status & (status::HOLDING | status::ANSWER_MISSED) != 0;
        let unseen = self
            .previous
            .is_some_and(|(seq, missed)| state.seq > seq + 1 || state.commands_missed > missed);
        self.previous = Some((state.seq, state.commands_missed));
        if flagged || unseen {
            self.jolted_at_ns = Some(state.stamp_ns);
        }
        self.jolted_at_ns
            .is_some_and(|at| state.stamp_ns.saturating_sub(at) as f64 * 1e-9 < JOLT_SETTLE_S)
    }

    /// A translate at speed: collect the free-motion force for [`FREE_MOTION_WINDOW_S`],
    /// then tell whether `resisting` rises over it by what counts as contact. False while
    /// ramping up and measuring, and while `settling` after a held cycle (whose samples
    /// neither count as free motion nor as contact).
    fn free_motion_shows_contact(
        &mut self,
        resisting: f64,
        moving_for: f64,
        settling: bool,
    ) -> bool {
        if moving_for < TRANSLATE_RAMP_S || settling {
            return false;
        }
        if moving_for < TRANSLATE_RAMP_S + FREE_MOTION_WINDOW_S {
            self.free_samples.push(resisting);
            return false;
        }
        if self.free.is_none() {
            self.free = FreeMotion::of(&self.free_samples);
            self.measured_free = self.free;
        }
        self.free.is_some_and(|free| free.shows_contact(resisting))
    }

    /// Whether object contact has stayed below `threshold` for the push's `lost_time` while
    /// the tool advanced at least [`LOST_ADVANCE`] (`advanced`: along the push direction since
    /// the push began, m). Threshold 0: the objects are too light to be felt, so loss is not
    /// judged.
    fn contact_lost(
        &mut self,
        p: &PushParams,
        stamp_ns: u64,
        contact: f64,
        threshold: f64,
        advanced: f64,
    ) -> bool {
        if threshold > 0.0 && contact < threshold {
            let (since, from) = *self.low_since.get_or_insert((stamp_ns, advanced));
            (stamp_ns - since) as f64 * 1e-9 >= p.lost_time && advanced - from >= LOST_ADVANCE
        } else {
            self.low_since = None;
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

/// The contact's lever arm about the tool centre, `tau_z / F_y`, m: what the torque says about
/// the offset, independent of how hard the object resists. The force is taken as at least
/// `loss` (and [`LEVER_FORCE_FLOOR`]): without contact the ratio means nothing.
fn contact_lever(torque_z: f64, resisting: f64, loss: f64) -> f64 {
    torque_z / lever_force(resisting, loss)
}

/// The force a lever arm is taken with: the resisting force, at least `loss` and
/// [`LEVER_FORCE_FLOOR`].
fn lever_force(resisting: f64, loss: f64) -> f64 {
    resisting.max(loss).max(LEVER_FORCE_FLOOR)
}

/// The contact's lever arm as measured now, for the speed regulation (which must stop the push
/// at once when the contact moves off-centre), and as low-passed, for the alignment gate
/// (which must not follow every bounce of a light object).
#[derive(Debug, Clone, Copy)]
struct Levers {
    now: f64,
    slow: f64,
    /// The low-passed resisting force the slow lever was taken with, N.
    slow_force: f64,
}

/// The twist of a push (or drag) in contact, `elapsed` s after it started. `levers` are the
/// contact's lever arm (see [`contact_lever`]), `loss` the force below which the object counts
/// as gone; `aligning` is the alignment gate's state, updated.
fn push_twist(
    p: &PushParams,
    force: &Vector3<f64>,
    torque_z: f64,
    levers: Levers,
    elapsed: f64,
    loss: f64,
    aligning: &mut bool,
) -> Twist {
    let mut twist = Twist::default();
    match p.mode {
        PushMode::Drag => twist.linear[1] = p.max_speed,
        PushMode::Push => {
            let resisting = -force.y;
            let regulated = if p.align {
                regulated_push_speed(
                    p.max_speed,
                    levers.now.abs().max(levers.slow.abs()),
                    p.regulation_lever,
                )
            } else {
                p.max_speed
            };
            let touch_force = TOUCH_FORCE_FACTOR * loss;
            if p.align {
                // An object no longer pressed tells nothing about the offset: the alignment
                // rests until the push has closed in again.
                *aligning = levers.slow_force >= touch_force
                    && alignment_engaged(*aligning, levers.slow, p.align_deadband);
                let gain = alignment_gain(p.align_gain, p.align_rate, lever_force(resisting, loss));
                twist.linear[0] = alignment(torque_z, gain, *aligning, p.align_speed_limit);
            }
            // While the tool slides across the object's face the push goes on slowly: fast,
            // it carries a light object along sideways (a sliding object has no friction left
            // against sideways forces); stopped, a wide face's pressure has no defined centre
            // and the torque no longer tells the offset.
            let limit = if *aligning {
                regulated.min(TOUCH_SPEED_SHARE * p.max_speed)
            } else {
                touching_speed_limit(
                    regulated,
                    resisting,
                    touch_force,
                    TOUCH_SPEED_SHARE * p.max_speed,
                )
            };
            twist.linear[1] = admittance(force.y, -p.push_force, p.push_damping, limit);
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
            align_rate: 0.0,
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
    fn translate_feels_a_light_object_by_the_rise_over_free_motion() {
        // The tool rubs on the support with 0.2 N and a little noise; a light block adds
        // 0.5 N, far below contact_force (2 N).
        let mut r = runner(ActionSpec::Translate(translate()));
        let free = |ms: u64| -0.2 - 0.01 * (ms % 3) as f64;
        let mut ms = 0;
        while ms < 900 {
            let step = r.step(&state(ms, [0.0; 3], [0.0, free(ms), 2.0], 0.0));
            assert!(matches!(step, Step::Move(_)), "{ms} ms: {step:?}");
            ms += 1;
        }
        let measured = r.take_free_motion().expect("free motion measured");
        assert!((measured.mean - 0.21).abs() < 1e-3, "{measured:?}");
        assert!(r.take_free_motion().is_none(), "taken once");
        let ended = (ms..ms + 10).find(|ms| {
            matches!(
                r.step(&state(*ms, [0.0; 3], [0.0, -0.7, 2.0], 0.0)),
                Step::End(ActionOutcome::Done, EndReason::ObjectContact)
            )
        });
        assert_eq!(ended, Some(ms + 2), "three states in a row");
    }

    /// A translate 0.9 s in, at speed and past its free-motion window, rubbing with 0.2 N.
    fn translate_at_speed() -> ActionRunner {
        let mut r = runner(ActionSpec::Translate(translate()));
        for ms in 0..900 {
            r.step(&state(ms, [0.0; 3], [0.0, -0.2, 2.0], 0.0));
        }
        r
    }

    #[test]
    fn the_jolt_of_a_held_cycle_is_no_contact_but_a_lasting_rise_still_is() {
        // In free motion at speed, a cycle the robot held still in (flagged by the plant)
        // followed by the ring of stopping and catching up: +2.4 N, -4 N, then ~0.9 N for
        // 15 ms, each far over the free-motion rise.
        let jolt = |held: u32| {
            let mut r = translate_at_speed();
            let mut ring = vec![2.4, -4.0];
            ring.extend([-0.9; 15]);
            ring.extend([-0.2; 30]);
            ring.iter().enumerate().find_map(|(i, fy)| {
                let mut s = state(900 + i as u64, [0.0; 3], [0.0, *fy, 2.0], 0.0);
                if i == 0 {
                    s.status = held;
                }
                matches!(r.step(&s), Step::End(..)).then_some(i)
            })
        };
        assert_eq!(jolt(status::ANSWER_MISSED), None, "a missed answer");
        assert_eq!(jolt(status::HOLDING), None, "the plant's own hold");
        // A hold whose flagged state the controller skipped still shows: in the plant's count
        // of held cycles, and in the gap of the sequence numbers.
        let unseen = |count_it: bool| {
            let mut r = translate_at_speed();
            let mut ring = vec![-4.0];
            ring.extend([-0.9; 15]);
            ring.iter().enumerate().find_map(|(i, fy)| {
                let seq = if count_it {
                    900 + i as u64
                } else {
                    901 + i as u64
                };
                let mut s = state(seq, [0.0; 3], [0.0, *fy, 2.0], 0.0);
                s.commands_missed = u64::from(count_it);
                matches!(r.step(&s), Step::End(..)).then_some(i)
            })
        };
        assert_eq!(unseen(true), None, "the count of held cycles rose");
        assert_eq!(unseen(false), None, "a state was skipped");
        // Unflagged, the same ring is a touch, and ends the translate: what the flag is for.
        assert_eq!(jolt(0), Some(3), "the catch-up and two samples of the ring");
        // Once settled, a rise that lasts is felt again.
        let mut r = translate_at_speed();
        let mut held = state(900, [0.0; 3], [0.0, -0.2, 2.0], 0.0);
        held.status = status::ANSWER_MISSED;
        r.step(&held);
        let ended = (901..1000).find(|ms| {
            matches!(
                r.step(&state(*ms, [0.0; 3], [0.0, -0.7, 2.0], 0.0)),
                Step::End(ActionOutcome::Done, EndReason::ObjectContact)
            )
        });
        assert_eq!(
            ended,
            Some(922),
            "20 ms of settling, then three states in a row"
        );
    }

    #[test]
    fn translate_takes_no_ramp_or_free_motion_sample_for_contact() {
        // During the ramp and the free-motion window only contact_force counts.
        let mut r = runner(ActionSpec::Translate(translate()));
        for ms in 0..700 {
            let step = r.step(&state(ms, [0.0; 3], [0.0, -1.5, 2.0], 0.0));
            assert!(matches!(step, Step::Move(_)), "{ms} ms: {step:?}");
        }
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
        // Sliding across the face, the push goes on at the touch speed at most; the blind
        // push at its full speed.
        assert!(
            (a.linear[1] - TOUCH_SPEED_SHARE * 0.02).abs() < 1e-12,
            "{:?}",
            a.linear
        );
        assert!((b.linear[1] - 0.02).abs() < 1e-12, "{:?}", b.linear);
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
    fn push_fails_when_contact_stays_lost_while_the_tool_runs_on() {
        let mut r = runner(ActionSpec::Push(push()));
        r.step(&state(0, [0.0; 3], [0.0, -10.0, 2.0], 0.0));
        // Nothing felt from 100 ms on, while the tool advances 2 cm/s.
        let ahead = |ms: u64| [0.0, 0.02 * (ms as f64 - 100.0) * 1e-3, 0.0];
        assert!(matches!(
            r.step(&state(100, ahead(100), [0.0, -0.2, 2.0], 0.0)),
            Step::Move(_)
        ));
        assert!(matches!(
            r.step(&state(500, ahead(500), [0.0, -0.2, 2.0], 0.0)),
            Step::Move(_)
        ));
        // Past lost_time (0.5 s) and 1.2 cm on.
        assert_eq!(
            r.step(&state(700, ahead(700), [0.0, -0.2, 2.0], 0.0)),
            Step::End(ActionOutcome::Failed, EndReason::ContactLost)
        );
    }

    #[test]
    fn a_faded_force_while_the_push_is_held_is_no_loss_and_the_tool_closes_in() {
        // Far off-centre (lever 4 cm, regulation stops the push at 2 cm) the force has faded
        // to 0.3 N after the impact (the lever is then judged over the 1 N threshold: 3 cm);
        // the tool stands still.
        let mut r = runner(ActionSpec::Push(PushParams {
            align: true,
            regulation_lever: 0.02,
            align_deadband: 0.01,
            ..push()
        }));
        r.step(&state(0, [0.0; 3], [0.0, -8.0, 2.0], -0.32));
        for ms in (100..=5000).step_by(100) {
            let step = r.step(&state(ms, [0.0; 3], [0.0, -0.3, 2.0], -0.03));
            let Step::Move(t) = step else {
                panic!("{ms} ms: {step:?}")
            };
            if ms < 500 {
                // The slow force that the alignment gate reads still shows the impact.
                continue;
            }
            // Regulation alone would hold the push; the touch speed brings it back.
            assert!(
                (t.linear[1] - TOUCH_SPEED_SHARE * 0.02).abs() < 1e-12,
                "{:?}",
                t.linear
            );
        }
        // Pressed again (2.5 N, over twice the 1 N threshold), the regulation holds it.
        let Step::Move(t) = r.step(&state(5100, [0.0; 3], [0.0, -2.5, 2.0], -0.1)) else {
            panic!()
        };
        assert_eq!(t.linear[1], 0.0);
    }

    #[test]
    fn a_light_object_below_lost_force_stays_felt_against_the_free_motion() {
        let free = FreeMotion {
            mean: 0.2,
            sigma: 0.01,
        };
        let light = |free| {
            let mut r = runner(ActionSpec::Push(push())).with_free_motion(free);
            // A 0.3 kg block resists 0.6 N as the tool pushes it along at 2 cm/s.
            (0..=2000)
                .step_by(10)
                .map(|ms| {
                    let y = 0.02 * ms as f64 * 1e-3;
                    r.step(&state(ms, [0.0, y, 0.0], [0.0, -0.6, 2.0], 0.0))
                })
                .find(|s| matches!(s, Step::End(..)))
        };
        assert_eq!(light(Some(free)), None);
        // Without the baseline lost_force (1 N) is all there is.
        assert_eq!(
            light(None),
            Some(Step::End(ActionOutcome::Failed, EndReason::ContactLost))
        );
    }

    #[test]
    fn the_alignment_switches_are_counted_and_reported() {
        let mut r = runner(ActionSpec::Push(PushParams {
            align: true,
            align_deadband: 0.01,
            ..push()
        }));
        // Lever 2 cm: engage; 0.8 cm: still sliding; 0.1 cm: rest; 2 cm again: engage. Two
        // seconds apart, so that the lever's low-pass has followed.
        for (ms, tau) in [(0, -0.2), (2000, -0.08), (4000, -0.01), (6000, -0.2)] {
            r.step(&state(ms, [0.0; 3], [0.0, -10.0, 2.0], tau));
        }
        let report = r.report(3, ActionOutcome::Done, EndReason::DistanceReached);
        assert_eq!(report.align_switches, 3);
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
        // Nothing under the tool for longer than lost_time while it advanced: the point
        // slipped off.
        r.step(&state(1, [0.0; 3], [0.0, 0.0, 0.0], 0.0));
        assert_eq!(
            r.step(&state(700, [0.0, 0.014, 0.0], [0.0, 0.0, 0.0], 0.0)),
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
