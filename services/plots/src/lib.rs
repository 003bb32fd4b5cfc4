//! Figures of a recorded run, drawn like the paper's: (a) the commanded velocity and the
//! measured wrench over plant time with each action phase shaded and named, (b) a top view
//! of the TCP's path and the objects' paths with the goal; and the success map of a sweep.
//!
//! Everything is drawn in memory and written as PNG, with fonts embedded in the binary: no
//! display, system font or fontconfig is needed.

mod canvas;
mod font;
mod phases;
mod series;
mod success_map;
mod timeline;
mod top_view;

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use recorder::Run;
use shared_types::schema::ResolvedTask;

pub use canvas::FIGURE_SIZE;
pub use phases::{phases_of, Phase, PhaseEnd};
pub use success_map::{draw_success_map, MapPanel, MapPoint};

/// How the file of figure (a) ends: `<recording>-velocity_wrench.png`.
pub const TIMELINE_FILE: &str = "velocity_wrench.png";
/// How the file of figure (b) ends: `<recording>-top_view.png`.
pub const TOP_VIEW_FILE: &str = "top_view.png";

/// The figures of the recording named `stem` in `out_dir`: [`TIMELINE_FILE`], then
/// [`TOP_VIEW_FILE`], each after the recording's name, so that the figures of two recordings
/// in one folder stay apart.
pub fn figure_paths(out_dir: &Path, stem: &str) -> Vec<PathBuf> {
    [TIMELINE_FILE, TOP_VIEW_FILE]
        .iter()
        .map(|file| out_dir.join(format!("{stem}-{file}")))
        .collect()
}

/// Where an object should end up, drawn on the top view.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalMark {
    /// Target position in the plane, m.
    pub position: [f64; 2],
    /// Allowed distance from it, m (drawn as a circle).
    pub tolerance: f64,
}

/// What the recording does not know but the figures can show.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlotOptions {
    /// The goal, if known.
    pub goal: Option<GoalMark>,
    /// Names of the objects in scene order, for the legend ("object N" where missing).
    pub object_names: Vec<String>,
}

impl PlotOptions {
    /// The goal and the object names of `task`.
    pub fn for_task(task: &ResolvedTask) -> Self {
        let goal = &task.task.goal;
        Self {
            goal: Some(GoalMark {
                position: goal.position,
                tolerance: goal.position_tolerance,
            }),
            object_names: task.scene().object_names(),
        }
    }
}

/// Draw the figures of `run`, the recording named `stem`, into `out_dir` (created if missing),
/// without a goal. Returns the files written, [`figure_paths`].
pub fn plot_run(run: &Run, out_dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    plot_run_with(run, out_dir, stem, &PlotOptions::default())
}

/// [`plot_run`] with a goal and object names.
pub fn plot_run_with(
    run: &Run,
    out_dir: &Path,
    stem: &str,
    options: &PlotOptions,
) -> Result<Vec<PathBuf>> {
    if run.states.is_empty() {
        bail!("the run holds no robot state: there is nothing to plot");
    }
    font::ensure_registered()?;
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let phases = phases_of(run);
    let [timeline, top_view]: [PathBuf; 2] =
        figure_paths(out_dir, stem).try_into().expect("two figures");
    timeline::draw(run, &phases, &timeline)
        .with_context(|| format!("cannot draw {}", timeline.display()))?;
    top_view::draw(run, options.goal.as_ref(), &options.object_names, &top_view)
        .with_context(|| format!("cannot draw {}", top_view.display()))?;
    Ok(vec![timeline, top_view])
}
