//! The distributed-memory seam (docs/method.md, "Module map"): every place where a run spread
//! over several processes would exchange node data or reduce a quantity over all of them goes
//! through [`Comm`]. This build runs in one address space, [`SingleProcess`], where each
//! exchange is a no-op and each reduction the identity; the stages are written against the
//! trait so that a message-passing implementation slots in without touching them.
//!
//! What crosses ranks, in the order the stages need it:
//! 1. positions and velocities of ghost nodes, before the neighbour search
//!    ([`Comm::exchange_kinematics`]);
//! 2. stresses and stabilisation stresses of ghost nodes, after the stress update
//!    ([`Comm::exchange_stresses`]);
//! 3. force contributions computed on ghosts, added to their owners after the internal
//!    force ([`Comm::return_forces`]);
//! 4. global reductions: the stable step ([`Comm::min`]), energies and metrics
//!    ([`Comm::sum`]), the non-finite check ([`Comm::any`]).

use glam::{DMat3, DVec3};

use crate::particles::Particles;

/// Exchanges and reductions over the processes of a run.
pub trait Comm {
    /// The smallest of `x` over all processes.
    fn min(&self, x: f64) -> f64;
    /// The sum of `x` over all processes.
    fn sum(&self, x: f64) -> f64;
    /// Whether `x` holds on any process.
    fn any(&self, x: bool) -> bool;
    /// Bring the positions and velocities of the ghost nodes up to date from their owners.
    fn exchange_kinematics(&self, particles: &mut Particles);
    /// Bring the stresses (and the stabilisation stresses, one row of `stabilisation` per
    /// node, empty unless stabilised) of the ghost nodes up to date from their owners.
    fn exchange_stresses(&self, stress: &mut [DMat3], stabilisation: &mut [[DMat3; 3]]);
    /// Add the force contributions accumulated on ghost nodes to their owners.
    fn return_forces(&self, force: &mut [DVec3]);
}

/// One process holding every node: no ghosts, reductions are the identity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SingleProcess;

impl Comm for SingleProcess {
    fn min(&self, x: f64) -> f64 {
        x
    }

    fn sum(&self, x: f64) -> f64 {
        x
    }

    fn any(&self, x: bool) -> bool {
        x
    }

    fn exchange_kinematics(&self, _particles: &mut Particles) {}

    fn exchange_stresses(&self, _stress: &mut [DMat3], _stabilisation: &mut [[DMat3; 3]]) {}

    fn return_forces(&self, _force: &mut [DVec3]) {}
}
