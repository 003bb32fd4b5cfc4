//! Time series taken from a run: what the figures draw.

use plotters::element::PathElement;
use plotters::style::ShapeStyle;
use recorder::Run;
use shared_types::{Frame, RobotState};

/// One line of a plot: (x, y) points in drawing order.
pub(crate) type Points = Vec<(f64, f64)>;

/// `v` expressed in the frame whose orientation in the world is the unit quaternion `q`
/// (`[x, y, z, w]`): the inverse rotation, `q* v q`.
pub(crate) fn world_to_frame(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [x, y, z, w] = q;
    // Rotating by the conjugate: negate the vector part.
    let u = [-x, -y, -z];
    // v' = v + 2w (u × v) + 2 u × (u × v)
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let t = cross(u, v);
    let t2 = cross(u, t);
    [
        v[0] + 2.0 * (w * t[0] + t2[0]),
        v[1] + 2.0 * (w * t[1] + t2[1]),
        v[2] + 2.0 * (w * t[2] + t2[2]),
    ]
}

/// A thick line as separate two-point segments. plotters joins the segments of a thick
/// polyline with mitres that, at a sharp turn between segments a pixel or two long (as a
/// noisy signal has everywhere), can shoot far across the figure; lone segments have no
/// joins, and at these widths the missing joins do not show.
pub(crate) fn segments(
    points: &[(f64, f64)],
    style: ShapeStyle,
) -> impl Iterator<Item = PathElement<(f64, f64)>> + '_ {
    points
        .windows(2)
        .map(move |pair| PathElement::new(vec![pair[0], pair[1]], style))
}

/// A tick label for `value` on an axis spanning `span`: as few decimals as show the value
/// at the tick spacing's precision, and no "-0.0" for a value that is zero but for rounding.
pub(crate) fn tick_label(value: f64, span: f64) -> String {
    // Ticks are about a tenth of the span apart.
    let step = (span.abs() / 10.0).max(1e-12);
    let value = if value.abs() < step * 1e-6 {
        0.0
    } else {
        value
    };
    let least = (-step.log10().floor()).clamp(0.0, 9.0) as usize;
    let text = (least..least + 4)
        .map(|decimals| format!("{value:.decimals$}"))
        .find(|text| {
            text.parse::<f64>()
                .is_ok_and(|v| (v - value).abs() <= step * 1e-3)
        })
        .unwrap_or_else(|| format!("{value:.least$}"));
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

/// Seconds of plant time.
pub(crate) fn seconds(stamp_ns: u64) -> f64 {
    stamp_ns as f64 * 1e-9
}

/// The measured wrench in the tool frame, however it was sent.
fn tool_wrench(state: &RobotState) -> ([f64; 3], [f64; 3]) {
    let w = &state.wrench;
    match Frame::try_from(state.wrench_frame) {
        Ok(Frame::World) => (
            world_to_frame(state.tcp_pose.orientation, w.force),
            world_to_frame(state.tcp_pose.orientation, w.torque),
        ),
        _ => (w.force, w.torque),
    }
}

/// The series of figure (a), all over plant time in seconds.
#[derive(Debug, Default)]
pub(crate) struct Timeline {
    /// Commanded vx, vy, vz (tool frame), m/s.
    pub velocity: [Points; 3],
    /// Commanded omega_z, rad/s.
    pub omega_z: Points,
    /// Measured Fx, Fy, Fz (tool frame), N.
    pub force: [Points; 3],
    /// Measured tau_z, N·m.
    pub torque_z: Points,
}

impl Timeline {
    pub(crate) fn of(run: &Run) -> Self {
        let mut timeline = Timeline::default();
        for state in &run.states {
            let t = seconds(state.stamp_ns);
            let (force, torque) = tool_wrench(state);
            for (axis, value) in force.into_iter().enumerate() {
                timeline.force[axis].push((t, value));
            }
            timeline.torque_z.push((t, torque[2]));
        }
        for command in &run.commands {
            // A command is drawn at the time of the state it answers; one whose state was
            // not recorded has no place on the axis.
            let Some(state) = state_of(run, command.answers_state) else {
                continue;
            };
            let t = seconds(state.stamp_ns);
            let (linear, angular) = match Frame::try_from(command.frame) {
                Ok(Frame::World) => {
                    let q = state.tcp_pose.orientation;
                    (
                        world_to_frame(q, command.twist.linear),
                        world_to_frame(q, command.twist.angular),
                    )
                }
                _ => (command.twist.linear, command.twist.angular),
            };
            for (axis, value) in linear.into_iter().enumerate() {
                timeline.velocity[axis].push((t, value));
            }
            timeline.omega_z.push((t, angular[2]));
        }
        timeline
    }
}

/// The recorded state numbered `seq`.
pub(crate) fn state_of(run: &Run, seq: u64) -> Option<&RobotState> {
    match run.states.binary_search_by_key(&seq, |s| s.seq) {
        Ok(index) => run.states.get(index),
        Err(_) => run.states.iter().find(|s| s.seq == seq),
    }
}

/// Plant time of state `seq` in seconds; if it was not recorded, that of the nearest
/// recorded state (so that a phase still gets a place on the axis).
pub(crate) fn time_of_seq(run: &Run, seq: u64) -> Option<f64> {
    if let Some(state) = state_of(run, seq) {
        return Some(seconds(state.stamp_ns));
    }
    run.states
        .iter()
        .min_by_key(|s| s.seq.abs_diff(seq))
        .map(|s| seconds(s.stamp_ns))
}

/// At most about `2 * buckets` points that keep every peak: each bucket of consecutive points
/// is replaced by its lowest and highest point, in time order. Non-finite points are dropped
/// (a line cannot be drawn through them).
pub(crate) fn decimate(points: &[(f64, f64)], buckets: usize) -> Points {
    let finite: Points = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if buckets == 0 || finite.len() <= 2 * buckets {
        return finite;
    }
    let size = finite.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in finite.chunks(size) {
        let (mut low, mut high) = (0, 0);
        for (i, &(_, y)) in chunk.iter().enumerate() {
            if y < chunk[low].1 {
                low = i;
            }
            if y > chunk[high].1 {
                high = i;
            }
        }
        let (first, second) = if low <= high {
            (low, high)
        } else {
            (high, low)
        };
        out.push(chunk[first]);
        if second != first {
            out.push(chunk[second]);
        }
    }
    out
}

/// A range that holds every finite value of `values`, with a margin, never empty.
pub(crate) fn range_of<'a>(values: impl IntoIterator<Item = &'a f64>) -> (f64, f64) {
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values.into_iter().filter(|v| v.is_finite()) {
        low = low.min(v);
        high = high.max(v);
    }
    if low > high {
        return (-1.0, 1.0);
    }
    let span = high - low;
    let margin = if span > 1e-12 {
        span * 0.05
    } else {
        (low.abs() * 0.1).max(1e-3)
    };
    (low - margin, high + margin)
}

/// The y range of several lines together.
pub(crate) fn y_range(lines: &[&Points]) -> (f64, f64) {
    range_of(lines.iter().flat_map(|line| line.iter().map(|(_, y)| y)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vector_is_expressed_in_a_yawed_frame() {
        // A frame yawed by +90°: its x axis is the world's y.
        let half = std::f64::consts::FRAC_PI_4;
        let q = [0.0, 0.0, half.sin(), half.cos()];
        let v = world_to_frame(q, [0.0, 1.0, 0.0]);
        assert!((v[0] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12, "{v:?}");
        let identity = world_to_frame([0.0, 0.0, 0.0, 1.0], [1.0, 2.0, 3.0]);
        assert_eq!(identity, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn decimation_keeps_the_peaks() {
        let mut points: Points = (0..10_000).map(|i| (i as f64, 0.0)).collect();
        points[4321].1 = 5.0;
        points[777].1 = -3.0;
        points[50].1 = f64::NAN;
        let fewer = decimate(&points, 100);
        assert!(fewer.len() <= 200);
        assert!(fewer.contains(&(4321.0, 5.0)));
        assert!(fewer.contains(&(777.0, -3.0)));
        assert!(fewer.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(fewer.iter().all(|(_, y)| y.is_finite()));
    }

    #[test]
    fn tick_labels_have_enough_decimals_and_no_negative_zero() {
        assert_eq!(tick_label(-1e-17, 0.45), "0.00");
        assert_eq!(tick_label(-0.35, 0.45), "-0.35");
        assert_eq!(tick_label(0.025, 0.45), "0.025");
        assert_eq!(tick_label(0.02, 0.12), "0.02");
        assert_eq!(tick_label(4.0, 10.0), "4");
        assert_eq!(tick_label(150.0, 1000.0), "150");
    }

    #[test]
    fn ranges_are_never_empty() {
        assert_eq!(range_of(&[]), (-1.0, 1.0));
        let (low, high) = range_of(&[0.0, 0.0]);
        assert!(low < 0.0 && high > 0.0);
        let (low, high) = range_of(&[1.0, f64::NAN, 3.0]);
        assert!(low < 1.0 && high > 3.0 && high < 3.2);
    }
}
