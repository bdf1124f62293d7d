//! Stabilised non-conforming nodal integration (SNNI; Chen et al. 2001, 2013; Chen,
//! Hillman & Chi 2017, eq. 55): the gradient at node `L` is the average over a nodal cell
//! `Omega_L`, turned into a surface integral by the divergence theorem,
//!
//! ```text
//! grad~Psi_I(x_L) = 1/V_L int_{dOmega_L} Psi_I n dA  ≈  1/V_L sum_faces Psi_I(x_f) n_f A_f .
//! ```
//!
//! The cell is an axis-aligned cube of the node's current volume `V_L` (edge
//! `s = V_L^(1/3)`) centred on the node, with one quadrature point at the centre of each
//! face: `d_k Psi_I ≈ [Psi_I(x_L + s/2 e_k) - Psi_I(x_L - s/2 e_k)] / s`, a central difference
//! of shape-function values across the cell. No shape-function derivative is needed.
//! The cells of neighbouring nodes do not tile the body exactly (hence "non-conforming").

use glam::DVec3;

use super::NodeOperands;
use crate::shape::UnresolvedBasis;
use crate::shape::{self, Hessian, Separations, SingularMoment};

/// The six face points of the cell: axis and side, `x_L ± s/2 e_k`, in the order their
/// terms are summed.
const FACES: [(DVec3, f64); 6] = [
    (DVec3::X, 1.0),
    (DVec3::X, -1.0),
    (DVec3::Y, 1.0),
    (DVec3::Y, -1.0),
    (DVec3::Z, 1.0),
    (DVec3::Z, -1.0),
];

/// The cell's twelve edge midpoints `x_L + s/2 (a e_k + b e_j)` that MSNNI's half-cells need
/// ([`super::msnni`]): for the axis pairs `(k, j)` of the off-diagonal entries of a
/// [`Hessian`] (`xy`, `yz`, `zx`), the four signs `(a, b)` in this order.
const EDGES: [(usize, usize); 3] = [(0, 1), (1, 2), (0, 2)];
const EDGE_SIGNS: [(f64, f64); 4] = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)];

/// Search radius covering all six face points: `a + s_max / 2`.
pub fn search_radius(kernel_radius: f64, max_cell: f64) -> f64 {
    kernel_radius + 0.5 * max_cell
}

/// Smoothed gradients `grad~Psi_I(x_L)` for the nodes of the row of node `L` (`node`, with
/// its current volume), written to `gradients`; `separations` and `values` are scratch.
///
/// With `second` given, also MSNNI's half-cell operator ([`super::msnni`]): the second
/// differences across the cell, `[Psi_I(x_L + s/2 e_k) + Psi_I(x_L - s/2 e_k) - 2 Psi_I(x_L)]
/// / s`, on the diagonal of `second`, and the cross differences over the cell's edge
/// midpoints, `[Psi_I(++) - Psi_I(+-) - Psi_I(-+) + Psi_I(--)] / (4 s)`, off it.
///
/// Returns whether any of the points fell back to the constant basis (`unresolved`).
#[inline(always)]
pub fn node_gradients(
    node: &NodeOperands,
    unresolved: UnresolvedBasis,
    separations: &mut Separations,
    values: &mut Vec<f64>,
    gradients: &mut [DVec3],
    second: Option<&mut [Hessian]>,
) -> Result<bool, SingularMoment> {
    let s = node.volume.cbrt();
    separations.fill(node.x, node.row, node.positions);
    let padded = separations.padded_len();
    // One buffer of kernel values per face point, in the order of `FACES`, then, for MSNNI,
    // one for the cell centre and one per edge midpoint, in the order of `EDGES`.
    let points = if second.is_some() {
        FACES.len() + 1 + 4 * EDGES.len()
    } else {
        FACES.len()
    };
    values.resize(points * padded, 0.0);
    let (face_values, rest) = values.split_at_mut(FACES.len() * padded);
    let (centre_values, edge_values) = rest.split_at_mut(padded.min(rest.len()));
    let n = node.row.len();
    let mut cell = CellPoints {
        node,
        separations,
        unresolved,
        constant_basis: false,
    };
    if second.is_some() {
        // The centre value enters each axis' second difference twice, with weight -1/s; each
        // edge midpoint its cross difference once, with weight ±1/(4s).
        cell.scaled_values(DVec3::ZERO, -2.0 / s, centre_values)?;
        let mut edge_buffers = edge_values.chunks_exact_mut(padded);
        for (k, j) in EDGES {
            for (a, b) in EDGE_SIGNS {
                let offset = 0.5 * s * (a * unit(k) + b * unit(j));
                let buffer = edge_buffers.next().expect("one buffer per edge midpoint");
                cell.scaled_values(offset, a * b / (4.0 * s), buffer)?;
            }
        }
    }
    // The face points' corrections, their kernel values left in `face_values`: the product
    // `Psi_I = phi_I c(r_I)` is formed in the loop below, where the differences need it.
    let mut corrections = [shape::Correction::default(); 6];
    for (((axis, sign), values), correction) in FACES
        .into_iter()
        .zip(face_values.chunks_exact_mut(padded))
        .zip(&mut corrections)
    {
        *correction = cell.correction(axis * (0.5 * s * sign), values)?;
    }
    let constant_basis = cell.constant_basis;
    let faces = FaceValues {
        kernel: [0, 1, 2, 3, 4, 5].map(|f| &face_values[f * padded..][..n]),
        corrections,
        separations,
    };
    let (plus, minus) = (1.0 / s, -1.0 / s);
    match second {
        None => {
            for (k, g) in gradients[..n].iter_mut().enumerate() {
                *g = face_gradient(&faces.at(k), plus, minus);
            }
        }
        Some(second) => {
            let second_difference = |centre: f64, p: f64, m: f64| (centre + p / s) + m / s;
            let edge = |e: usize| {
                let value = |q: usize| &edge_values[(4 * e + q) * padded..][..n];
                [value(0), value(1), value(2), value(3)]
            };
            let (exy, eyz, ezx) = (edge(0), edge(1), edge(2));
            let cross = |e: &[&[f64]; 4], k: usize| ((e[0][k] + e[1][k]) + e[2][k]) + e[3][k];
            for (k, (g, h)) in gradients[..n].iter_mut().zip(&mut second[..n]).enumerate() {
                let f = faces.at(k);
                *g = face_gradient(&f, plus, minus);
                let c = centre_values[k];
                *h = [
                    second_difference(c, f[0], f[1]),
                    second_difference(c, f[2], f[3]),
                    second_difference(c, f[4], f[5]),
                    cross(&exy, k),
                    cross(&eyz, k),
                    cross(&ezx, k),
                ];
            }
        }
    }
    Ok(constant_basis)
}

/// The unit vector along axis `k`.
#[inline(always)]
fn unit(k: usize) -> DVec3 {
    match k {
        0 => DVec3::X,
        1 => DVec3::Y,
        _ => DVec3::Z,
    }
}

/// `Psi_I` at the six face points of a cell, from their kernel values and corrections.
struct FaceValues<'a> {
    kernel: [&'a [f64]; 6],
    corrections: [shape::Correction; 6],
    separations: &'a Separations,
}

impl FaceValues<'_> {
    /// `Psi_k = phi_k c(r_k)` at the six face points, in the order of `FACES`.
    #[inline(always)]
    fn at(&self, k: usize) -> [f64; 6] {
        let s = self.separations;
        let (x, y, z) = (s.x[k], s.y[k], s.z[k]);
        let psi = |f: usize| self.kernel[f][k] * self.corrections[f].factor(x, y, z);
        [psi(0), psi(1), psi(2), psi(3), psi(4), psi(5)]
    }
}

/// The smoothed gradient from the six face values `f` (in the order of `FACES`): with
/// `n_f A_f / V_L = ±e_axis / s`, each component is `0 + psi(+) / s - psi(-) / s`, its two
/// faces' terms in the order of `FACES` (the other faces add nothing to it); `plus = 1 / s`,
/// `minus = -1 / s`.
#[inline(always)]
fn face_gradient(f: &[f64; 6], plus: f64, minus: f64) -> DVec3 {
    let difference = |p: f64, m: f64| (0.0 + plus * p) + minus * m;
    DVec3::new(
        difference(f[0], f[1]),
        difference(f[2], f[3]),
        difference(f[4], f[5]),
    )
}

/// The points of node `L`'s cell: the RK correction at `x_L + offset`, noting any fall-back
/// to the constant basis. (A method, not a closure, so that it is inlined into the wider
/// builds of [`super::node_operator`]; a closure that is not inlined is compiled on its own,
/// without their features.)
struct CellPoints<'a> {
    node: &'a NodeOperands<'a>,
    separations: &'a Separations,
    unresolved: UnresolvedBasis,
    constant_basis: bool,
}

impl CellPoints<'_> {
    #[inline(always)]
    fn correction(
        &mut self,
        offset: DVec3,
        values: &mut [f64],
    ) -> Result<shape::Correction, SingularMoment> {
        let c = shape::correction_at_offset(
            self.node.x + offset,
            offset,
            self.separations,
            self.node.kernel,
            self.unresolved,
            values,
        )?;
        self.constant_basis |= c.constant_basis;
        Ok(c)
    }

    /// `scale Psi_I(x_L + offset) = scale phi_I c(r_I)` for the row's nodes, written over
    /// the kernel values in `values`.
    #[inline(always)]
    fn scaled_values(
        &mut self,
        offset: DVec3,
        scale: f64,
        values: &mut [f64],
    ) -> Result<(), SingularMoment> {
        let c = self.correction(offset, values)?;
        let n = self.node.row.len();
        let s = self.separations;
        let (sx, sy, sz) = (&s.x[..n], &s.y[..n], &s.z[..n]);
        for k in 0..n {
            values[k] = scale * values[k] * c.factor(sx[k], sy[k], sz[k]);
        }
        Ok(())
    }
}
