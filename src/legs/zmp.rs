//! ZMP preview control on the cart-table model: the centre-of-mass path whose zero-moment point
//! follows a reference, looking ahead at the reference's future.
//!
//! Kajita, Kanehiro, Kaneko, Fujiwara, Harada, Yokoi and Hirukawa, "Biped Walking Pattern Generation
//! by using Preview Control of Zero-Moment Point" (ICRA 2003): state `x = (c, ċ, c̈)` of one horizontal
//! CoM coordinate at constant height `z_c`, input the jerk, output the ZMP `p = c − (z_c / g) c̈`;
//! an optimal servo with integral action (Katayama's augmented system) plus a feed-forward of the
//! next `N` reference samples. Gains come from the discrete Riccati equation, solved by iteration.

use glam::{DMat3, DMat4, DVec3, DVec4};

const G: f64 = 9.81;

/// Gains of a preview controller for one sample period and CoM height.
#[derive(Clone, Debug)]
pub struct Preview {
    dt: f64,
    zc: f64,
    gi: f64,
    gx: DVec3,
    /// Feed-forward gains of the reference `1..=N` samples ahead (`gd[j]` for `j + 1` ahead).
    gd: Vec<f64>,
}

impl Preview {
    /// Gains for samples `dt` apart, CoM height `zc`, preview `horizon_s`, tracking weight 1 and
    /// input weight `r` (1e-6 is the paper's choice).
    pub fn new(dt: f64, zc: f64, horizon_s: f64, r: f64) -> Preview {
        let a = DMat3::from_cols(
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(dt, 1.0, 0.0),
            DVec3::new(dt * dt / 2.0, dt, 1.0),
        );
        let b = DVec3::new(dt * dt * dt / 6.0, dt * dt / 2.0, dt);
        let c = DVec3::new(1.0, 0.0, -zc / G);
        // Augmented: (error integral, x). A1 = [[1, cA], [0, A]], B1 = [cB, B].
        let ca = a.transpose() * c; // the row c·A, as a column
        let a1 = DMat4::from_cols(
            DVec4::new(1.0, 0.0, 0.0, 0.0),
            DVec4::new(ca.x, a.x_axis.x, a.x_axis.y, a.x_axis.z),
            DVec4::new(ca.y, a.y_axis.x, a.y_axis.y, a.y_axis.z),
            DVec4::new(ca.z, a.z_axis.x, a.z_axis.y, a.z_axis.z),
        );
        let b1 = DVec4::new(c.dot(b), b.x, b.y, b.z);
        let mut q = DMat4::ZERO;
        q.x_axis.x = 1.0;
        let mut p = q;
        for _ in 0..20_000 {
            let pb = p * b1;
            let s = r + b1.dot(pb);
            let pa = p * a1;
            let bpa = pa.transpose() * b1; // (B1ᵀ P A1)ᵀ
            let next = a1.transpose() * pa - outer(bpa, bpa) * (1.0 / s) + q;
            let diff = (next - p)
                .to_cols_array()
                .iter()
                .map(|v| v.abs())
                .fold(0.0, f64::max);
            p = next;
            if diff < 1e-12 * p.x_axis.x.abs().max(1.0) {
                break;
            }
        }
        let s = r + b1.dot(p * b1);
        let k = (p * a1).transpose() * b1 / s; // K = (R + B1ᵀPB1)⁻¹ B1ᵀ P A1, as a column
        let ac = a1 - outer(b1, k);
        let n = (horizon_s / dt).round().max(1.0) as usize;
        let mut gd = Vec::with_capacity(n);
        let mut x = -(ac.transpose() * (p * DVec4::X));
        gd.push(-k.x);
        for _ in 1..n {
            gd.push(b1.dot(x) / s);
            x = ac.transpose() * x;
        }
        Preview {
            dt,
            zc,
            gi: k.x,
            gx: DVec3::new(k.y, k.z, k.w),
            gd,
        }
    }

    /// The CoM positions realizing the ZMP reference `zmp` (one sample per `dt`), starting at rest at
    /// `zmp[0]`. The reference is held at its last value beyond its end for the preview. Also returns
    /// the ZMP of the cart-table model along the path.
    pub fn com_path(&self, zmp: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let dt = self.dt;
        let Some(&first) = zmp.first() else {
            return (Vec::new(), Vec::new());
        };
        let last = *zmp.last().unwrap_or(&first);
        let at = |k: usize| *zmp.get(k).unwrap_or(&last);
        let mut x = DVec3::new(first, 0.0, 0.0);
        let mut err = 0.0;
        let (mut com, mut out) = (Vec::with_capacity(zmp.len()), Vec::with_capacity(zmp.len()));
        for k in 0..zmp.len() {
            let p = x.x - self.zc / G * x.z;
            com.push(x.x);
            out.push(p);
            err += p - at(k);
            let ff: f64 = self
                .gd
                .iter()
                .enumerate()
                .map(|(j, g)| g * at(k + 1 + j))
                .sum();
            let u = -self.gi * err - self.gx.dot(x) - ff;
            x = DVec3::new(
                x.x + dt * x.y + dt * dt / 2.0 * x.z + dt * dt * dt / 6.0 * u,
                x.y + dt * x.z + dt * dt / 2.0 * u,
                x.z + dt * u,
            );
        }
        (com, out)
    }
}

fn outer(a: DVec4, b: DVec4) -> DMat4 {
    DMat4::from_cols(a * b.x, a * b.y, a * b.z, a * b.w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_zmp_follows_a_stepping_reference_and_the_com_anticipates_it() {
        let dt = 0.01;
        let pc = Preview::new(dt, 0.23, 1.6, 1e-6);
        // Side to side every 0.6 s, 40 mm each way, after 1 s at the centre.
        let n = 800;
        let zref: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                if !(1.0..6.0).contains(&t) {
                    0.0
                } else if ((t - 1.0) / 0.6) as usize % 2 == 0 {
                    0.04
                } else {
                    -0.04
                }
            })
            .collect();
        let (com, zmp) = pc.com_path(&zref);
        let worst = zmp
            .iter()
            .zip(&zref)
            .skip(50)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // Only at the reference's 80 mm jumps is the model ZMP off by more than a few millimetres.
        assert!(worst < 0.04, "ZMP off the reference by {worst}");
        let mean_err: f64 = zmp
            .iter()
            .zip(&zref)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>()
            / n as f64;
        assert!(mean_err < 0.003, "mean ZMP error {mean_err}");
        // The CoM starts moving before the first shift (preview), sways less than the ZMP, and
        // ends at rest at the centre.
        assert!(com[95] > 0.001, "no anticipation: {}", com[95]);
        let peak = com.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        assert!(peak > 0.01 && peak < 0.04, "{peak}");
        assert!(com[n - 1].abs() < 1e-3);
    }

    #[test]
    fn a_constant_reference_keeps_the_com_still() {
        let pc = Preview::new(0.01, 0.23, 1.6, 1e-6);
        let (com, _) = pc.com_path(&[0.02; 300]);
        assert!(com.iter().all(|c| (c - 0.02).abs() < 1e-4));
        assert!(pc.com_path(&[]).0.is_empty());
    }
}
