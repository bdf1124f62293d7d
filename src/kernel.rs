//! B-spline kernel functions (windows) `phi_a(x - x_I)` of the RK approximation, with
//! spherical support of radius `a` (Chen et al. 1996, Liu et al. 1995).
//!
//! Both kernels are written in the normalised distance `z = |x - x_I| / a`, scaled so that
//! `phi(0) = 1`. The constant factor is irrelevant to the RK shape functions (it cancels
//! against the moment matrix inverse) and keeps the moment matrix entries of order one.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// Kernel function (window) of the RK approximation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum KernelKind {
    /// Cubic B-spline.
    CubicBSpline,
    /// Quartic B-spline.
    QuarticBSpline,
}

/// A kernel with spherical support of radius `radius`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kernel {
    /// Which B-spline.
    pub kind: KernelKind,
    /// Support radius `a` (m).
    pub radius: f64,
}

impl Kernel {
    /// Kernel of `kind` with support radius `radius`.
    pub fn new(kind: KernelKind, radius: f64) -> Self {
        Self { kind, radius }
    }

    /// Value `w(z)` and derivative `dw/dz` of the normalised profile at `z >= 0`.
    ///
    /// Cubic B-spline (Liu et al. 1995, eq. 2.13, scaled by 3/2):
    /// `w = 1 - 6z^2 + 6z^3` on `[0, 1/2]`, `2 (1 - z)^3` on `[1/2, 1]`, written branch-free
    /// as `w = 2 (1 - z)_+^3 - 8 (1/2 - z)_+^3`.
    ///
    /// Quartic B-spline (the fifth-order B-spline `M5` on knots `0, ±0.2, ±0.6, ±1`, in
    /// `q = 2.5 z`; Schoenberg 1946, as used for RK kernels by Chen et al. 1996), scaled by
    /// `1 / 14.375` so that `w(0) = 1`:
    /// `w = (2.5 - q)_+^4 - 5 (1.5 - q)_+^4 + 10 (0.5 - q)_+^4`.
    ///
    /// `(t)_+ = max(t, 0)`; the truncated powers make the profiles vanish past `z = 1` and
    /// keep the hot loops free of branches.
    #[inline(always)]
    pub fn profile(kind: KernelKind, z: f64) -> (f64, f64) {
        let (w, dw, _) = Self::profile_derivatives(kind, z);
        (w, dw)
    }

    /// Value `w(z)` and the first and second derivatives `dw/dz`, `d^2w/dz^2` of the
    /// normalised profile at `z >= 0`, from the truncated powers of [`Self::profile`] (which
    /// is this without the second derivative, bit for bit).
    #[inline(always)]
    pub fn profile_derivatives(kind: KernelKind, z: f64) -> (f64, f64, f64) {
        match kind {
            KernelKind::CubicBSpline => {
                let t1 = (1.0 - z).max(0.0);
                let t0 = (0.5 - z).max(0.0);
                (
                    2.0 * t1 * t1 * t1 - 8.0 * t0 * t0 * t0,
                    -6.0 * t1 * t1 + 24.0 * t0 * t0,
                    12.0 * t1 - 48.0 * t0,
                )
            }
            KernelKind::QuarticBSpline => {
                const SCALE: f64 = 1.0 / 14.375;
                let q = 2.5 * z;
                let t2 = (2.5 - q).max(0.0);
                let t1 = (1.5 - q).max(0.0);
                let t0 = (0.5 - q).max(0.0);
                let (c2, c1, c0) = (t2 * t2 * t2, t1 * t1 * t1, t0 * t0 * t0);
                (
                    SCALE * (c2 * t2 - 5.0 * c1 * t1 + 10.0 * c0 * t0),
                    SCALE * 2.5 * (-4.0 * c2 + 20.0 * c1 - 40.0 * c0),
                    SCALE * 2.5 * 2.5 * 12.0 * (t2 * t2 - 5.0 * t1 * t1 + 10.0 * t0 * t0),
                )
            }
        }
    }

    /// The kernel's 3-D integral `int phi dV`, from the normalisations of the SPH literature:
    /// the cubic M4 spline of support `2h` has `1 / (pi h^3)` (Monaghan & Lattanzio 1985),
    /// which with this scaling (`3/2`, `a = 2h`) gives `pi a^3 / 8`; the quintic-order M5
    /// spline of support `2.5h` has `1 / (20 pi h^3)` (Price 2012, eq. 14), which with this
    /// scaling (`1/14.375`, `a = 2.5h`) gives `20 pi a^3 / (14.375 * 2.5^3)`.
    pub fn integral(&self) -> f64 {
        use std::f64::consts::PI;
        let a3 = self.radius.powi(3);
        match self.kind {
            KernelKind::CubicBSpline => PI * a3 / 8.0,
            KernelKind::QuarticBSpline => 20.0 * PI * a3 / (14.375 * 2.5f64.powi(3)),
        }
    }

    /// Gradient `grad_x phi(x - x_I)` for the separation `r = x - x_I` (zero at `r = 0`).
    #[inline]
    pub fn gradient(&self, r: DVec3) -> DVec3 {
        self.value_and_gradient(r).1
    }

    /// Value and gradient together, from one evaluation of the profile: `grad_x phi =
    /// w'(z) r / (a |r|)` with `z = |r| / a` (zero at `r = 0`).
    #[inline]
    pub fn value_and_gradient(&self, r: DVec3) -> (f64, DVec3) {
        let d = r.length();
        let (w, dw) = Self::profile(self.kind, d / self.radius);
        if d == 0.0 {
            return (w, DVec3::ZERO);
        }
        (w, r * (dw / (self.radius * d)))
    }

    /// Hessian `grad grad phi` for the separation `r = x - x_I`: for the radial profile,
    /// `w'' / a^2` along `r` and `w' / (a |r|)` across it. At `r = 0` both are `w''(0) / a^2`.
    pub fn hessian(&self, r: DVec3) -> DMat3 {
        let a = self.radius;
        let d = r.length();
        let (_, dw, d2w) = Self::profile_derivatives(self.kind, d / a);
        let along = d2w / (a * a);
        if d == 0.0 {
            return DMat3::from_diagonal(DVec3::splat(along));
        }
        let across = dw / (a * d);
        let e = r / d;
        DMat3::from_diagonal(DVec3::splat(across))
            + DMat3::from_cols(e * e.x, e * e.y, e * e.z) * (along - across)
    }

    /// The gradient ([`Self::gradient`], bit for bit) and the largest magnitude of an
    /// eigenvalue of [`Self::hessian`] at the separation `r`, from one evaluation of the
    /// profile.
    #[inline]
    pub fn gradient_and_hessian_bound(&self, r: DVec3) -> (DVec3, f64) {
        let a = self.radius;
        let d = r.length();
        let (_, dw, d2w) = Self::profile_derivatives(self.kind, d / a);
        let along = (d2w / (a * a)).abs();
        if d == 0.0 {
            return (DVec3::ZERO, along);
        }
        (r * (dw / (a * d)), along.max((dw / (a * d)).abs()))
    }

    /// Kernel value only, for the separation `r = x - x_I`.
    #[inline]
    pub fn value(&self, r: DVec3) -> f64 {
        Self::profile(self.kind, r.length() / self.radius).0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The profiles are continuous with continuous first derivative at the knots and vanish
    /// with zero slope at the support edge (C1 checked here; both B-splines are C2 or
    /// smoother).
    #[test]
    fn profiles_are_smooth_at_knots() {
        for kind in [KernelKind::CubicBSpline, KernelKind::QuarticBSpline] {
            let knots: &[f64] = match kind {
                KernelKind::CubicBSpline => &[0.5],
                KernelKind::QuarticBSpline => &[0.2, 0.6],
            };
            for &k in knots {
                let (a, da) = Kernel::profile(kind, k - 1e-9);
                let (b, db) = Kernel::profile(kind, k + 1e-9);
                assert!(
                    (a - b).abs() < 1e-7 && (da - db).abs() < 1e-6,
                    "{kind:?} at {k}"
                );
            }
            let (w, dw) = Kernel::profile(kind, 1.0 - 1e-9);
            assert!(w.abs() < 1e-12 && dw.abs() < 1e-6);
            assert!((Kernel::profile(kind, 0.0).0 - 1.0).abs() < 1e-14);
            assert_eq!(Kernel::profile(kind, 0.0).1, 0.0);
        }
    }

    /// The analytic derivative matches a central finite difference of the value.
    #[test]
    fn derivative_matches_finite_difference() {
        for kind in [KernelKind::CubicBSpline, KernelKind::QuarticBSpline] {
            for i in 1..100 {
                let z = i as f64 / 100.0 + 0.003;
                let h = 1e-6;
                let fd =
                    (Kernel::profile(kind, z + h).0 - Kernel::profile(kind, z - h).0) / (2.0 * h);
                assert!(
                    (fd - Kernel::profile(kind, z).1).abs() < 1e-7,
                    "{kind:?} z={z}"
                );
            }
        }
    }

    /// The Hessian matches a central finite difference of the analytic gradient, and its
    /// bound bounds its columns.
    #[test]
    fn hessian_matches_finite_difference() {
        for kind in [KernelKind::CubicBSpline, KernelKind::QuarticBSpline] {
            let kernel = Kernel::new(kind, 1.3);
            for i in 1..60 {
                let t = i as f64;
                let r =
                    1.3 * (i as f64 / 61.0) * DVec3::new(t.sin(), (1.7 * t).cos(), 0.6).normalize();
                let h = 1e-6;
                let hess = kernel.hessian(r);
                for k in 0..3 {
                    let e = DVec3::AXES[k] * h;
                    let fd = (kernel.gradient(r + e) - kernel.gradient(r - e)) / (2.0 * h);
                    assert!((fd - hess.col(k)).length() < 1e-6, "{kind:?} {r} {k}");
                }
                let (grad, bound) = kernel.gradient_and_hessian_bound(r);
                assert_eq!(grad, kernel.gradient(r));
                for k in 0..3 {
                    assert!(hess.col(k).length() <= bound * (1.0 + 1e-12) + 1e-15);
                }
            }
        }
    }

    /// [`Kernel::integral`] (the normalisations of the SPH literature) matches the 3-D
    /// integral of each kernel by the midpoint rule with 20,000 shells, to 1e-8 relative.
    #[test]
    fn kernels_integrate_to_the_literature_normalisation() {
        use std::f64::consts::PI;
        let a = 1.7;
        for kind in [KernelKind::CubicBSpline, KernelKind::QuarticBSpline] {
            let kernel = Kernel::new(kind, a);
            let n = 20000;
            let integral: f64 = (0..n)
                .map(|i| {
                    let r = (i as f64 + 0.5) / n as f64 * a;
                    kernel.value(DVec3::new(0.0, r, 0.0)) * 4.0 * PI * r * r * a / n as f64
                })
                .sum();
            let expected = kernel.integral();
            assert!(
                (integral / expected - 1.0).abs() < 1e-8,
                "{kind:?}: {integral} vs {expected}"
            );
        }
    }
}
