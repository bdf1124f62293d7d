//! [`super::Stage::Contact`]: the hand-off to the kernel contact ([`crate::contact`]) of the
//! current configuration, with what it needs from this step's shape functions.

use super::Simulation;

impl Simulation {
    /// [`Stage::Contact`](super::Stage::Contact): the kernel contact of the current
    /// configuration ([`KernelContact::update`](crate::contact::KernelContact::update)), with
    /// each node's dilatation slope from this step's trial gradients for the layer's
    /// frequency bound.
    pub fn update_contact(&mut self) {
        let (p, bodies) = (&self.particles, &self.bodies);
        let (neighbours, op) = (&self.neighbours, &self.operator);
        let slope = |k: usize| {
            if bodies[p.body[k] as usize].rigid() {
                0.0
            } else {
                op.trial[neighbours.row_range(k)]
                    .iter()
                    .map(|g| g.length())
                    .sum()
            }
        };
        self.contact
            .update(p, bodies, &self.rigid.rotation, self.dt, &slope);
    }
}
