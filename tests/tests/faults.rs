//! Fault injection through the real processes: whatever dies or stalls, the robot ends still,
//! the supervisor names the cause and exits non-zero, and nothing is left running.
//!
//! Lockstep faults are timed in plant time, read from the plant's own state topic, so that a
//! kill lands at the same moment of the task on a fast machine as on a slow one.

use std::os::unix::process::ExitStatusExt;
use std::time::{Duration, Instant};

mod common;

use common::{
    after_last_command, no_services_left, plant_time_of, read_trace, run_cli, scratch, signal,
    wait_for_death, LiveRun, StateWatch, TraceRow,
};
use shared_types::status;

const STARTUP: Duration = Duration::from_secs(30);

/// The longest the supervisor may take to name a dead service.
const REPORT_LIMIT: Duration = Duration::from_secs(1);

/// The plant's cycle, s.
fn dt() -> f64 {
    shared_types::schema::default_task().scene().physics.dt
}

/// Cycles a command stays valid after the state it answers (the gate's staleness limit).
fn stale_cycles() -> u64 {
    shared_types::schema::default_task()
        .task
        .limits
        .stale_command_cycles as u64
}

fn cycle_at(plant_time: f64) -> u64 {
    (plant_time / dt()).round() as u64
}

/// When, in the push, the controller is killed.
#[derive(Debug, Clone, Copy)]
enum KillAt {
    /// Lockstep: once the plant has published the state of this plant time, s.
    PlantTime(f64),
    /// Lockstep: as `PlantTime`, with the supervisor stopped (SIGSTOP) at the same moment and
    /// for this long, so that only the plant itself can keep plant time from running on; the
    /// report is timed from the supervisor's resumption.
    PlantTimeUnsupervised(f64, Duration),
    /// Realtime: this long on the wall clock after the push began (plant time is wall time).
    AfterPushStarted(Duration),
}

/// What one controller kill showed.
struct Killed {
    /// From the kill to the supervisor naming the fault.
    report: Duration,
    /// The cycle at which the controller's last command first took effect.
    last_command_cycle: u64,
}

/// Kill the controller during the push; check the supervisor's account and the plant's trace.
fn kill_controller_during_push(clock: &str, at: KillAt, label: &str) -> Killed {
    let dir = scratch(&format!("kill-controller-{clock}"));
    let trace = dir.join(format!("trace-{label}.csv"));
    let mut run = LiveRun::start(
        "kill-ctl",
        &["--clock", clock, "--trace", trace.to_str().unwrap()],
    );
    run.wait_for_line("phase 1/4", STARTUP)
        .unwrap_or_else(|| panic!("{label}: the stack never started"));
    let watch = StateWatch::start(&run.instance);
    let (_, push_line) = run
        .wait_for("phase 3/4: push", STARTUP)
        .unwrap_or_else(|| panic!("{label}: the push never started"));
    let push_start = cycle_at(plant_time_of(&push_line));
    let pid = run.service_pid("controller").expect("controller running");
    let supervisor = run.child.id() as i32;
    let (target, killed_at) = match at {
        KillAt::PlantTime(t) | KillAt::PlantTimeUnsupervised(t, _) => {
            let target = cycle_at(t);
            let mut signals = vec![(pid, libc::SIGKILL)];
            if matches!(at, KillAt::PlantTimeUnsupervised(..)) {
                signals.insert(0, (supervisor, libc::SIGSTOP));
            }
            watch.signal_at(target, &signals);
            let (_, killed_at) = watch
                .wait_signalled(Duration::from_secs(60))
                .unwrap_or_else(|| {
                    panic!(
                        "{label}: the plant never reached cycle {target} (newest {:?}):\n{}",
                        watch.newest_seq(),
                        run.transcript()
                    )
                });
            match at {
                KillAt::PlantTimeUnsupervised(_, freeze) => {
                    std::thread::sleep(freeze);
                    signal(supervisor, libc::SIGCONT);
                    (target, Instant::now())
                }
                _ => (target, killed_at),
            }
        }
        KillAt::AfterPushStarted(delay) => {
            std::thread::sleep(delay);
            signal(pid, libc::SIGKILL);
            (push_start, Instant::now())
        }
    };
    let named_at = wait_for_death("controller", &mut run, label);
    let instance = run.instance.clone();
    let (code, out) = run.finish();
    assert_eq!(code, Some(1), "{label}: {out}");
    assert!(out.contains("summary: FAILED"), "{label}: {out}");
    assert!(
        no_services_left(&instance),
        "{label}: services left running"
    );
    let states = watch.stop();
    let rows = read_trace(&trace);
    let (last, after) = after_last_command(&rows).expect("trace has commands");
    // The state that set the kill off may have gone unanswered.
    assert!(
        last.cycle + 1 >= target,
        "{label}: the last command took effect at cycle {}, before the kill at {target}",
        last.cycle
    );
    eprintln!(
        "{label}: last command at cycle {}, {} trace rows after it",
        last.cycle,
        after.len()
    );
    match clock {
        "lockstep" => plant_time_stopped(&last, after, &states, label),
        _ => plant_held_on_its_own(after, label),
    }
    let final_state = states.last().expect("states seen");
    assert_eq!(
        final_state.status & (status::HOLDING | status::SHUTTING_DOWN),
        status::HOLDING | status::SHUTTING_DOWN,
        "{label}: the plant's last state is not a hold: {final_state:?}"
    );
    std::fs::remove_file(&trace).ok();
    Killed {
        report: named_at.saturating_duration_since(killed_at),
        last_command_cycle: last.cycle,
    }
}

/// Lockstep: the plant waits for the answer to its newest state, so with the controller dead
/// simulated time stands still: the trace ends within one cycle of the last command, and no
/// state is published beyond the one that went unanswered.
fn plant_time_stopped(
    last: &TraceRow,
    after: &[TraceRow],
    states: &[shared_types::RobotState],
    label: &str,
) {
    assert!(
        after.len() <= 1,
        "{label}: the trace runs on for {} cycles after the last command (cycle {})",
        after.len(),
        last.cycle
    );
    assert!(
        after.iter().all(TraceRow::is_hold),
        "{label}: moved after the last command: {after:?}"
    );
    let newest = states.iter().map(|s| s.seq).max().expect("states seen");
    assert!(
        newest <= last.cycle + 1,
        "{label}: plant time ran on to cycle {newest} after the last command at cycle {}",
        last.cycle
    );
}

/// Realtime: the plant keeps its 1 kHz cycle, and its gate holds still by itself once the last
/// command is stale: at most `stale_cycles - 1` more cycles apply it, every later row applies
/// nothing on any axis, and the TCP stays where it stopped.
fn plant_held_on_its_own(after: &[TraceRow], label: &str) {
    let moving = after.iter().take_while(|r| !r.is_hold()).count();
    assert!(
        (moving as u64) < stale_cycles(),
        "{label}: the plant moved {moving} cycles after the last command"
    );
    let held = &after[moving..];
    assert!(
        // The supervisor stops the stack once it has named the fault, which on a loaded
        // machine can be the very cycle the hold began: then the hold is the plant's last
        // row (and its last state, checked by the caller).
        !held.is_empty(),
        "{label}: the trace ends before the hold began"
    );
    assert!(
        held.iter().all(TraceRow::is_hold),
        "{label}: the plant did not stay held: {:?}",
        held.iter().find(|r| !r.is_hold())
    );
    assert_still(held, label);
}

/// Every row at the first row's TCP pose.
fn assert_still(rows: &[TraceRow], label: &str) {
    let first = rows[0].tcp;
    let drift = rows
        .iter()
        .flat_map(|r| r.tcp.iter().zip(first).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max);
    assert!(
        drift <= 1e-12,
        "{label}: the TCP moved by {drift} while held"
    );
}

/// A run's push phase, in plant time (start, end), s.
fn push_phase(run: &common::CliRun) -> (f64, f64) {
    let phases = run.summary.as_ref().expect("summary")["phases"]
        .as_array()
        .expect("phases");
    let push = phases
        .iter()
        .find(|p| p["action"] == "push")
        .expect("a push phase");
    (
        push["start_s"].as_f64().unwrap(),
        push["end_s"].as_f64().unwrap(),
    )
}

/// The default task's push, in plant time (start, end), from an undisturbed lockstep run.
fn push_window() -> (f64, f64) {
    let dir = scratch("push-window");
    let run = run_cli(&dir, None, &["--quiet"]);
    assert_eq!(run.code(), Some(0), "{}", run.stdout());
    push_phase(&run)
}

#[test]
fn killing_the_controller_in_lockstep_stops_the_robot() {
    // With the supervisor stopped too, for a tenth of the plant's 2 s answer timeout: plant
    // time must stand still by the plant's own doing.
    let (start, end) = push_window();
    let killed = kill_controller_during_push(
        "lockstep",
        KillAt::PlantTimeUnsupervised(start + 0.05 * (end - start), Duration::from_millis(200)),
        "lockstep",
    );
    eprintln!(
        "lockstep: controller kill named after {} µs",
        killed.report.as_micros()
    );
    assert!(killed.report < REPORT_LIMIT, "{:?}", killed.report);
}

#[test]
fn killing_the_controller_on_the_wall_clock_stops_the_robot() {
    let killed = kill_controller_during_push(
        "realtime",
        KillAt::AfterPushStarted(Duration::from_millis(300)),
        "realtime",
    );
    eprintln!(
        "realtime: controller kill named after {} µs",
        killed.report.as_micros()
    );
    assert!(killed.report < REPORT_LIMIT, "{:?}", killed.report);
}

#[test]
fn twenty_controller_kills_at_random_moments_of_the_push_all_stop_the_robot() {
    let (start, end) = push_window();
    let end_cycle = cycle_at(end);
    // A small seeded generator: the moments are the same in every run of the test.
    let mut state: u64 = 0x5eed_1234_abcd_0042;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut worst = Duration::ZERO;
    for trial in 0..20 {
        // Anywhere in the first 80 % of the push, which leaves the kill time to land in it.
        let fraction = (next() % 800) as f64 / 1000.0;
        let at = start + fraction * (end - start);
        let label = format!("trial {trial} (kill at {at:.3} s)");
        let killed = kill_controller_during_push("lockstep", KillAt::PlantTime(at), &label);
        assert!(
            killed.last_command_cycle < end_cycle,
            "{label}: landed after the push (cycle {})",
            killed.last_command_cycle
        );
        worst = worst.max(killed.report);
    }
    eprintln!(
        "20/20 kills stopped; slowest report {} µs",
        worst.as_micros()
    );
    assert!(
        worst < REPORT_LIMIT,
        "the slowest kill was named after {worst:?}"
    );
}

/// Kill the plant during the translate phase; the supervisor must name it.
fn kill_plant(clock: &str) {
    let mut run = LiveRun::start("kill-plant", &["--clock", clock]);
    run.wait_for_line("phase 2/4: translate", STARTUP)
        .expect("translate started");
    let pid = run.service_pid("plant").expect("plant running");
    signal(pid, libc::SIGKILL);
    let killed_at = Instant::now();
    let named_at = wait_for_death("plant", &mut run, clock);
    let report = named_at.saturating_duration_since(killed_at);
    eprintln!("{clock}: plant kill named after {} µs", report.as_micros());
    let instance = run.instance.clone();
    let (code, out) = run.finish();
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("summary: FAILED"), "{out}");
    assert!(no_services_left(&instance), "services left running");
    assert!(report < REPORT_LIMIT, "{clock}: {report:?}");
}

#[test]
fn killing_the_plant_ends_the_task_and_the_next_start_needs_no_cleanup() {
    kill_plant("realtime");
    kill_plant("lockstep");
    // The killed plants left their shared memory behind; a fresh start must just work.
    let dir = scratch("after-kill");
    let again = run_cli(&dir, None, &[]);
    assert_eq!(
        again.code(),
        Some(0),
        "{}\n{}",
        again.stdout(),
        again.stderr()
    );
}

#[test]
fn killing_the_supervisor_stops_every_service() {
    for clock in ["realtime", "lockstep"] {
        let dir = scratch("kill-supervisor");
        let trace = dir.join(format!("{clock}.csv"));
        let mut run = LiveRun::start(
            "kill-supervisor",
            &["--clock", clock, "--trace", trace.to_str().unwrap()],
        );
        run.wait_for_line("phase 1/4", STARTUP)
            .expect("stack started");
        let watch = StateWatch::start(&run.instance);
        run.wait_for_line("phase 2/4: translate", STARTUP)
            .expect("translate started");
        let instance = run.instance.clone();
        let plant = run.service_pid("plant");
        let controller = run.service_pid("controller");
        assert!(
            plant.is_some() && controller.is_some(),
            "{clock}: services were running"
        );
        signal(run.child.id() as i32, libc::SIGKILL);
        let (ended, out) = run.finish_status();
        assert_eq!(
            ended.signal(),
            Some(libc::SIGKILL),
            "{clock}: the supervisor ended by {ended}, not by the kill:\n{out}"
        );
        assert!(
            no_services_left(&instance),
            "{clock}: services outlived the supervisor"
        );
        // The plant stopped through its own shutdown path (it wrote its trace), and the last
        // thing it told the stack, right after its last cycle, is that it holds still.
        assert!(
            trace.exists(),
            "{clock}: the plant wrote no trace: it did not stop through its shutdown path"
        );
        let rows = read_trace(&trace);
        let last_row = rows.last().expect("trace rows");
        let states = watch.stop();
        let last = states.last().expect("states seen");
        assert_eq!(
            last.status & (status::HOLDING | status::SHUTTING_DOWN),
            status::HOLDING | status::SHUTTING_DOWN,
            "{clock}: the plant's last state is not a hold: {last:?}"
        );
        assert_eq!(
            last.seq,
            last_row.cycle + 1,
            "{clock}: the hold does not follow the last traced cycle"
        );
    }
}

#[test]
fn a_stalled_controller_on_the_wall_clock_is_a_fault_and_the_plant_holds() {
    let dir = scratch("sigstop-realtime");
    let trace = dir.join("trace.csv");
    let mut run = LiveRun::start(
        "sigstop-rt",
        &["--clock", "realtime", "--trace", trace.to_str().unwrap()],
    );
    if run.wait_for_line("phase 3/4: push", STARTUP).is_none() {
        let (_, out) = run.finish();
        panic!("push never started:\n{out}");
    }
    std::thread::sleep(Duration::from_millis(200));
    let pid = run.service_pid("controller").expect("controller running");
    signal(pid, libc::SIGSTOP);
    // Three times the supervisor's lag limit (100 cycles), so that it must name the stall.
    std::thread::sleep(Duration::from_millis(300));
    signal(pid, libc::SIGCONT);
    let instance = run.instance.clone();
    let (code, out) = run.finish();
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("FAULT: the controller has not answered"),
        "{out}"
    );
    assert!(no_services_left(&instance), "services left running");
    let rows = read_trace(&trace);
    // The plant held during the stall, by itself: from 3 cycles after the last command
    // (stale_command_cycles) until the supervisor stopped the stack at a lag of 101 cycles, so
    // about 98 cycles; far fewer may be traced if the stop lands between trace rows.
    let stale = |r: &TraceRow| r.status & status::COMMAND_STALE != 0;
    let stall = rows
        .split(|r| !stale(r))
        .max_by_key(|run| run.len())
        .unwrap_or_default();
    assert!(stall.len() >= 15, "only {} held cycles", stall.len());
    assert!(
        stall.iter().all(TraceRow::is_hold),
        "a stale cycle applied a command: {:?}",
        stall.iter().find(|r| !r.is_hold())
    );
    assert_still(stall, "stall");
}

#[test]
fn a_stalled_controller_in_lockstep_freezes_plant_time_and_changes_nothing() {
    // Simulated time stands still while the plant waits, so a 100 ms stall of the controller
    // leaves the trace exactly as an undisturbed run's.
    let dir = scratch("sigstop-lockstep");
    let reference = dir.join("reference.csv");
    let stalled = dir.join("stalled.csv");
    let undisturbed = run_cli(&dir, None, &["--trace", reference.to_str().unwrap()]);
    assert_eq!(undisturbed.code(), Some(0));
    let cycles = undisturbed.number("cycles") as u64;
    let mut run = LiveRun::start("sigstop-ls", &["--trace", stalled.to_str().unwrap()]);
    run.wait_for_line("phase 1/4", STARTUP)
        .expect("stack started");
    let watch = StateWatch::start(&run.instance);
    let (_, push_line) = run
        .wait_for("phase 3/4: push", STARTUP)
        .expect("push started");
    let pid = run.service_pid("controller").expect("controller running");
    signal(pid, libc::SIGSTOP);
    // A command sent just before the stop may still be answered by one more state, which a
    // loaded machine may publish late: the stall counts from when the states stood still
    // for 50 ms.
    let stopped_at = loop {
        let seen = watch.newest_seq();
        std::thread::sleep(Duration::from_millis(50));
        if watch.newest_seq() == seen {
            break seen.expect("states seen");
        }
    };
    std::thread::sleep(Duration::from_millis(100));
    let after_stall = watch.newest_seq();
    signal(pid, libc::SIGCONT);
    let (code, out) = run.finish();
    assert_eq!(code, Some(0), "{out}");
    assert_eq!(
        after_stall,
        Some(stopped_at),
        "plant time moved while the controller was stopped"
    );
    // The stall landed during the run (from the push on: the signal follows the push's line
    // by a wall-clock moment, which a loaded machine may stretch past the push's end), and
    // the run went on after it to its usual end.
    let push_start = cycle_at(plant_time_of(&push_line));
    assert!(
        (push_start..cycles).contains(&stopped_at),
        "stalled at cycle {stopped_at}, outside the run from the push on ({push_start}..{cycles})"
    );
    let newest = watch.stop().iter().map(|s| s.seq).max();
    assert!(newest >= Some(cycles), "the run ended at {newest:?}");
    assert!(
        std::fs::read(&reference).unwrap() == std::fs::read(&stalled).unwrap(),
        "traces differ"
    );
}
