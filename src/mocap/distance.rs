//! The frame distance: how far apart two poses are once the second is moved on the floor and turned
//! about the vertical to fit the first as well as it can (Kovar et al.'s motion-graph metric, as the
//! paper uses it).
//!
//! For point sets `a`, `b` with weights `w`, the distance is
//! `min over θ, t of sqrt(Σ wᵢ |aᵢ − (R_y(θ) bᵢ + t)|² / Σ wᵢ)` with `t = (tx, 0, tz)`: a weighted RMS
//! distance per point, in the units of the points (body heights for a [`crate::mocap::BodyPose`]).
//! It has a closed form (2-D Procrustes on XZ): after centring both sets on their weighted XZ
//! centroids, with `A = Σ w (ax·bx + az·bz)` and `B = Σ w (ax·bz − az·bx)`, the best angle is
//! `θ = atan2(B, A)` and the minimum of the squared sum is
//! `Σ w (|a_c|² + |b_c|²) − 2·sqrt(A² + B²) + Σ w (ay − by)²`.
//!
//! [`lower_bound_descriptor`] gives a rotation- and translation-invariant vector per pose whose
//! Euclidean distance never exceeds the frame distance (each point's height and its distance from the
//! XZ centroid: by Cauchy–Schwarz `a_c · R b_c ≤ |a_c| |b_c|`); the analyzer prunes with it without
//! changing any result.

use glam::{Quat, Vec3};

/// The best fit of `b` onto `a`: `a ≈ R_y(rot_y) b + (offset_xz[0], 0, offset_xz[1])`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alignment {
    /// The frame distance (weighted RMS per point after the fit).
    pub distance: f32,
    /// Rotation of `b` about Y, radians (glam's [`Quat::from_rotation_y`] convention).
    pub rot_y: f32,
    /// Floor translation applied after the rotation.
    pub offset_xz: [f32; 2],
}

impl Alignment {
    /// Applies the fit to a point of `b`.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        Quat::from_rotation_y(self.rot_y) * p + Vec3::new(self.offset_xz[0], 0.0, self.offset_xz[1])
    }
}

/// The frame distance between two point sets of the same length (see the module docs). `w` holds
/// one non-negative weight per point, or is empty for equal weights.
pub fn frame_distance(a: &[Vec3], b: &[Vec3], w: &[f32]) -> f32 {
    align(a, b, w).distance
}

/// The frame distance and the alignment that achieves it.
///
/// # Panics
/// If the slices differ in length, or `w` is neither empty nor as long as the sets.
pub fn align(a: &[Vec3], b: &[Vec3], w: &[f32]) -> Alignment {
    assert_eq!(
        a.len(),
        b.len(),
        "frame_distance: point sets of different sizes"
    );
    assert!(
        w.is_empty() || w.len() == a.len(),
        "frame_distance: one weight per point"
    );
    let wt = |i: usize| if w.is_empty() { 1.0f64 } else { w[i] as f64 };
    let total: f64 = (0..a.len()).map(wt).sum();
    if a.is_empty() || total <= 0.0 {
        return Alignment {
            distance: 0.0,
            rot_y: 0.0,
            offset_xz: [0.0, 0.0],
        };
    }
    let (mut ax, mut az, mut bx, mut bz) = (0.0f64, 0.0, 0.0, 0.0);
    for i in 0..a.len() {
        ax += wt(i) * a[i].x as f64;
        az += wt(i) * a[i].z as f64;
        bx += wt(i) * b[i].x as f64;
        bz += wt(i) * b[i].z as f64;
    }
    let (ax, az, bx, bz) = (ax / total, az / total, bx / total, bz / total);
    let (mut sa, mut sb, mut dot, mut cross, mut dy) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    for i in 0..a.len() {
        let (px, pz) = (a[i].x as f64 - ax, a[i].z as f64 - az);
        let (qx, qz) = (b[i].x as f64 - bx, b[i].z as f64 - bz);
        let k = wt(i);
        sa += k * (px * px + pz * pz);
        sb += k * (qx * qx + qz * qz);
        dot += k * (px * qx + pz * qz);
        cross += k * (px * qz - pz * qx);
        let h = a[i].y as f64 - b[i].y as f64;
        dy += k * h * h;
    }
    let d2 = (sa + sb - 2.0 * dot.hypot(cross) + dy).max(0.0) / total;
    let theta = cross.atan2(dot);
    // t = ā − R b̄ on the floor.
    let (s, c) = theta.sin_cos();
    let rbx = bx * c + bz * s;
    let rbz = -bx * s + bz * c;
    Alignment {
        distance: d2.sqrt() as f32,
        rot_y: theta as f32,
        offset_xz: [(ax - rbx) as f32, (az - rbz) as f32],
    }
}

/// A vector per pose, invariant to floor translation and rotation about Y, whose Euclidean distance
/// to another pose's is a lower bound of their frame distance (same weights; `w` empty means equal).
/// Two entries per point: `sqrt(wᵢ/Σw)·yᵢ` and `sqrt(wᵢ/Σw)·|XZ offset from the centroid|`.
pub fn lower_bound_descriptor(points: &[Vec3], w: &[f32], out: &mut Vec<f32>) {
    out.clear();
    let wt = |i: usize| if w.is_empty() { 1.0f64 } else { w[i] as f64 };
    let total: f64 = (0..points.len()).map(wt).sum();
    if total <= 0.0 {
        out.resize(points.len() * 2, 0.0);
        return;
    }
    let (mut cx, mut cz) = (0.0f64, 0.0);
    for (i, p) in points.iter().enumerate() {
        cx += wt(i) * p.x as f64;
        cz += wt(i) * p.z as f64;
    }
    let (cx, cz) = (cx / total, cz / total);
    for (i, p) in points.iter().enumerate() {
        let k = (wt(i) / total).sqrt();
        out.push((k * p.y as f64) as f32);
        out.push((k * (p.x as f64 - cx).hypot(p.z as f64 - cz)) as f32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cloud() -> impl Strategy<Value = Vec<Vec3>> {
        prop::collection::vec(
            (-1.0f32..1.0, 0.0f32..2.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
            3..20,
        )
    }

    proptest! {
        #[test]
        fn zero_against_itself(a in cloud()) {
            prop_assert!(frame_distance(&a, &a, &[]) < 1e-4);
        }

        #[test]
        fn invariant_to_floor_translation_and_vertical_rotation(
            a in cloud(), b in cloud(), theta in -6.3f32..6.3, tx in -5.0f32..5.0, tz in -5.0f32..5.0,
        ) {
            let n = a.len().min(b.len());
            let (a, b) = (&a[..n], &b[..n]);
            let q = Quat::from_rotation_y(theta);
            let moved: Vec<Vec3> = b.iter().map(|p| q * *p + Vec3::new(tx, 0.0, tz)).collect();
            let d0 = frame_distance(a, b, &[]);
            let d1 = frame_distance(a, &moved, &[]);
            prop_assert!((d0 - d1).abs() < 1e-3, "{} vs {}", d0, d1);
            // Moving the first set instead changes nothing either.
            let moved_a: Vec<Vec3> = a.iter().map(|p| q * *p + Vec3::new(tx, 0.0, tz)).collect();
            prop_assert!((frame_distance(&moved_a, b, &[]) - d0).abs() < 1e-3);
        }

        #[test]
        fn alignment_recovers_a_rigid_floor_motion(a in cloud(), theta in -3.1f32..3.1, tx in -5.0f32..5.0, tz in -5.0f32..5.0) {
            // Only meaningful when the set is not symmetric about the vertical: require spread on XZ.
            let q = Quat::from_rotation_y(theta);
            let b: Vec<Vec3> = a.iter().map(|p| q.inverse() * (*p - Vec3::new(tx, 0.0, tz))).collect();
            let al = align(&a, &b, &[]);
            prop_assert!(al.distance < 1e-3);
            for (pa, pb) in a.iter().zip(&b) {
                prop_assert!((al.apply(*pb) - *pa).length() < 2e-3);
            }
        }

        #[test]
        fn descriptor_distance_is_a_lower_bound(a in cloud(), b in cloud(), w in prop::collection::vec(0.0f32..2.0, 20)) {
            let n = a.len().min(b.len());
            let (a, b, w) = (&a[..n], &b[..n], &w[..n]);
            let (mut da, mut db) = (Vec::new(), Vec::new());
            lower_bound_descriptor(a, w, &mut da);
            lower_bound_descriptor(b, w, &mut db);
            let lb = da.iter().zip(&db).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt();
            prop_assert!(lb <= frame_distance(a, b, w) + 1e-4);
        }
    }

    #[test]
    fn a_known_distance() {
        // Same XZ shape, one point lifted by 0.3 of 3: RMS is sqrt(0.09 / 3).
        let a = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 1.0),
        ];
        let mut b = a;
        b[2].y += 0.3;
        assert!((frame_distance(&a, &b, &[]) - (0.09f32 / 3.0).sqrt()).abs() < 1e-6);
    }
}
