//! [`super::Stage::TimeStep`]: the stable step of the central-difference scheme from the
//! current wave speed, node by node, and the stability analysis that checks it.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::force::assemble_internal_force;
use super::{Simulation, StepError, MIN_TIME_STEP_RATIO};
use crate::integration::{row_gradient, row_stabilisation_gradients};
use crate::material::tensor::trace;
use crate::scatter::Scatter;

impl Simulation {
    /// The highest angular frequency `omega_max` of the linearised semi-discrete system
    /// `M u'' + K u = 0` about the current configuration, by `iterations` steps of power
    /// iteration on `M^-1 K` from a fixed start. `K` is the internal force of this step's
    /// operator (the assembly of [`super::Stage::InternalForce`]: test and trial gradients,
    /// stabilisation with its weights) with each body's elastic moduli, so where the material
    /// flows plastically it bounds the tangent's frequency from above, plus the stiffness of
    /// the contact layer about this step's contact state
    /// ([`KernelContact::linearised_force`](crate::contact::KernelContact::linearised_force));
    /// kinematic walls and the bulk viscosity are left out, and rigid nodes do not move. The
    /// central-difference step is stable while
    /// `dt omega_max <= 2` (Belytschko, Liu & Moran, *Nonlinear Finite Elements for Continua
    /// and Structures*, §6.3), so `dt omega_max / 2` is the margin left by
    /// [`Self::stable_time_step`]. Needs the operator of a built step
    /// ([`Self::check_initial_discretisation`] or a [`Self::step`]); 0 for a body without
    /// deformable nodes or for no iterations.
    pub fn highest_frequency(&self, iterations: usize) -> f64 {
        if iterations == 0 {
            return 0.0;
        }
        let p = &self.particles;
        let free = |node: usize| !self.bodies[p.body[node] as usize].rigid();
        let m_norm = |u: &[DVec3]| -> f64 {
            u.par_iter()
                .zip(p.mass.par_iter())
                .map(|(v, m)| m * v.length_squared())
                .sum::<f64>()
                .sqrt()
        };
        // A start with every mode in it: a fixed pseudo-random field on the free nodes.
        let mut u: Vec<DVec3> = (0..self.nodes())
            .map(|i| {
                let x = i as f64;
                let v = DVec3::new((1.1 * x).sin(), (2.3 * x).cos(), (0.7 * x + 0.3).sin());
                if free(i) {
                    v
                } else {
                    DVec3::ZERO
                }
            })
            .collect();
        // `norm` is `|u|_M`; after an iteration, `|M^-1 K u|_M` of the unit `u` before it,
        // the Rayleigh-type estimate of `omega_max^2`.
        let mut norm = m_norm(&u);
        for _ in 0..iterations {
            if norm == 0.0 {
                return 0.0;
            }
            u.par_iter_mut().for_each(|v| *v /= norm);
            u = self.stiffness_action(&u);
            norm = m_norm(&u);
        }
        norm.sqrt()
    }

    /// `M^-1 K u` of the linearised operator of [`Self::highest_frequency`] for the
    /// displacement `u` of the nodes (zero at rigid nodes, and so is the result there).
    pub fn stiffness_action(&self, u: &[DVec3]) -> Vec<DVec3> {
        let p = &self.particles;
        let images = self.halo.extend(u);
        let bodies = &self.bodies;
        let neighbours = &self.neighbours;
        let op = &self.operator;
        let material = |node: usize| &bodies[p.body[node] as usize].material;
        let free = |node: usize| !bodies[p.body[node] as usize].rigid();
        let strain = |l: DMat3| 0.5 * (l + l.transpose());
        // The velocity gradient of `u` at each node, for its stress and its dilatation.
        let gradient: Vec<DMat3> = (0..p.len())
            .into_par_iter()
            .map(|node| {
                let range = neighbours.row_range(node);
                row_gradient(neighbours.row(node), &op.trial[range], &images)
            })
            .collect();
        let (mut scatter, mut force) = (Scatter::default(), Vec::new());
        assemble_internal_force(
            self.discretisation.integration,
            self.discretisation.beta,
            p,
            images.len(),
            &self.domain.source_bounds(p.len()),
            neighbours,
            op,
            &mut scatter,
            &mut force,
            |node| material(node).elastic_stress(strain(gradient[node])),
            |node| {
                let range = neighbours.row_range(node);
                let ls =
                    row_stabilisation_gradients(neighbours.row(node), &op.second[range], &images);
                ls.map(|lk| material(node).elastic_stress(strain(lk)))
            },
        );
        self.halo.fold(&mut force);
        let theta: Vec<f64> = (0..p.len())
            .map(|node| {
                if free(node) {
                    trace(&gradient[node])
                } else {
                    0.0
                }
            })
            .collect();
        let contact = self.contact.linearised_force(p, bodies, u, &theta);
        force
            .par_iter()
            .zip(contact.par_iter())
            .enumerate()
            .map(|(i, (f, fc))| {
                if free(i) {
                    (*f - *fc) / p.mass[i]
                } else {
                    DVec3::ZERO
                }
            })
            .collect()
    }

    /// [`super::Stage::TimeStep`]: the stable step, shortened so as not to pass the end
    /// time (and so that the velocity update, which uses it, stays consistent with the move
    /// that follows); [`StepError::TimeStepCollapse`] if the stable step has fallen below
    /// [`MIN_TIME_STEP_RATIO`] of the first one (the shortening does not count).
    pub(super) fn next_time_step(&self) -> Result<f64, StepError> {
        let stable = self.stable_time_step();
        if stable < MIN_TIME_STEP_RATIO * self.initial_time_step {
            return Err(self.time_step_collapse(stable));
        }
        let remaining = self.end_time - self.time;
        Ok(if self.finished() {
            stable
        } else {
            stable.min(remaining)
        })
    }

    /// The [`StepError::TimeStepCollapse`] of stable step `stable`, naming the node that
    /// sets it.
    fn time_step_collapse(&self, stable: f64) -> StepError {
        let p = &self.particles;
        let node = (0..p.len())
            .filter(|&i| self.domain.owns(i))
            .map(|i| (self.node_time_step(i), i))
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
            .1;
        let (body, particle) = self.locate(node);
        let density = self.bodies[p.body[node] as usize].material.density;
        StepError::TimeStepCollapse {
            step: self.step,
            time: self.time,
            dt: stable,
            initial: self.initial_time_step,
            body: body.to_string(),
            particle,
            node: self.domain.global_node(node),
            volume_ratio: p.volume[node] * density / p.mass[node],
        }
    }

    /// `dt = cfl * min_L dt_L` over the deformable nodes (a rigid node has no frequency of
    /// its own: it moves with its body). For the bulk, `dt_b = V_L^(1/3) / c_L` with
    /// `c = sqrt((K + 4G/3) / rho)` at the current density `rho = m / V` (docs/method.md,
    /// "Time step, bulk viscosity and run checks"), divided per node by the stabilisation's
    /// stiffening
    /// ([`GradientOperator::stiffening`](crate::integration::GradientOperator::stiffening));
    /// with a bulk viscosity, `V^(1/3) / (Q + sqrt(Q^2 + c^2))`
    /// ([`BulkViscosity::signal_speed`](crate::viscosity::BulkViscosity::signal_speed)), `c`
    /// there the stiffened wave speed in both places (so the linear term of `Q` is stiffened
    /// too). `dt_b` is `2 / omega_b` of the node's bulk (on a 1-D lattice of step `l`,
    /// `omega_max = 2 c / l`; Belytschko, Liu & Moran, §6.3). A node in kernel contact adds
    /// the layer's `omega_c^2`, the Gershgorin bound of its row of the contact stiffness
    /// against its mass ([`KernelContact::frequency_squared`](
    /// crate::contact::KernelContact::frequency_squared)); since the largest eigenvalue of a
    /// sum of stiffnesses is at most the sum of theirs (Weyl's inequality), the node's step is
    /// `dt_L = 2 / sqrt(omega_b^2 + omega_c^2)`.
    ///
    /// A scenario of rigid bodies only has no such node; its step is then the rigid nodes'
    /// `dt_b` with their material's wave speed, a resolution of their motion.
    pub fn stable_time_step(&self) -> f64 {
        let p = &self.particles;
        let owned = |i: &usize| self.domain.owns(*i);
        let min = (0..p.len())
            .into_par_iter()
            .filter(owned)
            .map(|i| self.node_time_step(i))
            .reduce(|| f64::INFINITY, f64::min);
        let min = self.domain.comm().min(min);
        if min.is_finite() {
            return self.cfl * min;
        }
        let rigid = (0..p.len())
            .into_par_iter()
            .filter(owned)
            .map(|i| self.bulk_time_step(i))
            .reduce(|| f64::INFINITY, f64::min);
        self.cfl * self.domain.comm().min(rigid)
    }

    /// Node `i`'s term of [`Self::stable_time_step`] before the Courant number (s).
    fn node_time_step(&self, i: usize) -> f64 {
        let p = &self.particles;
        let body = &self.bodies[p.body[i] as usize];
        if body.rigid() {
            return f64::INFINITY;
        }
        let bulk = self.bulk_time_step(i);
        let omega_c2 = self.contact.frequency_squared(i);
        if omega_c2 == 0.0 {
            return bulk;
        }
        let omega_b = 2.0 / bulk;
        2.0 / (omega_b * omega_b + omega_c2).sqrt()
    }

    /// Node `i`'s bulk term `dt_b` of [`Self::stable_time_step`] (s).
    fn bulk_time_step(&self, i: usize) -> f64 {
        let p = &self.particles;
        let body = &self.bodies[p.body[i] as usize];
        let c = body.material.wave_speed(p.mass[i] / p.volume[i]);
        let stiffening = self.operator.stiffening.get(i).copied().unwrap_or(1.0);
        let l = p.volume[i].cbrt();
        let c = c * stiffening;
        match self.rates.volumetric.get(i) {
            Some(&trace_d) => {
                let q = self.bulk_viscosity.signal_speed(l, c, trace_d);
                l / (q + (q * q + c * c).sqrt())
            }
            None => l / c,
        }
    }
}
