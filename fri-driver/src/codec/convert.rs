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
/// that garbage input (e.g. an all-zero frame) cannot stall a control cycle.
pub fn frame_to_isometry(frame: &[f32; 12]) -> Isometry3<f64> {
    let at = |r: usize, c: usize| f64::from(frame[r * 4 + c]);
    let m = Matrix3::from_fn(at);
    let rotation = Rotation3::from_matrix_eps(&m, 1e-12, 100, Rotation3::identity());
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
