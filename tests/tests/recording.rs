//! Recording a run through the real processes: the MCAP file holds every message, the plots
//! come out, and recording changes nothing about the run.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{run_cli, scratch, supervisor_exe};

#[test]
fn a_recorded_run_has_every_channel_and_one_state_per_cycle() {
    let dir = scratch("record");
    let mcap_path = dir.join("run.mcap");
    let run = run_cli(&dir, None, &["--record", mcap_path.to_str().unwrap()]);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(
        run.stdout()
            .contains(&format!("recording:       {}", mcap_path.display())),
        "{}",
        run.stdout()
    );

    // Read it with the mcap crate itself: channels, schemas, counts.
    let bytes = std::fs::read(&mcap_path).unwrap();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut schemas: BTreeMap<String, (String, String)> = BTreeMap::new();
    let unreadable = |e: mcap::McapError| -> ! {
        panic!(
            "the recording ({} bytes) does not read: {e}\n{}\n{}",
            bytes.len(),
            run.stdout(),
            run.stderr()
        )
    };
    for message in mcap::MessageStream::new(&bytes).unwrap_or_else(|e| unreadable(e)) {
        let message = message.unwrap_or_else(|e| unreadable(e));
        let leaf = message
            .channel
            .topic
            .rsplit('/')
            .next()
            .unwrap()
            .to_string();
        *counts.entry(leaf.clone()).or_default() += 1;
        let schema = message
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        schemas.insert(
            leaf,
            (
                schema.encoding.clone(),
                message.channel.message_encoding.clone(),
            ),
        );
    }
    for leaf in [
        "robot_state",
        "twist_command",
        "action_command",
        "action_status",
        "object_poses",
    ] {
        assert!(
            counts.get(leaf).copied().unwrap_or(0) > 0,
            "no {leaf} messages: {counts:?}"
        );
        assert_eq!(
            schemas[leaf],
            ("jsonschema".to_string(), "json".to_string())
        );
    }
    assert_eq!(counts["action_command"], 4, "{counts:?}");
    assert_eq!(
        counts["action_status"], 8,
        "a start and an end per action: {counts:?}"
    );

    let recorded = recorder::read_run(&mcap_path).unwrap();
    let cycles = run.number("cycles") as u64;
    let states = &recorded.states;
    // The summary counts the recorded states from the file's statistics, and finds none
    // missing (every state is checked below).
    let summary = run.summary.as_ref().expect("summary");
    assert_eq!(summary["recorded_states"], states.len() as u64, "{summary}");
    assert_eq!(summary["recording_states_missing"], 0, "{summary}");
    assert!(
        run.stdout()
            .contains(&format!("({} robot states, none missing)", states.len())),
        "{}",
        run.stdout()
    );
    let (last, cyclic) = states.split_last().expect("states recorded");
    assert_eq!(cyclic.first().map(|s| s.seq), Some(0));
    // One state per cycle, in order, none repeated...
    for pair in cyclic.windows(2) {
        assert_eq!(
            pair[1].seq,
            pair[0].seq + 1,
            "states {} and {} follow each other",
            pair[0].seq,
            pair[1].seq
        );
    }
    assert!(
        cyclic
            .iter()
            .all(|s| s.status & shared_types::status::SHUTTING_DOWN == 0),
        "a shutdown state before the last"
    );
    // ...then the plant's last state, which may repeat the seq of the state it was waiting
    // to have answered.
    assert_ne!(
        last.status & shared_types::status::SHUTTING_DOWN,
        0,
        "the last recorded state is not the plant's shutdown state: {last:?}"
    );
    let previous = cyclic.last().expect("cyclic states").seq;
    assert!(
        last.seq == previous || last.seq == previous + 1,
        "the shutdown state {} after state {previous}",
        last.seq
    );
    assert!(
        last.seq >= cycles,
        "last state {} of {cycles} cycles",
        last.seq
    );
}

#[test]
fn the_plot_command_draws_figures_that_are_not_blank() {
    let dir = scratch("plot");
    let mcap_path = dir.join("run.mcap");
    let run = run_cli(&dir, None, &["--record", mcap_path.to_str().unwrap()]);
    assert_eq!(run.code(), Some(0), "{}", run.stderr());
    let out_dir = dir.join("figures");
    let plot = std::process::Command::new(supervisor_exe())
        .args([
            "plot",
            mcap_path.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    let files: Vec<String> = String::from_utf8_lossy(&plot.stdout)
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(files.len(), 2, "{files:?}");
    for file in files {
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&file).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert_eq!((info.width, info.height), (1200, 800), "{file}");
        let colours: std::collections::HashSet<&[u8]> = pixels.chunks(3).collect();
        assert!(
            colours.len() > 50,
            "{file} has only {} colours",
            colours.len()
        );
    }
    let csv = std::process::Command::new(supervisor_exe())
        .args([
            "csv",
            mcap_path.to_str().unwrap(),
            "--out",
            dir.join("csv").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        csv.status.success(),
        "{}",
        String::from_utf8_lossy(&csv.stderr)
    );
    assert!(String::from_utf8_lossy(&csv.stdout).lines().count() >= 5);
}

#[test]
fn a_recording_never_replaces_a_file_that_is_not_one() {
    let dir = scratch("record-no-overwrite");
    let task_text = shared_types::schema::DEFAULT_TASK_TOML;
    let task = dir.join("task.toml");
    std::fs::write(&task, task_text).unwrap();
    // The task file taken for the recording's name: refused before anything starts.
    let run = run_cli(&dir, None, &["--record", task.to_str().unwrap()]);
    assert_eq!(run.code(), Some(2), "{}", run.stderr());
    assert!(
        run.stderr().contains("`supervisor run TASK --record`"),
        "{}",
        run.stderr()
    );
    assert_eq!(std::fs::read_to_string(&task).unwrap(), task_text);
    // A file that is not a recording of this stack, even named .mcap.
    let notes = dir.join("notes.mcap");
    std::fs::write(&notes, "field notes").unwrap();
    let run = run_cli(&dir, None, &["--record", notes.to_str().unwrap()]);
    assert_eq!(run.code(), Some(2), "{}", run.stderr());
    assert!(run.stderr().contains("not a recording of this stack"));
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "field notes");
    // A folder that does not exist: said at once.
    let nowhere = dir.join("missing/run.mcap");
    let run = run_cli(&dir, None, &["--record", nowhere.to_str().unwrap()]);
    assert_eq!(run.code(), Some(2), "{}", run.stderr());
    assert!(run.stderr().contains("does not exist"), "{}", run.stderr());
    // An earlier recording of this stack is replaced, and `--record` alone picks a new name.
    let mcap = dir.join("run.mcap");
    for _ in 0..2 {
        let run = run_cli(&dir, None, &["--record", mcap.to_str().unwrap()]);
        assert_eq!(run.code(), Some(0), "{}", run.stderr());
    }
    let fresh = std::process::Command::new(supervisor_exe())
        .current_dir(&dir)
        .args(["run", "--quiet", "--record"])
        .output()
        .unwrap();
    assert!(fresh.status.success());
    let named: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|name| name.starts_with("run-") && name.ends_with(".mcap"))
        .collect();
    assert_eq!(named.len(), 1, "{named:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn figures_and_tables_are_named_after_their_recording_and_replaced_only_when_asked() {
    let dir = scratch("outputs-named");
    let recordings = ["first", "second"].map(|name| dir.join(format!("{name}.mcap")));
    for mcap in &recordings {
        let run = run_cli(&dir, None, &["--record", mcap.to_str().unwrap()]);
        assert_eq!(run.code(), Some(0), "{}", run.stderr());
    }
    let tool = |command: &str, mcap: &Path, extra: &[&str]| {
        std::process::Command::new(supervisor_exe())
            .args([command, mcap.to_str().unwrap()])
            .args(extra)
            .output()
            .unwrap()
    };
    for mcap in &recordings {
        assert!(tool("csv", mcap, &[]).status.success());
    }
    // Two recordings in one folder: two sets of tables.
    for stem in ["first", "second"] {
        assert!(
            dir.join(format!("{stem}-robot_state.csv")).is_file(),
            "{stem}"
        );
    }
    let before = std::fs::read(dir.join("first-robot_state.csv")).unwrap();
    let again = tool("csv", &recordings[0], &[]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert!(tool("csv", &recordings[0], &["--force"]).status.success());
    assert_eq!(
        std::fs::read(dir.join("first-robot_state.csv")).unwrap(),
        before
    );
    let plot = tool("plot", &recordings[1], &[]);
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert!(dir.join("second-velocity_wrench.png").is_file());
    assert_eq!(tool("plot", &recordings[1], &[]).status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn recording_changes_no_trajectory_in_lockstep() {
    let dir = scratch("record-invariance");
    let plain = dir.join("plain.csv");
    let recorded = dir.join("recorded.csv");
    let a = run_cli(&dir, None, &["--trace", plain.to_str().unwrap()]);
    let b = run_cli(
        &dir,
        None,
        &[
            "--trace",
            recorded.to_str().unwrap(),
            "--record",
            dir.join("r.mcap").to_str().unwrap(),
        ],
    );
    assert_eq!(a.code(), Some(0));
    assert_eq!(b.code(), Some(0), "{}", b.stderr());
    assert!(
        std::fs::read(&plain).unwrap() == std::fs::read(&recorded).unwrap(),
        "traces differ"
    );
}
