//! What goes out to ROS 2 for each message of the stack: the conversions of [`convert`],
//! stamped on one clock and decimated to the configured rate. Pure: the bridge sends what
//! comes out over DDS; the rosbag2 export writes it, at rate 0 (every cycle), to a bag.

use std::collections::VecDeque;

use crate::standard::{
    Header, JointState as Joints, PoseStamped, TfMessage, Time, TwistStamped, WrenchStamped,
};
use crate::topics::RosTopic;
use crate::{convert, encode, CdrError, Frames, StampClock, Stamped};
use shared_types::{
    ActionCommand, ActionStatus, JointState, LinkDiagnostics, ObjectPoses, RobotState, TwistCommand,
};

/// One message for ROS 2.
#[derive(Debug, Clone)]
pub enum Outgoing {
    /// `…/wrench`.
    Wrench(WrenchStamped),
    /// `…/tcp_pose`.
    TcpPose(PoseStamped),
    /// `/tf`.
    Tf(TfMessage),
    /// `…/robot_state`.
    State(Stamped<RobotState>),
    /// `…/twist_command`.
    Twist(TwistStamped),
    /// `…/twist_command/full`.
    Command(Stamped<TwistCommand>),
    /// `…/action_command`.
    Action(Stamped<ActionCommand>),
    /// `…/action_status`.
    Status(Stamped<ActionStatus>),
    /// `…/link_diagnostics`.
    Link(Stamped<LinkDiagnostics>),
    /// `…/joint_states`.
    Joints(Joints),
}

impl Outgoing {
    /// The topic it goes out on.
    pub fn topic(&self) -> RosTopic {
        match self {
            Outgoing::Wrench(_) => RosTopic::Wrench,
            Outgoing::TcpPose(_) => RosTopic::TcpPose,
            Outgoing::Tf(_) => RosTopic::Tf,
            Outgoing::State(_) => RosTopic::RobotState,
            Outgoing::Twist(_) => RosTopic::TwistCommand,
            Outgoing::Command(_) => RosTopic::TwistCommandFull,
            Outgoing::Action(_) => RosTopic::ActionCommand,
            Outgoing::Status(_) => RosTopic::ActionStatus,
            Outgoing::Link(_) => RosTopic::LinkDiagnostics,
            Outgoing::Joints(_) => RosTopic::JointStates,
        }
    }

    /// Its stamp (that of its header; a tf message's first transform's, which all share).
    pub fn stamp(&self) -> Time {
        match self {
            Outgoing::Wrench(m) => m.header.stamp,
            Outgoing::TcpPose(m) => m.header.stamp,
            Outgoing::Tf(m) => m
                .transforms
                .first()
                .map_or_else(Time::default, |t| t.header.stamp),
            Outgoing::State(m) => m.header.stamp,
            Outgoing::Twist(m) => m.header.stamp,
            Outgoing::Command(m) => m.header.stamp,
            Outgoing::Action(m) => m.header.stamp,
            Outgoing::Status(m) => m.header.stamp,
            Outgoing::Link(m) => m.header.stamp,
            Outgoing::Joints(m) => m.header.stamp,
        }
    }

    /// As ROS 2 serialises it (CDR with its encapsulation header).
    pub fn encode(&self) -> Result<Vec<u8>, CdrError> {
        match self {
            Outgoing::Wrench(m) => encode(m),
            Outgoing::TcpPose(m) => encode(m),
            Outgoing::Tf(m) => encode(m),
            Outgoing::State(m) => encode(m),
            Outgoing::Twist(m) => encode(m),
            Outgoing::Command(m) => encode(m),
            Outgoing::Action(m) => encode(m),
            Outgoing::Status(m) => encode(m),
            Outgoing::Link(m) => encode(m),
            Outgoing::Joints(m) => encode(m),
        }
    }
}

/// One message of the stack, as a recording holds it.
#[derive(Debug, Clone, Copy)]
pub enum Incoming<'a> {
    /// A robot state, logged at wall-clock ns `wall_ns`.
    State(&'a RobotState, u64),
    /// A twist command.
    Command(&'a TwistCommand),
    /// An action sent.
    Action(&'a ActionCommand),
    /// An action report.
    Status(&'a ActionStatus),
    /// The objects' ground truth.
    Objects(&'a ObjectPoses),
    /// The robot link's health.
    Link(&'a LinkDiagnostics),
    /// The arm's joints.
    Joints(&'a JointState),
}

/// Lets one message through per period of a stream's own time.
#[derive(Debug, Clone, Copy)]
struct Decimator {
    period_ns: u64,
    next_ns: Option<u64>,
}

impl Decimator {
    fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            next_ns: None,
        }
    }

    /// Whether the message at `now_ns` goes out. The schedule advances by whole periods, so
    /// the mean rate is the one asked for even when it does not divide the plant's; after a
    /// gap it restarts rather than catching up in a burst.
    fn due(&mut self, now_ns: u64) -> bool {
        if self.period_ns == 0 {
            return true;
        }
        match self.next_ns {
            Some(next) if now_ns < next => false,
            Some(next) => {
                let following = next + self.period_ns;
                self.next_ns = Some(if following <= now_ns {
                    now_ns + self.period_ns
                } else {
                    following
                });
                true
            }
            None => {
                self.next_ns = Some(now_ns + self.period_ns);
                true
            }
        }
    }
}

/// How many recent states' stamps are kept for the commands that answer them.
const STAMPS_KEPT: usize = 64;

/// The bridge's state between messages.
#[derive(Debug)]
pub struct Relay {
    frames: Frames,
    clock: StampClock,
    states: Decimator,
    commands: Decimator,
    links: Decimator,
    joints: Decimator,
    /// (seq, plant ns) of the newest states.
    stamps: VecDeque<(u64, u64)>,
    objects: Option<ObjectPoses>,
    newest_seq: Option<u64>,
}

impl Relay {
    /// A relay publishing the per-cycle topics at `rate_hz` (0: every cycle) with `frames`.
    pub fn new(frames: Frames, rate_hz: f64) -> Self {
        let period_ns = if rate_hz > 0.0 {
            (1e9 / rate_hz).round() as u64
        } else {
            0
        };
        Self {
            frames,
            clock: StampClock::default(),
            states: Decimator::new(period_ns),
            commands: Decimator::new(period_ns),
            links: Decimator::new(period_ns),
            joints: Decimator::new(period_ns),
            stamps: VecDeque::with_capacity(STAMPS_KEPT),
            objects: None,
            newest_seq: None,
        }
    }

    /// The newest state's `seq`, if one came.
    pub fn newest_seq(&self) -> Option<u64> {
        self.newest_seq
    }

    /// The stamp of plant time `plant_ns`.
    fn stamp(&self, plant_ns: u64) -> Time {
        self.clock.at(plant_ns)
    }

    /// The plant time of state `seq`, or of the newest state when it is no longer known.
    fn plant_ns_of(&self, seq: u64) -> u64 {
        self.stamps
            .iter()
            .rev()
            .find(|(s, _)| *s == seq)
            .or(self.stamps.back())
            .map_or(0, |(_, ns)| *ns)
    }

    fn header(&self, plant_ns: u64) -> Header {
        Header {
            stamp: self.stamp(plant_ns),
            frame_id: String::new(),
        }
    }

    /// A state, seen when the wall clock read `wall_ns`.
    pub fn on_state(&mut self, state: &RobotState, wall_ns: u64, out: &mut Vec<Outgoing>) {
        self.clock.anchor(state.stamp_ns, wall_ns);
        if self.stamps.len() == STAMPS_KEPT {
            self.stamps.pop_front();
        }
        self.stamps.push_back((state.seq, state.stamp_ns));
        self.newest_seq = Some(state.seq);
        if !self.states.due(state.stamp_ns) {
            return;
        }
        let stamp = self.stamp(state.stamp_ns);
        out.push(Outgoing::Wrench(convert::wrench(
            state,
            stamp,
            &self.frames,
        )));
        out.push(Outgoing::TcpPose(convert::tcp_pose(
            state,
            stamp,
            &self.frames,
        )));
        out.push(Outgoing::Tf(convert::transforms(
            state,
            self.objects.as_ref(),
            stamp,
            &self.frames,
        )));
        out.push(Outgoing::State(Stamped {
            header: Header {
                stamp,
                frame_id: self.frames.world.clone(),
            },
            message: *state,
        }));
    }

    /// The objects' ground truth: it goes out with the next state's transforms.
    pub fn on_objects(&mut self, objects: &ObjectPoses) {
        self.objects = Some(*objects);
    }

    /// A twist command, stamped with the state it answers.
    pub fn on_command(&mut self, command: &TwistCommand, out: &mut Vec<Outgoing>) {
        let plant_ns = self.plant_ns_of(command.answers_state);
        if !self.commands.due(plant_ns) {
            return;
        }
        let stamp = self.stamp(plant_ns);
        out.push(Outgoing::Twist(convert::twist_command(
            command,
            stamp,
            &self.frames,
        )));
        let mut header = self.header(plant_ns);
        header.frame_id = self.frames.of(command.frame).to_string();
        out.push(Outgoing::Command(Stamped {
            header,
            message: *command,
        }));
    }

    /// An action sent: every one goes out, stamped with the newest state.
    pub fn on_action(&mut self, action: &ActionCommand, out: &mut Vec<Outgoing>) {
        let plant_ns = self.stamps.back().map_or(0, |(_, ns)| *ns);
        out.push(Outgoing::Action(Stamped {
            header: self.header(plant_ns),
            message: *action,
        }));
    }

    /// An action report: every one goes out, stamped with the state it happened at.
    pub fn on_status(&mut self, status: &ActionStatus, out: &mut Vec<Outgoing>) {
        let plant_ns = self.plant_ns_of(status.state_seq);
        out.push(Outgoing::Status(Stamped {
            header: self.header(plant_ns),
            message: *status,
        }));
    }

    /// The robot link's health, decimated like the states.
    pub fn on_link(&mut self, link: &LinkDiagnostics, out: &mut Vec<Outgoing>) {
        let plant_ns = self.plant_ns_of(link.seq);
        if self.links.due(plant_ns) {
            out.push(Outgoing::Link(Stamped {
                header: self.header(plant_ns),
                message: *link,
            }));
        }
    }
}

impl Relay {
    /// Any message of the stack, through the handler of its kind.
    pub fn on(&mut self, message: Incoming<'_>, out: &mut Vec<Outgoing>) {
        match message {
            Incoming::State(state, wall_ns) => self.on_state(state, wall_ns, out),
            Incoming::Command(command) => self.on_command(command, out),
            Incoming::Action(action) => self.on_action(action, out),
            Incoming::Status(status) => self.on_status(status, out),
            Incoming::Objects(objects) => self.on_objects(objects),
            Incoming::Link(link) => self.on_link(link, out),
            Incoming::Joints(joints) => self.on_joints(joints, out),
        }
    }

    /// The arm's joints, decimated like the states.
    pub fn on_joints(&mut self, joints: &JointState, out: &mut Vec<Outgoing>) {
        let plant_ns = self.plant_ns_of(joints.seq);
        if self.joints.due(plant_ns) {
            out.push(Outgoing::Joints(convert::joint_state(
                joints,
                self.stamp(plant_ns),
            )));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(seq: u64) -> RobotState {
        RobotState {
            seq,
            stamp_ns: seq * 1_000_000,
            wrench_frame: 1,
            ..Default::default()
        }
    }

    fn relay(rate_hz: f64) -> Relay {
        Relay::new(Frames::new("/pushstack", &["box".into()]), rate_hz)
    }

    #[test]
    fn states_are_decimated_to_the_rate_and_keep_their_spacing() {
        let mut relay = relay(100.0);
        let mut out = Vec::new();
        for seq in 0..1000 {
            relay.on_state(&state(seq), 7_000_000_000 + seq * 1_000_000, &mut out);
        }
        let wrenches: Vec<&WrenchStamped> = out
            .iter()
            .filter_map(|o| match o {
                Outgoing::Wrench(w) => Some(w),
                _ => None,
            })
            .collect();
        assert_eq!(wrenches.len(), 100, "1 s of a 1 kHz plant at 100 Hz");
        assert_eq!(wrenches[0].header.stamp.nanos(), 7_000_000_000);
        assert_eq!(wrenches[1].header.stamp.nanos(), 7_010_000_000);
        assert_eq!(wrenches[0].header.frame_id, "pushstack/tool");
    }

    #[test]
    fn a_rate_that_does_not_divide_the_plant_s_keeps_its_mean() {
        let mut decimator = Decimator::new((1e9f64 / 300.0).round() as u64);
        let passed = (0..3000u64)
            .filter(|ms| decimator.due(ms * 1_000_000))
            .count();
        assert!((898..=902).contains(&passed), "{passed} in 3 s at 300 Hz");
    }

    #[test]
    fn rate_zero_passes_every_cycle() {
        let mut relay = relay(0.0);
        let mut out = Vec::new();
        for seq in 0..10 {
            relay.on_state(&state(seq), seq, &mut out);
        }
        assert_eq!(
            out.iter()
                .filter(|o| matches!(o, Outgoing::State(_)))
                .count(),
            10
        );
    }

    #[test]
    fn a_command_carries_the_stamp_of_the_state_it_answers() {
        let mut relay = relay(0.0);
        let mut out = Vec::new();
        for seq in 0..5 {
            relay.on_state(&state(seq), 1_000_000_000 + seq * 1_000_000, &mut out);
        }
        out.clear();
        let command = TwistCommand {
            answers_state: 2,
            frame: 0,
            ..Default::default()
        };
        relay.on_command(&command, &mut out);
        let Outgoing::Twist(twist) = &out[0] else {
            panic!("{out:?}")
        };
        assert_eq!(twist.header.stamp.nanos(), 1_002_000_000);
        assert_eq!(twist.header.frame_id, "world");
    }

    #[test]
    fn objects_join_the_tool_on_tf() {
        let mut relay = relay(0.0);
        let mut objects = ObjectPoses {
            count: 1,
            ..Default::default()
        };
        objects.poses[0].position = [0.4, 0.1, 0.02];
        relay.on_objects(&objects);
        let mut out = Vec::new();
        relay.on_state(&state(0), 0, &mut out);
        let tf = out
            .iter()
            .find_map(|o| match o {
                Outgoing::Tf(tf) => Some(tf),
                _ => None,
            })
            .unwrap();
        let children: Vec<&str> = tf
            .transforms
            .iter()
            .map(|t| t.child_frame_id.as_str())
            .collect();
        assert_eq!(children, ["pushstack/tool", "pushstack/box"]);
        assert_eq!(tf.transforms[1].transform.translation.x, 0.4);
    }
}
