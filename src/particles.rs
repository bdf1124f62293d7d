//! Particle (node) state as struct-of-arrays, and bodies as index ranges into it
//! (docs/method.md, "The method"). Units are SI.

use std::ops::Range;

use glam::{DMat3, DVec3};

use crate::kernel::Kernel;
use crate::material::{Material, MaterialState};
use serde::{Deserialize, Serialize};

use crate::geometry::Shape;

/// How a body moves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Motion {
    /// Deformable: its own RK approximation, stress and internal force.
    #[default]
    Deformable,
    /// Rigid, moving for ever with its initial `velocity` (a wall, a driven punch): the
    /// forces on it are taken up by the prescription.
    Prescribed,
    /// Rigid with free rigid-body motion (translation and rotation) under the contact and
    /// gravity forces on its nodes.
    Rigid,
}

impl Motion {
    /// Whether the body is rigid (no stress, no shape functions of its own).
    pub fn rigid(self) -> bool {
        self != Motion::Deformable
    }
}

/// The state of every node of every body. Body `b` owns the index range
/// `bodies[b].nodes`; all vectors have one entry per node.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Particles {
    /// Current position `x_I` (m).
    pub position: Vec<DVec3>,
    /// Position in the initial (reference) configuration `X_I` (m).
    pub reference_position: Vec<DVec3>,
    /// Velocity coefficient `v_I` at the last half step (m/s).
    pub velocity: Vec<DVec3>,
    /// Velocity coefficient at the half step before (m/s), for full-step kinetic energy.
    pub previous_velocity: Vec<DVec3>,
    /// Lumped mass `m_I = rho_0 V_I^0` (kg), constant.
    pub mass: Vec<f64>,
    /// Current nodal volume `V_I` (m^3), updated from `tr D`.
    pub volume: Vec<f64>,
    /// Cauchy stress (Pa), symmetric.
    pub stress: Vec<DMat3>,
    /// Material state (equivalent plastic strain, ...), [`MaterialState`].
    pub material_state: Vec<MaterialState>,
    /// Plastic work done so far at the node (J).
    pub plastic_work: Vec<f64>,
    /// Index of the owning body.
    pub body: Vec<u32>,
}

impl Particles {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Velocity at the full step `t^n`, `v^n = (v^{n-1/2} + v^{n+1/2}) / 2` (m/s): the
    /// velocity the kinetic energy and the recorded frames use.
    pub fn full_step_velocity(&self, node: usize) -> DVec3 {
        0.5 * (self.velocity[node] + self.previous_velocity[node])
    }

    /// Number of `f64` in one node's record ([`Self::pack_node`]).
    pub const RECORD: usize = 31;

    /// Append node `i`'s whole state to `out` as [`Self::RECORD`] numbers: what a node that
    /// moves to another rank, or is a ghost there, takes with it (docs/parallel.md).
    pub fn pack_node(&self, i: usize, out: &mut Vec<f64>) {
        for v in [
            self.position[i],
            self.reference_position[i],
            self.velocity[i],
            self.previous_velocity[i],
        ] {
            out.extend_from_slice(&v.to_array());
        }
        out.extend_from_slice(&[self.mass[i], self.volume[i]]);
        out.extend_from_slice(&self.stress[i].to_cols_array());
        out.extend_from_slice(&self.material_state[i].to_array());
        out.extend_from_slice(&[self.plastic_work[i], f64::from(self.body[i])]);
    }

    /// Append the node of a record of [`Self::pack_node`] (its first [`Self::RECORD`]
    /// numbers).
    pub fn push_packed(&mut self, r: &[f64]) {
        let v = |k: usize| DVec3::from_slice(&r[3 * k..3 * k + 3]);
        self.position.push(v(0));
        self.reference_position.push(v(1));
        self.velocity.push(v(2));
        self.previous_velocity.push(v(3));
        self.mass.push(r[12]);
        self.volume.push(r[13]);
        self.stress.push(DMat3::from_cols_slice(&r[14..23]));
        self.material_state
            .push(MaterialState::from_array(&r[23..29]));
        self.plastic_work.push(r[29]);
        self.body.push(r[30] as u32);
    }

    /// Append a body's nodes, all in the stress-free initial state of `material`
    /// ([`Material::initial_state`]) with velocity `velocity`.
    pub fn push_nodes(
        &mut self,
        positions: &[DVec3],
        volume: f64,
        material: &Material,
        velocity: DVec3,
        body: u32,
    ) {
        let density = material.density;
        let n = positions.len();
        self.position.extend_from_slice(positions);
        self.reference_position.extend_from_slice(positions);
        self.velocity.extend(std::iter::repeat_n(velocity, n));
        self.previous_velocity
            .extend(std::iter::repeat_n(velocity, n));
        self.mass.extend(std::iter::repeat_n(density * volume, n));
        self.volume.extend(std::iter::repeat_n(volume, n));
        self.stress.extend(std::iter::repeat_n(DMat3::ZERO, n));
        self.material_state
            .extend(std::iter::repeat_n(material.initial_state(), n));
        self.plastic_work.extend(std::iter::repeat_n(0.0, n));
        self.body.extend(std::iter::repeat_n(body, n));
    }
}

/// One body: a named range of nodes with its material and discretisation.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Name from the scenario.
    pub name: String,
    /// Global node indices.
    pub nodes: Range<usize>,
    /// Material.
    pub material: Material,
    /// Nominal particle spacing `h` (m).
    pub spacing: f64,
    /// Kernel with support radius `a = support * h`.
    pub kernel: Kernel,
    /// Initial geometry.
    pub shape: Shape,
    /// Lattice steps `(s_x, s_y, s_z)` the particles were generated with: each node stands
    /// for a cell of that size.
    pub lattice_steps: DVec3,
    /// Deformable or rigid.
    pub motion: Motion,
}

impl Body {
    /// Whether the body is rigid ([`Motion::rigid`]).
    pub fn rigid(&self) -> bool {
        self.motion.rigid()
    }
}
