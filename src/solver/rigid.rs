//! Rigid-body dynamics of the rigid bodies ([`Motion::Prescribed`], [`Motion::Rigid`]):
//! their momenta, spins and poses.
//!
//! A free rigid body ([`Motion::Rigid`]) advances its linear and angular momentum (about the
//! centre of mass) with the total force and torque of the contact and gravity forces on its
//! nodes, `P += dt F`, `H += dt sum_I r_I x f_I`, and every node takes the rigid velocity
//! `v_I = P / M + omega x r_I`, `omega = J^-1 H` with the current inertia tensor
//! `J = sum_I m_I (|r_I|^2 1 - r_I (x) r_I)` (`r_I = x_I - x_c`). Nodes move with these
//! velocities in [`super::Stage::Move`], so a rotation is followed to first order; the pose
//! ([`RigidBodies::rotation`]) is integrated from `omega` and carries the body's shape,
//! whose normal is the exact contact normal ([`crate::contact`]).

use glam::{DMat3, DQuat, DVec3};

use crate::contact::outer;
use crate::particles::{Body, Motion, Particles};

/// The rigid-body state of every body (used for the rigid ones only).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RigidBodies {
    /// Linear and angular momentum (about the centre of mass) of each body at the last half
    /// step; unused for the deformable bodies.
    momentum: Vec<(DVec3, DVec3)>,
    /// Angular velocity of each free rigid body over the last half step (zero for the other
    /// bodies).
    spin: Vec<DVec3>,
    /// Rotation of each body from its pose in the scenario, advanced each move by its
    /// angular velocity over the step (identity for the deformable bodies and the
    /// prescribed ones).
    pub rotation: Vec<DQuat>,
}

impl RigidBodies {
    /// The rigid-body state of `bodies` with the nodes' current velocities, at their
    /// scenario pose.
    pub fn new(p: &Particles, bodies: &[Body]) -> Self {
        let momentum: Vec<(DVec3, DVec3)> =
            bodies.iter().map(|b| momenta(p, b.nodes.clone())).collect();
        let spin = spins(p, bodies, &momentum);
        Self {
            momentum,
            spin,
            rotation: vec![DQuat::IDENTITY; bodies.len()],
        }
    }

    /// Advance every pose by its spin over `dt`.
    pub fn advance_poses(&mut self, dt: f64) {
        for (rotation, spin) in self.rotation.iter_mut().zip(&self.spin) {
            *rotation = (DQuat::from_scaled_axis(*spin * dt) * *rotation).normalize();
        }
    }

    /// The velocity update of the free rigid bodies over `dt` under the contact forces
    /// `contact` and gravity `g` (module docs): their nodes take the rigid velocity.
    ///
    /// `whole[b]` holds the positions, masses and contact forces of all of free body `b`'s
    /// nodes in their order (spread over ranks, gathered from every rank,
    /// `Simulation::free_rigid_bodies`); `None` takes them from `p` and `contact`.
    /// The sums run over them in that order, so every rank, and one process, gets the same
    /// bits.
    pub fn accelerate(
        &mut self,
        p: &mut Particles,
        bodies: &[Body],
        contact: &[DVec3],
        g: DVec3,
        dt: f64,
        whole: Option<&[(Particles, Vec<DVec3>)]>,
    ) {
        let rigid = self.momentum.iter_mut().zip(self.spin.iter_mut());
        for (b, (body, (momentum, spin))) in bodies.iter().zip(rigid).enumerate() {
            if body.motion != Motion::Rigid {
                continue;
            }
            let (q, fc, nodes) = match whole.map(|whole| &whole[b]) {
                Some((q, fc)) => (q, &fc[..], 0..q.len()),
                None => (&*p, contact, body.nodes.clone()),
            };
            let (mass, centre) = centre_of_mass(q, nodes.clone());
            let (mut force, mut torque) = (DVec3::ZERO, DVec3::ZERO);
            for i in nodes.clone() {
                let f = fc[i] + q.mass[i] * g;
                force += f;
                torque += (q.position[i] - centre).cross(f);
            }
            momentum.0 += dt * force;
            momentum.1 += dt * torque;
            let omega = angular_velocity(q, nodes, centre, momentum.1);
            *spin = omega;
            let translation = momentum.0 / mass;
            for i in body.nodes.clone() {
                p.velocity[i] = translation + omega.cross(p.position[i] - centre);
            }
        }
    }

    /// Take the nodes' current velocities as the bodies' momenta (after a velocity field was
    /// prescribed).
    pub fn reset(&mut self, p: &Particles, bodies: &[Body]) {
        for (body, momentum) in bodies.iter().zip(self.momentum.iter_mut()) {
            *momentum = momenta(p, body.nodes.clone());
        }
        self.spin = spins(p, bodies, &self.momentum);
    }
}

/// Total mass and centre of mass of `nodes`.
pub fn centre_of_mass(p: &Particles, nodes: std::ops::Range<usize>) -> (f64, DVec3) {
    let (m, mx) = nodes.fold((0.0, DVec3::ZERO), |(m, mx), i| {
        (m + p.mass[i], mx + p.mass[i] * p.position[i])
    });
    (m, mx / m)
}

/// The angular velocity `omega = J^-1 H` of rigid `nodes` with the angular momentum `H`
/// about their centre of mass `centre`, `J = sum_I m_I (|r_I|^2 1 - r_I (x) r_I)` the
/// current inertia tensor (`r_I = x_I - centre`); zero for nodes on a line.
fn angular_velocity(
    p: &Particles,
    nodes: std::ops::Range<usize>,
    centre: DVec3,
    angular_momentum: DVec3,
) -> DVec3 {
    let inertia: DMat3 = nodes
        .map(|i| {
            let r = p.position[i] - centre;
            p.mass[i] * (r.length_squared() * DMat3::IDENTITY - outer(r, r))
        })
        .sum();
    if inertia.determinant().abs() > 0.0 {
        inertia.inverse() * angular_momentum
    } else {
        DVec3::ZERO
    }
}

/// The angular velocity of each free rigid body ([`angular_velocity`]) from its momentum
/// `momentum[b]`, zero for the other bodies.
fn spins(p: &Particles, bodies: &[Body], momentum: &[(DVec3, DVec3)]) -> Vec<DVec3> {
    bodies
        .iter()
        .zip(momentum)
        .map(|(body, &(_, h))| {
            if body.motion != Motion::Rigid {
                return DVec3::ZERO;
            }
            let (_, centre) = centre_of_mass(p, body.nodes.clone());
            angular_velocity(p, body.nodes.clone(), centre, h)
        })
        .collect()
}

/// Linear and angular momentum (about the centre of mass) of `nodes`.
fn momenta(p: &Particles, nodes: std::ops::Range<usize>) -> (DVec3, DVec3) {
    let (_, centre) = centre_of_mass(p, nodes.clone());
    nodes.fold((DVec3::ZERO, DVec3::ZERO), |(lin, ang), i| {
        let mv = p.mass[i] * p.velocity[i];
        (lin + mv, ang + (p.position[i] - centre).cross(mv))
    })
}
