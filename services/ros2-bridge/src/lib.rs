//! The ROS 2 bridge: a stack's topics over DDS, as ROS 2's default middleware speaks them,
//! and the one request a ROS 2 computer may make, stop.
//!
//! A process of its own that only subscribes to the stack's shared memory, at an ordinary
//! priority below every real-time service and on the CPU the recorder uses: the 1 kHz loop
//! never waits for it, and its death only costs the ROS 2 view (the supervisor warns and the
//! task goes on). Topic names, type names and the CDR encoding are ROS 2's
//! ([`ros2_msgs::RosTopic`] is the table), so `ros2 topic echo`, `ros2 bag record` and RViz on
//! another computer see the stack with no ROS 2 install here.
//!
//! Inbound, only the safe direction: any message on `<namespace>/stop` becomes an
//! [`OperatorRequest`] to hold, which the supervisor carries out through the controller and
//! the plant's command gate like every other command.

pub use ros2_msgs::relay;
mod ros;

use std::net::IpAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use runtime::ipc::{Inbox, Outbox, TopicKind, MAX_BUFFER};
use shared_types::robot::DEFAULT_ROS2_RATE_HZ;
use shared_types::{
    ActionCommand, ActionStatus, JointState, LinkDiagnostics, ObjectPoses, OperatorRequest,
    RobotState, Topics, TwistCommand,
};

use relay::{Outgoing, Relay};

/// The bridge's iceoryx2 node role.
pub const ROLE: &str = "ros2-bridge";

/// Nice value of the bridge: below every ordinary process of the stack.
const BRIDGE_NICE: i32 = 10;

/// How long the bridge sleeps for a state between its polls of the inbound topic.
const POLL: Duration = Duration::from_millis(10);

/// Command line of the bridge process.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "ros2-bridge",
    about = "Publishes a push stack instance's topics to ROS 2 over DDS"
)]
pub struct BridgeArgs {
    /// Instance name: the topics under `pushstack/<instance>/` are bridged.
    #[arg(long)]
    pub instance: String,
    /// The task of the run (TOML): names the objects' tf frames.
    #[arg(long)]
    pub task: Option<PathBuf>,
    /// ROS 2 namespace of the topics, and prefix of the tf frames.
    #[arg(long, default_value = "/pushstack")]
    pub namespace: String,
    /// DDS domain (ROS_DOMAIN_ID).
    #[arg(long, default_value_t = 0)]
    pub domain_id: u16,
    /// Rate of the per-cycle topics, Hz (0: every cycle).
    #[arg(long, default_value_t = DEFAULT_ROS2_RATE_HZ)]
    pub rate_hz: f64,
    /// The address of the one interface DDS uses (default: all but loopback).
    #[arg(long)]
    pub interface: Option<IpAddr>,
    /// Stop when this process (the supervisor) is gone.
    #[arg(long)]
    pub parent_pid: Option<i32>,
    /// Pin the process to this CPU (the one off the plant's).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Listen for a start on `<namespace>/start` (the robot file's `ros2.start_from_ros2`).
    #[arg(long)]
    pub accept_start: bool,
}

impl BridgeArgs {
    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        runtime::service::CommandLine::default()
            .value("instance", &self.instance)
            .option("task", self.task.as_ref().map(|p| p.display()))
            .value("namespace", &self.namespace)
            .value("domain-id", self.domain_id)
            .value("rate-hz", self.rate_hz)
            .option("interface", self.interface)
            .option("parent-pid", self.parent_pid)
            .option("cpu", self.cpu)
            .flag("accept-start", self.accept_start)
            .into_args()
    }
}

/// The stack's ports the bridge reads, and the one it writes.
struct Ports {
    states: Inbox<RobotState>,
    commands: Inbox<TwistCommand>,
    objects: Inbox<ObjectPoses>,
    links: Inbox<LinkDiagnostics>,
    joints: Inbox<JointState>,
    actions: Inbox<ActionCommand>,
    statuses: Inbox<ActionStatus>,
    requests: Outbox<OperatorRequest>,
}

impl Ports {
    fn open(node: &iceoryx2::node::Node<runtime::ipc::Service>, topics: &Topics) -> Result<Self> {
        // Deep buffers: at rate 0 every cycle goes out, and a bridge descheduled for a while
        // (it runs below everything else) catches up instead of losing states.
        let deep = TopicKind::Cyclic;
        Ok(Self {
            states: Inbox::open_with_buffer(node, &topics.robot_state(), deep, MAX_BUFFER)?,
            commands: Inbox::open_with_buffer(node, &topics.twist_command(), deep, MAX_BUFFER)?,
            objects: Inbox::open(node, &topics.object_poses(), TopicKind::Cyclic)?,
            links: Inbox::open_with_buffer(node, &topics.link_diagnostics(), deep, MAX_BUFFER)?,
            joints: Inbox::open_with_buffer(node, &topics.joint_state(), deep, MAX_BUFFER)?,
            actions: Inbox::open(node, &topics.action_command(), TopicKind::Ordered)?,
            statuses: Inbox::open(node, &topics.action_status(), TopicKind::Ordered)?,
            requests: Outbox::open(node, &topics.operator_request(), TopicKind::Ordered)?,
        })
    }

    /// Everything unread, through the relay. Commands and reports after the states they
    /// refer to, so that their stamps are known.
    fn drain(&mut self, relay: &mut Relay, out: &mut Vec<Outgoing>) -> Result<()> {
        while let Some(objects) = self.objects.next()? {
            relay.on_objects(&objects);
        }
        while let Some(state) = self.states.next()? {
            relay.on_state(&state, wall_ns(), out);
        }
        while let Some(command) = self.commands.next()? {
            relay.on_command(&command, out);
        }
        while let Some(action) = self.actions.next()? {
            relay.on_action(&action, out);
        }
        while let Some(status) = self.statuses.next()? {
            relay.on_status(&status, out);
        }
        while let Some(link) = self.links.next()? {
            relay.on_link(&link, out);
        }
        while let Some(joints) = self.joints.next()? {
            relay.on_joints(&joints, out);
        }
        Ok(())
    }
}

/// Wall-clock ns since the Unix epoch: ROS 2 stamps are on the system clock.
fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// The objects' names in scene order, from the task file.
fn object_names(task: Option<&PathBuf>) -> Result<Vec<String>> {
    let Some(path) = task else {
        return Ok(Vec::new());
    };
    let task = shared_types::schema::load_task_file(path)
        .with_context(|| format!("cannot read the task {}", path.display()))?;
    Ok(task.scene().object_names())
}

/// Lower the whole process (RustDDS's threads too) below the stack's ordinary processes.
fn lower_priority() {
    // SAFETY: plain system call on this process; failure only leaves the priority.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, BRIDGE_NICE) } != 0 {
        tracing::debug!("could not lower the bridge's priority");
    }
}

/// CPU time this process has used, s (user and system).
fn cpu_seconds() -> f64 {
    // SAFETY: getrusage(2) writes the struct it is given.
    let usage = unsafe {
        let mut usage: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut usage);
        usage
    };
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    seconds(usage.ru_utime) + seconds(usage.ru_stime)
}

/// The bridge process: bridge until SIGINT/SIGTERM or the supervisor's end.
pub fn main_with(args: BridgeArgs) -> Result<()> {
    runtime::service::start_off_path(ROLE, args.parent_pid, args.cpu)?;
    if let Some(issue) = shared_types::robot::ros2_namespace_issue(&args.namespace) {
        bail!("--namespace {issue}");
    }
    if !(args.rate_hz.is_finite() && args.rate_hz >= 0.0) {
        bail!("--rate-hz {} is not a rate (0 or more Hz)", args.rate_hz);
    }
    lower_priority();
    let frames = ros2_msgs::Frames::new(&args.namespace, &object_names(args.task.as_ref())?);
    let node = runtime::ipc::node(ROLE, &args.instance)?;
    let mut ports = Ports::open(&node, &Topics::new(&args.instance))?;
    let mut ros = ros::Ros::open(
        &args.namespace,
        args.domain_id,
        args.interface,
        args.accept_start,
    )?;
    tracing::info!(
        namespace = args.namespace,
        domain = args.domain_id,
        rate_hz = args.rate_hz,
        "bridging to ROS 2"
    );
    let mut relay = Relay::new(frames, args.rate_hz);
    let mut out = Vec::with_capacity(64);
    let mut requests = 0u64;
    let started = Instant::now();
    let cpu_at_start = cpu_seconds();
    while !runtime::signals::stop_requested() {
        ports.states.wait(POLL)?;
        ports.drain(&mut relay, &mut out)?;
        for message in out.drain(..) {
            ros.publish(message);
        }
        while let Some((kind, source)) = ros.next_request() {
            requests += 1;
            let mut request = OperatorRequest {
                seq: requests,
                state_seq: relay.newest_seq().unwrap_or(0),
                kind: kind as u32,
                ..Default::default()
            };
            request.set_source(&source);
            tracing::warn!(
                state = request.state_seq,
                "{} requested over ROS 2 ({source}): relayed to the supervisor",
                kind.name()
            );
            ports.requests.send(request)?;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu_at_start;
    tracing::info!(
        published = ros.published(),
        failed = ros.failed(),
        wall_s = format!("{wall:.2}"),
        cpu_s = format!("{cpu:.3}"),
        cpu_percent = format!("{:.1}", 100.0 * cpu / wall.max(1e-9)),
        "bridge stopped"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn bridge_arguments_survive_their_command_line() {
        let sample = BridgeArgs::parse_from([
            "ros2-bridge",
            "--instance=i",
            "--task=/tmp/task.toml",
            "--namespace=/lab2",
            "--domain-id=7",
            "--rate-hz=250",
            "--interface=198.18.0.1",
            "--parent-pid=1",
            "--cpu=1",
            "--accept-start",
        ]);
        let again = BridgeArgs::parse_from(
            std::iter::once("ros2-bridge".to_string()).chain(sample.to_args()),
        );
        assert_eq!(format!("{again:?}"), format!("{sample:?}"));
    }
}
