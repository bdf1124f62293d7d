//! [`super::Stage::Boundaries`]: the kinematic boundaries hold the deformable bodies
//! ([`crate::boundary::Boundary::constrain`]); the energy they absorb is booked as wall
//! energy.

use super::Simulation;

impl Simulation {
    /// [`super::Stage::Boundaries`] over the next step.
    pub(super) fn apply_boundaries(&mut self) {
        let mut absorbed = 0.0;
        for boundary in &self.boundaries {
            absorbed += boundary.constrain(&mut self.particles, &self.bodies, self.dt, &|i| {
                self.domain.owns(i)
            });
        }
        self.ledger.wall += absorbed;
    }
}
