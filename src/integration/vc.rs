//! Variationally consistent nodal integration (Chen, Hillman & Rüter 2013; Chen, Hillman &
//! Chi 2017, eqs. 54 and 56). Galerkin exactness for linear fields requires the integration
//! of the test functions to satisfy the discrete divergence theorem for every node `I`,
//!
//! ```text
//! sum_L grad^Psi_I(x_L) V_L = sum_B Psi_I(x_B) n_B A_B ,
//! ```
//!
//! which nodal integration generally violates (DNI always; SNNI once its cells stop tiling
//! the body). The test-function gradients are corrected, the trial gradients left alone (a
//! Petrov–Galerkin form, so the velocity gradient of a linear field stays exact):
//!
//! ```text
//! grad^Psi_I(x_L) + xi_I phi_I(x_L),   xi_I = (b_I - sum_L grad^Psi_I(x_L) V_L) / sum_L phi_I(x_L) V_L
//! ```
//!
//! with `b_I` the boundary sum and `phi_I` node `I`'s kernel, non-negative with `I`'s
//! support, so the correction keeps the operator's sparsity, its denominator is positive
//! (it includes `phi_I(x_I) V_I`), and the constraint holds to round-off for every node.
//! A uniform stress then gives `f_I = sigma b_I`: zero at every node whose support does not
//! reach the boundary, which is the linear patch test.
//!
//! **Boundary points.** [`BoundaryFacets`]: at `t = 0`, every exposed face of a lattice cell
//! ([`crate::geometry::exposed_faces`]) becomes a boundary point of its node, with the face's
//! area vector `a_B = n_B A_B`. The area vectors follow the deformation by Nanson's formula
//! `a = J F^-T a_0`, integrated in rate form `da/dt = tr(L) a - L^T a` with the node's
//! velocity gradient. The point sits half a nodal cell out from its node along the current
//! normal, `x_B = x_L + (s_L / 2) a_B / |a_B|` with `s_L = V_L^(1/3)`: at `t = 0` on the
//! lattice this is exactly the centre of the exposed face of the SNNI cell.
//!
//! **On ranks** ([`super::Spread`]): the sums `b_I` and the moments are cut into chunks by global
//! index, as the internal force is, and every ghost node then takes its owner's `xi_I`, whose
//! sums hold terms from nodes the ghost's rank does not hold.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::{GradientOperator, ShapeFailure, Spread};
use crate::neighbours::{split_rows_mut, NeighbourList};
use crate::particles::{Body, Particles};
use crate::shape::UnresolvedBasis;
use crate::shape::{self, Separations};

/// Boundary points of the VC correction: per point, its node and current area vector.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoundaryFacets {
    /// Global index of the node that carries the point.
    pub node: Vec<u32>,
    /// Current area vector `n_B A_B` (m^2).
    pub area: Vec<DVec3>,
}

impl BoundaryFacets {
    /// Number of boundary points.
    pub fn len(&self) -> usize {
        self.node.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.node.is_empty()
    }

    /// Add the exposed faces of a body's lattice, `(local index, area vector)`, for the body
    /// whose first node is `first`.
    pub fn extend(&mut self, first: usize, faces: &[(usize, DVec3)]) {
        for &(k, a) in faces {
            self.node.push((first + k) as u32);
            self.area.push(a);
        }
    }

    /// The points of `node`: the facets are in ascending node order, as set up (each body's
    /// exposed faces, [`crate::geometry::exposed_faces`], node by node).
    pub fn of_node(&self, node: usize) -> std::ops::Range<usize> {
        let at = |n: usize| self.node.partition_point(|&m| (m as usize) < n);
        at(node)..at(node + 1)
    }

    /// Current position of point `f`: half a nodal cell out from its node along the normal.
    pub fn point(&self, f: usize, particles: &Particles) -> DVec3 {
        let node = self.node[f] as usize;
        let a = self.area[f];
        particles.position[node] + a * (0.5 * particles.volume[node].cbrt() / a.length())
    }

    /// Advance the area vectors over `dt` with the nodes' velocity gradients (Nanson's
    /// formula in rate form, `da/dt = tr(L) a - L^T a`).
    pub fn advance(&mut self, velocity_gradient: &[DMat3], dt: f64) {
        let nodes = &self.node;
        self.area.par_iter_mut().zip(nodes).for_each(|(a, &node)| {
            let l = velocity_gradient[node as usize];
            let tr = l.x_axis.x + l.y_axis.y + l.z_axis.z;
            *a += dt * (tr * *a - l.transpose() * *a);
        });
    }
}

/// Compute the boundary integrals and the corrected test gradients of `op` from its trial
/// gradients; `unresolved` as for the trial gradients. A boundary point of a node without a
/// row (a ghost of the second layer, [`crate::solver::Domain`]) adds nothing.
pub(super) fn correct(
    op: &mut GradientOperator,
    unresolved: UnresolvedBasis,
    particles: &Particles,
    bodies: &[Body],
    neighbours: &NeighbourList,
    facets: &BoundaryFacets,
    spread: &mut dyn Spread,
) -> Result<(), ShapeFailure> {
    let n = particles.len();
    // Shape-function values at each boundary point, over its node's row.
    op.facet_offsets.clear();
    op.facet_offsets.push(0);
    for &node in &facets.node {
        let len = neighbours.row(node as usize).len();
        op.facet_offsets
            .push(op.facet_offsets.last().unwrap() + len);
    }
    op.facet_values
        .resize(*op.facet_offsets.last().unwrap(), 0.0);
    let mut slices = Vec::with_capacity(facets.len());
    let mut rest = op.facet_values.as_mut_slice();
    for f in 0..facets.len() {
        let (head, tail) = rest.split_at_mut(op.facet_offsets[f + 1] - op.facet_offsets[f]);
        slices.push(head);
        rest = tail;
    }
    let facet_values = slices.into_par_iter().enumerate().try_for_each_init(
        || (Separations::default(), Vec::new()),
        |(separations, padded), (f, values)| {
            let node = facets.node[f] as usize;
            let row = neighbours.row(node);
            if row.is_empty() {
                return Ok(());
            }
            let x_node = particles.position[node];
            let x_b = facets.point(f, particles);
            separations.fill(x_node, row, &particles.position);
            padded.resize(separations.padded_len(), 0.0);
            let kernel = &bodies[particles.body[node] as usize].kernel;
            shape::values_at_offset(x_b, x_b - x_node, separations, kernel, unresolved, padded)
                .map_err(|cause| ShapeFailure { node, cause })?;
            values.copy_from_slice(&padded[..row.len()]);
            Ok(())
        },
    );
    if spread.any_failed(facet_values.is_err()) {
        // Failed here or on another rank: the error is this rank's, if any (the stage's
        // vote reports it, crate::solver::Simulation::agree).
        return facet_values;
    }
    // b_I = sum_B Psi_I(x_B) a_B.
    let (values, offsets) = (&op.facet_values, &op.facet_offsets);
    op.boundary_scatter.add(
        n,
        &spread.facet_chunks(facets.len()),
        &mut op.boundary_integral,
        |f, part| {
            let a = facets.area[f];
            let row = neighbours.row(facets.node[f] as usize);
            for (&i, &psi) in row.iter().zip(&values[offsets[f]..offsets[f + 1]]) {
                part[i as usize] += a * psi;
            }
        },
    );
    // phi_I(x_L) for every pair of the rows, once. (This array and the test gradients are
    // written whole, so they are resized, not cleared.)
    op.kernel_values.resize(op.trial.len(), 0.0);
    let rows = split_rows_mut(&mut op.kernel_values, &neighbours.offsets);
    rows.into_par_iter().enumerate().for_each(|(node, phi)| {
        let kernel = &bodies[particles.body[node] as usize].kernel;
        let x = particles.position[node];
        for (w, &i) in phi.iter_mut().zip(neighbours.row(node)) {
            *w = kernel.value(x - particles.position[i as usize]);
        }
    });
    // (sum_L grad^Psi_I(x_L) V_L, sum_L phi_I(x_L) V_L) per node I.
    let (trial, phi) = (&op.trial, &op.kernel_values);
    op.moment_scatter
        .add(n, &spread.node_chunks(n), &mut op.moments, |node, part| {
            let volume = particles.volume[node];
            let range = neighbours.row_range(node);
            for ((&i, g), w) in neighbours
                .row(node)
                .iter()
                .zip(&trial[range.clone()])
                .zip(&phi[range])
            {
                part[i as usize] += (*g * volume).extend(w * volume);
            }
        });
    let (boundary, moments) = (&op.boundary_integral, &op.moments);
    op.xi.clear();
    op.xi.par_extend(
        boundary
            .par_iter()
            .zip(moments.par_iter())
            .map(|(b, m)| (*b - m.truncate()) / m.w),
    );
    spread.share(&mut op.xi);
    let xi = &op.xi;
    op.test.resize(trial.len(), DVec3::ZERO);
    let rows = split_rows_mut(&mut op.test, &neighbours.offsets);
    rows.into_par_iter()
        .enumerate()
        .for_each(|(node, test_row)| {
            let range = neighbours.row_range(node);
            for (((t, g), w), &i) in test_row
                .iter_mut()
                .zip(&trial[range.clone()])
                .zip(&phi[range])
                .zip(neighbours.row(node))
            {
                *t = *g + xi[i as usize] * *w;
            }
        });
    Ok(())
}
