//! Stabilised non-conforming nodal integration (SNNI; Chen et al. 2001, 2013; seed eq. 55):
//! the gradient at node `L` is the average over a nodal cell `Omega_L`, turned into a
//! surface integral by the divergence theorem,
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
use crate::scenario::UnresolvedBasis;
use crate::shape::{self, Hessian, Separations, SingularMoment};

/// Search radius covering all six face points: `a + s_max / 2`.
pub fn search_radius(kernel_radius: f64, max_cell: f64) -> f64 {
    kernel_radius + 0.5 * max_cell
}

/// Smoothed gradients `grad~Psi_I(x_L)` for the nodes of the row of node `L` (`node`, with
/// its current volume), written to `gradients`; `separations` and `values` are scratch.
///
/// With `second` given, also the second differences across the cell,
/// `c_Ik = [Psi_I(x_L + s/2 e_k) + Psi_I(x_L - s/2 e_k) - 2 Psi_I(x_L)] / s`, as the diagonal
/// of `second` (the MSNNI sub-cell operator, see [`super::msnni`]).
///
/// Returns whether any of the points fell back to the constant basis (`unresolved`).
#[inline(always)]
pub fn node_gradients(
    node: &NodeOperands,
    unresolved: UnresolvedBasis,
    separations: &mut Separations,
    values: &mut Vec<f64>,
    gradients: &mut [DVec3],
    mut second: Option<&mut [Hessian]>,
) -> Result<bool, SingularMoment> {
    let s = node.volume.cbrt();
    separations.fill(node.x, node.row, node.positions);
    gradients.fill(DVec3::ZERO);
    values.resize(separations.padded_len(), 0.0);
    let n = node.row.len();
    let (sx, sy, sz) = (
        &separations.x[..n],
        &separations.y[..n],
        &separations.z[..n],
    );
    let mut cell = CellPoints {
        node,
        separations,
        unresolved,
        constant_basis: false,
    };
    if let Some(second) = second.as_deref_mut() {
        // The centre value enters each axis' second difference twice, with weight -1/s.
        let c = cell.correction(DVec3::ZERO, values)?;
        for k in 0..n {
            let centre = -2.0 / s * values[k] * c.factor(sx[k], sy[k], sz[k]);
            second[k] = [centre, centre, centre, 0.0, 0.0, 0.0];
        }
    }
    for (d, axis) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
        for sign in [1.0, -1.0] {
            let offset = axis * (0.5 * s * sign);
            let c = cell.correction(offset, values)?;
            // n_f A_f / V_L = ±e_axis / s; Psi_I(x_f) = phi_I c(r_I).
            let weight = axis * (sign / s);
            match second.as_deref_mut() {
                None => {
                    for k in 0..n {
                        gradients[k] += weight * (values[k] * c.factor(sx[k], sy[k], sz[k]));
                    }
                }
                Some(second) => {
                    for k in 0..n {
                        let psi = values[k] * c.factor(sx[k], sy[k], sz[k]);
                        gradients[k] += weight * psi;
                        second[k][d] += psi / s;
                    }
                }
            }
        }
    }
    Ok(cell.constant_basis)
}

/// The points of node `L`'s cell: the RK correction at `x_L + offset`, noting any fall-back
/// to the constant basis. (A method, not a closure, so that it is inlined into the AVX2
/// build of [`super::node_operator`]; a closure is compiled on its own, without it.)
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
}
