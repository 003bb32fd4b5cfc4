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

/// Torque-based alignment, the paper's eq. 4: `v_along = -k tau_z`, limited to `±limit`,
/// while `engaged` (see [`alignment_engaged`]); nothing otherwise.
/// It slides the tool along the face toward the point where the torque vanishes, i.e. until
/// the contact is centred on the tool.
///
/// The gate is not a shift: while engaged the law is the paper's, so the tool never creeps
/// along the face slowly. A slow creep is what drags a sliding object sideways with the tool
/// (friction holds them together below the sliding threshold), while a decisive slide moves the
/// tool relative to the object.
pub fn alignment(torque_z: f64, gain: f64, engaged: bool, limit: f64) -> f64 {
    if engaged {
        (-gain * torque_z).clamp(-limit, limit)
    } else {
        0.0
    }
}

/// Below this contact force (N) the alignment's gain is no longer raised: a lever arm taken
/// with a force this small is mostly the sensor's drift (0.01 N·m of drifted torque reads as
/// 2.5 mm at 4 N, as 2 cm at 0.5 N), and a tool sliding fast on it hunts from end to end of the
/// face.
pub const ALIGN_SCHEDULE_FORCE_FLOOR: f64 = 4.0;

/// The alignment gain for a contact pressed with `force` (N): the paper's fixed `gain` k, or
/// with a `rate` r > 0 the gain scheduled on the force, `max(k, r / F)` with F at least
/// [`ALIGN_SCHEDULE_FORCE_FLOOR`]. Then `v = -k tau_z = -r * lever` for light objects: the
/// lever arm closes at the rate r however little the object resists, where a fixed gain tuned
/// on a heavy object creeps across a light one's face and drags it sideways the whole time.
/// Heavy objects keep the fixed gain, which already slides decisively.
pub fn alignment_gain(gain: f64, rate: f64, force: f64) -> f64 {
    if rate > 0.0 {
        gain.max(rate / force.max(ALIGN_SCHEDULE_FORCE_FLOOR))
    } else {
        gain
    }
}

/// Share of the alignment deadband at which an engaged alignment lets go: it engages when the
/// contact's lever arm leaves the band and rests again only once the lever is back within this
/// share of it. A single threshold switched the alignment on and off at its edge from one
/// cycle to the next (hundreds to thousands of times per push) as the noisy torque crossed it.
pub const ALIGN_RELEASE_SHARE: f64 = 0.25;

/// The alignment's gate with hysteresis: whether it acts for a contact lever arm `lever`
/// (`tau_z / F`, m), given whether it acted on the previous state. It engages beyond
/// `deadband` and releases within `ALIGN_RELEASE_SHARE * deadband`, so one excursion of the
/// contact gives one decisive slide rather than a chatter at the band's edge.
pub fn alignment_engaged(was_engaged: bool, lever: f64, deadband: f64) -> bool {
    let threshold = if was_engaged {
        deadband * ALIGN_RELEASE_SHARE
    } else {
        deadband
    };
    lever.abs() > threshold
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

/// The push speed limit that keeps the object touched: below `touch_force` the limit is at
/// least `touch_speed`, so that the tool closes in again when the regulation (or anything else)
/// has brought the push to rest and the object has slid off the face's pressure. Without it a
/// push held by the regulation cannot re-establish its force reference: the admittance may not
/// advance, the force settles near zero while the tool still touches the object, and the push
/// reads as a lost contact. At or above `touch_force` the limit is `limit` unchanged.
pub fn touching_speed_limit(limit: f64, contact: f64, touch_force: f64, touch_speed: f64) -> f64 {
    if contact < touch_force {
        limit.max(touch_speed)
    } else {
        limit
    }
}

/// Statistics of the push-axis force in free motion, the baseline against which contact and
/// its loss are judged: what the pusher feels with nothing in front of it (its own rubbing on
/// the support, its inertia, the sensor's noise), N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeMotion {
    /// Mean of the resisting force `-F_y`, N.
    pub mean: f64,
    /// Its standard deviation, N.
    pub sigma: f64,
}

/// Standard deviations of the free-motion force a rise must exceed to count as contact: six
/// leave about one false contact in a billion samples of Gaussian noise.
pub const CONTACT_SIGMAS: f64 = 6.0;

/// Smallest rise over the free-motion mean that counts as contact, N: the filtered noise of an
/// ideal sensor is zero, and a rise of nothing must not count.
pub const CONTACT_RISE_FLOOR: f64 = 0.1;

impl FreeMotion {
    /// Mean and standard deviation of `samples` (None without any).
    pub fn of(samples: &[f64]) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        let n = samples.len() as f64;
        let mean = samples.iter().sum::<f64>() / n;
        let variance = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Some(Self {
            mean,
            sigma: variance.sqrt(),
        })
    }

    /// The rise over the mean that counts as meeting something, N.
    pub fn contact_rise(&self) -> f64 {
        (CONTACT_SIGMAS * self.sigma).max(CONTACT_RISE_FLOOR)
    }

    /// Whether a resisting force `-F_y` shows something in front of the pusher.
    pub fn shows_contact(&self, resisting: f64) -> bool {
        resisting - self.mean >= self.contact_rise()
    }
}

/// The resisting force below which object contact counts as gone: the task's `lost_force`,
/// lowered to where the free-motion baseline says a touch begins, so that an object lighter
/// than `lost_force` is still felt as present. `lost_force` 0 stays 0 (loss not judged).
pub fn loss_threshold(lost_force: f64, free: Option<FreeMotion>) -> f64 {
    match free {
        Some(free) if lost_force > 0.0 => lost_force.min(free.mean + free.contact_rise()),
        _ => lost_force,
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
    fn a_scheduled_gain_closes_the_lever_at_one_rate_for_light_objects() {
        // Without a rate the paper's fixed gain.
        assert_eq!(alignment_gain(1.0, 0.0, 5.0), 1.0);
        let lever = 0.02;
        let slide =
            |force: f64| alignment(lever * force, alignment_gain(1.0, 10.0, force), true, 1.0);
        // With a rate, the same lever arm gives the same slide at 5 N as at 8 N: -r * lever.
        assert!((slide(5.0) - slide(8.0)).abs() < 1e-12);
        assert!((slide(5.0) + 10.0 * lever).abs() < 1e-12, "{}", slide(5.0));
        // A heavy object keeps the fixed gain, which is the faster there.
        assert_eq!(alignment_gain(1.0, 10.0, 30.0), 1.0);
        // Below the floor the gain stops rising: no force, no division by it.
        let floor = ALIGN_SCHEDULE_FORCE_FLOOR;
        assert_eq!(alignment_gain(1.0, 10.0, 0.5), 10.0 / floor);
        assert_eq!(alignment_gain(1.0, 10.0, 0.0), 10.0 / floor);
    }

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
        assert!(alignment(x_c * f_y, 0.2, true, 1.0) > 0.0);
        // Mirror image.
        assert!(alignment(-x_c * f_y, 0.2, true, 1.0) < 0.0);
        assert_eq!(alignment(0.0, 0.2, true, 1.0), 0.0);
        assert_eq!(alignment(-100.0, 0.2, true, 0.05), 0.05);
        assert!((alignment(0.03, 0.5, true, 1.0) + 0.015).abs() < 1e-12);
        assert_eq!(alignment(0.03, 0.5, false, 1.0), 0.0);
    }

    #[test]
    fn the_alignment_gate_engages_outside_the_band_and_releases_well_inside_it() {
        let band = 0.01;
        assert!(!alignment_engaged(false, 0.009, band));
        assert!(alignment_engaged(false, -0.011, band));
        // Engaged, it keeps sliding through the band until a quarter of it.
        assert!(alignment_engaged(true, 0.009, band));
        assert!(alignment_engaged(true, -0.003, band));
        assert!(!alignment_engaged(true, 0.002, band));
        // Released, a lever back at the same value does not engage it again.
        assert!(!alignment_engaged(false, 0.003, band));
    }

    #[test]
    fn a_noisy_lever_at_the_band_edge_switches_the_gate_rarely() {
        // The lever wanders about the band's edge with ±1.5 mm of noise. A single threshold
        // switches about every other sample; the hysteresis once.
        let band = 0.01;
        let mut rng = 12345u64;
        let mut engaged = false;
        let mut single = false;
        let (mut switches, mut single_switches) = (0, 0);
        for _ in 0..2000 {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((rng >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.003;
            let lever = band + noise;
            let next = alignment_engaged(engaged, lever, band);
            switches += usize::from(next != engaged);
            engaged = next;
            let next_single = lever.abs() > band;
            single_switches += usize::from(next_single != single);
            single = next_single;
        }
        assert!(single_switches > 500, "{single_switches}");
        assert_eq!(switches, 1);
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
    fn a_push_at_rest_with_a_faded_force_closes_in_again() {
        // Regulation holds the push (limit 0); with the force faded the tool may advance at
        // the touch speed, with the object pressed it may not.
        assert_eq!(touching_speed_limit(0.0, 0.3, 2.0, 0.01), 0.01);
        assert_eq!(touching_speed_limit(0.0, 2.5, 2.0, 0.01), 0.0);
        // A push that may go faster is not slowed.
        assert_eq!(touching_speed_limit(0.04, 0.3, 2.0, 0.01), 0.04);
    }

    #[test]
    fn free_motion_statistics_and_the_contact_rise() {
        let free = FreeMotion::of(&[0.2, 0.4, 0.2, 0.4]).unwrap();
        assert!((free.mean - 0.3).abs() < 1e-12 && (free.sigma - 0.1).abs() < 1e-12);
        assert!((free.contact_rise() - 0.6).abs() < 1e-12);
        assert!(!free.shows_contact(0.85));
        assert!(free.shows_contact(0.95));
        // A noiseless baseline still needs the floor's rise.
        let quiet = FreeMotion::of(&[0.2; 10]).unwrap();
        assert_eq!(quiet.contact_rise(), CONTACT_RISE_FLOOR);
        assert!(!quiet.shows_contact(0.25) && quiet.shows_contact(0.31));
        assert!(FreeMotion::of(&[]).is_none());
    }

    #[test]
    fn the_loss_threshold_drops_to_what_free_motion_says_a_touch_is() {
        let free = FreeMotion {
            mean: 0.2,
            sigma: 0.01,
        };
        // A light object resists 0.5 N: above 0.3 N it is still there, though below 1 N.
        assert!((loss_threshold(1.0, Some(free)) - 0.3).abs() < 1e-12);
        assert_eq!(loss_threshold(0.1, Some(free)), 0.1);
        assert_eq!(loss_threshold(1.0, None), 1.0);
        assert_eq!(loss_threshold(0.0, Some(free)), 0.0);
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
