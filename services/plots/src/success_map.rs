//! The success map of a sweep: one panel per strategy, every trial a mark at its two chosen
//! parameter values, filled green where the push succeeded and a red cross where it failed.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use crate::canvas::{Canvas, FIGURE_SIZE};
use crate::font::SANS;
use crate::series::{range_of, tick_label};

const SUCCESS_COLOUR: RGBColor = RGBColor(44, 160, 44);
const FAILURE_COLOUR: RGBColor = RGBColor(214, 39, 40);

/// One trial on the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapPoint {
    /// Value of the map's first parameter.
    pub x: f64,
    /// Value of the second.
    pub y: f64,
    /// Whether the trial succeeded.
    pub success: bool,
}

/// The trials of one strategy.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPanel {
    /// Title of the panel (the strategy, with its rate).
    pub title: String,
    /// Its trials.
    pub points: Vec<MapPoint>,
}

/// Draw the success map into `path`: `panels` side by side over the same axes, named `x_name`
/// and `y_name`.
pub fn draw_success_map(
    title: &str,
    x_name: &str,
    y_name: &str,
    panels: &[MapPanel],
    path: &Path,
) -> Result<()> {
    crate::font::ensure_registered()?;
    let all = || panels.iter().flat_map(|p| p.points.iter());
    let x_range = range_of(all().map(|p| &p.x));
    let y_range = range_of(all().map(|p| &p.y));
    let mut canvas = Canvas::new(FIGURE_SIZE);
    {
        let root = BitMapBackend::with_buffer(&mut canvas.pixels, canvas.size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, (SANS, 26).into_font())?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (panel, area) in panels.iter().zip(areas) {
            let mut chart = ChartBuilder::on(&area)
                .caption(&panel.title, (SANS, 20).into_font())
                .margin(15)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;
            let x_label = |v: &f64| tick_label(*v, x_range.1 - x_range.0);
            let y_label = |v: &f64| tick_label(*v, y_range.1 - y_range.0);
            chart
                .configure_mesh()
                .x_label_formatter(&x_label)
                .y_label_formatter(&y_label)
                .light_line_style(BLACK.mix(0.03))
                .bold_line_style(BLACK.mix(0.1))
                .label_style((SANS, 15).into_font())
                .axis_desc_style((SANS, 17).into_font())
                .x_desc(x_name)
                .y_desc(y_name)
                .draw()?;
            chart.draw_series(
                panel
                    .points
                    .iter()
                    .filter(|p| p.success)
                    .map(|p| Circle::new((p.x, p.y), 5, SUCCESS_COLOUR.filled())),
            )?;
            chart.draw_series(
                panel
                    .points
                    .iter()
                    .filter(|p| !p.success)
                    .map(|p| Cross::new((p.x, p.y), 6, FAILURE_COLOUR.stroke_width(2))),
            )?;
        }
        root.present()?;
    }
    canvas.save(path)
}
