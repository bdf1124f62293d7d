//! Nodal integration: the gradient operator `B_I(x_L)` at each integration node `L`
//! (DESIGN.md §2.4, seed §"Nodal integration").
//!
//! Every scheme produces, for each node `L` and each neighbour `I` in row `L` of the
//! neighbour list, a vector `grad^Psi_I(x_L)` stored aligned with the CSR indices. The same
//! operator gives the velocity gradient `L_L = sum_I v_I (x) grad^Psi_I(x_L)` and the internal
//! force `f_I = sum_L B_I(x_L)^T sigma_L V_L` (seed eq. 55 and the discrete equilibrium
//! equation), which keeps the discretisation variationally consistent in the sense of
//! using one test/trial gradient for both.
//!
//! - [`dni`]: direct nodal integration, the direct gradient at the node.
//! - [`snni`]: stabilised non-conforming nodal integration, the gradient smoothed over a
//!   cubic nodal cell of the node's current volume.

pub mod dni;
pub mod snni;

use glam::DVec3;
use rayon::prelude::*;

use crate::neighbours::{split_rows_mut, NeighbourList};
use crate::particles::{Body, Particles};
use crate::scenario::IntegrationKind;
use crate::shape::{Separations, SingularMoment};

/// Shape functions could not be built for one node's integration point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeFailure {
    /// Global index of the integration node.
    pub node: usize,
    /// What went wrong at which point.
    pub cause: SingularMoment,
}

/// Neighbour search radius that a scheme needs so that row `L` holds every node whose
/// support (radius `kernel_radius`) covers any of `L`'s evaluation points; `cell` is the
/// nodal-cell edge `V_L^(1/3)` (or the largest one, for a whole body).
pub fn search_radius(kind: IntegrationKind, kernel_radius: f64, cell: f64) -> f64 {
    match kind {
        IntegrationKind::Dni => kernel_radius,
        IntegrationKind::Snni => snni::search_radius(kernel_radius, cell),
    }
}

/// Build the gradient operator of scheme `kind` for every node, aligned with
/// `neighbours.indices`.
pub fn gradient_operator(
    kind: IntegrationKind,
    particles: &Particles,
    bodies: &[Body],
    neighbours: &NeighbourList,
    gradients: &mut Vec<DVec3>,
) -> Result<(), ShapeFailure> {
    gradients.clear();
    gradients.resize(neighbours.pairs(), DVec3::ZERO);
    let rows = split_rows_mut(gradients, &neighbours.offsets);
    rows.into_par_iter().enumerate().try_for_each_init(
        || (Vec::new(), Separations::default()),
        |(scratch, separations): &mut (Vec<f64>, Separations), (node, row_gradients)| {
            let body = &bodies[particles.body[node] as usize];
            let row = neighbours.row(node);
            let result = match kind {
                IntegrationKind::Dni => dni::node_gradients(
                    particles.position[node],
                    row,
                    &particles.position,
                    &body.kernel,
                    separations,
                    scratch,
                    row_gradients,
                ),
                IntegrationKind::Snni => snni::node_gradients(
                    particles.position[node],
                    particles.volume[node],
                    row,
                    &particles.position,
                    &body.kernel,
                    separations,
                    scratch,
                    row_gradients,
                ),
            };
            result.map_err(|cause| ShapeFailure { node, cause })
        },
    )
}
