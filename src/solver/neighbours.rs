//! [`super::Stage::Neighbours`]: each deformable body's neighbour rows in the current
//! configuration, as wide as the integration scheme's evaluation points need
//! ([`crate::neighbours`]).

use super::Simulation;
use crate::integration;
use crate::neighbours::{candidate_radius, SearchGroup};

impl Simulation {
    /// [`Stage::Neighbours`](super::Stage::Neighbours): exact fixed-radius neighbour rows per
    /// body in the current configuration, with the radius the integration scheme needs
    /// (cell-list candidates with a Verlet skin).
    ///
    /// With particles spread over ranks, the ghosts' velocities were exchanged before the
    /// move ([`super::Domain::exchange_velocities`]); when the candidates are stale the nodes are first redistributed ([`super::decomposition`]), and only the
    /// owned nodes and the first ghost layer get rows. Every later stage reads neighbours
    /// only through these rows.
    ///
    /// With planes of symmetry the ghosts are chosen again when the candidates are stale
    /// and brought up to date from their owners otherwise ([`super::Halo`]).
    pub fn rebuild_neighbours(&mut self) {
        let mut groups = self.search_groups();
        let stale = self
            .search
            .stale(&self.particles.position, &groups, self.domain.comm());
        // With kernel contact, bodies close in on each other without using up the skin.
        let stale = self.ghosts_stale() || stale;
        if stale && self.domain.distributed() {
            self.redistribute(false);
            groups = self.search_groups();
        }
        if self.halo.active() {
            if stale {
                let nodes: Vec<_> = groups.iter().map(|g| g.nodes.clone()).collect();
                let reach: Vec<f64> = groups.iter().map(|g| candidate_radius(g.radius)).collect();
                self.halo
                    .select(&self.particles, &nodes, &reach, self.domain.comm());
            } else {
                self.halo.refresh(&self.particles);
            }
            for (k, g) in groups.iter_mut().enumerate() {
                g.ghosts = self.halo.group_ghosts(k);
            }
        }
        let kind = self.discretisation.integration;
        let (bodies, p, domain) = (&self.bodies, &self.particles, &self.domain);
        // Each row only as wide as its own node's evaluation points need (none for the second
        // ghost layer).
        let row_radius = |i: usize| {
            if !domain.has_row(i) {
                return 0.0;
            }
            let kernel = &bodies[p.body[i] as usize].kernel;
            integration::search_radius(kind, kernel.radius, p.volume[i].cbrt())
        };
        let points = self.halo.positions(&p.position);
        self.search.update(
            points,
            p.len(),
            &groups,
            &row_radius,
            &mut self.neighbours,
            stale,
        );
    }

    /// One search group per deformable body, with the largest radius its integration scheme
    /// needs now (rows are then cut to each node's own radius); rigid bodies get empty rows.
    /// The largest volume is over all ranks' owned nodes (collective).
    pub fn search_groups(&self) -> Vec<SearchGroup> {
        let kind = self.discretisation.integration;
        let mirrored = self.halo.mirrored_axes();
        let deformable: Vec<_> = self.bodies.iter().filter(|body| !body.rigid()).collect();
        let mut max_volume: Vec<f64> = deformable
            .iter()
            .map(|body| {
                body.nodes
                    .clone()
                    .filter(|&i| self.domain.owns(i))
                    .fold(0.0f64, |a, i| a.max(self.particles.volume[i]))
            })
            .collect();
        self.domain.comm().max_all(&mut max_volume);
        deformable
            .iter()
            .zip(max_volume)
            .map(|(body, max_volume)| SearchGroup {
                nodes: body.nodes.clone(),
                ghosts: 0..0,
                mirrored,
                radius: integration::search_radius(kind, body.kernel.radius, max_volume.cbrt()),
            })
            .collect()
    }
}
