//! The control laws of the paper, as pure functions over plain numbers.
//!
//! Sign conventions: forces and torques are the wrench the environment applies to the tool,
//! in the tool frame (x along the pushing face, y the push direction, z up). A resisting
//! object therefore reads `F_y < 0`, the support reads `F_z > 0`, and a contact to the tool's
//! +x side of centre reads `tau_z = x_c F_y < 0`.

/// 1-DOF admittance, the paper's eq. 3 with a force reference: `D x_d = F - F_ref`, so the
/// commanded velocity is `(F - F_ref) / D`, limited to `±limit`. A pure damper: no spring, so
/// the tool drifts until the measured force equals the reference.
pub fn admittance(force: f64, force_ref: f64, damping: f64, limit: f64) -> f64 {
    ((force - force_ref) / damping).clamp(-limit, limit)
}

/// Torque-based alignment, the paper's eq. 4: `v_along = -k tau_z`, limited to `±limit`.
/// It slides the tool along the face toward the point where the torque vanishes, i.e. until
/// the contact is centred on the tool.
///
/// Torques within `±deadband` command nothing. The band is a gate, not a shift: outside it the
/// law is the paper's, so the tool never creeps along the face slowly. A slow creep is what
/// drags a sliding object sideways with the tool (friction holds them together below the
/// sliding threshold), while a decisive slide moves the tool relative to the object.
pub fn alignment(torque_z: f64, gain: f64, deadband: f64, limit: f64) -> f64 {
    if torque_z.abs() <= deadband {
        0.0
    } else {
        (-gain * torque_z).clamp(-limit, limit)
    }
}

/// Push-speed regulation during alignment (paper, sec. 2.3): the push speed limit is highest
/// when the torque vanishes and falls linearly to zero as the contact's lever arm about the tool
/// centre, `|tau_z / F|`, reaches `lever_stop`: `v_max * max(0, 1 - |lever| / lever_stop)`.
/// Normalising the torque by the contact force makes one setting serve light and heavy objects.
///
/// Why it must reach zero: an object that slides forward has no friction left against sideways
/// forces, so a tool that slides along its face while pushing drags it sideways. Stopping the
/// push while the contact is far off-centre lets the object come to rest, and the tool then
/// slides along the face without carrying it. `lever_stop <= 0` disables the regulation.
pub fn regulated_push_speed(max_speed: f64, lever: f64, lever_stop: f64) -> f64 {
    if lever_stop > 0.0 {
        max_speed * (1.0 - lever.abs() / lever_stop).max(0.0)
    } else {
        max_speed
    }
}

/// Curved-gripper emulation, open loop (paper, sec. 2.3 and 3.4): a timed oscillation about
/// the vertical axis, `omega_z = A sin(2 pi f t)` (the paper's `0.2 sin t` is A = 0.2 rad/s,
/// f = 1/(2 pi) Hz). It sweeps objects from either end of a line pusher toward its centre.
pub fn oscillation(amplitude: f64, frequency: f64, t: f64) -> f64 {
    amplitude * (std::f64::consts::TAU * frequency * t).sin()
}

/// Curved-gripper emulation, closed loop (the paper's eq. 5, `omega_z = k_z tau_z`): the
/// torque of an off-centre contact turns the tool so that the end where the object sits
/// advances, as a curved pusher's raised ends would. In this stack's tool frame an object at
/// +x reads `tau_z < 0` and needs `omega_z > 0`, so the law reads `omega_z = -k_z tau_z` here;
/// the paper writes it in its sensor's frame. Limited to `±limit`.
pub fn yaw_feedback(torque_z: f64, gain: f64, limit: f64) -> f64 {
    (-gain * torque_z).clamp(-limit, limit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn admittance_moves_toward_the_reference_force() {
        // Pushing in +y wants F_y = -15 N (the object resisting): with no contact (F = 0) the
        // tool advances, at the reference it stops, past it it backs off.
        assert!(admittance(0.0, -15.0, 300.0, 1.0) > 0.0);
        assert_eq!(admittance(-15.0, -15.0, 300.0, 1.0), 0.0);
        assert!(admittance(-20.0, -15.0, 300.0, 1.0) < 0.0);
        assert!((admittance(-5.0, -15.0, 200.0, 1.0) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn admittance_is_limited() {
        assert_eq!(admittance(0.0, -100.0, 1.0, 0.04), 0.04);
        assert_eq!(admittance(0.0, 100.0, 1.0, 0.04), -0.04);
    }

    #[test]
    fn support_admittance_descends_until_the_reference_is_felt() {
        // z: F_ref = +2 N upward from the table. In the air the tool descends.
        assert!(admittance(0.0, 2.0, 400.0, 0.1) < 0.0);
        assert!(admittance(5.0, 2.0, 400.0, 0.1) > 0.0);
    }

    #[test]
    fn alignment_moves_toward_the_torque_free_point_in_both_directions() {
        // Contact at +x of the tool centre: tau_z = x_c F_y with F_y < 0 gives tau_z < 0,
        // and the tool must move +x.
        let x_c = 0.05;
        let f_y = -10.0;
        assert!(alignment(x_c * f_y, 0.2, 0.0, 1.0) > 0.0);
        // Mirror image.
        assert!(alignment(-x_c * f_y, 0.2, 0.0, 1.0) < 0.0);
        assert_eq!(alignment(0.0, 0.2, 0.0, 1.0), 0.0);
        assert_eq!(alignment(-100.0, 0.2, 0.0, 0.05), 0.05);
    }

    #[test]
    fn alignment_rests_inside_the_deadband_and_follows_the_law_outside() {
        assert_eq!(alignment(0.009, 0.5, 0.01, 1.0), 0.0);
        assert_eq!(alignment(-0.01, 0.5, 0.01, 1.0), 0.0);
        assert!((alignment(0.03, 0.5, 0.01, 1.0) + 0.015).abs() < 1e-12);
        assert!((alignment(-0.03, 0.5, 0.01, 1.0) - 0.015).abs() < 1e-12);
    }

    #[test]
    fn push_speed_is_highest_at_zero_torque() {
        assert_eq!(regulated_push_speed(0.04, 0.0, 0.02), 0.04);
        assert!((regulated_push_speed(0.04, 0.01, 0.02) - 0.02).abs() < 1e-12);
        assert!((regulated_push_speed(0.04, -0.01, 0.02) - 0.02).abs() < 1e-12);
        assert!(regulated_push_speed(0.04, 0.015, 0.02) < regulated_push_speed(0.04, 0.005, 0.02));
        assert_eq!(regulated_push_speed(0.04, 0.5, 0.02), 0.0);
        assert_eq!(regulated_push_speed(0.04, 0.5, 0.0), 0.04);
    }

    #[test]
    fn the_open_loop_oscillation_is_the_papers_0_2_sin_t() {
        let f = 1.0 / std::f64::consts::TAU;
        for t in [0.0, 0.5, 1.0, 2.0, 4.0] {
            assert!((oscillation(0.2, f, t) - 0.2 * f64::sin(t)).abs() < 1e-12);
        }
    }

    #[test]
    fn yaw_feedback_advances_the_end_where_the_object_sits() {
        // Object at +x: F_y < 0, tau_z = x_c F_y < 0; the +x end advances when omega_z > 0.
        let tau = 0.05 * -4.0;
        assert!(yaw_feedback(tau, 2.0, 1.0) > 0.0);
        assert!(yaw_feedback(-tau, 2.0, 1.0) < 0.0);
        assert_eq!(yaw_feedback(0.0, 2.0, 1.0), 0.0);
        assert_eq!(yaw_feedback(-10.0, 2.0, 0.5), 0.5);
    }
}
