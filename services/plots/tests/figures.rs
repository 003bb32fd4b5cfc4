//! Plotting a synthetic run: the figures have the expected size and show something.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use plots::{figure_paths, GoalMark, PlotOptions, FIGURE_SIZE, TIMELINE_FILE, TOP_VIEW_FILE};
use recorder::Run;
use shared_types::{
    ActionCommand, ActionKind, ActionOutcome, ActionStatus, EndReason, Frame, ObjectPoses, Pose,
    RobotState, Twist, TwistCommand, Wrench,
};

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plots-test-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A push as the stack would record it: reach, translate, push, disconnect, 1 s each plus a
/// longer push, at 1 kHz.
fn synthetic_run(with_objects: bool) -> Run {
    let kinds = [
        (ActionKind::Reach, 1000),
        (ActionKind::Translate, 1000),
        (ActionKind::Push, 3000),
        (ActionKind::Disconnect, 1000),
    ];
    let mut run = Run::default();
    let mut seq = 0u64;
    let (mut x, mut y, mut z) = (0.04, -0.1, 0.05);
    let mut object = [0.0, 0.05];
    for (index, (kind, cycles)) in kinds.into_iter().enumerate() {
        let action_seq = index as u64 + 1;
        run.actions.push(ActionCommand {
            seq: action_seq,
            kind: kind as u32,
            ..Default::default()
        });
        run.statuses.push(ActionStatus {
            action_seq,
            state_seq: seq,
            outcome: ActionOutcome::Started as u32,
            ..Default::default()
        });
        for i in 0..cycles {
            let t = i as f64 / cycles as f64;
            let (v, force, torque_z) = match kind {
                ActionKind::Reach => ([0.0, 0.0, -0.05], [0.0, 0.0, 4.0 * t * t], 0.0),
                ActionKind::Translate => ([0.0, 0.05, 0.0], [0.1, -3.0 * t * t, 2.0], 0.0),
                ActionKind::Push => {
                    let lever = 0.04 * (1.0 - t);
                    (
                        [-0.01 * (1.0 - t), 0.05, 0.0],
                        [0.2, -5.0, 2.0],
                        -5.0 * lever,
                    )
                }
                _ => ([0.0, -0.01, 0.05], [0.0, -2.0 * (1.0 - t), 1.0 - t], 0.0),
            };
            x += v[0] * 1e-3;
            y += v[1] * 1e-3;
            z += v[2] * 1e-3;
            if kind == ActionKind::Push {
                object[0] += v[0] * 0.3e-3;
                object[1] += v[1] * 1e-3;
            }
            let noise = ((seq * 7919) % 101) as f64 / 101.0 - 0.5;
            run.states.push(RobotState {
                seq,
                stamp_ns: seq * 1_000_000,
                tcp_pose: Pose {
                    position: [x, y, z],
                    ..Default::default()
                },
                wrench: Wrench {
                    force: [force[0] + 0.05 * noise, force[1] + 0.1 * noise, force[2]],
                    torque: [0.0, 0.0, torque_z + 0.002 * noise],
                },
                wrench_frame: Frame::Tool as u32,
                ..Default::default()
            });
            run.commands.push(TwistCommand {
                seq: seq + 1,
                answers_state: seq,
                action_seq,
                twist: Twist {
                    linear: v,
                    angular: [0.0, 0.0, torque_z * 2.0],
                },
                frame: Frame::Tool as u32,
                flags: 0,
                ..Default::default()
            });
            if with_objects {
                let mut poses = ObjectPoses {
                    seq,
                    stamp_ns: seq * 1_000_000,
                    count: 2,
                    ..Default::default()
                };
                poses.poses[0].position = [object[0], object[1], 0.025];
                poses.poses[1].position = [0.15, 0.2, 0.025];
                run.object_poses.push(poses);
            }
            seq += 1;
        }
        run.statuses.push(ActionStatus {
            action_seq,
            state_seq: seq - 1,
            outcome: ActionOutcome::Done as u32,
            reason: EndReason::SupportContact as u32,
            ..Default::default()
        });
    }
    run
}

struct Image {
    width: u32,
    height: u32,
    /// RGB triples, row by row.
    pixels: Vec<[u8; 3]>,
}

fn load(path: &Path) -> Image {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buffer).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let pixels = buffer[..info.buffer_size()]
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    Image {
        width: info.width,
        height: info.height,
        pixels,
    }
}

impl Image {
    fn distinct_colours(&self) -> usize {
        self.pixels.iter().collect::<HashSet<_>>().len()
    }

    fn non_white_fraction(&self) -> f64 {
        let inked = self
            .pixels
            .iter()
            .filter(|p| **p != [255, 255, 255])
            .count();
        inked as f64 / self.pixels.len() as f64
    }

    /// Pixels of rows `rows` that are nearly black: text.
    fn dark_pixels_in_rows(&self, rows: std::ops::Range<u32>) -> usize {
        let width = self.width as usize;
        rows.flat_map(|row| &self.pixels[row as usize * width..(row as usize + 1) * width])
            .filter(|p| p.iter().all(|c| *c < 90))
            .count()
    }

    fn has_colour_near(&self, colour: [u8; 3]) -> bool {
        self.pixels
            .iter()
            .any(|p| p.iter().zip(colour).all(|(a, b)| a.abs_diff(b) <= 8))
    }
}

fn check_figure(path: &Path) -> Image {
    let image = load(path);
    assert_eq!((image.width, image.height), FIGURE_SIZE);
    let colours = image.distinct_colours();
    let inked = image.non_white_fraction();
    assert!(colours > 100, "{}: only {colours} colours", path.display());
    assert!(inked > 0.03, "{}: only {inked:.3} inked", path.display());
    // The title is text, so the embedded font was drawn.
    let title_ink = image.dark_pixels_in_rows(0..36);
    assert!(
        title_ink > 300,
        "{}: no title ({title_ink})",
        path.display()
    );
    image
}

#[test]
fn both_figures_are_drawn_with_phases_paths_and_goal() {
    let dir = scratch("full");
    let run = synthetic_run(true);
    let options = PlotOptions {
        goal: Some(GoalMark {
            position: [0.0, 0.2],
            tolerance: 0.02,
        }),
        object_names: vec!["block".to_string()],
    };
    let files = plots::plot_run_with(&run, &dir, "run", &options).unwrap();
    assert_eq!(files, figure_paths(&dir, "run"));
    assert_eq!(
        files,
        vec![
            dir.join(format!("run-{TIMELINE_FILE}")),
            dir.join(format!("run-{TOP_VIEW_FILE}"))
        ]
    );

    let timeline = check_figure(&files[0]);
    // The vy line (green) and the push phase's shade (light orange) are there.
    assert!(timeline.has_colour_near([44, 160, 44]));
    assert!(timeline.has_colour_near([255, 239, 225]));
    let top = check_figure(&files[1]);
    // The TCP path (blue), the first object (orange) and the goal (red).
    assert!(top.has_colour_near([31, 119, 180]));
    assert!(top.has_colour_near([255, 127, 14]));
    assert!(top.has_colour_near([214, 39, 40]));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_without_ground_truth_or_goal_still_plots() {
    let dir = scratch("bare");
    let files = plots::plot_run(&synthetic_run(false), &dir, "bare").unwrap();
    assert_eq!(files, figure_paths(&dir, "bare"));
    for file in &files {
        check_figure(file);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_empty_run_is_refused() {
    let dir = scratch("empty");
    let err = plots::plot_run(&Run::default(), &dir, "empty").unwrap_err();
    assert!(err.to_string().contains("no robot state"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
