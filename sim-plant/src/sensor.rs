//! The imperfect F/T sensor: bias, drift and white noise added to the ideal wrench, from a
//! seeded generator so that lockstep runs stay bit-identical.

use nalgebra::Vector3;
use shared_types::schema::SensorErrors;

/// A small xorshift generator: deterministic, allocation-free, good enough for sensor noise.
#[derive(Debug, Clone)]
struct XorShift(u64);

impl XorShift {
    fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }

    /// Uniform in (0, 1].
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller; one of the pair is used, which keeps the state simple).
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Adds the configured errors to ideal measurements.
#[derive(Debug, Clone)]
pub struct SensorModel {
    errors: SensorErrors,
    rng: XorShift,
    ideal: bool,
}

impl SensorModel {
    /// A model of the given errors.
    pub fn new(errors: &SensorErrors) -> Self {
        let ideal = errors
            .bias
            .iter()
            .chain(&errors.drift)
            .chain(&errors.noise)
            .all(|v| *v == 0.0);
        Self {
            errors: errors.clone(),
            // A zero state would stay zero forever.
            rng: XorShift(errors.seed ^ 0x9e37_79b9_7f4a_7c15),
            ideal,
        }
    }

    /// The measured force and torque at plant time `t` (s) for the ideal ones.
    pub fn measure(
        &mut self,
        force: Vector3<f64>,
        torque: Vector3<f64>,
        t: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        if self.ideal {
            return (force, torque);
        }
        let e = &self.errors;
        let mut out = [force.x, force.y, force.z, torque.x, torque.y, torque.z];
        for (i, v) in out.iter_mut().enumerate() {
            let noise = if e.noise[i] > 0.0 {
                e.noise[i] * self.rng.normal()
            } else {
                0.0
            };
            *v += e.bias[i] + e.drift[i] * t + noise;
        }
        (
            Vector3::new(out[0], out[1], out[2]),
            Vector3::new(out[3], out[4], out[5]),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ideal_sensor_changes_nothing() {
        let mut m = SensorModel::new(&SensorErrors::default());
        let f = Vector3::new(1.0, -2.0, 3.0);
        assert_eq!(m.measure(f, f, 5.0), (f, f));
    }

    #[test]
    fn bias_drift_and_noise_have_their_statistics() {
        let errors = SensorErrors {
            bias: [0.5, 0.0, 0.0, 0.0, 0.0, 0.01],
            drift: [0.0, 0.1, 0.0, 0.0, 0.0, 0.0],
            noise: [0.0, 0.0, 0.2, 0.0, 0.0, 0.0],
            seed: 7,
        };
        let mut m = SensorModel::new(&errors);
        let n = 20_000;
        let (mut sum, mut sq) = (0.0, 0.0);
        for _ in 0..n {
            let (f, t) = m.measure(Vector3::zeros(), Vector3::zeros(), 10.0);
            assert_eq!(f.x, 0.5);
            assert!((f.y - 1.0).abs() < 1e-12);
            assert_eq!(t.z, 0.01);
            sum += f.z;
            sq += f.z * f.z;
        }
        let mean = sum / n as f64;
        let sd = (sq / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((sd - 0.2).abs() < 0.01, "{sd}");
    }

    #[test]
    fn the_noise_is_reproducible_from_its_seed() {
        let run = |seed| {
            let errors = SensorErrors {
                noise: [0.1; 6],
                seed,
                ..Default::default()
            };
            let mut m = SensorModel::new(&errors);
            (0..100)
                .map(|_| m.measure(Vector3::zeros(), Vector3::zeros(), 0.0))
                .collect::<Vec<_>>()
        };
        let first = run(42);
        assert_eq!(first, run(42));
        // It is noise: every component of every sample differs from the true zero, and
        // another seed draws other values.
        assert!(
            first
                .iter()
                .all(|(f, t)| f.iter().chain(t.iter()).all(|v| *v != 0.0)),
            "{first:?}"
        );
        let other = run(43);
        assert!(
            first.iter().zip(&other).all(|(a, b)| a != b),
            "seeds 42 and 43 share samples"
        );
    }
}
