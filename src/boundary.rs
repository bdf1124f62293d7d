//! Kinematic boundaries of the deformable bodies: the rigid planes of a scenario and the
//! velocity constraint they impose ([`Boundary::constrain`]), and the planes of symmetry,
//! which impose nothing on the nodes but give each body its mirror image across them
//! ([`crate::solver::halo`]).

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::particles::{Body, Particles};
use crate::scatter::sums;

/// A kinematic boundary.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Boundary {
    /// Frictionless rigid plane through `point` with outward unit `normal` (pointing into the
    /// half-space where the bodies are).
    RigidPlane {
        /// A point on the plane (m).
        point: DVec3,
        /// Normal into the allowed half-space (normalised on load).
        normal: DVec3,
    },
    /// Plane of symmetry through `point` with unit `normal` along a coordinate axis, pointing
    /// into the half that is modelled: the deformable bodies are approximated with their
    /// mirror images across it (ghost nodes, [`crate::solver::halo`]), so the plane is a
    /// frictionless face that the body may slide on but not leave, with the RK
    /// approximation two-sided at it. Rigid bodies and kernel contact see no images.
    SymmetryPlane {
        /// A point on the plane (m).
        point: DVec3,
        /// Normal into the modelled half: `±x`, `±y` or `±z` (normalised on load).
        normal: DVec3,
    },
}

impl Boundary {
    /// The same boundary with its normal made a unit vector.
    pub fn normalised(self) -> Self {
        match self {
            Boundary::RigidPlane { point, normal } => Boundary::RigidPlane {
                point,
                normal: normal.normalize(),
            },
            Boundary::SymmetryPlane { point, normal } => Boundary::SymmetryPlane {
                point,
                normal: normal.normalize(),
            },
        }
    }

    /// Hold the nodes of the deformable bodies to the boundary over the next step `dt`;
    /// returns the energy the constraint absorbs (J).
    ///
    /// A [`Boundary::RigidPlane`] is frictionless: a node whose centre would come closer to
    /// the plane than the half-width of its lattice cell along the normal,
    /// `(|n_x| s_x + |n_y| s_y + |n_z| s_z) / 2`, within the next step has its normal
    /// velocity raised so that it lands on that stand-off; tangential velocity is untouched
    /// and the node may leave freely.
    ///
    /// The constraint applies the impulse `J = m (v_after - v_before)`; its work over the
    /// step is `J . v^n` with the full-step velocity `v^n = (v^{n-1/2} + v_after) / 2`
    /// (the same velocity the kinetic energy uses), so a node held at rest costs nothing and
    /// a node stopped from `v` costs `m v^2 / 2`. Minus that work is what is absorbed,
    /// summed in a fixed order ([`sums`]) over the nodes `counted` (a rank's owned nodes).
    ///
    /// A [`Boundary::SymmetryPlane`] constrains nothing: its images hold the body.
    pub fn constrain(
        &self,
        p: &mut Particles,
        bodies: &[Body],
        dt: f64,
        counted: &(dyn Fn(usize) -> bool + Sync),
    ) -> f64 {
        let Boundary::RigidPlane { point, normal } = *self else {
            return 0.0;
        };
        let held = |b: u32| !bodies[b as usize].rigid();
        let work: Vec<f64> = p
            .velocity
            .par_iter_mut()
            .zip(p.previous_velocity.par_iter())
            .zip(p.position.par_iter())
            .zip(p.mass.par_iter())
            .zip(p.body.par_iter())
            .map(|((((v, v_prev), x), m), &b)| {
                if !held(b) {
                    return 0.0;
                }
                let standoff = 0.5 * normal.abs().dot(bodies[b as usize].lattice_steps);
                let gap = (*x - point).dot(normal) - standoff;
                let vn = v.dot(normal);
                let limit = (-gap.max(0.0)) / dt;
                if vn < limit {
                    let impulse = normal * (*m * (limit - vn));
                    *v += impulse / *m;
                    -impulse.dot(0.5 * (*v_prev + *v))
                } else {
                    0.0
                }
            })
            .collect();
        sums(work.len(), |i| [if counted(i) { work[i] } else { 0.0 }])[0]
    }
}
