//! Setting a simulation up from a scenario: the particles of every body, the rigid bodies'
//! state, the contact, the first step; and the memory a run will need.

use glam::{DMat3, DVec3};

use super::energy::EnergyLedger;
use super::stress::NodeRates;
use super::{Domain, Halo, RigidBodies, Simulation, Stabilisation, StageTimes};
use crate::boundary::Boundary;
use crate::contact::KernelContact;
use crate::geometry;
use crate::integration::stress_points::NodeStressPoints;
use crate::integration::{self, BoundaryFacets, GradientOperator};
use crate::kernel::Kernel;
use crate::neighbours::{NeighbourList, VerletSearch};
use crate::particles::{Body, Particles};
use crate::scatter::{Scatter, TASKS};
use crate::scenario::{Discretisation, Scenario};

impl Simulation {
    /// Generate the particles of every body of a (validated) scenario and set up the loop.
    pub fn new(scenario: &Scenario) -> Self {
        let mut particles = Particles::default();
        let mut bodies = Vec::with_capacity(scenario.bodies.len());
        let mut facets = BoundaryFacets::default();
        let kind = scenario.discretisation.integration;
        for (b, spec) in scenario.bodies.iter().enumerate() {
            let generated = geometry::generate(&spec.shape, spec.spacing);
            let start = particles.len();
            let lattice_steps = geometry::lattice_steps(&spec.shape, spec.spacing);
            if kind.variationally_consistent() && !spec.motion.rigid() {
                facets.extend(
                    start,
                    &geometry::exposed_faces(&generated.positions, lattice_steps),
                );
            }
            particles.push_nodes(
                &generated.positions,
                generated.volume,
                &spec.material,
                spec.velocity,
                b as u32,
            );
            bodies.push(Body {
                name: spec.name.clone(),
                nodes: start..particles.len(),
                material: spec.material,
                spacing: spec.spacing,
                kernel: Kernel::new(
                    scenario.discretisation.kernel,
                    scenario.discretisation.support * spec.spacing,
                ),
                shape: spec.shape,
                lattice_steps,
                motion: spec.motion,
            });
        }
        let boundaries: Vec<Boundary> =
            scenario.boundaries.iter().map(|b| b.normalised()).collect();
        let halo = Halo::new(&boundaries);
        let rigid = RigidBodies::new(&particles, &bodies);
        let contact = KernelContact::new(
            &bodies,
            |a, b| scenario.friction_coefficient(a, b),
            scenario.contact,
        );
        let stabilisation = Stabilisation::new(kind, &particles);
        let mut sim = Self {
            particles,
            bodies,
            discretisation: scenario.discretisation,
            cfl: scenario.cfl,
            end_time: scenario.end_time,
            time: 0.0,
            step: 0,
            dt: 0.0,
            ledger: EnergyLedger::default(),
            stage_times: StageTimes::default(),
            initial_kinetic: 0.0,
            constant_basis_nodes: 0,
            constant_basis_nodes_max: 0,
            contact,
            rigid,
            boundaries,
            gravity: scenario.gravity,
            bulk_viscosity: scenario.bulk_viscosity,
            initial_time_step: 0.0,
            fastest_signal: 0.0,
            facets,
            stabilisation,
            rates: NodeRates::default(),
            neighbours: NeighbourList::default(),
            search: VerletSearch::default(),
            halo,
            operator: GradientOperator::default(),
            force: Vec::new(),
            force_scatter: Scatter::default(),
            domain: Domain::default(),
        };
        sim.initial_time_step = sim.stable_time_step();
        sim.dt = sim
            .next_time_step()
            .expect("the first step is its own reference");
        sim.fastest_signal = sim.fastest_signal();
        sim.initial_kinetic = sim.energies().kinetic;
        sim
    }

    /// Replace every node's velocity by `field(x)` (both half-step copies) and take the
    /// result as the initial kinetic energy: for starting a run from a prescribed velocity
    /// field, e.g. a vibration mode.
    pub fn set_velocities(&mut self, field: impl Fn(DVec3) -> DVec3) {
        let p = &mut self.particles;
        for (v, x) in p.velocity.iter_mut().zip(&p.position) {
            *v = field(*x);
        }
        p.previous_velocity.copy_from_slice(&p.velocity);
        self.rigid.reset(&self.particles, &self.bodies);
        self.initial_kinetic = self.energies().kinetic;
        self.fastest_signal = self.fastest_signal();
    }

    /// The largest node speed now plus the largest elastic wave speed of any body at its
    /// initial density (m/s).
    fn fastest_signal(&self) -> f64 {
        let speed = self
            .particles
            .velocity
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max);
        let wave = self
            .bodies
            .iter()
            .map(|b| b.material.wave_speed(b.material.density))
            .fold(0.0, f64::max);
        speed + wave
    }
}

/// Estimated peak memory of a run (bytes) with bodies of `(spacing, nodes)`: node state,
/// neighbour rows with their per-pair gradients and VC kernel values (the search ball of
/// the scheme on the lattice), the per-task force arrays, the Verlet candidate rows and
/// their reference positions; index lists count twice (they are assembled from per-task
/// pieces), plus a fixed 32 MiB for the program itself. Needs no particles, so it can
/// refuse a run before allocating them.
///
/// Spread over `ranks` MPI ranks (docs/parallel.md), per rank: every rank holds the whole
/// node state while it sets up (rank 0 keeps it, for the outputs), and the rows of its part
/// and of its first ghost layer, taken as twice its share of the nodes (at most all of them;
/// a part of 10^5 nodes or more has fewer first-layer ghosts than owned nodes).
pub fn estimated_memory_bytes(
    discretisation: &Discretisation,
    bodies: &[(f64, f64)],
    ranks: usize,
) -> f64 {
    let kind = discretisation.integration;
    let stabilisation = std::mem::size_of::<NodeStressPoints>()
        + std::mem::size_of::<[DMat3; 3]>()
        + std::mem::size_of::<f64>() * 3;
    let node_state = std::mem::size_of::<DVec3>() * (4 + TASKS + 1)
        + std::mem::size_of::<DMat3>()
        + std::mem::size_of::<f64>() * 4
        + std::mem::size_of::<u32>()
        + stabilisation * kind.stabilised() as usize;
    let vc = kind.variationally_consistent() as usize;
    let per_pair = 2 * std::mem::size_of::<u32>()
        + std::mem::size_of::<DVec3>() * (1 + vc)
        + std::mem::size_of::<f64>() * vc
        + std::mem::size_of::<crate::shape::Hessian>() * kind.stabilised() as usize;
    let per_candidate =
        2.0 * std::mem::size_of::<u32>() as f64 * (1.0 + crate::neighbours::SKIN_FRACTION).powi(3);
    let program = 32.0 * (1u64 << 20) as f64;
    let nodes: f64 = bodies
        .iter()
        .map(|&(h, nodes)| {
            let r = integration::search_radius(
                discretisation.integration,
                discretisation.support * h,
                h,
            );
            let ball = 4.0 / 3.0 * std::f64::consts::PI * (r / h).powi(3);
            let with_rows = nodes * (2.0 / ranks.max(1) as f64).min(1.0);
            nodes * node_state as f64 + with_rows * ball * (per_pair as f64 + per_candidate)
        })
        .sum();
    program + nodes
}
