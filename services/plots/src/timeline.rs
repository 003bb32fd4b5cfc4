//! Figure (a): commanded velocity and measured wrench over plant time, the action phases
//! shaded and named.

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use recorder::Run;
use shared_types::ActionKind;

use crate::canvas::{Canvas, FIGURE_SIZE};
use crate::font::SANS;
use crate::phases::{Phase, PhaseEnd};
use crate::series::{decimate, seconds, segments, tick_label, y_range, Points, Timeline};

/// Points kept per line: a few per pixel column, enough to show every peak.
const BUCKETS: usize = 1500;

const X_COLOUR: RGBColor = RGBColor(214, 39, 40);
const Y_COLOUR: RGBColor = RGBColor(44, 160, 44);
const Z_COLOUR: RGBColor = RGBColor(31, 119, 180);
const ROTATION_COLOUR: RGBColor = RGBColor(148, 103, 189);

/// The shade of a phase, by action kind, so that the same action looks the same everywhere.
fn phase_colour(phase: &Phase) -> RGBColor {
    match phase.kind {
        Some(ActionKind::Reach) => RGBColor(31, 119, 180),
        Some(ActionKind::Translate) => RGBColor(44, 160, 44),
        Some(ActionKind::Push) => RGBColor(255, 127, 14),
        Some(ActionKind::Disconnect) => RGBColor(148, 103, 189),
        Some(ActionKind::Idle) => RGBColor(127, 127, 127),
        _ => RGBColor(140, 86, 75),
    }
}

/// One panel: three lines on the left axis, one on the right.
struct Panel<'a> {
    left: [(&'a str, &'a Points, RGBColor); 3],
    left_axis: &'a str,
    right: (&'a str, &'a Points, RGBColor),
    right_axis: &'a str,
    /// Whether the phase names go on this panel.
    label_phases: bool,
    /// The time axis' description, on the lowest panel only.
    x_axis: Option<&'a str>,
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x_range: (f64, f64),
    phases: &[Phase],
    panel: &Panel,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let left_lines: Vec<Points> = panel
        .left
        .iter()
        .map(|(_, points, _)| decimate(points, BUCKETS))
        .collect();
    let right_line = decimate(panel.right.1, BUCKETS);
    let (y_low, y_high) = y_range(&left_lines.iter().collect::<Vec<_>>());
    let (r_low, r_high) = y_range(&[&right_line]);
    // Headroom at the top for the phase names.
    let y_high = if panel.label_phases {
        y_high + (y_high - y_low) * 0.12
    } else {
        y_high
    };
    let r_high = if panel.label_phases {
        r_high + (r_high - r_low) * 0.12
    } else {
        r_high
    };

    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(if panel.x_axis.is_some() { 45 } else { 25 })
        .y_label_area_size(75)
        .right_y_label_area_size(75)
        .build_cartesian_2d(x_range.0..x_range.1, y_low..y_high)?
        .set_secondary_coord(x_range.0..x_range.1, r_low..r_high);
    let label_style = (SANS, 16).into_font();
    let left_label = |v: &f64| tick_label(*v, y_high - y_low);
    let right_label = |v: &f64| tick_label(*v, r_high - r_low);
    let time_label = |v: &f64| tick_label(*v, x_range.1 - x_range.0);
    chart
        .configure_mesh()
        .y_label_formatter(&left_label)
        .x_label_formatter(&time_label)
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .label_style(label_style.clone())
        .axis_desc_style((SANS, 18).into_font())
        .y_desc(panel.left_axis)
        .x_desc(panel.x_axis.unwrap_or(""))
        .draw()?;
    chart
        .configure_secondary_axes()
        .y_label_formatter(&right_label)
        .label_style(label_style)
        .axis_desc_style((SANS, 18).into_font())
        .y_desc(panel.right_axis)
        .draw()?;

    // Phases behind the lines.
    chart.draw_series(phases.iter().map(|phase| {
        Rectangle::new(
            [(phase.start_s, y_low), (phase.end_s, y_high)],
            phase_colour(phase).mix(0.13).filled(),
        )
    }))?;
    chart.draw_series(phases.iter().map(|phase| {
        PathElement::new(
            vec![(phase.start_s, y_low), (phase.start_s, y_high)],
            phase_colour(phase).mix(0.5),
        )
    }))?;
    if panel.label_phases {
        let (plot_width, _) = chart.plotting_area().dim_in_pixel();
        let per_second = plot_width as f64 / (x_range.1 - x_range.0);
        let row = (y_high - y_low) * 0.055;
        // Labels of narrow phases alternate between two rows so that neighbours do not
        // overprint each other.
        let mut lower = false;
        let labels: Vec<(String, f64, RGBColor)> = phases
            .iter()
            .map(|phase| {
                let text = phase.label();
                let width_px = (phase.end_s - phase.start_s) * per_second;
                let narrow = width_px < 9.0 * text.len() as f64;
                let y = if narrow && lower {
                    y_high - row
                } else {
                    y_high
                };
                lower = narrow && !lower;
                let colour = if phase.end == PhaseEnd::Failed {
                    RGBColor(200, 0, 0)
                } else {
                    RGBColor(60, 60, 60)
                };
                (text, y, colour)
            })
            .collect();
        chart.draw_series(
            phases
                .iter()
                .zip(&labels)
                .map(|(phase, (text, y, colour))| {
                    let style = TextStyle::from((SANS, 17).into_font())
                        .color(colour)
                        .pos(Pos::new(HPos::Center, VPos::Top));
                    Text::new(
                        text.clone(),
                        ((phase.start_s + phase.end_s) / 2.0, *y - row * 0.15),
                        style,
                    )
                }),
        )?;
    }

    for ((name, _, colour), points) in panel.left.iter().zip(left_lines) {
        let colour = *colour;
        chart
            .draw_series(segments(&points, colour.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(3))
            });
    }
    let (name, _, colour) = panel.right;
    chart
        .draw_secondary_series(segments(&right_line, colour.stroke_width(2)))?
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(3)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((SANS, 16).into_font())
        .draw()?;
    Ok(())
}

/// Draw figure (a) of `run` into `path`.
pub(crate) fn draw(run: &Run, phases: &[Phase], path: &Path) -> Result<()> {
    let timeline = Timeline::of(run);
    // The time axis spans the recorded states exactly.
    let first = run.states.first().map_or(0.0, |s| seconds(s.stamp_ns));
    let last = run.states.last().map_or(0.0, |s| seconds(s.stamp_ns));
    let x_range = (first, if last > first { last } else { first + 1.0 });

    let mut canvas = Canvas::new(FIGURE_SIZE);
    {
        let root = BitMapBackend::with_buffer(&mut canvas.pixels, canvas.size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Commanded velocity and measured wrench, tool frame",
            (SANS, 26).into_font(),
        )?;
        let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
        draw_panel(
            &top,
            x_range,
            phases,
            &Panel {
                left: [
                    ("vx", &timeline.velocity[0], X_COLOUR),
                    ("vy", &timeline.velocity[1], Y_COLOUR),
                    ("vz", &timeline.velocity[2], Z_COLOUR),
                ],
                left_axis: "commanded velocity (m/s)",
                right: ("ωz (right axis)", &timeline.omega_z, ROTATION_COLOUR),
                right_axis: "commanded ωz (rad/s)",
                label_phases: true,
                x_axis: None,
            },
        )?;
        draw_panel(
            &bottom,
            x_range,
            phases,
            &Panel {
                left: [
                    ("Fx", &timeline.force[0], X_COLOUR),
                    ("Fy", &timeline.force[1], Y_COLOUR),
                    ("Fz", &timeline.force[2], Z_COLOUR),
                ],
                left_axis: "measured force (N)",
                right: ("τz (right axis)", &timeline.torque_z, ROTATION_COLOUR),
                right_axis: "measured τz (N·m)",
                label_phases: false,
                x_axis: Some("plant time (s)"),
            },
        )?;
        root.present()?;
    }
    canvas.save(path)
}
