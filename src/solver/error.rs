//! Why a step could not be completed, and the chokepoint that finds a state that is no
//! longer physics before it spreads (run after [`super::Stage::Move`] and at the end of
//! every step).

use rayon::prelude::*;

use super::Simulation;

/// Why a step could not be completed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A position, velocity or stress became NaN or infinite, or a volume non-positive.
    #[error(
        "non-finite {field} at step {step} (t = {time:.6e} s) in body '{body}', particle {particle} \
         (global node {node})"
    )]
    NonFinite {
        /// Which of the node's state.
        field: StateField,
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Body name.
        body: String,
        /// Index within the body.
        particle: usize,
        /// Global node index.
        node: usize,
    },
    /// Shape functions could not be built.
    #[error("at step {step} in body '{body}', particle {particle} (global node {node}): {cause}")]
    Shape {
        /// Step number.
        step: u64,
        /// Body name.
        body: String,
        /// Index within the body.
        particle: usize,
        /// Global node index.
        node: usize,
        /// The failure.
        cause: crate::shape::SingularMoment,
    },
    /// A node's material could not complete its stress update (the return map did not
    /// converge, or the node melted).
    #[error(
        "material update failed at step {step} (t = {time:.6e} s) in body '{body}', particle \
         {particle} (global node {node}): {cause}"
    )]
    Material {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Body name.
        body: String,
        /// Index within the body.
        particle: usize,
        /// Global node index.
        node: usize,
        /// The failure.
        cause: crate::material::MaterialError,
    },
    /// A node moves faster than [`RUNAWAY_FACTOR`] times the fastest signal of the scenario:
    /// finite, but no longer physics.
    #[error(
        "speed {speed:.3e} m/s at step {step} (t = {time:.6e} s) in body '{body}', particle \
         {particle} (global node {node}) is more than {RUNAWAY_FACTOR} times the fastest \
         signal of the scenario (initial speed plus elastic wave speed, {signal:.1} m/s): the \
         run has gone unstable"
    )]
    Runaway {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// The node's speed (m/s).
        speed: f64,
        /// The fastest signal (m/s).
        signal: f64,
        /// Body name.
        body: String,
        /// Index within the body.
        particle: usize,
        /// Global node index.
        node: usize,
    },
    /// The stable step fell below [`MIN_TIME_STEP_RATIO`] of the first one: the run has
    /// become unstable (or a node is crushed to nothing) and would never reach its end time.
    #[error(
        "stable time step {dt:.3e} s at step {step} (t = {time:.6e} s) is below \
         {MIN_TIME_STEP_RATIO:e} of the first step {initial:.3e} s; the step is set by body \
         '{body}', particle {particle} (global node {node}), whose volume is {volume_ratio:.3e} \
         of its initial volume: the run has gone unstable"
    )]
    TimeStepCollapse {
        /// Step number.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// The stable step (s).
        dt: f64,
        /// The first step (s).
        initial: f64,
        /// Body name.
        body: String,
        /// Index within the body.
        particle: usize,
        /// Global node index.
        node: usize,
        /// The node's volume over its initial volume.
        volume_ratio: f64,
    },
    /// Another rank of a run spread over ranks could not complete the step
    /// ([`super::decomposition`]); its own error is `message`.
    #[error("{message} (on rank {rank})")]
    OnRank {
        /// The rank that failed (the lowest, if several did).
        rank: usize,
        /// Its error.
        message: String,
    },
}

impl StepError {
    /// The global index of the node the error names, if it names one.
    pub fn node(&self) -> Option<usize> {
        match *self {
            StepError::NonFinite { node, .. }
            | StepError::Shape { node, .. }
            | StepError::Material { node, .. }
            | StepError::Runaway { node, .. }
            | StepError::TimeStepCollapse { node, .. } => Some(node),
            StepError::OnRank { .. } => None,
        }
    }
}

/// The part of a node's state that [`StepError::NonFinite`] found bad.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateField {
    /// The position.
    Position,
    /// The velocity.
    Velocity,
    /// The Cauchy stress.
    Stress,
    /// The volume (also non-positive).
    Volume,
}

impl std::fmt::Display for StateField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StateField::Position => "position",
            StateField::Velocity => "velocity",
            StateField::Stress => "stress",
            StateField::Volume => "volume",
        })
    }
}

/// A node faster than this many times the fastest signal of the scenario (the largest
/// initial speed plus the largest elastic wave speed) stops the run with
/// [`StepError::Runaway`].
pub const RUNAWAY_FACTOR: f64 = 10.0;

/// Smallest accepted ratio of the stable time step to the first one (the role of LS-DYNA's
/// `*CONTROL_TERMINATION` `DTMIN`): below it the run stops with
/// [`StepError::TimeStepCollapse`] instead of crawling on.
pub const MIN_TIME_STEP_RATIO: f64 = 1e-3;

impl Simulation {
    /// The chokepoint ([`super::Stage::Measure`], also run after the move): every position,
    /// velocity and stress must be finite, every volume finite and positive, and no node
    /// faster than [`RUNAWAY_FACTOR`] times the fastest signal.
    pub(super) fn check_finite(&mut self) -> Result<(), StepError> {
        let p = &self.particles;
        let limit = RUNAWAY_FACTOR * self.fastest_signal;
        let domain = &self.domain;
        let bad = (0..p.len()).into_par_iter().find_first(|&i| {
            domain.owns(i)
                && !(p.position[i].is_finite()
                    && p.velocity[i].is_finite()
                    && p.stress[i].is_finite()
                    && p.volume[i].is_finite()
                    && p.volume[i] > 0.0
                    && p.velocity[i].length_squared() <= limit * limit)
        });
        match bad {
            None => Ok(()),
            Some(node) if p.velocity[node].is_finite() && p.velocity[node].length() > limit => {
                let (body, particle) = self.locate(node);
                Err(StepError::Runaway {
                    step: self.step,
                    time: self.time,
                    speed: p.velocity[node].length(),
                    signal: self.fastest_signal,
                    body: body.to_string(),
                    particle,
                    node: self.domain.global_node(node),
                })
            }
            Some(node) => {
                let field = if !p.position[node].is_finite() {
                    StateField::Position
                } else if !p.velocity[node].is_finite() {
                    StateField::Velocity
                } else if !p.stress[node].is_finite() {
                    StateField::Stress
                } else {
                    StateField::Volume
                };
                let (body, particle) = self.locate(node);
                Err(StepError::NonFinite {
                    field,
                    step: self.step,
                    time: self.time,
                    body: body.to_string(),
                    particle,
                    node: self.domain.global_node(node),
                })
            }
        }
    }
}
