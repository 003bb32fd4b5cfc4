//! The supervisor's children and their command lines. Each child is started with the argument
//! struct it parses itself, written out by that struct's `to_args`: the supervisor assembles
//! no command line of its own, and a flag renamed in a child cannot be missed here. Where each
//! child runs (real-time priority from `runtime::rt`, CPU, wait strategy) is decided here too.

use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{anyhow, Result};
use controller::ControllerArgs;
use fri_driver::driver::config::Six;
use fri_driver::driver::{DriverArgs, KrcWrenchFrame, Mode, TauZSource};
use fri_driver::mounting::{MountingArgs, Triple};
use krc_emulator::sim::KrcSimArgs;
use recorder::RecorderArgs;
use ros2_bridge::BridgeArgs;
use runtime::rt::{CoreMap, CONTROLLER_PRIORITY, KRC_PRIORITY, PLANT_PRIORITY};
use runtime::service::ServiceArgs;
use runtime::wait::{WaitSettings, WaitStrategy};
use runtime::ClockMode;
use shared_types::robot::{self, RobotFile};
use sim_plant::PlantArgs;

use crate::bench::BenchArgs;
use crate::run::PlantChoice;

/// A child process: a subcommand of the multi-call executable with its arguments.
pub trait Child {
    /// The subcommand.
    const NAME: &'static str;
    /// The arguments after the subcommand.
    fn args(&self) -> Vec<String>;
}

impl Child for PlantArgs {
    const NAME: &'static str = "plant";
    fn args(&self) -> Vec<String> {
        self.to_args()
    }
}

impl Child for ControllerArgs {
    const NAME: &'static str = "controller";
    fn args(&self) -> Vec<String> {
        self.to_args()
    }
}

impl Child for RecorderArgs {
    const NAME: &'static str = "recorder";
    fn args(&self) -> Vec<String> {
        self.to_args()
    }
}

impl Child for BridgeArgs {
    const NAME: &'static str = "ros2-bridge";
    fn args(&self) -> Vec<String> {
        self.to_args()
    }
}

impl Child for DriverArgs {
    const NAME: &'static str = "fri-driver";
    fn args(&self) -> Vec<String> {
        self.to_args()
    }
}

impl Child for KrcSimArgs {
    const NAME: &'static str = "krc-sim";
    fn args(&self) -> Vec<String> {
        self.to_args()
    }
}

impl Child for BenchArgs {
    const NAME: &'static str = "bench";
    fn args(&self) -> Vec<String> {
        self.to_args()
    }
}

/// `P` as clap parses it from `args` alone: every other field at the default clap gives it,
/// so that no default is written out twice.
pub fn with_defaults<P: clap::Parser>(args: Vec<String>) -> Result<P> {
    let program = P::command().get_name().to_string();
    P::try_parse_from(std::iter::once(program.clone()).chain(args))
        .map_err(|e| anyhow!("the arguments of the {program} do not parse: {e}"))
}

/// The supervisor's pid, as its children watch it.
pub fn own_pid() -> i32 {
    std::process::id() as i32
}

/// What every service of one stack is started with.
#[derive(Debug, Clone)]
pub struct StackSpec {
    /// Instance name.
    pub instance: String,
    /// The resolved task file.
    pub task_file: PathBuf,
    /// The robot file of the run, as resolved and written beside the task.
    pub robot_file: PathBuf,
    /// What it holds.
    pub robot: RobotFile,
    /// Clock mode.
    pub clock: ClockMode,
}

impl StackSpec {
    /// A service's arguments: the stack's, the supervisor as the parent, the rest at their
    /// defaults.
    pub fn service(&self) -> ServiceArgs {
        ServiceArgs {
            parent_pid: Some(own_pid()),
            ..ServiceArgs::new(&self.instance, &self.task_file, self.clock)
        }
    }
}

/// Where and how a service runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Placement {
    /// SCHED_FIFO priority (0: none).
    pub rt_priority: i32,
    /// The CPU it is pinned to.
    pub cpu: Option<usize>,
    /// How it waits for its message, if not the default way.
    pub wait: Option<WaitSettings>,
    /// Leave the CPU's idle states alone.
    pub keep_idle_states: bool,
}

/// Sleep on events.
const EVENT_WAIT: WaitSettings = WaitSettings {
    strategy: WaitStrategy::Event,
    spin: Duration::from_micros(runtime::wait::DEFAULT_SPIN_US),
    poll_offset: Duration::from_micros(runtime::wait::DEFAULT_POLL_OFFSET_US),
};

fn micros(duration: Duration) -> u64 {
    u64::try_from(duration.as_micros()).unwrap_or(u64::MAX)
}

impl Placement {
    fn apply(self, service: &mut ServiceArgs) {
        service.rt_priority = self.rt_priority;
        service.cpu = self.cpu;
        if let Some(wait) = self.wait {
            service.wait_strategy = wait.strategy;
            service.spin_us = micros(wait.spin);
            service.poll_offset_us = micros(wait.poll_offset);
        }
        service.keep_idle_states = self.keep_idle_states;
    }
}

/// The placements of the plant and the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Placements {
    /// The plant (also when the FRI driver stands in for it: the CPU the recorder avoids).
    pub plant: Placement,
    /// The controller.
    pub controller: Placement,
}

/// Realtime: the plant (the clock) outranks the controller; both try SCHED_FIFO and fall back
/// with a warning where the machine refuses it.
pub fn realtime_placements(cores: &CoreMap, plant: &PlantChoice) -> Placements {
    // The default wait strategy busy-polls within a short window, which pays only when each
    // service has a CPU of its own; where they must share one, they sleep on events instead
    // (`supervisor bench` measures both).
    let shared = cores.is_shared();
    Placements {
        plant: Placement {
            rt_priority: PLANT_PRIORITY,
            cpu: cores.plant,
            wait: shared.then_some(EVENT_WAIT),
            keep_idle_states: false,
        },
        controller: Placement {
            rt_priority: CONTROLLER_PRIORITY,
            cpu: cores.controller,
            // The FRI link's cycle is the robot controller's, not on this machine's 1 ms grid
            // that the controller's spin window follows.
            wait: (shared || *plant != PlantChoice::Sim).then_some(EVENT_WAIT),
            // With the KRC emulator on this machine, idle states held off made its link miss
            // answers (measured on a 2-vCPU VM); a real KRC is a machine of its own.
            keep_idle_states: *plant == PlantChoice::Fri(None),
        },
    }
}

/// Lockstep services take turns and never run at once: on one core each hand-over is a
/// same-core wake-up (a few µs) instead of a cross-core one (tens of µs on a VM), which makes
/// the simulation several times faster.
pub fn lockstep_placements(cpu: Option<usize>) -> Placements {
    let on_cpu = Placement {
        cpu,
        ..Placement::default()
    };
    Placements {
        plant: on_cpu,
        controller: on_cpu,
    }
}

/// The CPU for a lockstep instance: one of `cpus`, picked by the instance name so that
/// concurrent stacks spread over the machine.
pub fn lockstep_cpu(instance: &str, cpus: &[usize]) -> Option<usize> {
    let hash = instance.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x1000_0000_01b3)
    });
    let count = u64::try_from(cpus.len()).ok().filter(|n| *n > 0)?;
    cpus.get((hash % count) as usize).copied()
}

/// The recorder's CPU: one of `cpus` other than the plant's, when the plant has one. In
/// lockstep this keeps it off the services' CPU.
pub fn recorder_cpu(plant_cpu: Option<usize>, cpus: &[usize]) -> Option<usize> {
    let taken = plant_cpu?;
    cpus.iter().copied().find(|c| *c != taken)
}

/// The simulated plant.
pub fn plant(spec: &StackSpec, placement: Placement, trace: Option<PathBuf>) -> Result<PlantArgs> {
    let mut service = spec.service();
    placement.apply(&mut service);
    let mut args: PlantArgs = with_defaults(service.to_args())?;
    args.trace = trace;
    args.robot = Some(spec.robot_file.clone());
    Ok(args)
}

/// The controller.
pub fn controller(spec: &StackSpec, placement: Placement) -> ControllerArgs {
    let mut service = spec.service();
    placement.apply(&mut service);
    ControllerArgs { service }
}

/// The recorder of every topic of the stack, to the file `out` and live on `foxglove`. It
/// attaches the stack's task and shows its scene.
pub fn recorder(
    spec: &StackSpec,
    out: Option<&Path>,
    foxglove: Option<std::net::SocketAddr>,
    cpu: Option<usize>,
) -> RecorderArgs {
    RecorderArgs {
        instance: spec.instance.clone(),
        out: out.map(Path::to_path_buf),
        task: Some(spec.task_file.clone()),
        foxglove,
        parent_pid: Some(own_pid()),
        cpu,
    }
}

/// The ROS 2 bridge of the stack, as the robot file's `[ros2]` section sets it up, on the
/// recorder's CPU (off the plant's).
pub fn ros2_bridge(spec: &StackSpec, cpu: Option<usize>) -> BridgeArgs {
    let ros2 = &spec.robot.ros2;
    BridgeArgs {
        instance: spec.instance.clone(),
        task: Some(spec.task_file.clone()),
        namespace: ros2.namespace.clone(),
        domain_id: ros2.domain_id,
        rate_hz: ros2.rate_hz,
        interface: ros2.interface,
        parent_pid: Some(own_pid()),
        cpu,
        accept_start: ros2.start_from_ros2,
    }
}

/// The FRI driver, for a robot controller sending to `port`: on this machine (`emulated`,
/// the KRC emulator) or a KRC of its own.
/// The FRI driver on `port`, listening to the KRC at `krc` (bound to the local address that
/// routes to it), or to the emulator on loopback when there is none.
pub fn fri_driver(spec: &StackSpec, krc: Option<IpAddr>, port: u16) -> Result<DriverArgs> {
    let mut service = spec.service();
    service.rt_priority = PLANT_PRIORITY;
    // The emulator runs here: see `realtime_placements` on the idle states.
    service.keep_idle_states = krc.is_none();
    let mut args: DriverArgs = with_defaults(service.to_args())?;
    args.port = port;
    match krc {
        Some(krc) => {
            args.krc = krc;
            args.bind = spec.robot.krc.as_ref().and_then(|k| k.bind);
        }
        None => {
            args.krc = IpAddr::V4(Ipv4Addr::LOCALHOST);
            args.bind = Some(IpAddr::V4(Ipv4Addr::LOCALHOST));
        }
    }
    let control = &spec.robot.control;
    args.mode = match control.mode {
        robot::ControlMode::Cartesian => Mode::Cartesian,
        robot::ControlMode::Joint => Mode::Joint,
    };
    args.tau_z_source = match control.tau_z_source {
        robot::TauZSource::Joint7 => TauZSource::Joint7,
        robot::TauZSource::Tcp => TauZSource::Tcp,
    };
    args.krc_wrench_frame = match control.krc_wrench_frame {
        robot::KrcWrenchFrame::Flange => KrcWrenchFrame::Flange,
        robot::KrcWrenchFrame::Base => KrcWrenchFrame::Base,
    };
    args.cart_stiffness = Six(control.cart_stiffness);
    args.cart_damping = Six(control.cart_damping);
    args.joint_limit_margin_deg = control.joint_limit_margin_deg;
    args.mounting = mounting(&spec.robot);
    args.robot = Some(spec.robot_file.clone());
    Ok(args)
}

/// Where the robot file puts the base and the tool, as the driver and the emulator take it.
fn mounting(robot: &RobotFile) -> MountingArgs {
    MountingArgs {
        base_position: Triple(robot.base.position),
        base_yaw_deg: robot.base.yaw_deg,
        tool_offset: Triple(robot.tool.offset),
        tool_rpy_deg: Triple(robot.tool.rpy_deg),
    }
}

/// The KRC emulator, with the stack's scene as its physics, sending to the driver's `port`.
pub fn krc_sim(spec: &StackSpec, port: u16) -> Result<KrcSimArgs> {
    let mut args: KrcSimArgs = with_defaults(Vec::new())?;
    args.task = Some(spec.task_file.clone());
    args.instance = Some(spec.instance.clone());
    args.parent_pid = Some(own_pid());
    args.clock = ClockMode::Realtime;
    args.port = port;
    args.rt_priority = KRC_PRIORITY;
    // The emulated arm stands where the robot file puts the real one.
    args.mounting = mounting(&spec.robot);
    // The real thresholds are not public; on a shared machine the strict defaults trip over
    // scheduling hiccups a lab PC would not have.
    args.lenient_quality = true;
    Ok(args)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Cli, Command};
    use clap::Parser;

    fn spec(clock: ClockMode) -> StackSpec {
        StackSpec {
            instance: "1234-abcd".into(),
            task_file: PathBuf::from("/tmp/pushstack/1234-abcd/task.toml"),
            robot_file: PathBuf::from("/tmp/pushstack/1234-abcd/robot.toml"),
            robot: RobotFile::default(),
            clock,
        }
    }

    /// What the multi-call executable parses from `C::NAME` and the child's arguments.
    fn through_cli<C: Child>(child: &C) -> Command {
        let line = ["supervisor", C::NAME].map(String::from);
        let line = line.into_iter().chain(child.args());
        Cli::try_parse_from(line)
            .unwrap_or_else(|e| panic!("{} does not parse: {e}", C::NAME))
            .command
    }

    #[test]
    fn every_child_s_command_line_reaches_its_own_subcommand_unchanged() {
        let spec = spec(ClockMode::Realtime);
        let cores = CoreMap {
            plant: Some(1),
            controller: Some(2),
        };
        let placed = realtime_placements(&cores, &PlantChoice::Sim);
        let plant = super::plant(&spec, placed.plant, Some("/tmp/t.csv".into())).unwrap();
        let Command::Plant(parsed) = through_cli(&plant) else {
            panic!("not the plant")
        };
        assert_eq!(format!("{parsed:?}"), format!("{plant:?}"));
        let controller = super::controller(&spec, placed.controller);
        let Command::Controller(parsed) = through_cli(&controller) else {
            panic!("not the controller")
        };
        assert_eq!(format!("{parsed:?}"), format!("{controller:?}"));
        let recorder = super::recorder(
            &spec,
            Some(Path::new("/tmp/r.mcap")),
            Some("127.0.0.1:8765".parse().unwrap()),
            Some(0),
        );
        let Command::Recorder(parsed) = through_cli(&recorder) else {
            panic!("not the recorder")
        };
        assert_eq!(format!("{parsed:?}"), format!("{recorder:?}"));
        let driver = fri_driver(&spec, None, 49_001).unwrap();
        let Command::FriDriver(parsed) = through_cli(&driver) else {
            panic!("not the driver")
        };
        assert_eq!(format!("{parsed:?}"), format!("{driver:?}"));
        let krc = krc_sim(&spec, 49_001).unwrap();
        let Command::KrcSim(parsed) = through_cli(&krc) else {
            panic!("not the emulator")
        };
        assert_eq!(format!("{parsed:?}"), format!("{krc:?}"));
        let peer = crate::bench::peer("timer", Some(PLANT_PRIORITY), Some(1), "i").unwrap();
        let Command::Bench(parsed) = through_cli(&peer) else {
            panic!("not the bench")
        };
        assert_eq!(format!("{parsed:?}"), format!("{peer:?}"));
    }

    #[test]
    fn emulator_arguments_survive_their_command_line() {
        // Tested here: the emulator's module keeps only its own code.
        let every_flag = KrcSimArgs::parse_from([
            "krc-sim",
            "--port=50010",
            "--remote=127.0.0.2",
            "--local-port=50011",
            "--cycle-ms=2",
            "--cycles=900",
            "--strategy=20",
            "--good-cycles=7",
            "--lenient-quality",
            "--drop-start=100",
            "--drop-count=5",
            "--drives-off-at=600",
            "--drives-off-for=300",
            "--local-ip=127.0.0.3",
            "--corrupt-prob=0.01",
            "--latency-ms=0.4",
            "--jitter-ms=0.2",
            "--seed=99",
            "--wrench-frame=base",
            "--task=/tmp/task.toml",
            "--instance=i",
            "--base-position=-0.45,0.1,0.02",
            "--base-yaw-deg=-12.5",
            "--tool-offset=0,0.01,0.1",
            "--tool-rpy-deg=180,0,-90",
            "--seed-joints=0.1,-0.2,0.3,-1.4,0.5,0.6,-0.7",
            "--poll-us=50",
            "--rt-priority=90",
            "--cpu=1",
            "--clock=realtime",
            "--parent-pid=77",
            "--timing=/tmp/krc-timing.csv",
        ]);
        let random_drops = KrcSimArgs::parse_from(["krc-sim", "--drop-prob=0.25"]);
        runtime::service::check_round_trip(&[every_flag, random_drops], KrcSimArgs::to_args)
            .unwrap();
    }

    #[test]
    fn realtime_ranks_the_plant_over_the_controller_and_shares_a_cpu_by_events() {
        let split = CoreMap {
            plant: Some(1),
            controller: Some(2),
        };
        let p = realtime_placements(&split, &PlantChoice::Sim);
        assert!(p.plant.rt_priority > p.controller.rt_priority);
        assert_eq!((p.plant.cpu, p.controller.cpu), (Some(1), Some(2)));
        assert_eq!((p.plant.wait, p.controller.wait), (None, None));
        let shared = realtime_placements(&CoreMap::shared(0), &PlantChoice::Sim);
        assert_eq!(
            (shared.plant.wait, shared.controller.wait),
            (Some(EVENT_WAIT), Some(EVENT_WAIT))
        );
        let plant = super::plant(&spec(ClockMode::Realtime), shared.plant, None).unwrap();
        assert_eq!(plant.service.wait_settings(), EVENT_WAIT);
    }

    #[test]
    fn an_fri_plant_makes_the_controller_wait_on_events_and_an_emulator_keeps_idle_states() {
        let split = CoreMap {
            plant: Some(1),
            controller: Some(2),
        };
        let emulated = realtime_placements(&split, &PlantChoice::Fri(None));
        assert_eq!(emulated.controller.wait, Some(EVENT_WAIT));
        assert!(emulated.controller.keep_idle_states && emulated.plant.wait.is_none());
        let krc = "192.168.0.20:49938".parse().ok();
        let real = realtime_placements(&split, &PlantChoice::Fri(krc));
        assert_eq!(real.controller.wait, Some(EVENT_WAIT));
        assert!(!real.controller.keep_idle_states);
        let lab_krc = "192.168.0.20".parse().unwrap();
        let driver = fri_driver(&spec(ClockMode::Realtime), Some(lab_krc), 1).unwrap();
        assert!(!driver.service.keep_idle_states);
        assert_eq!(driver.service.rt_priority, PLANT_PRIORITY);
        // Listening to the lab's KRC, bound where the route to it leaves this computer.
        assert_eq!((driver.krc, driver.bind), (lab_krc, None));
    }

    #[test]
    fn the_robot_file_reaches_the_driver_the_emulator_and_the_plant() {
        let mut spec = spec(ClockMode::Realtime);
        spec.robot.control.mode = robot::ControlMode::Joint;
        spec.robot.control.tau_z_source = robot::TauZSource::Tcp;
        spec.robot.control.cart_stiffness[0] = 1500.0;
        spec.robot.tool.offset = [0.0, 0.01, 0.15];
        spec.robot.base.yaw_deg = 30.0;
        spec.robot.krc = Some(robot::KrcLink {
            address: "198.18.0.2".parse().unwrap(),
            port: 49938,
            bind: Some("198.18.0.1".parse().unwrap()),
        });
        let driver = fri_driver(&spec, Some("198.18.0.2".parse().unwrap()), 49938).unwrap();
        assert_eq!(
            (driver.mode, driver.tau_z_source),
            (Mode::Joint, TauZSource::Tcp)
        );
        assert_eq!(driver.cart_stiffness.0[0], 1500.0);
        assert_eq!(driver.bind, Some("198.18.0.1".parse().unwrap()));
        assert_eq!(driver.robot.as_ref(), Some(&spec.robot_file));
        // The emulated arm stands and holds its tool as the driver believes.
        let krc = krc_sim(&spec, 49938).unwrap();
        for mounting in [&driver.mounting, &krc.mounting] {
            assert_eq!(mounting.tool_offset.0, [0.0, 0.01, 0.15]);
            assert_eq!(mounting.base_yaw_deg, 30.0);
        }
        let plant = plant(&spec, Placement::default(), None).unwrap();
        assert_eq!(plant.robot.as_ref(), Some(&spec.robot_file));
        // And each survives its command line.
        assert!(matches!(through_cli(&driver), Command::FriDriver(a) if a.mode == Mode::Joint));
    }

    #[test]
    fn lockstep_puts_both_services_on_one_cpu_without_priority() {
        let p = lockstep_placements(Some(3));
        assert_eq!(p.plant, p.controller);
        assert_eq!((p.plant.cpu, p.plant.rt_priority), (Some(3), 0));
        let controller = controller(&spec(ClockMode::Lockstep), p.controller);
        let default = runtime::wait::WaitSettings::default().strategy;
        assert_eq!(controller.service.wait_strategy, default);
    }

    #[test]
    fn instances_spread_over_the_cpus_and_the_recorder_avoids_the_plant_s() {
        let cpus = [0, 1, 2, 3];
        let picked: std::collections::BTreeSet<usize> = (0..64)
            .filter_map(|i| lockstep_cpu(&format!("{i}-0000abcd"), &cpus))
            .collect();
        assert!(picked.len() > 1 && picked.iter().all(|c| cpus.contains(c)));
        assert_eq!(lockstep_cpu("x", &[]), None);
        assert_eq!(recorder_cpu(Some(0), &cpus), Some(1));
        assert_eq!(recorder_cpu(Some(0), &[0]), None);
        assert_eq!(recorder_cpu(None, &cpus), None);
    }

    #[test]
    fn the_emulator_runs_the_stack_s_scene_on_the_wall_clock() {
        let krc = krc_sim(&spec(ClockMode::Realtime), 50_000).unwrap();
        assert_eq!(krc.task, Some(spec(ClockMode::Realtime).task_file));
        assert_eq!(
            (krc.port, krc.rt_priority, krc.clock),
            (50_000, KRC_PRIORITY, ClockMode::Realtime)
        );
        assert!(krc.lenient_quality && krc.instance.is_some());
    }
}
