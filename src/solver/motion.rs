//! The central-difference integrator's two halves: [`super::Stage::Move`],
//! `x^{n+1} = x^n + dt v^{n+1/2}`, and [`super::Stage::UpdateVelocity`],
//! `v^{n+1/2} = v^{n-1/2} + dt (f^c + m g - f_int) / m` with the work of the contact and
//! gravity forces booked in the energy ledger (Belytschko, Liu & Moran, §6.2.1).

use glam::DVec3;
use rayon::prelude::*;

use super::energy::EnergyLedger;
use super::Simulation;
use crate::particles::{Body, Motion, Particles};
use crate::scatter::sums;

impl Simulation {
    /// [`super::Stage::Move`]: every node by its half-step velocity (the ghosts' from their
    /// owners first, [`super::Domain::exchange_velocities`]), the rigid bodies' poses by
    /// their spins ([`super::RigidBodies::advance_poses`]), the clock by `dt`.
    pub(super) fn move_nodes(&mut self) {
        self.domain.exchange_velocities(&mut self.particles);
        move_nodes(&mut self.particles, self.dt);
        self.rigid.advance_poses(self.dt);
        self.time += self.dt;
        self.step += 1;
    }

    /// [`super::Stage::UpdateVelocity`] over the step `dt` (the mean of the steps before and
    /// after `t^n`).
    pub(super) fn update_velocity(&mut self, dt: f64) {
        accelerate(
            &mut self.particles,
            &self.bodies,
            &self.force,
            &self.contact.force,
            self.gravity,
            dt,
        );
        let whole = self.free_rigid_bodies();
        self.rigid.accelerate(
            &mut self.particles,
            &self.bodies,
            &self.contact.force,
            self.gravity,
            dt,
            whole.as_deref(),
        );
        book_external_work(
            &self.particles,
            &self.bodies,
            &self.contact.force,
            self.gravity,
            dt,
            &|i| self.domain.owns(i),
            &mut self.ledger,
        );
    }
}

/// `x^{n+1} = x^n + dt v^{n+1/2}` for every node.
fn move_nodes(p: &mut Particles, dt: f64) {
    p.position
        .par_iter_mut()
        .zip(p.velocity.par_iter())
        .for_each(|(x, v)| *x += *v * dt);
}

/// `v^{n+1/2} = v^{n-1/2} + dt (f^c + m g - f_int) / m` for the nodes of deformable bodies
/// (the internal force acts against the stress divergence, hence the sign); the velocity
/// before is kept as [`Particles::previous_velocity`].
fn accelerate(
    p: &mut Particles,
    bodies: &[Body],
    internal: &[DVec3],
    contact: &[DVec3],
    g: DVec3,
    dt: f64,
) {
    p.previous_velocity.copy_from_slice(&p.velocity);
    p.velocity
        .par_iter_mut()
        .zip(p.mass.par_iter())
        .zip(internal.par_iter().zip(contact.par_iter()))
        .zip(p.body.par_iter())
        .for_each(|(((v, m), (f, fc)), &b)| {
            if !bodies[b as usize].rigid() {
                *v += (*fc + *m * g - *f) * (dt / m);
            }
        });
}

/// The work of the contact and gravity forces over the step, booked with the full-step
/// velocity `v^n = (v^{n-1/2} + v^{n+1/2}) / 2` (the one the kinetic energy uses); on a
/// prescribed body the force that keeps its velocity does the opposite work, booked as wall
/// energy. Only the nodes `counted` are booked (a rank's owned nodes).
#[allow(clippy::too_many_arguments)]
fn book_external_work(
    p: &Particles,
    bodies: &[Body],
    contact: &[DVec3],
    g: DVec3,
    dt: f64,
    counted: &(dyn Fn(usize) -> bool + Sync),
    ledger: &mut EnergyLedger,
) {
    let [contact_work, gravity_work, constraint_work] = sums(p.len(), |i| {
        if !counted(i) {
            return [0.0; 3];
        }
        let vn = p.full_step_velocity(i);
        let (fc, fg) = (contact[i], p.mass[i] * g);
        let prescribed = bodies[p.body[i] as usize].motion == Motion::Prescribed;
        let constraint = if prescribed { (fc + fg).dot(vn) } else { 0.0 };
        [fc.dot(vn), fg.dot(vn), constraint]
    });
    ledger.contact -= dt * contact_work;
    ledger.gravity -= dt * gravity_work;
    ledger.wall += dt * constraint_work;
}
