//! Coulomb friction of an object sliding on the table, solved exactly in the plane.
//!
//! Rapier's contact solver clamps each contact's friction impulse to the friction disc along
//! the direction of its effective-mass-weighted slip, not of the slip itself. Where a point's
//! effective mass is anisotropic (any point away from the centre of mass: the corners of a
//! block), the friction force then leans away from the sliding direction: a block sliding freely
//! decelerated as if µ were 0.88× the written value along one axis and 0.94× along the other,
//! drifted sideways on diagonals, and picked up a spin. So the plant takes the object–table
//! friction out of Rapier (its normal forces stay there) and applies this solution after each
//! step instead.
//!
//! The model is the planar rigid body resting on its support points (the table keeps it from
//! pitching or rolling): velocities `(v_x, v_y, ω_z)`, one friction impulse per support point
//! bounded by `µ λ_n` (its normal impulse). The impulses are those of the maximum-dissipation
//! principle, the convex form of Coulomb's law: they minimise the kinetic energy left after
//! them, so a sliding point's friction opposes its slip exactly and a sticking point holds
//! (up to the bound) whatever the push. Solved by block Gauss–Seidel over the points, each
//! point's disc-constrained step exact.

use nalgebra::{Matrix2, SymmetricEigen, Vector2, Vector3, U2};

/// A point where the object rests on the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Support {
    /// The point relative to the object's centre of mass, world x and y, m.
    pub offset: Vector2<f64>,
    /// The normal impulse the table gave at this point over the step, N·s.
    pub normal_impulse: f64,
}

/// The planar inertia of a body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarInertia {
    /// Mass, kg.
    pub mass: f64,
    /// Moment of inertia about the vertical axis through the centre of mass, kg·m².
    pub yaw_inertia: f64,
}

/// The friction impulses of one step and what they do to the body.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionStep {
    /// The planar velocity `(v_x, v_y, ω_z)` after friction.
    pub velocity: Vector3<f64>,
    /// Each support's friction impulse, world x and y, N·s (same order as the supports).
    pub impulses: Vec<Vector2<f64>>,
}

/// At most this many sweeps over the support points; a sliding or sticking block converges in
/// a few, and the sweeps stop when no impulse changes any more.
const SWEEPS: usize = 24;
/// Newton steps of one point's disc-constrained solve (it converges in a handful).
const NEWTON_STEPS: usize = 30;

/// The velocity of a support point for a planar body velocity.
fn point_velocity(velocity: &Vector3<f64>, offset: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(
        velocity.x - velocity.z * offset.y,
        velocity.y + velocity.z * offset.x,
    )
}

/// The speed of a support point for a planar body velocity, m/s.
pub fn point_speed(velocity: &Vector3<f64>, offset: &Vector2<f64>) -> f64 {
    point_velocity(velocity, offset).norm()
}

/// The body's planar velocity change for an impulse at a point.
fn velocity_change(body: &PlanarInertia, offset: &Vector2<f64>, p: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(
        p.x / body.mass,
        p.y / body.mass,
        (offset.x * p.y - offset.y * p.x) / body.yaw_inertia,
    )
}

/// How a point's velocity answers an impulse at that point (its inverse effective mass).
fn point_compliance(body: &PlanarInertia, offset: &Vector2<f64>) -> Matrix2<f64> {
    let (x, y) = (offset.x, offset.y);
    Matrix2::identity() / body.mass + Matrix2::new(y * y, -x * y, -x * y, x * x) / body.yaw_inertia
}

/// The impulse `q` with `|q| <= bound` that minimises `½ qᵀ K q + qᵀ b`: the point's velocity
/// after it, `b + K q`, is zero when the bound allows, else opposite to `q` (the KKT condition
/// `(K + ν I) q = -b`). In K's eigenbasis `|q(ν)|² = Σ b_j² / (k_j + ν)²`; the multiplier ν
/// comes from Newton's method on `1/|q(ν)| = 1/bound`, which is nearly linear in ν and so
/// converges in a few steps.
fn disc_step(eigen: &SymmetricEigen<f64, U2>, b: &Vector2<f64>, bound: f64) -> Vector2<f64> {
    if bound <= 0.0 || b.norm() == 0.0 {
        return Vector2::zeros();
    }
    let (k1, k2) = (eigen.eigenvalues[0], eigen.eigenvalues[1]);
    let (e1, e2) = (eigen.eigenvectors.column(0), eigen.eigenvectors.column(1));
    let (b1, b2) = (e1.dot(b), e2.dot(b));
    let q = |nu: f64| -> Vector2<f64> { -(e1 * (b1 / (k1 + nu)) + e2 * (b2 / (k2 + nu))) };
    let free = q(0.0);
    if free.norm() <= bound {
        return free;
    }
    let mut nu = 0.0f64;
    for _ in 0..NEWTON_STEPS {
        let (d1, d2) = (k1 + nu, k2 + nu);
        let norm2 = (b1 / d1).powi(2) + (b2 / d2).powi(2);
        let norm = norm2.sqrt();
        // d|q|/dν = -(Σ b_j² / d_j³) / |q|
        let slope = -((b1 * b1) / (d1 * d1 * d1) + (b2 * b2) / (d2 * d2 * d2)) / norm;
        let residual = 1.0 / norm - 1.0 / bound;
        let derivative = -slope / norm2;
        let next = (nu - residual / derivative).max(0.0);
        if (next - nu).abs() <= 1e-14 * (1.0 + nu) {
            nu = next;
            break;
        }
        nu = next;
    }
    let q = q(nu);
    // Land exactly on the disc's edge: the friction of a sliding point is µ λ_n.
    q * (bound / q.norm())
}

/// The friction of one step: `velocity` is the planar velocity the step left without
/// friction, `mu` the object–table coefficient.
pub fn solve(
    body: &PlanarInertia,
    velocity: Vector3<f64>,
    supports: &[Support],
    mu: f64,
) -> FrictionStep {
    let compliances: Vec<Matrix2<f64>> = supports
        .iter()
        .map(|s| point_compliance(body, &s.offset))
        .collect();
    let eigens: Vec<SymmetricEigen<f64, U2>> =
        compliances.iter().map(|k| k.symmetric_eigen()).collect();
    let mut impulses = vec![Vector2::zeros(); supports.len()];
    let mut v = velocity;
    let scale: f64 = supports
        .iter()
        .map(|s| mu * s.normal_impulse.max(0.0))
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);
    for _ in 0..SWEEPS {
        let mut largest_change = 0.0f64;
        for (i, support) in supports.iter().enumerate() {
            let old = impulses[i];
            // The point's velocity with this point's own impulse taken out.
            let without = point_velocity(&v, &support.offset) - compliances[i] * old;
            let new = disc_step(&eigens[i], &without, mu * support.normal_impulse.max(0.0));
            v += velocity_change(body, &support.offset, &(new - old));
            largest_change = largest_change.max((new - old).norm());
            impulses[i] = new;
        }
        if largest_change <= 1e-12 * scale {
            break;
        }
    }
    FrictionStep {
        velocity: v,
        impulses,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;
    const DT: f64 = 0.001;

    /// A 2 kg block, 0.2 × 0.15 m, resting on its four corners.
    fn block() -> (PlanarInertia, Vec<Support>) {
        let (m, a, b) = (2.0, 0.2, 0.15);
        let body = PlanarInertia {
            mass: m,
            yaw_inertia: m * (a * a + b * b) / 12.0,
        };
        let supports = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .map(|(sx, sy)| Support {
                offset: Vector2::new(sx * a / 2.0, sy * b / 2.0),
                normal_impulse: m * G * DT / 4.0,
            })
            .to_vec();
        (body, supports)
    }

    #[test]
    fn a_sliding_block_decelerates_at_mu_g_against_its_motion_in_every_direction() {
        let (body, supports) = block();
        for step in 0..16 {
            let angle = step as f64 * std::f64::consts::PI / 8.0;
            let direction = Vector3::new(angle.cos(), angle.sin(), 0.0);
            let out = solve(&body, direction * 0.5, &supports, 0.4);
            let change = (out.velocity - direction * 0.5) / DT;
            let along = change.dot(&direction);
            assert!((along + 0.4 * G).abs() < 1e-9, "{angle}: {change:?}");
            assert!(
                (change - direction * along).norm() < 1e-9,
                "{angle}: {change:?}"
            );
        }
    }

    #[test]
    fn a_push_below_the_friction_bound_is_held() {
        let (body, supports) = block();
        // The velocity a 5 N push gives the block in one step (friction bound 7.85 N).
        let pushed = Vector3::new(0.0, 5.0 * DT / 2.0, 0.0);
        let out = solve(&body, pushed, &supports, 0.4);
        assert!(out.velocity.norm() < 1e-12, "{:?}", out.velocity);
        let total: Vector2<f64> = out.impulses.iter().sum();
        assert!((total.y + 5.0 * DT).abs() < 1e-12, "{total:?}");
    }

    #[test]
    fn a_push_over_the_bound_slides_at_the_bound() {
        let (body, supports) = block();
        let pushed = Vector3::new(10.0 * DT / 2.0, 0.0, 0.0);
        let out = solve(&body, pushed, &supports, 0.4);
        let total: Vector2<f64> = out.impulses.iter().sum();
        assert!((total.x + 0.4 * 2.0 * G * DT).abs() < 1e-12, "{total:?}");
    }

    #[test]
    fn spin_on_four_corners_decays_at_the_analytic_rate() {
        let (body, supports) = block();
        // Each corner at radius r carries µ m g / 4: torque µ m g r.
        let r = (0.1f64.powi(2) + 0.075f64.powi(2)).sqrt();
        let expected = 0.4 * 2.0 * G * r / body.yaw_inertia;
        let out = solve(&body, Vector3::new(0.0, 0.0, 3.0), &supports, 0.4);
        let rate = (3.0 - out.velocity.z) / DT;
        assert!(
            (rate - expected).abs() < 1e-9 * expected,
            "{rate} vs {expected}"
        );
        assert!(out.velocity.xy().norm() < 1e-12);
    }

    #[test]
    fn a_slow_spin_stops_without_reversing() {
        let (body, supports) = block();
        let out = solve(&body, Vector3::new(0.0, 0.001, 0.002), &supports, 0.4);
        assert!(out.velocity.norm() < 1e-12, "{:?}", out.velocity);
    }

    #[test]
    fn no_load_means_no_friction() {
        let (body, mut supports) = block();
        for s in &mut supports {
            s.normal_impulse = 0.0;
        }
        let v = Vector3::new(0.3, -0.2, 1.0);
        assert_eq!(solve(&body, v, &supports, 0.4).velocity, v);
    }
}
