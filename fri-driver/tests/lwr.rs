//! Checks of the LWR 4+ kinematic model.

use fri_driver::lwr::{
    dls_joint_velocities, dls_with_jacobian, forward_kinematics, inverse_kinematics, jacobian,
    link_frames, within_joint_limits, JointVector, KinematicsError, Twist, JOINT_LIMITS_DEG,
    JOINT_LIMITS_RAD, JOINT_SPEED_LIMITS_DEG_S, JOINT_SPEED_LIMITS_RAD_S, N_JOINTS,
};
use nalgebra::{Isometry3, Vector3};
use proptest::prelude::*;

/// Generic configurations away from singularities.
fn generic_configs() -> [JointVector; 3] {
    [
        JointVector::from([0.4, 0.6, -0.3, -1.1, 0.5, 0.9, -0.2]),
        JointVector::from([-1.2, -0.8, 0.7, 1.4, -0.6, -1.0, 1.5]),
        JointVector::from([2.0, 0.3, 1.1, -0.5, 2.2, 0.4, -2.5]),
    ]
}

/// Pose change from `a` to `b` as `[dp, rotation log]` in the base frame.
fn pose_delta(a: &Isometry3<f64>, b: &Isometry3<f64>) -> Twist {
    let dp = b.translation.vector - a.translation.vector;
    let dr = (b.rotation * a.rotation.inverse()).scaled_axis();
    Twist::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

#[test]
fn zero_pose_points_straight_up() {
    let flange = forward_kinematics(&JointVector::zeros());
    let expected = Vector3::new(0.0, 0.0, 0.31 + 0.4 + 0.39 + 0.078);
    assert!((flange.translation.vector - expected).norm() < 1e-12);
    assert!(flange.rotation.angle() < 1e-12);
}

#[test]
fn zero_pose_axes_alternate_z_and_y() {
    let frames = link_frames(&JointVector::zeros());
    let z = Vector3::z();
    let y = Vector3::y();
    let expected = [z, -y, z, y, z, -y, z];
    for (i, want) in expected.iter().enumerate() {
        let axis = frames[i].rotation * Vector3::z();
        assert!(
            (axis - want).norm() < 1e-12,
            "joint {} axis {axis:?}",
            i + 1
        );
    }
    // Joint axes pass through the shoulder, elbow and wrist at the published heights.
    for (frame, height) in [(1, 0.31), (3, 0.71), (5, 1.1)] {
        assert!((frames[frame].translation.vector.z - height).abs() < 1e-12);
    }
}

#[test]
fn elbow_bend_moves_the_wrist_sideways() {
    // Bending joint 4 (axis +y at the elbow) by +90° swings the forearm towards +x.
    let mut q = JointVector::zeros();
    q[3] = std::f64::consts::FRAC_PI_2;
    let p = forward_kinematics(&q).translation.vector;
    let expected = Vector3::new(0.39 + 0.078, 0.0, 0.31 + 0.4);
    assert!((p - expected).norm() < 1e-12, "{p:?}");
}

fn check_jacobian_against_finite_differences(q: &JointVector) {
    let j = jacobian(q);
    let h = 1e-6;
    for i in 0..N_JOINTS {
        let mut plus = *q;
        let mut minus = *q;
        plus[i] += h;
        minus[i] -= h;
        let fd = pose_delta(&forward_kinematics(&minus), &forward_kinematics(&plus)) / (2.0 * h);
        let col = j.column(i);
        assert!(
            (fd.fixed_rows::<3>(0) - col.fixed_rows::<3>(0)).norm() < 1e-7,
            "position rows, joint {i}: fd {fd:?} vs {col:?}"
        );
        assert!(
            (fd.fixed_rows::<3>(3) - col.fixed_rows::<3>(3)).norm() < 1e-7,
            "orientation rows, joint {i}: fd {fd:?} vs {col:?}"
        );
    }
}

#[test]
fn jacobian_matches_finite_differences_at_fixed_configs() {
    for q in generic_configs() {
        check_jacobian_against_finite_differences(&q);
    }
    check_jacobian_against_finite_differences(&JointVector::zeros());
}

fn joint_config() -> impl Strategy<Value = JointVector> {
    let ranges = JOINT_LIMITS_RAD.map(|lim| -lim..lim);
    ranges.prop_map(JointVector::from)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn jacobian_matches_finite_differences_at_random_configs(q in joint_config()) {
        check_jacobian_against_finite_differences(&q);
    }
}

#[test]
fn dls_step_moves_the_flange_along_the_twist() {
    let twists = [
        Twist::new(0.05, -0.02, 0.03, 0.0, 0.0, 0.0),
        Twist::new(0.0, 0.0, 0.0, 0.2, -0.1, 0.3),
        Twist::new(-0.04, 0.01, 0.02, -0.1, 0.2, 0.05),
    ];
    let dt = 1e-5;
    for q in generic_configs() {
        for v in &twists {
            let qdot = dls_joint_velocities(&q, v, 1e-4).expect("generic configuration");
            let achieved = pose_delta(
                &forward_kinematics(&q),
                &forward_kinematics(&(q + qdot * dt)),
            ) / dt;
            assert!(
                (achieved - v).norm() < 1e-4 * v.norm(),
                "q {q:?}: wanted {v:?}, achieved {achieved:?}"
            );
        }
    }
}

#[test]
fn dls_stays_bounded_at_the_stretched_singularity() {
    // At q = 0 no joint can move the flange along z; damping keeps the answer finite.
    let v = Twist::new(0.0, 0.0, 0.1, 0.0, 0.0, 0.0);
    let qdot = dls_joint_velocities(&JointVector::zeros(), &v, 0.1).expect("damped");
    assert!(qdot.iter().all(|x| x.is_finite()));
    assert!(qdot.norm() < 1e-6, "{qdot:?}");
}

#[test]
fn dls_rejects_bad_inputs() {
    let q = generic_configs()[0];
    let v = Twist::zeros();
    for lambda in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let err = dls_joint_velocities(&q, &v, lambda);
        assert!(
            matches!(err, Err(KinematicsError::InvalidDamping(_))),
            "{lambda}: {err:?}"
        );
    }
    let mut bad_q = q;
    bad_q[2] = f64::NAN;
    assert_eq!(
        dls_joint_velocities(&bad_q, &v, 0.01),
        Err(KinematicsError::NonFiniteInput)
    );
    let bad_v = Twist::new(0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        dls_joint_velocities(&q, &bad_v, 0.01),
        Err(KinematicsError::NonFiniteInput)
    );
    assert_eq!(
        KinematicsError::InvalidDamping(0.0).to_string(),
        "damping lambda must be finite and > 0, got 0"
    );
}

#[test]
fn limits_have_the_published_values() {
    assert_eq!(JOINT_LIMITS_DEG.len(), 7);
    assert_eq!(JOINT_SPEED_LIMITS_DEG_S.len(), 7);
    assert_eq!(
        JOINT_LIMITS_DEG,
        [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0]
    );
    assert_eq!(
        JOINT_SPEED_LIMITS_DEG_S,
        [120.0, 120.0, 160.0, 160.0, 250.0, 220.0, 220.0]
    );
    for i in 0..N_JOINTS {
        assert!((JOINT_LIMITS_RAD[i] - JOINT_LIMITS_DEG[i].to_radians()).abs() < 1e-15);
        assert!(
            (JOINT_SPEED_LIMITS_RAD_S[i] - JOINT_SPEED_LIMITS_DEG_S[i].to_radians()).abs() < 1e-15
        );
    }
}

#[test]
fn joint_limit_check_is_inclusive_and_symmetric() {
    let at_limit = JointVector::from(JOINT_LIMITS_RAD);
    assert!(within_joint_limits(&at_limit));
    assert!(within_joint_limits(&-at_limit));
    let mut over = at_limit;
    over[1] += 1e-9;
    assert!(!within_joint_limits(&over));
    let mut nan = JointVector::zeros();
    nan[0] = f64::NAN;
    assert!(!within_joint_limits(&nan));
}

#[test]
fn dls_with_a_given_jacobian_matches_the_model_one() {
    let v = Twist::new(0.03, -0.01, 0.02, 0.1, 0.0, -0.2);
    for q in generic_configs() {
        let from_model = dls_joint_velocities(&q, &v, 0.01).expect("regular");
        let given = dls_with_jacobian(&jacobian(&q), &v, 0.01).expect("regular");
        assert!((from_model - given).norm() < 1e-12);
    }
    let mut bad = jacobian(&generic_configs()[0]);
    bad[(2, 3)] = f64::NAN;
    assert_eq!(
        dls_with_jacobian(&bad, &v, 0.01),
        Err(KinematicsError::NonFiniteInput)
    );
}

#[test]
fn inverse_kinematics_reaches_a_pose_or_says_how_far_it_got() {
    let q = generic_configs()[1];
    let target = forward_kinematics(&q);
    let seed = q + JointVector::repeat(0.1);
    let solved = inverse_kinematics(&target, &seed, 0.05, 200, 1e-10).expect("reachable");
    let reached = forward_kinematics(&solved);
    assert!((reached.translation.vector - target.translation.vector).norm() < 1e-9);
    assert!(reached.rotation.angle_to(&target.rotation) < 1e-9);
    // Two metres away: out of reach, with the remaining error named.
    let far = Isometry3::translation(2.0, 0.0, 0.5);
    match inverse_kinematics(&far, &seed, 0.05, 50, 1e-10) {
        Err(KinematicsError::NoConvergence {
            position_error_m,
            iterations,
            ..
        }) => {
            assert!(position_error_m > 0.9, "{position_error_m}");
            assert_eq!(iterations, 50);
        }
        other => panic!("{other:?}"),
    }
}
