//! [`super::Stage::Stress`]: the velocity gradient at every node,
//! `L_L = sum_I v_I (x) grad^Psi_I(x_L)` with the trial gradients of the nodal integration,
//! the material's objective stress update and return map ([`crate::material`]), the plastic
//! work, the volume update `V_L *= exp(dt tr D)` (docs/method.md, "One time step", stage 4)
//! and the stabilisation's stress points ([`super::stabilisation`]).
//!
//! The VC boundary points' area vectors advance with the nodes' velocity gradients, and the
//! work done against the VC correction of the test gradients is booked
//! ([`super::Energies::vc_correction`]). With a bulk viscosity, each node's `tr D` is kept for
//! its viscous pressure `q`, and the work `V q (-tr D) dt` is booked
//! ([`super::Energies::viscous`]).

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::force::viscous_pressure;
use super::{Simulation, StepError};
use crate::integration::{row_gradient, GradientOperator};
use crate::material::tensor::trace;
use crate::material::MaterialError;
use crate::neighbours::NeighbourList;
use crate::particles::{Body, Particles};

/// Per node, what the stress stage computes beside the stress and leaves for later stages;
/// resized, not reallocated, from step to step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeRates {
    /// The velocity gradient `L_L` of the last stress update (1/s).
    pub velocity_gradient: Vec<DMat3>,
    /// `tr D` of each node in the last stress update (1/s), for the bulk viscosity; empty
    /// when it is off.
    pub volumetric: Vec<f64>,
    /// The power of the stress against the VC correction of the test gradients at each node,
    /// `V_L sigma_L : sum_I v_I (x) (B^_I - B_I)(x_L)` with the mid-step stress (W); zero
    /// for the schemes without the correction.
    pub vc_power: Vec<f64>,
}

impl Simulation {
    /// [`super::Stage::Stress`] over the step `self.dt`.
    pub(super) fn update_stress(&mut self) -> Result<(), StepError> {
        let dt = self.dt;
        let kind = self.discretisation.integration;
        let n = self.particles.len();
        let rates = &mut self.rates;
        rates.velocity_gradient.resize(n, DMat3::ZERO);
        let velocity = self.halo.velocities(&self.particles.velocity);
        velocity_gradients(
            velocity,
            &self.neighbours,
            &self.operator,
            &mut rates.velocity_gradient,
        );
        // The stress points use the reach and weights of the volume at the start of the step.
        let failed_point = self.stabilisation.advance(
            kind,
            self.discretisation.beta,
            &self.particles,
            velocity,
            &self.bodies,
            &self.neighbours,
            &self.operator,
            &rates.velocity_gradient,
            dt,
        );
        let vc = kind.variationally_consistent();
        rates.vc_power.resize(n, 0.0);
        let failed_node = update_node_stresses(
            &mut self.particles,
            &self.bodies,
            &self.neighbours,
            &self.operator,
            &rates.velocity_gradient,
            vc.then_some(&mut rates.vc_power[..]),
            dt,
        );
        if let Some((node, cause)) = earliest(failed_node, failed_point) {
            let (body, particle) = self.locate(node);
            return Err(StepError::Material {
                step: self.step,
                time: self.time,
                body: body.to_string(),
                particle,
                node: self.domain.global_node(node),
                cause,
            });
        }
        if self.bulk_viscosity.on() {
            rates.volumetric.resize(n, 0.0);
            rates
                .volumetric
                .par_iter_mut()
                .zip(rates.velocity_gradient.par_iter())
                .for_each(|(rate, l)| *rate = trace(l));
            let (p, rate, bodies) = (&self.particles, &rates.volumetric, &self.bodies);
            let [power] =
                self.domain.owned_sums(p.len(), |i| {
                    [viscous_pressure(&self.bulk_viscosity, p, bodies, rate, i)
                        * rate[i]
                        * p.volume[i]]
                });
            self.ledger.viscous -= dt * power;
        }
        if vc {
            self.facets.advance(&rates.velocity_gradient, dt);
            let power = &rates.vc_power;
            let [work] = self.domain.owned_sums(power.len(), |i| [power[i]]);
            self.ledger.vc_correction += dt * work;
        }
        Ok(())
    }
}

/// A failed material update at a node: the node and why.
pub(super) type NodeFailure = Option<(usize, MaterialError)>;

/// The failure at the lowest node of `a` and `b`, so that the error reported does not
/// depend on the number of threads.
pub(super) fn earliest(a: NodeFailure, b: NodeFailure) -> NodeFailure {
    match (a, b) {
        (Some(x), Some(y)) => Some(if x.0 <= y.0 { x } else { y }),
        (x, y) => x.or(y),
    }
}

/// `L_L = sum_I v_I (x) grad^Psi_I(x_L)` at every node, with the trial gradients; `velocity`
/// holds every node the rows index (the particles' own, then any ghosts').
fn velocity_gradients(
    velocity: &[DVec3],
    neighbours: &NeighbourList,
    op: &GradientOperator,
    out: &mut [DMat3],
) {
    out.par_iter_mut().enumerate().for_each(|(node, l)| {
        *l = row_gradient(
            neighbours.row(node),
            &op.trial[neighbours.row_range(node)],
            velocity,
        );
    });
}

/// Every deformable node's stress and material state by its material's update with its
/// velocity gradient, its plastic work, and its volume `V *= exp(dt tr D)`; with
/// `vc_power`, also the power of the mid-step stress against the VC correction of the test
/// gradients at the new volume. Returns the lowest node whose material update failed, if
/// any.
fn update_node_stresses(
    p: &mut Particles,
    bodies: &[Body],
    neighbours: &NeighbourList,
    op: &GradientOperator,
    velocity_gradient: &[DMat3],
    vc_power: Option<&mut [f64]>,
    dt: f64,
) -> NodeFailure {
    let velocity = &p.velocity;
    let update = |node: usize,
                  stress: &mut DMat3,
                  state: &mut crate::material::MaterialState,
                  volume: &mut f64,
                  work: &mut f64,
                  body: u32|
     -> Result<DMat3, (usize, MaterialError)> {
        let body = &bodies[body as usize];
        let stress_before = *stress;
        if body.rigid() {
            // A rigid body's node has an empty row and no strain: its stress stays zero.
            return Ok(stress_before);
        }
        let l = velocity_gradient[node];
        let material = &body.material;
        let update = material
            .update_stress(stress, state, l, dt)
            .map_err(|e| (node, e))?;
        *volume *= (dt * trace(&l)).exp();
        *work += update.plastic_work_density * *volume;
        Ok(stress_before)
    };
    let nodes = p
        .stress
        .par_iter_mut()
        .zip(p.material_state.par_iter_mut())
        .zip(p.volume.par_iter_mut())
        .zip(p.plastic_work.par_iter_mut())
        .zip(p.body.par_iter())
        .enumerate();
    match vc_power {
        None => nodes
            .map(|(node, ((((stress, state), volume), work), &body))| {
                update(node, stress, state, volume, work, body).err()
            })
            .reduce(|| None, earliest),
        Some(vc_power) => nodes
            .zip(vc_power.par_iter_mut())
            .map(
                |((node, ((((stress, state), volume), work), &body)), power)| {
                    let before = match update(node, stress, state, volume, work, body) {
                        Ok(before) => before,
                        Err(failure) => return Some(failure),
                    };
                    let range = neighbours.row_range(node);
                    let l = velocity_gradient[node];
                    let l_vc = row_gradient(neighbours.row(node), &op.test[range], velocity) - l;
                    let mid = 0.5 * (before + *stress);
                    *power = *volume * (0..3).map(|c| mid.col(c).dot(l_vc.col(c))).sum::<f64>();
                    None
                },
            )
            .reduce(|| None, earliest),
    }
}
