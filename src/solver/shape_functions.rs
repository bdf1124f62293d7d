//! [`super::Stage::ShapeFunctions`]: the semi-Lagrangian RK shape functions at the
//! integration scheme's evaluation points, reduced to its gradient operator
//! ([`crate::integration`]).

use super::{Simulation, StepError};
use crate::integration::ShapeFailure;
use crate::shape::UnresolvedBasis;

impl Simulation {
    /// [`Stage::ShapeFunctions`](super::Stage::ShapeFunctions): semi-Lagrangian RK shape
    /// functions at the evaluation points of the nodal integration, reduced to the gradient
    /// operator aligned with the neighbour rows; `unresolved` says what to do where the
    /// neighbours do not resolve the linear basis.
    pub fn build_shape_functions(&mut self, unresolved: UnresolvedBasis) -> Result<(), StepError> {
        self.operator
            .build(
                self.discretisation.integration,
                self.discretisation.beta,
                unresolved,
                &self.particles,
                self.halo.positions(&self.particles.position),
                &self.bodies,
                &self.neighbours,
                &self.facets,
                &mut self.domain,
            )
            .map_err(|ShapeFailure { node, cause }| {
                let (body, particle) = self.locate(node);
                StepError::Shape {
                    step: self.step,
                    body: body.to_string(),
                    particle,
                    node: self.domain.global_node(node),
                    cause,
                }
            })?;
        let mut count = [self.operator.constant_basis_nodes as f64];
        if unresolved != UnresolvedBasis::Refuse {
            self.domain.comm().sum_all(&mut count);
        }
        self.constant_basis_nodes = count[0] as usize;
        self.constant_basis_nodes_max =
            self.constant_basis_nodes_max.max(self.constant_basis_nodes);
        Ok(())
    }
}
