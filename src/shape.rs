//! Semi-Lagrangian reproducing-kernel shape functions with a linear basis (Chen, Hillman &
//! Chi 2017, eqs. 111–114; Chen et al. 1996), and implicit gradients with a
//! quadratic basis ([`implicit_gradients_at`], Chen et al. 2017, eq. 35).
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
//!
//! Where the neighbours of a point do not resolve the linear basis (fewer than four cover
//! it, they are coplanar, or the condition number of `M` passes a limit) the functions are
//! refused, or, with [`UnresolvedBasis::ConstantBasis`] (the smoothed schemes' values only),
//! built on the constant basis `H = [1]`: Shepard functions `Psi_I = phi_I / sum_J phi_J`
//! (Shepard 1968), which reproduce constants, so a rigid translation still strains nothing.

use glam::{DMat4, DVec3, DVec4};

use crate::kernel::Kernel;
use serde::{Deserialize, Serialize};

use crate::kernel::KernelKind;

/// Basis of the RK correction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Basis {
    /// `H = [1, x, y, z]`.
    Linear,
}

/// What the RK shape functions do at a point whose moment matrix no longer resolves the
/// linear basis: singular (fewer than four covering nodes, or all of them coplanar) or with a
/// 1-norm condition number past a limit. The initial configuration is always held to
/// [`UnresolvedBasis::Refuse`]: there, an unresolved point means a support too small for
/// the lattice, not a separation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum UnresolvedBasis {
    /// Stop the run with an error naming the node, past the condition number
    /// [`crate::shape::MAX_CONDITION`].
    #[default]
    Refuse,
    /// Use the constant basis there (Shepard functions `Psi_I = phi_I / sum_J phi_J`, which
    /// still form a partition of unity, so a rigid translation strains nothing), past the
    /// condition number `max_condition`; a point that no support covers gets no function.
    /// This is how material separates: a node whose neighbours have moved beyond its
    /// support keeps only a constant approximation, and a node left alone is a free
    /// particle. Near-singular linear bases are what fling the nodes of a torn sheet off;
    /// `max_condition` of about 1e3 is what the perforation scenario needs (a corner of a
    /// regular lattice reaches about 1.7e3, so it, too, falls back there). Smoothed
    /// schemes only (not `Dni`, whose direct gradients have no constant-basis form here).
    ConstantBasis {
        /// Largest 1-norm condition number of the moment matrix at which the linear basis
        /// is kept (> 1).
        max_condition: f64,
    },
}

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
    /// Number of basis terms: 4 for the linear basis, 10 for the quadratic basis of the
    /// implicit gradients.
    pub basis_terms: usize,
}

impl std::fmt::Display for SingularMoment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "moment matrix at ({:.6e}, {:.6e}, {:.6e}) is singular or ill-conditioned \
             (condition {:.3e}, {} covering nodes): too few neighbours for a {} basis",
            self.point.x,
            self.point.y,
            self.point.z,
            self.condition,
            self.covering_nodes,
            if self.basis_terms == 4 {
                "linear"
            } else {
                "quadratic (implicit-gradient)"
            }
        )
    }
}

/// 1-norm of a 4×4 matrix.
fn norm1(m: &DMat4) -> f64 {
    [m.x_axis, m.y_axis, m.z_axis, m.w_axis]
        .iter()
        .map(|c| c.abs().element_sum())
        .fold(0.0, f64::max)
}

/// Invert the moment matrix, refusing singular ones and those whose condition number passes
/// `max_condition`.
fn invert(
    m: &DMat4,
    point: DVec3,
    covering_nodes: usize,
    max_condition: f64,
) -> Result<DMat4, SingularMoment> {
    let fail = |condition| SingularMoment {
        point,
        covering_nodes,
        condition,
        basis_terms: 4,
    };
    if covering_nodes < 4 {
        return Err(fail(f64::INFINITY));
    }
    // A singular matrix has no finite inverse: no separate determinant is needed to refuse
    // it.
    let inv = m.inverse();
    let condition = norm1(m) * norm1(&inv);
    if !inv.is_finite() || !condition.is_finite() {
        return Err(fail(f64::INFINITY));
    }
    if condition > max_condition {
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
    let mut separations = Separations::default();
    separations.fill(x, nodes, positions);
    let mut padded = vec![0.0; separations.padded_len()];
    values_at_offset(
        x,
        DVec3::ZERO,
        &separations,
        kernel,
        UnresolvedBasis::Refuse,
        &mut padded,
    )?;
    values[..nodes.len()].copy_from_slice(&padded[..nodes.len()]);
    Ok(())
}

/// Width of the independent partial sums in the moment-matrix loop; rows of separations are
/// padded to a multiple of it.
pub const LANES: usize = 8;

/// Separation given to padding entries: far outside any support, so their kernel value is
/// exactly zero, yet small enough that its square stays finite.
const FAR: f64 = 1e100;

/// Separations `x_0 - x_k` of candidate nodes from a reference point `x_0`, stored as
/// struct-of-arrays so that the shape-function loops vectorise, padded to a multiple of
/// [`LANES`] with far-away entries (kernel value zero).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Separations {
    /// Number of real (unpadded) entries.
    pub len: usize,
    /// x components (m).
    pub x: Vec<f64>,
    /// y components (m).
    pub y: Vec<f64>,
    /// z components (m).
    pub z: Vec<f64>,
}

impl Separations {
    /// Fill with `x0 - positions[j]` for `j` in `nodes`.
    pub fn fill(&mut self, x0: DVec3, nodes: &[u32], positions: &[DVec3]) {
        self.len = nodes.len();
        let padded = self.padded_len();
        // Sized first and written by index: pushing would test the capacity per entry.
        for component in [&mut self.x, &mut self.y, &mut self.z] {
            component.resize(padded, FAR);
            component[nodes.len()..].fill(FAR);
        }
        let (xs, ys, zs) = (&mut self.x[..], &mut self.y[..], &mut self.z[..]);
        for (((x, y), z), &j) in xs
            .iter_mut()
            .zip(ys.iter_mut())
            .zip(zs.iter_mut())
            .zip(nodes)
        {
            let r = x0 - positions[j as usize];
            (*x, *y, *z) = (r.x, r.y, r.z);
        }
    }

    /// Length of the padded arrays (and of the value buffers the evaluation routines take).
    pub fn padded_len(&self) -> usize {
        self.len.div_ceil(LANES) * LANES
    }
}

/// The RK correction at one evaluation point: `Psi_k = phi_k (constant + linear . r_k)` with
/// `phi_k` the kernel value and `r_k` the separation of node `k` from the reference point
/// (`b = M^-1 H(0)` of the module docs, with the offset and the basis scaling folded in).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Correction {
    /// Constant part.
    pub constant: f64,
    /// Coefficient of the separation (1/m).
    pub linear: DVec3,
    /// Whether the point fell back to the constant basis ([`UnresolvedBasis::ConstantBasis`]):
    /// then `linear` is zero and `constant = 1 / sum_k phi_k` (zero where no support covers
    /// the point).
    pub constant_basis: bool,
}

impl Correction {
    /// `Psi_k / phi_k` for separation `(rx, ry, rz)`.
    #[inline(always)]
    pub fn factor(&self, rx: f64, ry: f64, rz: f64) -> f64 {
        self.constant + self.linear.x * rx + self.linear.y * ry + self.linear.z * rz
    }
}

/// Shape-function values at `x = x_0 + offset` from the separations `x_0 - x_k` of the
/// candidate nodes from a reference point `x_0` (the node whose smoothing cell is being
/// integrated). Evaluating several points about one node this way reads the node positions
/// once. `x` is only used to name the point in an error. `values` must hold
/// [`Separations::padded_len`] entries. `unresolved` says what to do where the neighbours
/// do not resolve the linear basis.
#[inline]
pub fn values_at_offset(
    x: DVec3,
    offset: DVec3,
    separations: &Separations,
    kernel: &Kernel,
    unresolved: UnresolvedBasis,
    values: &mut [f64],
) -> Result<(), SingularMoment> {
    let c = correction_at_offset(x, offset, separations, kernel, unresolved, values)?;
    let n = values.len();
    let (sx, sy, sz) = (
        &separations.x[..n],
        &separations.y[..n],
        &separations.z[..n],
    );
    for k in 0..n {
        values[k] *= c.factor(sx[k], sy[k], sz[k]);
    }
    Ok(())
}

/// Kernel values `phi_k` at `x = x_0 + offset` (written to `kernel_values`, which must hold
/// [`Separations::padded_len`] entries; padding entries get zero) and the RK
/// correction there, from the separations `x_0 - x_k`: the moment-matrix work of
/// [`values_at_offset`] without the final product, for callers that fold that product into
/// their own loop.
#[inline(always)]
pub fn correction_at_offset(
    x: DVec3,
    offset: DVec3,
    separations: &Separations,
    kernel: &Kernel,
    unresolved: UnresolvedBasis,
    kernel_values: &mut [f64],
) -> Result<Correction, SingularMoment> {
    match kernel.kind {
        KernelKind::CubicBSpline => correction_at_offset_with(
            |z| Kernel::profile(KernelKind::CubicBSpline, z).0,
            x,
            offset,
            separations,
            kernel.radius,
            unresolved,
            kernel_values,
        ),
        KernelKind::QuarticBSpline => correction_at_offset_with(
            |z| Kernel::profile(KernelKind::QuarticBSpline, z).0,
            x,
            offset,
            separations,
            kernel.radius,
            unresolved,
            kernel_values,
        ),
    }
}

/// The lane chunk of separations from `base`, scaled, `u = (x_0 - x_k + offset) / a`, and
/// the kernel values there; `None` when the whole chunk lies outside the support. Rows are
/// sorted by node index, so a chunk is a spatially compact run of nodes and often lies
/// wholly outside: it then adds nothing.
#[inline(always)]
fn lane_kernel_values(
    profile: &impl Fn(f64) -> f64,
    separations: &Separations,
    base: usize,
    offset: DVec3,
    inv_a: f64,
) -> Option<([[f64; LANES]; 3], [f64; LANES])> {
    // One bounds check per chunk: indexing `x[base + l]` would check each lane and load
    // the lanes one by one.
    let chunk = |c: &[f64]| -> [f64; LANES] {
        c[base..base + LANES]
            .try_into()
            .expect("a lane chunk of the padded arrays")
    };
    let (sx, sy, sz) = (
        chunk(&separations.x),
        chunk(&separations.y),
        chunk(&separations.z),
    );
    let mut u = [0.0; LANES];
    let mut v = [0.0; LANES];
    let mut w = [0.0; LANES];
    for l in 0..LANES {
        u[l] = (sx[l] + offset.x) * inv_a;
        v[l] = (sy[l] + offset.y) * inv_a;
        w[l] = (sz[l] + offset.z) * inv_a;
    }
    let mut z2 = [0.0; LANES];
    for l in 0..LANES {
        z2[l] = u[l] * u[l] + v[l] * v[l] + w[l] * w[l];
    }
    if z2.iter().all(|&z| z >= 1.0) {
        return None;
    }
    let mut phi = [0.0; LANES];
    for l in 0..LANES {
        phi[l] = profile(z2[l].sqrt());
    }
    Some(([u, v, w], phi))
}

/// [`correction_at_offset`] for one kernel profile `w(z)`, monomorphised so that the loop is
/// branch-free (nodes outside the support get `w = 0` and add nothing).
#[inline(always)]
fn correction_at_offset_with(
    profile: impl Fn(f64) -> f64,
    x: DVec3,
    offset: DVec3,
    separations: &Separations,
    radius: f64,
    unresolved: UnresolvedBasis,
    values: &mut [f64],
) -> Result<Correction, SingularMoment> {
    let inv_a = 1.0 / radius;
    let n = separations.padded_len();
    let values = &mut values[..n];
    // The ten distinct entries of the symmetric moment matrix in the scaled basis, summed in
    // `LANES` independent partial sums so that the loop vectorises without reassociating
    // floating-point additions (the order of each partial sum is fixed).
    let mut sums = [[0.0f64; LANES]; 10];
    let mut covering = [0usize; LANES];
    for base in (0..n).step_by(LANES) {
        let Some(([u, v, w], phi)) = lane_kernel_values(&profile, separations, base, offset, inv_a)
        else {
            values[base..base + LANES].fill(0.0);
            continue;
        };
        for l in 0..LANES {
            let (pu, pv, pw) = (phi[l] * u[l], phi[l] * v[l], phi[l] * w[l]);
            sums[0][l] += phi[l];
            sums[1][l] += pu;
            sums[2][l] += pv;
            sums[3][l] += pw;
            sums[4][l] += pu * u[l];
            sums[5][l] += pu * v[l];
            sums[6][l] += pu * w[l];
            sums[7][l] += pv * v[l];
            sums[8][l] += pv * w[l];
            sums[9][l] += pw * w[l];
            covering[l] += (phi[l] > 0.0) as usize;
        }
        values[base..base + LANES].copy_from_slice(&phi);
    }
    let total = |i: usize| sums[i].iter().sum::<f64>();
    let covering: usize = covering.iter().sum();
    let (m00, m01, m02, m03, m11) = (total(0), total(1), total(2), total(3), total(4));
    let (m12, m13, m22, m23, m33) = (total(5), total(6), total(7), total(8), total(9));
    let m = DMat4::from_cols(
        DVec4::new(m00, m01, m02, m03),
        DVec4::new(m01, m11, m12, m13),
        DVec4::new(m02, m12, m22, m23),
        DVec4::new(m03, m13, m23, m33),
    );
    let max_condition = match unresolved {
        UnresolvedBasis::Refuse => MAX_CONDITION,
        UnresolvedBasis::ConstantBasis { max_condition } => max_condition,
    };
    let inv = match (invert(&m, x, covering, max_condition), unresolved) {
        (Ok(inv), _) => inv,
        (Err(e), UnresolvedBasis::Refuse) => return Err(e),
        // Shepard functions: the constant basis' moment matrix is `m00` alone.
        (Err(_), UnresolvedBasis::ConstantBasis { .. }) => {
            return Ok(Correction {
                constant: if m00 > 0.0 { 1.0 / m00 } else { 0.0 },
                linear: DVec3::ZERO,
                constant_basis: true,
            })
        }
    };
    let b = inv.x_axis * DVec4::new(1.0, inv_a, inv_a, inv_a);
    Ok(Correction {
        constant: b.x + b.y * offset.x + b.z * offset.y + b.w * offset.z,
        linear: DVec3::new(b.y, b.z, b.w),
        constant_basis: false,
    })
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
    let mut separations = Separations::default();
    separations.fill(x, nodes, positions);
    let mut padded = vec![0.0; separations.padded_len()];
    values_and_gradients_at(x, &separations, kernel, &mut padded, gradients)?;
    values[..nodes.len()].copy_from_slice(&padded[..nodes.len()]);
    Ok(())
}

/// [`values_and_gradients`] at the reference point `x` of `separations` (`x - x_k`); `values`
/// must hold [`Separations::padded_len`] entries, `gradients` one per real entry.
///
/// With the scaled basis `H = [1, u]`, `u = (x - x_I)/a`, and `d_d H = e_{d+1} / a`, the
/// moment-matrix derivative is
/// `d_d M = (e_{d+1} m_0^T + m_0 e_{d+1}^T) / a + sum H H^T d_d phi` with `m_0 = sum H phi`
/// the first column of `M`, so only the kernel-derivative sums need accumulating.
#[inline(always)]
pub fn values_and_gradients_at(
    x: DVec3,
    separations: &Separations,
    kernel: &Kernel,
    values: &mut [f64],
    gradients: &mut [DVec3],
) -> Result<(), SingularMoment> {
    match kernel.kind {
        KernelKind::CubicBSpline => gradients_with(
            |z| Kernel::profile(KernelKind::CubicBSpline, z),
            x,
            separations,
            kernel.radius,
            values,
            gradients,
        ),
        KernelKind::QuarticBSpline => gradients_with(
            |z| Kernel::profile(KernelKind::QuarticBSpline, z),
            x,
            separations,
            kernel.radius,
            values,
            gradients,
        ),
    }
}

/// The ten distinct entries of a symmetric 4×4 matrix in the order
/// `00, 01, 02, 03, 11, 12, 13, 22, 23, 33`, as a matrix.
fn symmetric(e: &[f64; 10]) -> DMat4 {
    DMat4::from_cols(
        DVec4::new(e[0], e[1], e[2], e[3]),
        DVec4::new(e[1], e[4], e[5], e[6]),
        DVec4::new(e[2], e[5], e[7], e[8]),
        DVec4::new(e[3], e[6], e[8], e[9]),
    )
}

/// [`values_and_gradients_at`] for one kernel profile `(w(z), w'(z))`, monomorphised and
/// summed in lanes like [`correction_at_offset`].
#[inline(always)]
fn gradients_with(
    profile: impl Fn(f64) -> (f64, f64),
    x: DVec3,
    separations: &Separations,
    radius: f64,
    values: &mut [f64],
    gradients: &mut [DVec3],
) -> Result<(), SingularMoment> {
    let inv_a = 1.0 / radius;
    let n = separations.padded_len();
    let (sx, sy, sz) = (&separations.x, &separations.y, &separations.z);
    // Kernel value and `g = w'(z) / (z a)`, so that `d_d phi = g u_d`. (A function, not a
    // closure, so that it is inlined into the wider builds of the node operator.)
    #[inline(always)]
    fn kernel_sample(
        profile: &impl Fn(f64) -> (f64, f64),
        r: DVec3,
        radius: f64,
        inv_a: f64,
    ) -> (DVec3, f64, f64) {
        let u = r * inv_a;
        let z = u.length();
        let (w, dw) = profile(z);
        let g = if z > 0.0 { dw / (z * radius) } else { 0.0 };
        (u, w, g)
    }
    // sums[0]: M = sum H H^T phi; sums[1 + d]: sum H H^T d_d phi.
    let mut sums = [[[0.0f64; LANES]; 10]; 4];
    let mut covering = 0usize;
    for base in (0..n).step_by(LANES) {
        // One bounds check per chunk (as in `lane_kernel_values`).
        let chunk = |c: &[f64]| -> [f64; LANES] {
            c[base..base + LANES]
                .try_into()
                .expect("a lane chunk of the padded arrays")
        };
        let (cx, cy, cz) = (chunk(sx), chunk(sy), chunk(sz));
        let chunk_values: &mut [f64; LANES] = (&mut values[base..base + LANES])
            .try_into()
            .expect("a lane chunk of the padded values");
        for l in 0..LANES {
            let (u, phi, g) =
                kernel_sample(&profile, DVec3::new(cx[l], cy[l], cz[l]), radius, inv_a);
            chunk_values[l] = phi;
            covering += (phi > 0.0) as usize;
            let mono = [
                1.0,
                u.x,
                u.y,
                u.z,
                u.x * u.x,
                u.x * u.y,
                u.x * u.z,
                u.y * u.y,
                u.y * u.z,
                u.z * u.z,
            ];
            let weights = [phi, g * u.x, g * u.y, g * u.z];
            for (sum, weight) in sums.iter_mut().zip(weights) {
                for (entry, m) in sum.iter_mut().zip(mono) {
                    entry[l] += weight * m;
                }
            }
        }
    }
    let total =
        |s: &[[f64; LANES]; 10]| -> [f64; 10] { std::array::from_fn(|i| s[i].iter().sum()) };
    let m = symmetric(&total(&sums[0]));
    let inv = invert(&m, x, covering, MAX_CONDITION)?;
    let b = inv.x_axis;
    let m0 = m.x_axis;
    let db: [DVec4; 3] = std::array::from_fn(|d| {
        let mut e = DVec4::ZERO;
        e[d + 1] = inv_a;
        let mut dm = symmetric(&total(&sums[d + 1]));
        dm += DMat4::from_cols(m0 * e.x, m0 * e.y, m0 * e.z, m0 * e.w);
        dm += DMat4::from_cols(e * m0.x, e * m0.y, e * m0.z, e * m0.w);
        -(inv * (dm * b))
    });
    let b_scaled = DVec3::new(b.y, b.z, b.w) * inv_a;
    for (k, gradient) in gradients.iter_mut().enumerate().take(separations.len) {
        let (u, phi, g) = kernel_sample(&profile, DVec3::new(sx[k], sy[k], sz[k]), radius, inv_a);
        let h = DVec4::new(1.0, u.x, u.y, u.z);
        let bh = b.dot(h);
        *gradient = DVec3::new(db[0].dot(h), db[1].dot(h), db[2].dot(h)) * phi
            + b_scaled * phi
            + u * (bh * g);
        values[k] = bh * phi;
    }
    Ok(())
}

/// Number of terms of the quadratic basis.
const QUADRATIC_TERMS: usize = 10;

/// Entries of the symmetric second-derivative operator, in the order `xx, yy, zz, xy, yz, zx`.
pub type Hessian = [f64; 6];

/// Implicit-gradient RK functions for the second derivatives at the reference point `x` of
/// `separations` (`x - x_k`), with a quadratic basis (Chen et al. 2017, eq. 35; Chen et al.
/// 2004, Hillman & Chen 2016): weights `Psi_I^{∇α}(x)` with `sum_I Psi_I^{∇α}(x) p(x_I) =
/// D^α p(x)` for every polynomial `p` of degree two and every second derivative `α`,
/// written to `second[k]` ([`Hessian`] order) for every real entry `k`. `kernel_values` is
/// scratch.
///
/// With `Q(u) = [1, u_x, u_y, u_z, u_x²/2, u_y²/2, u_z²/2, u_x u_y, u_y u_z, u_z u_x]`,
/// `u = (x_I - x) / a`, Taylor's theorem gives `p(x_I) = sum_β a^|β| Q_β(u_I) D^β p(x)`, so
/// `Psi_I^{∇α} = a^-2 (M^-1 e_α) . Q(u_I) phi_I` with `M = sum_I Q Q^T phi_I`. Only the
/// moment matrix at `x` is formed: no derivative of it, and no derivative of the kernel.
#[inline(always)]
pub fn implicit_gradients_at(
    x: DVec3,
    separations: &Separations,
    kernel: &Kernel,
    kernel_values: &mut Vec<f64>,
    second: &mut [Hessian],
) -> Result<(), SingularMoment> {
    match kernel.kind {
        KernelKind::CubicBSpline => implicit_gradients_with(
            |z| Kernel::profile(KernelKind::CubicBSpline, z).0,
            x,
            separations,
            kernel.radius,
            kernel_values,
            second,
        ),
        KernelKind::QuarticBSpline => implicit_gradients_with(
            |z| Kernel::profile(KernelKind::QuarticBSpline, z).0,
            x,
            separations,
            kernel.radius,
            kernel_values,
            second,
        ),
    }
}

/// The quadratic monomials `Q(u)` of [`implicit_gradients_at`].
#[inline(always)]
fn quadratic_basis(u: f64, v: f64, w: f64) -> [f64; QUADRATIC_TERMS] {
    [
        1.0,
        u,
        v,
        w,
        0.5 * u * u,
        0.5 * v * v,
        0.5 * w * w,
        u * v,
        v * w,
        w * u,
    ]
}

/// [`implicit_gradients_at`] for one kernel profile, monomorphised.
#[inline(always)]
fn implicit_gradients_with(
    profile: impl Fn(f64) -> f64,
    x: DVec3,
    separations: &Separations,
    radius: f64,
    phi: &mut Vec<f64>,
    second: &mut [Hessian],
) -> Result<(), SingularMoment> {
    const T: usize = QUADRATIC_TERMS;
    let inv_a = 1.0 / radius;
    let n = separations.len;
    let (sx, sy, sz) = (&separations.x, &separations.y, &separations.z);
    // `u = (x_k - x) / a` is minus the stored separation, scaled.
    let basis = |k: usize| quadratic_basis(-sx[k] * inv_a, -sy[k] * inv_a, -sz[k] * inv_a);
    // Kernel values in lanes (vectorised), once; both sums skip the nodes they are zero at.
    phi.clear();
    phi.resize(separations.padded_len(), 0.0);
    for base in (0..n).step_by(LANES) {
        if let Some((_, w)) = lane_kernel_values(&profile, separations, base, DVec3::ZERO, inv_a) {
            phi[base..base + LANES].copy_from_slice(&w);
        }
    }
    let mut m = [[0.0f64; T]; T];
    let mut covering = 0usize;
    for (k, &phi) in phi[..n].iter().enumerate() {
        if phi == 0.0 {
            continue;
        }
        covering += 1;
        let q = basis(k);
        for i in 0..T {
            let qi = q[i] * phi;
            for j in i..T {
                m[i][j] += qi * q[j];
            }
        }
    }
    for i in 1..T {
        let (upper, lower) = m.split_at_mut(i);
        for (j, row) in upper.iter().enumerate() {
            lower[0][j] = row[i];
        }
    }
    let inverse = invert_dense(&m);
    let condition = inverse
        .as_ref()
        .map_or(f64::INFINITY, |inv| norm1_dense(&m) * norm1_dense(inv));
    let (Some(inv), true) = (inverse, covering >= T && condition <= MAX_CONDITION) else {
        return Err(SingularMoment {
            point: x,
            covering_nodes: covering,
            condition,
            basis_terms: T,
        });
    };
    // Columns of M^-1 for the second derivatives (M is symmetric, so rows will do), scaled
    // by a^-2, transposed: `d2[j][m]` multiplies `Q_j` in the weight of derivative `m`, and
    // the six weights are summed in vector lanes, each over `j` in order from -0.0 as
    // `Iterator::sum` does.
    let inv_a2 = inv_a * inv_a;
    let mut d2 = [[0.0f64; LANES]; T];
    for (j, lanes) in d2.iter_mut().enumerate() {
        for (m, lane) in lanes.iter_mut().take(6).enumerate() {
            *lane = inv[4 + m][j] * inv_a2;
        }
    }
    for (k, (s, &phi)) in second.iter_mut().zip(&phi[..n]).enumerate() {
        *s = if phi == 0.0 {
            [0.0; 6]
        } else {
            let q = basis(k);
            let mut sum = [-0.0f64; LANES];
            for (lanes, &qj) in d2.iter().zip(&q) {
                for (total, &b) in sum.iter_mut().zip(lanes) {
                    *total += b * qj;
                }
            }
            [
                sum[0] * phi,
                sum[1] * phi,
                sum[2] * phi,
                sum[3] * phi,
                sum[4] * phi,
                sum[5] * phi,
            ]
        };
    }
    Ok(())
}

/// 1-norm of a dense square matrix.
fn norm1_dense<const T: usize>(m: &[[f64; T]; T]) -> f64 {
    (0..T)
        .map(|j| (0..T).map(|i| m[i][j].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Inverse of a dense square matrix by Gauss–Jordan elimination with partial pivoting, or
/// `None` if a pivot vanishes.
#[inline(always)]
fn invert_dense<const T: usize>(m: &[[f64; T]; T]) -> Option<[[f64; T]; T]> {
    let mut a = *m;
    let mut inv = [[0.0; T]; T];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..T {
        let pivot = (col..T).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= f64::MIN_POSITIVE || a[pivot][col].is_nan() {
            return None;
        }
        a.swap(col, pivot);
        inv.swap(col, pivot);
        let p = 1.0 / a[col][col];
        for j in 0..T {
            a[col][j] *= p;
            inv[col][j] *= p;
        }
        for i in 0..T {
            if i != col {
                let f = a[i][col];
                if f != 0.0 {
                    for j in 0..T {
                        a[i][j] -= f * a[col][j];
                        inv[i][j] -= f * inv[col][j];
                    }
                }
            }
        }
    }
    Some(inv)
}
