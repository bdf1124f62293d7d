//! # slrkpm
//!
//! An explicit semi-Lagrangian reproducing-kernel particle method (SL-RKPM) for impact and
//! penetration of solids. One time step ([`solver::Simulation::step`]) runs, in the order
//! data flows (docs/method.md, "One time step"):
//!
//! 1. **move** nodes with their half-step velocities;
//! 2. **neighbours**: fixed-radius CSR lists per body in the current configuration
//!    ([`neighbours`]);
//! 3. **shape functions**: semi-Lagrangian RK functions ([`kernel`], [`shape`]) at the
//!    evaluation points of the nodal integration ([`integration`]: DNI, SNNI, NSNI, MSNNI
//!    and their variationally consistent forms), reduced to the gradient operators
//!    `B_I(x_L)` (trial and, corrected, test) and the stabilisation operators;
//! 4. **stress**: velocity gradient, objective stress update and J2 return map
//!    ([`material`]), volume update, stabilisation stresses;
//! 5. **internal force** with the test gradients and the stabilisation, a deterministic
//!    scatter ([`scatter`]);
//! 6. **contact**: kernel contact between bodies with a friction-like plasticity layer
//!    ([`contact`]);
//! 7. **time step** from the deformable nodes' wave speed, the stabilisation's stiffening and
//!    the contact layer's stiffness;
//! 8. **velocity update** with lumped masses, gravity, and rigid-body motion;
//! 9. **boundaries**: kinematic constraints (rigid planes);
//! 10. **measure**: non-finite chokepoint and energies ([`metrics`]).
//!
//! Around the loop: scenarios in RON ([`scenario`]; [`fields`] finds every number of one)
//! and the checks and cost estimate made before a run ([`check`]), particle lattices ([`geometry`]),
//! struct-of-arrays state ([`particles`]), the driver ([`run`]) that hands the recorded
//! steps to the recorders ([`record`]: `summary.json`, `history.csv`, MCAP, Rerun, VTK)
//! and writes the checkpoints a run resumes from ([`checkpoint`]), and the plots of a
//! finished run ([`plot`]).

pub mod check;
pub mod fields;
pub mod scenario;

pub mod geometry;
pub mod particles;

pub mod neighbours;

pub mod kernel;
pub mod shape;

pub mod integration;

pub mod material;
pub mod viscosity;

pub mod boundary;
pub mod contact;
pub mod scatter;
pub mod solver;

pub mod checkpoint;
pub mod metrics;
pub mod record;
pub mod report;
pub mod run;

pub mod colour;
pub mod plot;
