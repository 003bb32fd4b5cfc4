//! Conditioning of the measured wrench: a first-order low-pass, so that sensor noise neither
//! ends an action on one spike nor shakes the control laws.

use shared_types::RobotState;

/// A first-order low-pass on the six wrench components, `y += a (x - y)` with
/// `a = dt / (tau + dt)` and `tau = 1 / (2 pi f_c)`. The step `dt` comes from the states'
/// stamps, so a skipped state is filtered with its true age. The first state passes unchanged:
/// starting from zero would read as a force transient.
#[derive(Debug, Clone, Default)]
pub struct WrenchFilter {
    cutoff_hz: f64,
    last: Option<(u64, [f64; 6])>,
}

impl WrenchFilter {
    /// A filter with cut-off `cutoff_hz`; 0 (or less) passes the wrench unchanged.
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            cutoff_hz,
            last: None,
        }
    }

    /// The state with its wrench filtered.
    pub fn apply(&mut self, state: &RobotState) -> RobotState {
        if self.cutoff_hz <= 0.0 {
            return *state;
        }
        let input = state.wrench.components();
        let output = match self.last {
            None => input,
            Some((stamp_ns, previous)) => {
                let dt = state.stamp_ns.saturating_sub(stamp_ns) as f64 * 1e-9;
                let tau = 1.0 / (std::f64::consts::TAU * self.cutoff_hz);
                let a = dt / (tau + dt);
                std::array::from_fn(|i| previous[i] + a * (input[i] - previous[i]))
            }
        };
        self.last = Some((state.stamp_ns, output));
        let mut filtered = *state;
        filtered.wrench = shared_types::Wrench::from_components(output);
        filtered
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(ms: u64, fz: f64) -> RobotState {
        let mut s = RobotState {
            seq: ms,
            stamp_ns: ms * 1_000_000,
            ..Default::default()
        };
        s.wrench.force[2] = fz;
        s
    }

    #[test]
    fn zero_cutoff_passes_unchanged() {
        let mut f = WrenchFilter::new(0.0);
        assert_eq!(f.apply(&state(0, 1.0)).wrench.force[2], 1.0);
        assert_eq!(f.apply(&state(1, 5.0)).wrench.force[2], 5.0);
    }

    #[test]
    fn a_step_rises_with_the_time_constant() {
        // f_c = 1/(2 pi) Hz: tau = 1 s. After one tau a step has risen to 1 - 1/e.
        let mut f = WrenchFilter::new(1.0 / std::f64::consts::TAU);
        f.apply(&state(0, 0.0));
        let mut y = 0.0;
        for ms in 1..=1000 {
            y = f.apply(&state(ms, 1.0)).wrench.force[2];
        }
        assert!((y - (1.0 - (-1.0f64).exp())).abs() < 2e-3, "{y}");
    }

    #[test]
    fn noise_is_attenuated() {
        // Alternating ±1 N at 1 kHz through a 20 Hz low-pass: well under 0.1 N left.
        let mut f = WrenchFilter::new(20.0);
        let mut worst: f64 = 0.0;
        for ms in 0..2000 {
            let x = if ms % 2 == 0 { 1.0 } else { -1.0 };
            let y = f.apply(&state(ms, x)).wrench.force[2];
            if ms > 200 {
                worst = worst.max(y.abs());
            }
        }
        assert!(worst < 0.1, "{worst}");
    }
}
