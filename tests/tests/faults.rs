//! Fault injection through the real processes: whatever dies or stalls, the robot ends still,
//! the supervisor names the cause and exits non-zero, and nothing is left running.

use std::time::{Duration, Instant};

mod common;

use common::{cycles_to_hold, processes_with, read_trace, run_cli, scratch, signal, LiveRun};

const STARTUP: Duration = Duration::from_secs(30);

fn no_services_left(instance: &str) -> bool {
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if processes_with(&format!("--instance {instance} ")).is_empty() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Kill the controller during the push; check the supervisor's account and the plant's trace.
/// Returns the time from the kill to the supervisor naming the fault.
fn kill_controller_during_push(clock: &str, delay: Duration) -> Duration {
    let dir = scratch(&format!("kill-controller-{clock}"));
    let trace = dir.join(format!("trace-{}.csv", delay.as_micros()));
    let mut run = LiveRun::start(
        "kill-ctl",
        &["--clock", clock, "--trace", trace.to_str().unwrap()],
    );
    run.wait_for_line("phase 3/4: push", STARTUP)
        .expect("push phase started");
    std::thread::sleep(delay);
    let pid = run.service_pid("controller").expect("controller running");
    signal(pid, libc::SIGKILL);
    let killed_at = Instant::now();
    let named_at = run
        .wait_for_line("FAULT: the controller", Duration::from_secs(10))
        .expect("the supervisor names the controller");
    let instance = run.instance.clone();
    let (code, out) = run.finish();
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("summary: FAILED"), "{out}");
    assert!(no_services_left(&instance), "services left running");
    let rows = read_trace(&trace);
    let (moving, held) = cycles_to_hold(&rows).expect("trace has commands");
    eprintln!(
        "{clock}: plant holding {moving} cycle(s) after the controller's last command arrived"
    );
    assert!(
        moving <= 3,
        "plant moved {moving} cycles after the last command"
    );
    assert!(held, "plant did not stay held");
    named_at.saturating_duration_since(killed_at)
}

#[test]
fn killing_the_controller_in_lockstep_stops_the_robot() {
    let t = kill_controller_during_push("lockstep", Duration::from_millis(50));
    eprintln!("lockstep: controller kill named after {} µs", t.as_micros());
    assert!(t < Duration::from_secs(1), "{t:?}");
}

#[test]
fn killing_the_controller_on_the_wall_clock_stops_the_robot() {
    let t = kill_controller_during_push("realtime", Duration::from_millis(300));
    eprintln!("realtime: controller kill named after {} µs", t.as_micros());
    assert!(t < Duration::from_secs(1), "{t:?}");
}

#[test]
fn twenty_controller_kills_at_random_moments_all_stop_the_robot() {
    // A small seeded generator: the moments are the same in every run of the test.
    let mut state: u64 = 0x5eed_1234_abcd_0042;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut stopped = 0;
    let mut worst = Duration::ZERO;
    for _ in 0..20 {
        let delay = Duration::from_millis(next() % 250);
        worst = worst.max(kill_controller_during_push("lockstep", delay));
        stopped += 1;
    }
    eprintln!(
        "{stopped}/20 trials stopped; slowest report {} µs",
        worst.as_micros()
    );
    assert_eq!(stopped, 20);
}

/// Kill the plant during the translate phase; the supervisor must name it.
fn kill_plant(clock: &str) {
    let mut run = LiveRun::start("kill-plant", &["--clock", clock]);
    run.wait_for_line("phase 2/4: translate", STARTUP)
        .expect("translate started");
    let pid = run.service_pid("plant").expect("plant running");
    signal(pid, libc::SIGKILL);
    let killed_at = Instant::now();
    let named_at = run
        .wait_for_line("FAULT: the plant", Duration::from_secs(15))
        .expect("the supervisor names the plant");
    eprintln!(
        "{clock}: plant kill named after {} µs",
        named_at.saturating_duration_since(killed_at).as_micros()
    );
    let instance = run.instance.clone();
    let (code, out) = run.finish();
    assert_eq!(code, Some(1), "{out}");
    assert!(no_services_left(&instance), "services left running");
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
        let mut run = LiveRun::start("kill-supervisor", &["--clock", clock]);
        run.wait_for_line("phase 2/4: translate", STARTUP)
            .expect("translate started");
        let instance = run.instance.clone();
        let plant = run.service_pid("plant");
        let controller = run.service_pid("controller");
        signal(run.child.id() as i32, libc::SIGKILL);
        let _ = run.finish();
        assert!(
            plant.is_some() && controller.is_some(),
            "{clock}: services were running"
        );
        assert!(
            no_services_left(&instance),
            "{clock}: services outlived the supervisor"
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
    std::thread::sleep(Duration::from_millis(100));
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
    // (stale_command_cycles) until the supervisor stopped the stack at a lag of 21 cycles, so at
    // least 18 cycles; a few less may be traced if the stop lands between trace rows.
    let held = rows
        .iter()
        .filter(|r| r.status & shared_types::status::COMMAND_STALE != 0)
        .count();
    assert!(held >= 15, "only {held} held cycles");
}

#[test]
fn a_stalled_controller_in_lockstep_changes_nothing() {
    // Simulated time stands still while the plant waits, so a 100 ms stall of the controller
    // leaves the trace exactly as an undisturbed run's.
    let dir = scratch("sigstop-lockstep");
    let reference = dir.join("reference.csv");
    let stalled = dir.join("stalled.csv");
    let undisturbed = run_cli(&dir, None, &["--trace", reference.to_str().unwrap()]);
    assert_eq!(undisturbed.code(), Some(0));
    let mut run = LiveRun::start("sigstop-ls", &["--trace", stalled.to_str().unwrap()]);
    run.wait_for_line("phase 3/4: push", STARTUP)
        .expect("push started");
    let pid = run.service_pid("controller").expect("controller running");
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(100));
    signal(pid, libc::SIGCONT);
    let (code, out) = run.finish();
    assert_eq!(code, Some(0), "{out}");
    assert!(
        std::fs::read(&reference).unwrap() == std::fs::read(&stalled).unwrap(),
        "traces differ"
    );
}
