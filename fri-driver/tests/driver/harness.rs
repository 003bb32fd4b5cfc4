//! The driver against the emulator over loopback UDP, each in its own thread, and a probe that
//! plays the controller and the supervisor on the stack's topics.

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use fri_driver::codec::InterfaceState;
use fri_driver::driver::{Driver, DriverOptions, DriverSummary};
use iceoryx2::node::Node;
use krc_emulator::sim::lenient_quality;
use krc_emulator::udp::{LoopbackRunner, RunSummary, UdpConfig};
use krc_emulator::{Counters, KrcConfig, KrcEmulator};
use runtime::ipc::{Inbox, Outbox, Service, TopicKind};
use shared_types::schema::default_task;
use shared_types::{Frame, LinkDiagnostics, RobotState, Topics, Twist, TwistCommand};

/// The real-time tests share two cores with everything else: one at a time.
static REALTIME: Mutex<()> = Mutex::new(());

/// Takes the real-time slot (a failed test elsewhere does not block the others).
pub fn realtime() -> MutexGuard<'static, ()> {
    REALTIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A fresh instance name per test and run.
pub fn instance(test: &str) -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!(
        "fri-test-{}-{test}-{}-{nanos:08x}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// Loopback, any free port.
pub fn loopback_any() -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0))
}

/// An emulator configuration a loaded machine can satisfy.
pub fn lenient_config() -> KrcConfig {
    KrcConfig {
        quality: lenient_quality(),
        good_cycles_to_command: 10,
        ..KrcConfig::default()
    }
}

/// The driver's defaults for an instance, on a free loopback port.
pub fn driver_options(instance: &str) -> DriverOptions {
    DriverOptions::new(instance, loopback_any(), &default_task().task.limits)
}

/// What the emulator thread shows while it runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct Snapshot {
    pub state: Option<InterfaceState>,
    pub counters: Counters,
    /// The fastest any joint's setpoint moved from one cycle to the next so far, deg/s.
    pub fastest_joint_deg_s: f64,
}

/// A running driver and emulator.
pub struct Stack {
    pub driver_addr: SocketAddr,
    pub snapshot: Arc<Mutex<Snapshot>>,
    driver_stop: Arc<AtomicBool>,
    emulator_stop: Arc<AtomicBool>,
    driver: Option<JoinHandle<anyhow::Result<DriverSummary>>>,
    emulator: Option<JoinHandle<(KrcEmulator, Result<RunSummary, String>)>>,
}

/// The end of a run.
pub struct Ended {
    pub driver: anyhow::Result<DriverSummary>,
    pub emulator: KrcEmulator,
}

impl Stack {
    /// Starts the driver, then the emulator sending to it; the emulator runs at most
    /// `max_cycles`.
    pub fn start(options: DriverOptions, config: KrcConfig, max_cycles: u64) -> Stack {
        let driver = Driver::bind(options).expect("driver binds");
        let driver_addr = driver.local_addr().expect("driver address");
        let driver_stop = Arc::new(AtomicBool::new(false));
        let emulator_stop = Arc::new(AtomicBool::new(false));
        let snapshot = Arc::new(Mutex::new(Snapshot::default()));
        let driver_thread = {
            let stop = driver_stop.clone();
            thread::spawn(move || driver.run(&|| stop.load(Ordering::Relaxed)))
        };
        let emulator_thread = {
            let stop = emulator_stop.clone();
            let snapshot = snapshot.clone();
            thread::spawn(move || {
                let mut emu = KrcEmulator::new(config).expect("valid emulator configuration");
                let cycle_s = emu.config().cycle_time_s();
                let mut last_setpoint = emu.joint_setpoint();
                let mut fastest_joint_deg_s: f64 = 0.0;
                let runner = LoopbackRunner::bind(UdpConfig {
                    remote: driver_addr,
                    max_cycles: Some(max_cycles),
                    ..UdpConfig::default()
                })
                .expect("emulator binds");
                let run = runner
                    .run_with(
                        &mut emu,
                        &|| stop.load(Ordering::Relaxed),
                        |_| None,
                        |emu, d| {
                            let setpoint = emu.joint_setpoint();
                            for (now, before) in setpoint.iter().zip(last_setpoint) {
                                let speed = (now - before).abs().to_degrees() / cycle_s;
                                fastest_joint_deg_s = fastest_joint_deg_s.max(speed);
                            }
                            last_setpoint = setpoint;
                            if let Ok(mut s) = snapshot.lock() {
                                *s = Snapshot {
                                    state: Some(d.msr.intf.state),
                                    counters: emu.counters(),
                                    fastest_joint_deg_s,
                                };
                            }
                        },
                    )
                    .map_err(|e| e.to_string());
                (emu, run)
            })
        };
        Stack {
            driver_addr,
            snapshot,
            driver_stop,
            emulator_stop,
            driver: Some(driver_thread),
            emulator: Some(emulator_thread),
        }
    }

    /// The emulator's latest snapshot.
    pub fn snapshot(&self) -> Snapshot {
        self.snapshot.lock().map(|s| *s).unwrap_or_default()
    }

    /// Waits for the driver thread to end by itself (within `timeout`), then stops the
    /// emulator.
    pub fn wait_for_driver(mut self, timeout: Duration) -> Ended {
        let deadline = Instant::now() + timeout;
        let driver = self.driver.take().expect("driver thread");
        while !driver.is_finished() {
            assert!(
                Instant::now() < deadline,
                "the driver did not end within {timeout:?}"
            );
            thread::sleep(Duration::from_millis(5));
        }
        let result = driver.join().expect("driver thread");
        self.emulator_stop.store(true, Ordering::Relaxed);
        let (emulator, run) = self
            .emulator
            .take()
            .expect("emulator")
            .join()
            .expect("emulator thread");
        let run = run.expect("emulator run");
        assert!(run.cycles > 0, "{run:?}");
        Ended {
            driver: result,
            emulator,
        }
    }

    /// Asks the driver to stop (as a signal would), waits for it, then stops the emulator.
    pub fn stop(self, timeout: Duration) -> Ended {
        self.driver_stop.store(true, Ordering::Relaxed);
        self.wait_for_driver(timeout)
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        // A failed assertion must not leave threads running into the next test.
        self.driver_stop.store(true, Ordering::Relaxed);
        self.emulator_stop.store(true, Ordering::Relaxed);
        if let Some(d) = self.driver.take() {
            let _ = d.join();
        }
        if let Some(e) = self.emulator.take() {
            let _ = e.join();
        }
    }
}

/// The controller's and the supervisor's view of the stack.
pub struct Probe {
    _node: Node<Service>,
    commands: Outbox<TwistCommand>,
    states: Inbox<RobotState>,
    diagnostics: Inbox<LinkDiagnostics>,
    seq: u64,
    pub last_state: Option<RobotState>,
    pub last_diagnostics: Option<LinkDiagnostics>,
}

impl Probe {
    pub fn open(instance: &str) -> Probe {
        let topics = Topics::new(instance);
        let node = runtime::ipc::node("probe", instance).expect("node");
        Probe {
            commands: Outbox::open(&node, &topics.twist_command(), TopicKind::Cyclic)
                .expect("commands"),
            states: Inbox::open(&node, &topics.robot_state(), TopicKind::Cyclic).expect("states"),
            diagnostics: Inbox::open(&node, &topics.link_diagnostics(), TopicKind::Cyclic)
                .expect("diagnostics"),
            _node: node,
            seq: 0,
            last_state: None,
            last_diagnostics: None,
        }
    }

    /// Takes in what arrived; waits a little if nothing did. Returns a new state, if any.
    pub fn poll(&mut self) -> Option<RobotState> {
        let mut state = self.states.latest().expect("receive state");
        if state.is_none() {
            let _ = self.states.wait(Duration::from_millis(5));
            state = self.states.latest().expect("receive state");
        }
        if let Some(d) = self.diagnostics.latest().expect("receive diagnostics") {
            self.last_diagnostics = Some(d);
        }
        if let Some(s) = state {
            self.last_state = Some(s);
        }
        state
    }

    /// Answers `state` with a tool-frame twist.
    pub fn answer(&mut self, state: &RobotState, linear: [f64; 3]) {
        self.seq += 1;
        self.commands
            .send(TwistCommand {
                seq: self.seq,
                answers_state: state.seq,
                twist: Twist {
                    linear,
                    angular: [0.0; 3],
                },
                frame: Frame::Tool as u32,
                ..Default::default()
            })
            .expect("send command");
    }

    /// Polls until `done` holds for the newest diagnostics, or panics after `timeout`.
    pub fn until_diagnostics(
        &mut self,
        timeout: Duration,
        what: &str,
        done: impl Fn(&LinkDiagnostics) -> bool,
    ) -> LinkDiagnostics {
        let deadline = Instant::now() + timeout;
        loop {
            self.poll();
            if let Some(d) = self.last_diagnostics.filter(|d| done(d)) {
                return d;
            }
            assert!(
                Instant::now() < deadline,
                "{what}: not within {timeout:?}; last diagnostics {:?}",
                self.last_diagnostics
            );
        }
    }

    /// Waits for command mode.
    pub fn until_commanding(&mut self) -> LinkDiagnostics {
        self.until_diagnostics(Duration::from_secs(5), "command mode", |d| d.state == 2)
    }

    /// Answers every state with `linear` (tool frame) for `duration`.
    pub fn drive(&mut self, linear: [f64; 3], duration: Duration) -> Driven {
        let end = Instant::now() + duration;
        let mut driven = Driven::default();
        while Instant::now() < end {
            if let Some(state) = self.poll() {
                self.answer(&state, linear);
                driven.answered += 1;
                if state.status & shared_types::status::HOLDING == 0 {
                    driven.applied += 1;
                }
                driven.fastest_y = driven.fastest_y.max(state.tcp_twist.linear[1]);
            }
        }
        driven
    }

    /// Answers every state with `linear` (tool frame) until the driver's last state arrives
    /// or `timeout` passes; returns every state answered, with the diagnostics of the time.
    pub fn drive_recorded(&mut self, linear: [f64; 3], timeout: Duration) -> Vec<Sample> {
        let end = Instant::now() + timeout;
        let mut samples = Vec::new();
        while Instant::now() < end {
            let Some(state) = self.poll() else { continue };
            samples.push(Sample {
                state,
                diagnostics: self.last_diagnostics,
            });
            if state.status & shared_types::status::SHUTTING_DOWN != 0 {
                break;
            }
            self.answer(&state, linear);
        }
        samples
    }

    /// Only listens for `duration`.
    pub fn listen(&mut self, duration: Duration) {
        let end = Instant::now() + duration;
        while Instant::now() < end {
            self.poll();
        }
    }

    /// The newest TCP position.
    pub fn position(&self) -> [f64; 3] {
        self.last_state.expect("a state").tcp_pose.position
    }
}

/// One state a drive answered, and the newest link diagnostics when it came.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub state: RobotState,
    pub diagnostics: Option<LinkDiagnostics>,
}

impl Sample {
    pub fn position(&self) -> [f64; 3] {
        self.state.tcp_pose.position
    }
}

/// What a drive saw.
#[derive(Debug, Clone, Copy, Default)]
pub struct Driven {
    /// States answered.
    pub answered: u64,
    /// Of those, states reporting an applied command (not a hold).
    pub applied: u64,
    /// Fastest commanded TCP speed along world y reported, m/s.
    pub fastest_y: f64,
}

/// Distance between two points.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
