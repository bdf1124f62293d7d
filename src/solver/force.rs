//! [`super::Stage::InternalForce`]: `f_I = sum_L B_I(x_L)^T sigma_L V_L` with the test
//! gradients of the nodal integration, plus the stabilisation's term and the bulk
//! viscosity's pressure (Chen, Hillman & Chi 2017, eq. 55 and the discrete equilibrium
//! equation).

use glam::{DMat3, DVec3};

use super::Simulation;
use crate::integration::{stabilisation_weights, GradientOperator, IntegrationKind};
use crate::neighbours::NeighbourList;
use crate::particles::{Body, Particles};
use crate::scatter::Scatter;
use crate::viscosity::BulkViscosity;

impl Simulation {
    /// [`super::Stage::InternalForce`]: the internal force of the nodes' stresses
    /// ([`assemble_internal_force`]), with a bulk viscosity `sigma_L - q_L 1` in place of
    /// `sigma_L` ([`BulkViscosity`]).
    pub(super) fn internal_force(&mut self) {
        let p = &self.particles;
        let stabilisation = &self.stabilisation.stress;
        let (bulk, rate, bodies) = (&self.bulk_viscosity, &self.rates.volumetric, &self.bodies);
        assemble_internal_force(
            self.discretisation.integration,
            self.discretisation.beta,
            p,
            p.len() + self.halo.ghosts(),
            &self.domain.source_bounds(p.len()),
            &self.neighbours,
            &self.operator,
            &mut self.force_scatter,
            &mut self.force,
            |node| {
                let q = viscous_pressure(bulk, p, bodies, rate, node);
                p.stress[node] - DMat3::from_diagonal(DVec3::splat(q))
            },
            |node| stabilisation[node],
        );
        self.halo.fold(&mut self.force);
    }
}

/// The internal force's assembly ([`super::Stage::InternalForce`]):
/// `f_I = sum_L B_I(x_L)^T sigma_L V_L + sum_L sum_k W_Lk sigma^s_Lk S_I(x_L) e_k` with the
/// test gradients `B` ([`GradientOperator::test_gradients`]) and, for the stabilised
/// schemes, the stabilisation operators `S` and weights `W` ([`crate::integration`]), from
/// the stress `stress(L)` and the stabilisation stresses `stabilisation(L)` of each node
/// (called only when the scheme is stabilised). Scattered from the rows of `L` in a fixed
/// order ([`Scatter`]), so the force is bitwise the same whatever the number of threads.
/// `force` gets `targets` entries: the particles, then any ghosts the rows index
/// ([`super::Halo::fold`] returns theirs to their owners); the sources are taken in the
/// chunks `bounds` ([`Scatter::add`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn assemble_internal_force(
    kind: IntegrationKind,
    beta: f64,
    p: &Particles,
    targets: usize,
    bounds: &[usize; crate::scatter::TASKS + 1],
    neighbours: &NeighbourList,
    op: &GradientOperator,
    scatter: &mut Scatter<DVec3>,
    force: &mut Vec<DVec3>,
    stress: impl Fn(usize) -> DMat3 + Sync,
    stabilisation: impl Fn(usize) -> [DMat3; 3] + Sync,
) {
    let gradients = op.test_gradients();
    scatter.add(targets, bounds, force, |node, f| {
        let row = neighbours.row(node);
        if row.is_empty() {
            return;
        }
        let sv = stress(node) * p.volume[node];
        let range = neighbours.row_range(node);
        for (&j, g) in row.iter().zip(&gradients[range.clone()]) {
            f[j as usize] += sv * *g;
        }
        if kind.stabilised() {
            let w =
                stabilisation_weights(kind, p.volume[node], beta) * op.stabilisation_scale[node];
            let [s0, s1, s2] = stabilisation(node);
            let (s0, s1, s2) = (s0 * w.x, s1 * w.y, s2 * w.z);
            for (&j, h) in row.iter().zip(&op.second[range]) {
                f[j as usize] += s0 * DVec3::new(h[0], h[3], h[5])
                    + s1 * DVec3::new(h[3], h[1], h[4])
                    + s2 * DVec3::new(h[5], h[4], h[2]);
            }
        }
    });
}

/// [`BulkViscosity::pressure`] at node `i` of `p` with the `tr D` of `volumetric_rate`
/// (zero where it has no entry: the viscosity is off).
pub(super) fn viscous_pressure(
    bulk: &BulkViscosity,
    p: &Particles,
    bodies: &[Body],
    volumetric_rate: &[f64],
    i: usize,
) -> f64 {
    let Some(&trace_d) = volumetric_rate.get(i) else {
        return 0.0;
    };
    let rho = p.mass[i] / p.volume[i];
    let c = bodies[p.body[i] as usize].material.wave_speed(rho);
    bulk.pressure(rho, p.volume[i].cbrt(), c, trace_d)
}
