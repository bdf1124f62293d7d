//! The explicit time loop: [`Simulation::step`] runs the stages of docs/method.md, "One time
//! step", in order, each a named call bracketed by a stage timer ([`Stage`]).
//!
//! Time integration is the explicit central-difference (leap-frog) scheme with lumped
//! masses (Belytschko, Liu & Moran, *Nonlinear Finite Elements for Continua and Structures*,
//! §6.2.1): velocities live at half steps, `x^{n+1} = x^n + dt^{n+1/2} v^{n+1/2}`,
//! `v^{n+1/2} = v^{n-1/2} + (dt^{n-1/2} + dt^{n+1/2})/2 · f^n / m`. The step size is
//! recomputed every step from the current wave speed.
//!
//! Bodies are approximated independently: each body's neighbour rows hold its own nodes
//! only. Bodies interact through kernel contact ([`crate::contact`], [`Stage::Contact`]);
//! deformable bodies also meet kinematic boundaries ([`crate::boundary`]). Rigid bodies
//! ([`crate::particles::Motion`]) have no rows, stress or internal force: a prescribed one
//! keeps its initial velocity, a free one moves as a rigid body under the contact and
//! gravity forces on its nodes ([`rigid`]).
//!
//! Each stage lives in its own file and takes explicit borrows of what it reads and writes:
//! [`motion`] (the move and the velocity update), [`neighbours`], [`shape_functions`],
//! [`stress`] (with [`stabilisation`]), [`force`], [`contact`] (the hand-off to
//! [`crate::contact`]), [`time_step`], [`rigid`], [`boundaries`], [`energy`], [`error`]
//! (the chokepoint checks); [`halo`] keeps the ghost nodes of the planes of symmetry;
//! [`setup`] builds a simulation from a scenario, [`state`] takes out
//! and puts back what a checkpoint holds, and [`comm`] is the
//! seam where a distributed-memory run exchanges and reduces.

pub mod boundaries;
pub mod comm;
pub mod contact;
pub mod decomposition;
pub mod energy;
pub mod error;
pub mod force;
pub mod halo;
pub mod motion;
#[cfg(feature = "mpi")]
pub mod mpi_comm;
pub mod neighbours;
pub mod rigid;
pub mod setup;
pub mod shape_functions;
pub mod stabilisation;
pub mod state;
pub mod stress;
pub mod time_step;

use std::time::Instant;

use glam::{DMat3, DVec3};

use crate::boundary::Boundary;
use crate::contact::KernelContact;
use crate::integration::{BoundaryFacets, GradientOperator};
use crate::neighbours::{NeighbourList, VerletSearch};
use crate::particles::{Body, Particles};
use crate::scatter::Scatter;
use crate::scenario::Discretisation;
use crate::shape::UnresolvedBasis;
use crate::viscosity::BulkViscosity;

pub use comm::{Comm, SingleProcess};
pub use decomposition::{Domain, ParallelCounters, Partition, RankTotals};
pub use energy::{Energies, EnergyLedger};
pub use error::{StateField, StepError, MIN_TIME_STEP_RATIO, RUNAWAY_FACTOR};
pub use halo::Halo;
pub use rigid::{centre_of_mass, RigidBodies};
pub use setup::estimated_memory_bytes;
pub use stabilisation::Stabilisation;
pub use state::{SimulationState, StateMismatch};

/// The stages of one step, in the order they run (docs/method.md, "One time step").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// `x += dt v` ([`motion`]).
    Move,
    /// Neighbour lists in the current configuration.
    Neighbours,
    /// RK shape functions and the nodal-integration gradient operator.
    ShapeFunctions,
    /// Velocity gradient, objective stress update, return map, volume update
    /// ([`stress`], [`stabilisation`]).
    Stress,
    /// Internal force `f_I = sum_L B_I(x_L)^T sigma_L V_L` (+ stabilisation) ([`force`]).
    InternalForce,
    /// Kernel contact between bodies ([`crate::contact`]).
    Contact,
    /// Stable time step from the current wave speed ([`time_step`]).
    TimeStep,
    /// Velocity update `v += dt f / m` ([`motion`], [`rigid`]).
    UpdateVelocity,
    /// Kinematic boundaries (rigid planes) ([`boundaries`]).
    Boundaries,
    /// Non-finite checks ([`error`]) and energy bookkeeping.
    Measure,
}

impl Stage {
    /// All stages in order.
    pub const ALL: [Stage; 10] = [
        Stage::Move,
        Stage::Neighbours,
        Stage::ShapeFunctions,
        Stage::Stress,
        Stage::InternalForce,
        Stage::Contact,
        Stage::TimeStep,
        Stage::UpdateVelocity,
        Stage::Boundaries,
        Stage::Measure,
    ];

    /// Name used in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Move => "move",
            Stage::Neighbours => "neighbours",
            Stage::ShapeFunctions => "shape_functions",
            Stage::Stress => "stress",
            Stage::InternalForce => "internal_force",
            Stage::Contact => "contact",
            Stage::TimeStep => "time_step",
            Stage::UpdateVelocity => "update_velocity",
            Stage::Boundaries => "boundaries",
            Stage::Measure => "measure",
        }
    }
}

/// Accumulated wall time per stage (s).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTimes {
    seconds: [f64; Stage::ALL.len()],
}

impl StageTimes {
    /// Seconds spent in `stage` so far.
    pub fn get(&self, stage: Stage) -> f64 {
        self.seconds[stage as usize]
    }

    /// `(name, seconds)` for every stage, in order.
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        Stage::ALL
            .iter()
            .map(|s| (s.name(), self.get(*s)))
            .collect()
    }
}

/// A simulation: particles, bodies, discretisation, boundaries, and the loop's state.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// Node state.
    pub particles: Particles,
    /// Bodies as ranges of nodes.
    pub bodies: Vec<Body>,
    /// Kernel, support and integration scheme.
    pub discretisation: Discretisation,
    /// Courant number.
    pub cfl: f64,
    /// Simulated end time (s): the last step is shortened to land on it.
    pub end_time: f64,
    /// Current simulated time `t^n` (s).
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Step size `dt^{n+1/2}` used by the next move (s).
    pub dt: f64,
    /// Energy bookkeeping.
    pub ledger: EnergyLedger,
    /// Accumulated stage wall times.
    pub stage_times: StageTimes,
    /// Kinetic energy at t = 0 (J).
    pub initial_kinetic: f64,
    /// Nodes with a point on the constant basis in the last step, over all ranks
    /// ([`UnresolvedBasis::ConstantBasis`]).
    constant_basis_nodes: usize,
    /// The most nodes with a point on the constant basis in any one step so far.
    pub constant_basis_nodes_max: usize,
    /// Kernel contact between the bodies.
    pub contact: KernelContact,
    /// Rigid-body motion of the rigid bodies.
    pub rigid: RigidBodies,
    /// Kinematic boundaries.
    boundaries: Vec<Boundary>,
    /// Gravitational acceleration (m/s^2).
    gravity: DVec3,
    /// Artificial bulk viscosity (off when both coefficients are zero).
    bulk_viscosity: BulkViscosity,
    /// The stable time step at t = 0 (s).
    initial_time_step: f64,
    /// The fastest signal of the scenario (m/s): the largest initial speed plus the largest
    /// elastic wave speed of any body at its initial density ([`RUNAWAY_FACTOR`]).
    fastest_signal: f64,
    /// Boundary points of the variationally consistent correction (empty for the other
    /// schemes).
    facets: BoundaryFacets,
    /// The stabilisation's stress points and stresses (empty unless stabilised).
    stabilisation: Stabilisation,
    /// Per node, what the stress stage leaves for later stages ([`stress::NodeRates`]).
    rates: stress::NodeRates,
    neighbours: NeighbourList,
    search: VerletSearch,
    /// The ghost nodes of the planes of symmetry (inactive without them).
    halo: Halo,
    operator: GradientOperator,
    force: Vec<DVec3>,
    force_scatter: Scatter<DVec3>,
    /// This rank's share of the nodes (inactive in a single process).
    domain: Domain,
}

impl Simulation {
    /// Advance one step `t^n -> t^{n+1}`: one call per stage of docs/method.md, "One time
    /// step", each timed.
    pub fn step(&mut self) -> Result<(), StepError> {
        self.timed(Stage::Move, Self::move_nodes);
        // Chokepoint before the search: a non-finite position must not reach the cell list.
        self.timed(Stage::Measure, |s| {
            let checked = s.check_finite();
            s.agree(checked)
        })?;
        self.timed(Stage::Neighbours, Self::rebuild_neighbours);
        self.timed(Stage::ShapeFunctions, |s| {
            let built = s.build_shape_functions(s.discretisation.unresolved_basis);
            s.agree(built)
        })?;
        self.timed(Stage::Stress, |s| {
            let updated = s.update_stress();
            s.agree(updated)
        })?;
        self.timed(Stage::InternalForce, Self::internal_force);
        self.timed(Stage::Contact, Self::update_contact);
        let dt_previous = self.dt;
        self.dt = self.timed(Stage::TimeStep, |s| {
            let dt = s.next_time_step();
            let dt_ok = dt.as_ref().map(|_| ()).map_err(Clone::clone);
            s.agree(dt_ok).and(dt)
        })?;
        self.timed(Stage::UpdateVelocity, |s| {
            s.update_velocity(0.5 * (dt_previous + s.dt))
        });
        self.timed(Stage::Boundaries, Self::apply_boundaries);
        self.timed(Stage::Measure, |s| {
            let checked = s.check_finite();
            s.agree(checked)
        })?;
        Ok(())
    }

    /// `result` of a stage, made the same on every rank: if any rank failed, every rank
    /// returns an error, so that no rank goes on to wait in an exchange the others never
    /// make. Rank 0's is the error of the failing node with the lowest global index, as one
    /// process would report it (an owned node's failure is found by its owner, and by the
    /// ranks that hold it as a ghost of the first layer, from the same inputs): its own, or
    /// another rank's as [`StepError::OnRank`]. Collective; `result` itself in a single
    /// process.
    fn agree(&self, result: Result<(), StepError>) -> Result<(), StepError> {
        if !self.domain.distributed() {
            return result;
        }
        let comm = self.domain.comm();
        if !comm.any(result.is_err()) {
            return Ok(());
        }
        // Each failing rank sends the global node its error names (or none) and its text.
        let report = match &result {
            Err(e) => format!("{} {e}", e.node().map_or(-1, |n| n as i64)),
            Ok(()) => String::new(),
        };
        let reports = comm.gather_text(&report);
        let first = reports
            .iter()
            .enumerate()
            .filter_map(|(rank, r)| {
                let (node, message) = r.split_once(' ')?;
                Some((node.parse::<i64>().ok()?, rank, message))
            })
            .min_by_key(|&(node, rank, _)| (node, rank));
        match (result, first) {
            (Err(e), Some((_, 0, _))) => Err(e),
            (_, Some((_, rank, message))) => Err(StepError::OnRank {
                rank,
                message: message.to_string(),
            }),
            // Not rank 0: it reports.
            (Err(e), None) => Err(e),
            (Ok(()), None) => Err(StepError::OnRank {
                rank: 0,
                message: String::new(),
            }),
        }
    }

    /// This rank's share of the nodes.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    fn timed<R>(&mut self, stage: Stage, f: impl FnOnce(&mut Self) -> R) -> R {
        let start = Instant::now();
        let r = f(self);
        self.stage_times.seconds[stage as usize] += start.elapsed().as_secs_f64();
        r
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.particles.len()
    }

    /// Neighbour pairs stored in the last rebuild (of the owned nodes' rows, over all ranks,
    /// in an assembled simulation).
    pub fn neighbour_pairs(&self) -> usize {
        match self.domain.totals {
            Some(totals) => totals.neighbour_pairs,
            None => self.neighbours.pairs(),
        }
    }

    /// The neighbour rows of the last rebuild.
    pub fn neighbours(&self) -> &NeighbourList {
        &self.neighbours
    }

    /// The internal force `f_I` of the last step (N).
    pub fn internal_force_vector(&self) -> &[DVec3] {
        &self.force
    }

    /// The gradient operators of the last shape-function build, aligned with
    /// [`Self::neighbours`].
    pub fn operator(&self) -> &GradientOperator {
        &self.operator
    }

    /// The stabilisation's state (empty unless the scheme is stabilised).
    pub fn stabilisation(&self) -> &Stabilisation {
        &self.stabilisation
    }

    /// The boundary points of the VC correction (empty for the other schemes).
    pub fn facets(&self) -> &BoundaryFacets {
        &self.facets
    }

    /// The stabilisation stresses `sigma^s_Lk` of node `node` (zero unless stabilised).
    pub fn stabilisation_stress(&self, node: usize) -> [DMat3; 3] {
        self.stabilisation
            .stress
            .get(node)
            .copied()
            .unwrap_or([DMat3::ZERO; 3])
    }

    /// Build the neighbour lists and shape functions of the initial configuration, so that a
    /// discretisation that cannot work (a support too small for the lattice, a body one layer
    /// thick) is reported before anything runs: the moment matrices are held to
    /// [`UnresolvedBasis::Refuse`] whatever the scenario says. The state is not changed.
    pub fn check_initial_discretisation(&mut self) -> Result<(), StepError> {
        self.rebuild_neighbours();
        self.build_shape_functions(UnresolvedBasis::Refuse)
    }

    /// Nodes whose cell had a point on the constant basis in the last step, over all ranks
    /// ([`UnresolvedBasis::ConstantBasis`]).
    pub fn constant_basis_nodes(&self) -> usize {
        self.constant_basis_nodes
    }

    /// Contact pairs of the last contact stage (of the owned nodes' rows, over all ranks, in
    /// an assembled simulation).
    pub fn contact_pairs(&self) -> usize {
        match self.domain.totals {
            Some(totals) => totals.contact_pairs,
            None => self.contact.pairs(),
        }
    }

    /// Contact candidate searches so far (rank 0's, in an assembled simulation).
    pub fn contact_searches(&self) -> u64 {
        match self.domain.totals {
            Some(totals) => totals.contact_searches,
            None => self.contact.searches(),
        }
    }

    /// Cell-list candidate searches so far (the other steps filter the candidates).
    pub fn neighbour_searches(&self) -> u64 {
        self.search.searches
    }

    /// Body name and index within the body of global node `node`.
    pub fn locate(&self, node: usize) -> (&str, usize) {
        let b = self.particles.body[node] as usize;
        let body = &self.bodies[b];
        let particle = self
            .domain
            .particle(b, node)
            .unwrap_or(node - body.nodes.start);
        (&body.name, particle)
    }

    /// Whether the end time has been reached, to within a sliver (`1e-9` of the current step)
    /// left by rounding.
    pub fn finished(&self) -> bool {
        self.end_time - self.time <= 1e-9 * self.dt
    }

    /// The height `z` of a plane of symmetry with normal `+z`, if the scenario has one: the
    /// plane a Taylor bar on it stands on ([`crate::metrics::cylinder_metrics`]).
    pub fn symmetry_floor(&self) -> Option<f64> {
        self.boundaries.iter().find_map(|b| match *b {
            Boundary::SymmetryPlane { point, normal } if normal == DVec3::Z => Some(point.z),
            _ => None,
        })
    }

    /// Estimated peak memory of this run in one process (bytes); see
    /// [`estimated_memory_bytes`].
    pub fn estimated_memory_bytes(&self) -> f64 {
        let bodies: Vec<(f64, f64)> = self
            .bodies
            .iter()
            .map(|b| (b.spacing, b.nodes.len() as f64))
            .collect();
        estimated_memory_bytes(&self.discretisation, &bodies, 1)
    }
}
