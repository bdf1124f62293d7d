//! [`super::Stage::Neighbours`]: each deformable body's neighbour rows in the current
//! configuration, as wide as the integration scheme's evaluation points need
//! ([`crate::neighbours`]).

use super::{Comm, Simulation};
use crate::integration;
use crate::neighbours::SearchGroup;

impl Simulation {
    /// [`Stage::Neighbours`](super::Stage::Neighbours): exact fixed-radius neighbour rows per
    /// body in the current configuration, with the radius the integration scheme needs
    /// (cell-list candidates with a Verlet skin).
    ///
    /// With particles spread over ranks, the ghost layer one search radius thick is
    /// exchanged just before this search ([`Comm::exchange_kinematics`]), and every later
    /// stage reads neighbours only through these rows.
    pub fn rebuild_neighbours(&mut self) {
        self.comm.exchange_kinematics(&mut self.particles);
        let groups = self.search_groups();
        let kind = self.discretisation.integration;
        let (bodies, p) = (&self.bodies, &self.particles);
        // Each row only as wide as its own node's evaluation points need.
        let row_radius = |i: usize| {
            let kernel = &bodies[p.body[i] as usize].kernel;
            integration::search_radius(kind, kernel.radius, p.volume[i].cbrt())
        };
        self.search
            .update(&p.position, &groups, &row_radius, &mut self.neighbours);
    }

    /// One search group per deformable body, with the largest radius its integration scheme
    /// needs now (rows are then cut to each node's own radius); rigid bodies get empty rows.
    pub fn search_groups(&self) -> Vec<SearchGroup> {
        let kind = self.discretisation.integration;
        self.bodies
            .iter()
            .filter(|body| !body.rigid())
            .map(|body| {
                let max_volume = self.particles.volume[body.nodes.clone()]
                    .iter()
                    .fold(0.0f64, |a, &v| a.max(v));
                SearchGroup {
                    nodes: body.nodes.clone(),
                    radius: integration::search_radius(kind, body.kernel.radius, max_volume.cbrt()),
                }
            })
            .collect()
    }
}
