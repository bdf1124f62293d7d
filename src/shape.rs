//! Semi-Lagrangian reproducing-kernel shape functions with a linear basis
//! (seed eqs. 111–114; Chen et al. 1996; DESIGN.md §2.3).
//!
//! ```text
//! Psi_I(x) = H(0)^T M(x)^-1 H(x - x_I) phi_a(x - x_I)
//! M(x)     = sum_I H(x - x_I) H(x - x_I)^T phi_a(x - x_I)
//! H(r)     = [1, r_x / a, r_y / a, r_z / a]
//! ```
//!
//! The nodes `x_I` are the current particle positions and the kernel support `a` does not
//! deform with the material (semi-Lagrangian), so the functions are rebuilt every step at
//! whatever evaluation points the nodal integration asks for. Scaling the basis by `a`
//! keeps the moment matrix of order one whatever the units.
//!
//! With `b(x) = M(x)^-1 H(0)` (M is symmetric), `Psi_I = b . H_I phi_I` and the direct
//! gradient follows from `d b = -M^-1 (d M) b`:
//! `d_k Psi_I = (d_k b . H_I) phi_I + b . (d_k H_I) phi_I + (b . H_I) d_k phi_I`.

use glam::{DMat4, DVec3, DVec4};

use crate::kernel::Kernel;

/// Largest accepted 1-norm condition number of the moment matrix. Past it the linear basis
/// is not resolved by the neighbours (too few, or nearly coplanar) and the shape functions
/// would be noise.
pub const MAX_CONDITION: f64 = 1e10;

/// Why shape functions could not be built at a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingularMoment {
    /// The evaluation point.
    pub point: DVec3,
    /// Number of nodes whose support covers it.
    pub covering_nodes: usize,
    /// 1-norm condition estimate of the moment matrix (infinite when singular).
    pub condition: f64,
}

impl std::fmt::Display for SingularMoment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "moment matrix at ({:.6e}, {:.6e}, {:.6e}) is singular or ill-conditioned \
             (condition {:.3e}, {} covering nodes): too few neighbours for a linear basis",
            self.point.x, self.point.y, self.point.z, self.condition, self.covering_nodes
        )
    }
}

/// The scaled linear basis `H(r) = [1, r / a]`.
#[inline]
fn basis(r: DVec3, inv_a: f64) -> DVec4 {
    DVec4::new(1.0, r.x * inv_a, r.y * inv_a, r.z * inv_a)
}

/// `h h^T * w` as a matrix.
#[inline]
fn outer(h: DVec4, w: f64) -> DMat4 {
    let hw = h * w;
    DMat4::from_cols(hw * h.x, hw * h.y, hw * h.z, hw * h.w)
}

/// 1-norm of a 4×4 matrix.
fn norm1(m: &DMat4) -> f64 {
    [m.x_axis, m.y_axis, m.z_axis, m.w_axis]
        .iter()
        .map(|c| c.abs().element_sum())
        .fold(0.0, f64::max)
}

/// Invert the moment matrix, refusing singular or ill-conditioned ones.
fn invert(m: &DMat4, point: DVec3, covering_nodes: usize) -> Result<DMat4, SingularMoment> {
    let det = m.determinant();
    let fail = |condition| SingularMoment {
        point,
        covering_nodes,
        condition,
    };
    if covering_nodes < 4 || det.abs() <= f64::MIN_POSITIVE || !det.is_finite() {
        return Err(fail(f64::INFINITY));
    }
    let inv = m.inverse();
    let condition = norm1(m) * norm1(&inv);
    if !(condition <= MAX_CONDITION) {
        return Err(fail(condition));
    }
    Ok(inv)
}

/// Shape-function values `Psi_I(x)` of the candidate nodes `nodes` (global indices into
/// `positions`), written to `values` aligned with `nodes` (zero outside the support).
pub fn values(
    x: DVec3,
    nodes: &[u32],
    positions: &[DVec3],
    kernel: &Kernel,
    values: &mut [f64],
) -> Result<(), SingularMoment> {
    let inv_a = 1.0 / kernel.radius;
    let mut m = DMat4::ZERO;
    let mut covering = 0;
    for (k, &j) in nodes.iter().enumerate() {
        let r = x - positions[j as usize];
        let phi = kernel.value(r);
        values[k] = phi;
        if phi > 0.0 {
            covering += 1;
            m += outer(basis(r, inv_a), phi);
        }
    }
    let b = invert(&m, x, covering)?.x_axis;
    for (k, &j) in nodes.iter().enumerate() {
        if values[k] > 0.0 {
            values[k] *= b.dot(basis(x - positions[j as usize], inv_a));
        }
    }
    Ok(())
}

/// Shape-function values and direct gradients `grad Psi_I(x)` of the candidate nodes, aligned
/// with `nodes`.
pub fn values_and_gradients(
    x: DVec3,
    nodes: &[u32],
    positions: &[DVec3],
    kernel: &Kernel,
    values: &mut [f64],
    gradients: &mut [DVec3],
) -> Result<(), SingularMoment> {
    let inv_a = 1.0 / kernel.radius;
    let dh = [
        DVec4::new(0.0, inv_a, 0.0, 0.0),
        DVec4::new(0.0, 0.0, inv_a, 0.0),
        DVec4::new(0.0, 0.0, 0.0, inv_a),
    ];
    let mut m = DMat4::ZERO;
    let mut dm = [DMat4::ZERO; 3];
    let mut covering = 0;
    for (k, &j) in nodes.iter().enumerate() {
        let r = x - positions[j as usize];
        let s = kernel.sample(r);
        values[k] = s.value;
        gradients[k] = s.gradient;
        if s.value > 0.0 {
            covering += 1;
            let h = basis(r, inv_a);
            m += outer(h, s.value);
            for d in 0..3 {
                // d_d (H H^T phi) = (dH H^T + H dH^T) phi + H H^T d_d phi
                let a = h * s.value;
                let sym = DMat4::from_cols(
                    dh[d] * a.x + a * dh[d].x,
                    dh[d] * a.y + a * dh[d].y,
                    dh[d] * a.z + a * dh[d].z,
                    dh[d] * a.w + a * dh[d].w,
                );
                dm[d] += sym + outer(h, s.gradient[d]);
            }
        }
    }
    let inv = invert(&m, x, covering)?;
    let b = inv.x_axis;
    let db = [
        -(inv * (dm[0] * b)),
        -(inv * (dm[1] * b)),
        -(inv * (dm[2] * b)),
    ];
    for (k, &j) in nodes.iter().enumerate() {
        let phi = values[k];
        if phi <= 0.0 {
            values[k] = 0.0;
            gradients[k] = DVec3::ZERO;
            continue;
        }
        let h = basis(x - positions[j as usize], inv_a);
        let bh = b.dot(h);
        let dphi = gradients[k];
        gradients[k] = DVec3::new(
            db[0].dot(h) * phi + b.dot(dh[0]) * phi + bh * dphi.x,
            db[1].dot(h) * phi + b.dot(dh[1]) * phi + bh * dphi.y,
            db[2].dot(h) * phi + b.dot(dh[2]) * phi + bh * dphi.z,
        );
        values[k] = bh * phi;
    }
    Ok(())
}
