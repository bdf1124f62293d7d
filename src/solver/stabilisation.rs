//! The stabilisation of NSNI and MSNNI in the [`super::Stage::Stress`] stage: each node's
//! stress points ([`crate::integration::stress_points`]) are driven by the node's velocity
//! gradient and its stabilisation gradients `L^s_k = sum_I v_I (x) S_I e_k`, their stress
//! difference gives the stabilisation stresses `sigma^s_k` that the internal force uses,
//! and the work done on them is booked per node ([`super::Energies::stabilisation`]).

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::stress::{earliest, NodeFailure};
use crate::integration::stress_points::{self, NodeStressPoints, StressPoint};
use crate::integration::{
    row_stabilisation_gradients, stabilisation_reach, stabilisation_weights, GradientOperator,
    IntegrationKind,
};
use crate::neighbours::NeighbourList;
use crate::particles::{Body, Particles};

/// The stabilisation's state, one entry per node; every array is empty unless the scheme is
/// stabilised.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stabilisation {
    /// Stabilisation stresses `sigma^s_Lk`, `k = x, y, z` (Pa), from [`Self::points`].
    pub stress: Vec<[DMat3; 3]>,
    /// Work done on each node's stabilisation stresses so far (J).
    pub work: Vec<f64>,
    /// The stress points that give the stabilisation stresses.
    pub points: Vec<NodeStressPoints>,
}

impl Stabilisation {
    /// The initial (stress-free) state of the nodes of `p` under scheme `kind`, each stress
    /// point in its node's material state.
    pub fn new(kind: IntegrationKind, p: &Particles) -> Self {
        if !kind.stabilised() {
            return Self::default();
        }
        let nodes = p.len();
        Self {
            stress: vec![[DMat3::ZERO; 3]; nodes],
            work: vec![0.0; nodes],
            points: p
                .material_state
                .iter()
                .map(|&state| {
                    [[StressPoint {
                        stress: DMat3::ZERO,
                        state,
                    }; 2]; 3]
                })
                .collect(),
        }
    }

    /// Number of `f64` in one node's record ([`Self::pack_node`]): three stabilisation
    /// stresses, the work and six stress points of a stress and a material state each.
    pub const RECORD: usize = 27 + 1 + 6 * (9 + 6);

    /// Append node `i`'s stabilisation state to `out` ([`Self::RECORD`] numbers; none
    /// unless stabilised).
    pub fn pack_node(&self, i: usize, out: &mut Vec<f64>) {
        if self.points.is_empty() {
            return;
        }
        for s in &self.stress[i] {
            out.extend_from_slice(&s.to_cols_array());
        }
        out.push(self.work[i]);
        for point in self.points[i].iter().flatten() {
            out.extend_from_slice(&point.stress.to_cols_array());
            out.extend_from_slice(&point.state.to_array());
        }
    }

    /// Append the node of a record of [`Self::pack_node`], if `r` holds one.
    pub fn push_packed(&mut self, r: &[f64]) {
        if r.is_empty() {
            return;
        }
        let m = |k: usize| DMat3::from_cols_slice(&r[9 * k..9 * k + 9]);
        self.stress.push([m(0), m(1), m(2)]);
        self.work.push(r[27]);
        let point = |k: usize| {
            let at = 28 + 15 * k;
            StressPoint {
                stress: DMat3::from_cols_slice(&r[at..at + 9]),
                state: crate::material::MaterialState::from_array(&r[at + 9..at + 15]),
            }
        };
        self.points
            .push([0, 1, 2].map(|k| [point(2 * k), point(2 * k + 1)]));
    }

    /// Advance every node's stress points over `dt` with its velocity gradient
    /// `velocity_gradient[L]` and its stabilisation gradients, at the reach and weights of its
    /// volume at the start of the step; the work on the stabilisation stresses is
    /// `W_Lk sigma^s_Lk : D^s_Lk dt` with the mid-step stabilisation stress. Nothing to do
    /// unless stabilised. Returns the lowest node at which a stress point's material update
    /// failed, if any.
    #[allow(clippy::too_many_arguments)]
    pub fn advance(
        &mut self,
        kind: IntegrationKind,
        beta: f64,
        p: &Particles,
        velocity: &[DVec3],
        bodies: &[Body],
        neighbours: &NeighbourList,
        op: &GradientOperator,
        velocity_gradient: &[DMat3],
        dt: f64,
    ) -> NodeFailure {
        if !kind.stabilised() {
            return None;
        }
        self.stress
            .par_iter_mut()
            .zip(self.work.par_iter_mut())
            .zip(self.points.par_iter_mut())
            .enumerate()
            .map(|(node, ((sigma_s, work), points))| {
                let body = &bodies[p.body[node] as usize];
                if body.rigid() {
                    // No strain at a rigid body's node: its stress points stay stress-free.
                    return None;
                }
                let row = neighbours.row(node);
                let range = neighbours.row_range(node);
                let ls = row_stabilisation_gradients(row, &op.second[range], velocity);
                let volume = p.volume[node];
                let weights =
                    stabilisation_weights(kind, volume, beta) * op.stabilisation_scale[node];
                let reach = stabilisation_reach(kind, volume);
                let material = &body.material;
                let old = *sigma_s;
                let l = velocity_gradient[node];
                *sigma_s = match stress_points::advance(material, points, l, ls, reach, dt) {
                    Ok(sigma) => sigma,
                    Err(cause) => return Some((node, cause)),
                };
                for (((new, old), lk), wk) in
                    sigma_s.iter().zip(old).zip(ls).zip(weights.to_array())
                {
                    let dk = 0.5 * (lk + lk.transpose());
                    let mid = 0.5 * (old + *new);
                    let power: f64 = (0..3).map(|c| mid.col(c).dot(dk.col(c))).sum();
                    *work += wk * power * dt;
                }
                None
            })
            .reduce(|| None, earliest)
    }
}
