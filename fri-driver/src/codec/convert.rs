//! Conversions between the wire's storage orders and natural nalgebra types (f64).

use nalgebra::{Isometry3, Matrix3, Rotation3, SMatrix, Translation3, UnitQuaternion, Vector3};

/// Maps a natural index (x y z Rx Ry Rz) to its wire index (x y z Rz Ry Rx).
///
/// The permutation is its own inverse, so it converts both ways.
const ROT_REVERSED: [usize; 6] = [0, 1, 2, 5, 4, 3];

/// Converts a wire 6-vector (x y z Rz Ry Rx, e.g. Fx Fy Fz Tz Ty Tx) to natural order
/// (x y z Rx Ry Rz).
pub fn wire6_to_natural(wire: &[f32; 6]) -> [f64; 6] {
    ROT_REVERSED.map(|w| f64::from(wire[w]))
}

/// Converts a natural-order 6-vector (x y z Rx Ry Rz) to wire order (x y z Rz Ry Rx).
pub fn natural6_to_wire(natural: &[f64; 6]) -> [f32; 6] {
    // Narrowing to the wire's f32 is the point; out-of-range values become infinite and are
    // rejected by the encoder.
    ROT_REVERSED.map(|n| natural[n] as f32)
}

/// Converts a wire Jacobian (6x7 row-major, rows X Y Z Rz Ry Rx) to a matrix with rows
/// X Y Z Rx Ry Rz.
pub fn jacobian_from_wire(wire: &[f32; 42]) -> SMatrix<f64, 6, 7> {
    SMatrix::from_fn(|r, c| f64::from(wire[ROT_REVERSED[r] * 7 + c]))
}

/// Converts a Jacobian with rows X Y Z Rx Ry Rz to the wire layout (rows X Y Z Rz Ry Rx).
pub fn jacobian_to_wire(jacobian: &SMatrix<f64, 6, 7>) -> [f32; 42] {
    std::array::from_fn(|i| jacobian[(ROT_REVERSED[i / 7], i % 7)] as f32)
}

/// Converts a 7x7 row-major wire matrix (the mass matrix) to nalgebra.
pub fn matrix7_from_wire(wire: &[f32; 49]) -> SMatrix<f64, 7, 7> {
    SMatrix::from_fn(|r, c| f64::from(wire[r * 7 + c]))
}

/// Converts a 7x7 matrix to the wire's row-major layout.
pub fn matrix7_to_wire(m: &SMatrix<f64, 7, 7>) -> [f32; 49] {
    std::array::from_fn(|i| m[(i / 7, i % 7)] as f32)
}

/// Converts a wire frame (3x4 row-major `[R | p]`) to an isometry.
///
/// The rotation part is projected onto the nearest rotation: after f32 rounding it is
/// never exactly orthonormal. The projection is iterative; its iteration count is bounded so
/// that garbage input (e.g. an all-zero frame) cannot stall a control cycle. It starts from
/// the matrix's own quaternion (the direct conversion), not from the identity: from the
/// identity its correction vanishes at a half turn, so that a flange pointing straight down
/// (half a turn about x or y) stayed the identity, upside down.
pub fn frame_to_isometry(frame: &[f32; 12]) -> Isometry3<f64> {
    let at = |r: usize, c: usize| f64::from(frame[r * 4 + c]);
    let m = Matrix3::from_fn(at);
    let direct = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    let guess = UnitQuaternion::try_new(direct.into_inner(), 1e-9)
        .filter(|q| q.coords.iter().all(|c| c.is_finite()))
        .map_or_else(Rotation3::identity, |q| q.to_rotation_matrix());
    let rotation = Rotation3::from_matrix_eps(&m, 1e-12, 100, guess);
    let translation = Translation3::new(at(0, 3), at(1, 3), at(2, 3));
    Isometry3::from_parts(translation, UnitQuaternion::from_rotation_matrix(&rotation))
}

/// Converts an isometry to a wire frame (3x4 row-major `[R | p]`).
pub fn isometry_to_frame(iso: &Isometry3<f64>) -> [f32; 12] {
    let r = iso.rotation.to_rotation_matrix();
    let p: Vector3<f64> = iso.translation.vector;
    std::array::from_fn(|i| {
        let (row, col) = (i / 4, i % 4);
        let v = if col == 3 { p[row] } else { r[(row, col)] };
        v as f32
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_half_turn_survives_the_wire() {
        // A flange pointing straight down, as the LWR 4+ holds a pushing tool: half a turn
        // about y, and about x, and nearly so (off by what f64 kinematics leave).
        let nearly = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            2.0e-8, -1.1e-9, -1.0, 8.7e-10,
        ));
        for rotation in [
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
            nearly,
            UnitQuaternion::from_euler_angles(0.3, -0.2, 2.0),
            UnitQuaternion::identity(),
        ] {
            let iso = Isometry3::from_parts(Translation3::new(-0.59, -0.05, 0.12), rotation);
            let back = frame_to_isometry(&isometry_to_frame(&iso));
            let angle = back.rotation.angle_to(&rotation);
            assert!(
                angle < 1e-6,
                "{rotation:?} came back as {:?}",
                back.rotation
            );
            assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        }
        // Exactly down, yawed by nanoradians: as the emulated arm reported it in a push, a
        // symmetric matrix on the wire. From the identity the projection stalled there and
        // returned the identity, upside down (the TCP 24 cm above where it was).
        for yaw in [0.0f32, 2.2398232e-9, -3.9e-9, 1e-6] {
            let frame = [
                -1.0, yaw, 0.0, -0.59, yaw, 1.0, 0.0, -0.04, 0.0, 0.0, -1.0, 0.119,
            ];
            let rotation = frame_to_isometry(&frame).rotation;
            assert!(
                (rotation * Vector3::z() + Vector3::z()).norm() < 1e-9,
                "yaw {yaw}: {rotation:?}"
            );
            assert!((rotation * Vector3::y() - Vector3::y()).norm() < 1e-5);
        }
    }
}
