//! Figure (b): the run seen from above: the TCP's path, each object's path, the goal.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;
use recorder::Run;
use shared_types::MAX_OBJECTS;

use crate::canvas::{Canvas, FIGURE_SIZE};
use crate::font::SANS;
use crate::series::{range_of, segments, tick_label, Points};
use crate::GoalMark;

/// Points kept per path; paths are smooth, so a stride loses nothing visible.
const MAX_PATH_POINTS: usize = 4000;

const TCP_COLOUR: RGBColor = RGBColor(31, 119, 180);
const GOAL_COLOUR: RGBColor = RGBColor(214, 39, 40);
const OBJECT_COLOURS: [RGBColor; 4] = [
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

// The chart's fixed layout, needed to compute the plotting area before building the chart
// (equal scales on both axes depend on it).
const MARGIN: u32 = 20;
const X_LABEL_AREA: u32 = 50;
const Y_LABEL_AREA: u32 = 80;

/// Every `n`-th point and the last, at most about `MAX_PATH_POINTS`.
fn thin(points: Points) -> Points {
    let stride = points.len().div_ceil(MAX_PATH_POINTS).max(1);
    let last = points.last().copied();
    let mut kept: Points = points.into_iter().step_by(stride).collect();
    if kept.last().copied() != last {
        kept.extend(last);
    }
    kept
}

fn finite(points: impl Iterator<Item = (f64, f64)>) -> Points {
    points
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

/// The paths of the TCP and of every object that appears in the ground truth.
fn paths(run: &Run) -> (Points, Vec<Points>) {
    let tcp = finite(
        run.states
            .iter()
            .map(|s| (s.tcp_pose.position[0], s.tcp_pose.position[1])),
    );
    let count = run
        .object_poses
        .iter()
        .map(|o| (o.count as usize).min(MAX_OBJECTS))
        .max()
        .unwrap_or(0);
    let objects: Vec<Points> = (0..count)
        .map(|i| {
            finite(
                run.object_poses
                    .iter()
                    .filter(|o| (o.count as usize) > i)
                    .map(|o| (o.poses[i].position[0], o.poses[i].position[1])),
            )
        })
        .collect();
    (thin(tcp), objects.into_iter().map(thin).collect())
}

/// A circle of `radius` about `centre`, as a closed line.
fn circle(centre: [f64; 2], radius: f64) -> Points {
    (0..=72)
        .map(|i| {
            let a = i as f64 / 72.0 * std::f64::consts::TAU;
            (centre[0] + radius * a.cos(), centre[1] + radius * a.sin())
        })
        .collect()
}

/// Ranges that hold every point with the same scale on both axes for a plotting area of
/// `width` x `height` pixels, so that a circle looks like a circle.
fn equal_scale_ranges(points: &[(f64, f64)], width: u32, height: u32) -> ((f64, f64), (f64, f64)) {
    let (x_low, x_high) = range_of(points.iter().map(|(x, _)| x));
    let (y_low, y_high) = range_of(points.iter().map(|(_, y)| y));
    // At least 5 cm across, so that a robot standing still is not blown up to the full page.
    let span_x = (x_high - x_low).max(0.05);
    let span_y = (y_high - y_low).max(0.05);
    let scale = (span_x / width.max(1) as f64).max(span_y / height.max(1) as f64);
    let (cx, cy) = ((x_low + x_high) / 2.0, (y_low + y_high) / 2.0);
    let (half_x, half_y) = (scale * width as f64 / 2.0, scale * height as f64 / 2.0);
    ((cx - half_x, cx + half_x), (cy - half_y, cy + half_y))
}

/// Draw figure (b) of `run` into `path`.
pub(crate) fn draw(
    run: &Run,
    goal: Option<&GoalMark>,
    object_names: &[String],
    path: &Path,
) -> Result<()> {
    let (tcp, objects) = paths(run);
    let goal_circle = goal.map(|g| circle(g.position, g.tolerance.max(0.0)));
    let mut everything: Points = tcp.clone();
    everything.extend(objects.iter().flatten());
    everything.extend(goal_circle.iter().flatten());
    if let Some(g) = goal {
        everything.push((g.position[0], g.position[1]));
    }

    let mut canvas = Canvas::new(FIGURE_SIZE);
    {
        let root = BitMapBackend::with_buffer(&mut canvas.pixels, canvas.size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Top view: paths of the TCP and the objects",
            (SANS, 26).into_font(),
        )?;
        let (width, height) = root.dim_in_pixel();
        let plot_width = width.saturating_sub(2 * MARGIN + Y_LABEL_AREA);
        let plot_height = height.saturating_sub(2 * MARGIN + X_LABEL_AREA);
        let (x_range, y_range) = equal_scale_ranges(&everything, plot_width, plot_height);

        let mut chart = ChartBuilder::on(&root)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;
        let x_label = |v: &f64| tick_label(*v, x_range.1 - x_range.0);
        let y_label = |v: &f64| tick_label(*v, y_range.1 - y_range.0);
        chart
            .configure_mesh()
            .x_label_formatter(&x_label)
            .y_label_formatter(&y_label)
            .light_line_style(BLACK.mix(0.03))
            .bold_line_style(BLACK.mix(0.1))
            .label_style((SANS, 16).into_font())
            .axis_desc_style((SANS, 18).into_font())
            .x_desc("world x (m)")
            .y_desc("world y (m)")
            .draw()?;

        if let (Some(g), Some(ring)) = (goal, goal_circle) {
            chart
                .draw_series(segments(&ring, GOAL_COLOUR.mix(0.6).stroke_width(2)))?
                .label(format!(
                    "goal ({:.0} mm tolerance)",
                    g.tolerance.max(0.0) * 1e3
                ))
                .legend(|(x, y)| Cross::new((x + 11, y), 6, GOAL_COLOUR.stroke_width(2)));
            chart.draw_series(std::iter::once(Cross::new(
                (g.position[0], g.position[1]),
                9,
                GOAL_COLOUR.stroke_width(3),
            )))?;
        }

        let mut lines: Vec<(String, Points, RGBColor)> = vec![("TCP".to_string(), tcp, TCP_COLOUR)];
        for (i, path) in objects.into_iter().enumerate() {
            let name = object_names
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("object {}", i + 1));
            lines.push((name, path, OBJECT_COLOURS[i % OBJECT_COLOURS.len()]));
        }
        for (name, points, colour) in lines {
            let (start, end) = (points.first().copied(), points.last().copied());
            chart
                .draw_series(segments(&points, colour.stroke_width(3)))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(3))
                });
            // Start hollow, end filled.
            chart.draw_series(start.map(|p| Circle::new(p, 7, colour.stroke_width(2))))?;
            chart.draw_series(end.map(|p| Circle::new(p, 7, colour.filled())))?;
        }
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 11, y), 6, BLACK.stroke_width(2)));
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label("end")
            .legend(|(x, y)| Circle::new((x + 11, y), 6, BLACK.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font((SANS, 17).into_font())
            .draw()?;
        root.present()?;
    }
    canvas.save(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_axes_get_the_same_scale() {
        let points = [(0.0, 0.0), (0.1, 0.4)];
        let ((x0, x1), (y0, y1)) = equal_scale_ranges(&points, 1000, 500);
        assert!(((x1 - x0) / 1000.0 - (y1 - y0) / 500.0).abs() < 1e-12);
        assert!(x0 <= 0.0 && x1 >= 0.1 && y0 <= 0.0 && y1 >= 0.4);
    }

    #[test]
    fn thinning_keeps_the_ends() {
        let points: Points = (0..10_001).map(|i| (i as f64, 0.0)).collect();
        let kept = thin(points);
        assert!(kept.len() <= MAX_PATH_POINTS + 1);
        assert_eq!(kept.first(), Some(&(0.0, 0.0)));
        assert_eq!(kept.last(), Some(&(10_000.0, 0.0)));
    }
}
