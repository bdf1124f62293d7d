//! Running a scenario to its end time: the time loop, progress, and the recorded steps
//! handed to the recorders ([`crate::record`]) (DESIGN.md §1).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use crate::geometry;
use crate::metrics::{cylinder_metrics, CavityExpansion, CylinderMetrics, PenetrationProbe};
use crate::record::summary::SummaryRecorder;
use crate::record::{Frame, RecordError, Recorder, Recorders};
use crate::scenario::{Scenario, Shape};
use crate::solver::{Energies, Simulation, StepError};

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Where `summary.json` and `history.csv` go (none: nothing is written).
    pub out_dir: Option<PathBuf>,
    /// Hide the progress bar even on a terminal.
    pub quiet: bool,
}

/// One row of `history.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HistoryRow {
    /// Simulated time (s).
    pub time: f64,
    /// Height of the first cylindrical body (m), NaN if there is none.
    pub height: f64,
    /// Impact-face radius of the first cylindrical body (m), NaN if there is none.
    pub radius: f64,
    /// Depth of penetration (m), NaN without a penetration spec ([`PenetrationProbe`]).
    pub penetration_depth: f64,
    /// Projectile velocity along -z (m/s), NaN without a penetration spec.
    pub projectile_velocity: f64,
    /// Energies (J).
    pub energies: Energies,
}

/// Metrics of one body, in centimetres as the Taylor-bar literature reports them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BodyMetricsCm {
    /// Final height (cm): extent of centres plus one lattice step.
    pub height_cm: f64,
    /// Impact-face radius (cm): x and y extents of the face nodes plus half a lattice step
    /// each side, averaged and halved.
    pub radius_cm: f64,
    /// Extent of particle centres (cm).
    pub height_centres_cm: f64,
    /// Impact-face radius from the particle-centre extents alone (cm).
    pub radius_centres_cm: f64,
    /// Largest node distance from the axis plus half a step (cm).
    pub radius_max_cm: f64,
    /// Radius of the initial bottom layer (cm), see
    /// [`CylinderMetrics::radius_bottom_layer`].
    pub radius_bottom_layer_cm: f64,
    /// Footprint radius averaged around the rim (cm), see [`CylinderMetrics::radius_rim`].
    pub radius_rim_cm: f64,
    /// Impact-face roughness (per lattice step), see [`CylinderMetrics::face_roughness`].
    pub face_roughness: f64,
}

impl From<CylinderMetrics> for BodyMetricsCm {
    fn from(m: CylinderMetrics) -> Self {
        Self {
            height_cm: m.height * 100.0,
            radius_cm: m.radius * 100.0,
            height_centres_cm: m.height_centres * 100.0,
            radius_centres_cm: m.radius_centres * 100.0,
            radius_max_cm: m.radius_max * 100.0,
            radius_bottom_layer_cm: m.radius_bottom_layer * 100.0,
            radius_rim_cm: m.radius_rim * 100.0,
            face_roughness: m.face_roughness,
        }
    }
}

/// The energy balance at the end of the run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EnergyBalance {
    /// Kinetic energy at t = 0 (J).
    pub initial_kinetic: f64,
    /// Final energies (J).
    pub last: Energies,
    /// `(total - initial_kinetic) / initial_kinetic` (NaN if nothing moved at the start).
    pub relative_error: f64,
    /// `wall / initial_kinetic`.
    pub wall_share: f64,
    /// `vc_correction / initial_kinetic`: `relative_error + vc_correction_share` is the
    /// balance with the VC correction's work counted (zero for the other schemes).
    pub vc_correction_share: f64,
}

/// The band within which the energy balance closes in the validation runs and the tests
/// (README, "Validation"; `tests/taylor_bar.rs`, `tests/penetration.rs`), as a fraction of
/// the initial kinetic energy. Every Taylor-bar, penetration and perforation row of the
/// README's validation tables that completes closes within it, save DNI's full bar on the
/// plane (+4.1 %), which its spurious modes push out; so does SNNI's coarse bar at CFL 0.8
/// (+5.4 %). Outside it `slrkpm run` warns ([`EnergyBalance::warning`]).
pub const ENERGY_BALANCE_BAND: f64 = 0.02;

impl EnergyBalance {
    /// What the balance leaves unexplained once the VC correction's work is counted:
    /// `relative_error + vc_correction_share`, `relative_error` for the schemes without the
    /// correction (its work is booked on its own, [`Energies::vc_correction`]).
    pub fn unexplained(&self) -> f64 {
        self.relative_error + self.vc_correction_share
    }

    /// The warning to give when [`Self::unexplained`] is outside [`ENERGY_BALANCE_BAND`]
    /// (none if it is inside, or undefined because nothing moved at the start).
    pub fn warning(&self) -> Option<String> {
        let unexplained = self.unexplained();
        (unexplained.abs() > ENERGY_BALANCE_BAND).then(|| {
            format!(
                "the energy balance is off by {:+.2} % of the initial kinetic energy, outside \
                 the {} % that the validation runs close within: the step may be too long for \
                 this integration (a smaller `cfl`), or spurious modes of an unstabilised one \
                 (Dni, Snni, VcSnni) may be pumping energy (README, \"Validation\")",
                100.0 * unexplained,
                100.0 * ENERGY_BALANCE_BAND
            )
        })
    }
}

/// Contents of `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Nodal integration scheme.
    pub integration: String,
    /// `completed` or `failed`.
    pub status: String,
    /// The error that stopped the run, if any.
    pub error: Option<String>,
    /// Total nodes.
    pub nodes: usize,
    /// Nodes per body.
    pub body_nodes: BTreeMap<String, usize>,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached (s).
    pub simulated_time: f64,
    /// Wall time of the loop (s).
    pub wall_seconds: f64,
    /// Rayon threads.
    pub threads: usize,
    /// `nodes * steps / wall_seconds`.
    pub node_steps_per_second: f64,
    /// The same per thread.
    pub node_steps_per_second_per_thread: f64,
    /// Wall seconds per stage.
    pub stage_seconds: BTreeMap<String, f64>,
    /// Neighbour pairs in the last list (mean per node).
    pub mean_neighbours: f64,
    /// Steps whose neighbour stage ran a k-d tree search (the others filtered the Verlet
    /// candidates).
    pub neighbour_searches: u64,
    /// Steps whose contact stage ran a k-d tree search for its candidates (the others
    /// reused them, or had none, [`crate::contact`]).
    pub contact_searches: u64,
    /// Cylinder (Taylor-bar) metrics per body.
    pub metrics: BTreeMap<String, BodyMetricsCm>,
    /// Energy balance.
    pub energy: EnergyBalance,
    /// Penetration results, if the scenario asks for them.
    pub penetration: Option<PenetrationSummary>,
    /// Mean wall time per step of each stage (ms).
    pub stage_milliseconds_per_step: BTreeMap<String, f64>,
    /// Contact pairs in the last step (each counted from both sides).
    pub contact_pairs: usize,
    /// Nodes whose cell had a point on the constant basis in the last step
    /// ([`crate::scenario::UnresolvedBasis::ConstantBasis`]; zero otherwise).
    pub constant_basis_nodes: usize,
    /// The most such nodes in any one step.
    pub constant_basis_nodes_max: usize,
}

/// The penetration results of `summary.json` ([`crate::scenario::PenetrationSpec`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PenetrationSummary {
    /// Projectile body.
    pub projectile: String,
    /// Target body.
    pub target: String,
    /// Final depth of the projectile's lowest point below the target's initial top
    /// surface (m).
    pub depth_m: f64,
    /// The largest depth reached (m).
    pub max_depth_m: f64,
    /// Final depth over the projectile's diameter (if it is a nosed rod).
    pub depth_over_diameter: Option<f64>,
    /// The cavity-expansion depth for a rigid projectile of this mass and nose at the
    /// striking speed, over the diameter ([`CavityExpansion::depth`]; nosed rods only).
    pub cavity_expansion_depth_over_diameter: Option<f64>,
    /// Striking speed along -z (m/s).
    pub striking_velocity_m_s: f64,
    /// Final projectile velocity along -z (m/s): the residual velocity.
    pub residual_velocity_m_s: f64,
    /// The target's thickness along z (m): its height if it is a cylinder or a box.
    pub target_thickness_m: Option<f64>,
    /// Whether the projectile's lowest point has passed the target's initial rear face.
    pub perforated: bool,
    /// The residual velocity of a rigid projectile through the thick-target
    /// cavity-expansion resistance over the target's thickness
    /// ([`CavityExpansion::residual_velocity`]: a reference for a plate, not a prediction;
    /// nosed rods into cylinders or boxes only).
    pub cavity_expansion_residual_velocity_m_s: Option<f64>,
    /// `(time s, velocity along -z m/s, depth m)` at every recorded step.
    pub history: Vec<[f64; 3]>,
}

/// A run that stopped early: the error, with the summary as far as it got (already written
/// when an output directory was given).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The physics failed.
    #[error("{error}")]
    Step {
        /// What failed.
        error: StepError,
        /// Summary up to the failure.
        summary: Box<Summary>,
    },
    /// A recorder could not write its output; the run stopped there (the summary, if one
    /// was asked for, is written with status `failed` unless it is what failed).
    #[error("{error}")]
    Record {
        /// What failed.
        error: RecordError,
        /// Summary up to the failure.
        summary: Box<Summary>,
    },
}

/// The result of a completed run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// What went into `summary.json`.
    pub summary: Summary,
    /// What went into `history.csv`.
    pub history: Vec<HistoryRow>,
}

/// Run `scenario` to its end time.
pub fn run(scenario: &Scenario, options: &RunOptions) -> Result<RunResult, RunError> {
    run_simulation(Simulation::new(scenario), scenario, options)
}

/// Run an already set-up simulation of `scenario` (e.g. one given a prescribed initial
/// velocity field) to the scenario's end time, writing `summary.json` and `history.csv` to
/// `options.out_dir` if given.
pub fn run_simulation(
    sim: Simulation,
    scenario: &Scenario,
    options: &RunOptions,
) -> Result<RunResult, RunError> {
    let mut recorders = Recorders::new();
    if let Some(dir) = &options.out_dir {
        recorders.push(Box::new(SummaryRecorder::new(dir)));
    }
    run_recorded(sim, scenario, options.quiet, &mut recorders)
}

/// Run `sim` to the scenario's end time, handing the state at t = 0, at every output
/// interval and at the last step to `recorder`, and the summary to its `finish`. A
/// recorder that fails stops the run.
pub fn run_recorded(
    mut sim: Simulation,
    scenario: &Scenario,
    quiet: bool,
    recorder: &mut dyn Recorder,
) -> Result<RunResult, RunError> {
    let mut history = Vec::new();
    let progress = progress_bar(quiet);
    let start = Instant::now();
    let mut next_output = scenario.output_interval;
    let probe = scenario.penetration.as_ref().map(|spec| {
        let index = |name: &str| {
            sim.bodies
                .iter()
                .position(|b| b.name == name)
                .expect("validated body name")
        };
        PenetrationProbe::new(
            &sim.particles,
            &sim.bodies,
            index(&spec.projectile),
            index(&spec.target),
        )
    });
    let probe = probe.as_ref();
    let mut failure = record(&sim, probe, recorder, &mut history)
        .err()
        .map(Failure::Record);
    // The solver shortens the last step to land on the end time; stop within a sliver of it.
    while failure.is_none() && !sim.finished() {
        if let Err(e) = sim.step() {
            failure = Some(Failure::Step(e));
            break;
        }
        if sim.time >= next_output || sim.finished() {
            if let Err(e) = record(&sim, probe, recorder, &mut history) {
                failure = Some(Failure::Record(e));
                break;
            }
            next_output =
                ((sim.time / scenario.output_interval).floor() + 1.0) * scenario.output_interval;
            let elapsed = start.elapsed().as_secs_f64();
            progress.set_position((1000.0 * sim.time / scenario.end_time) as u64);
            progress.set_message(format!(
                "t = {:.3e} s, {:.0} steps/s",
                sim.time,
                sim.step as f64 / elapsed.max(1e-9)
            ));
        }
    }
    progress.finish_and_clear();
    let summary = summarise(
        scenario,
        &sim,
        probe,
        &history,
        start.elapsed().as_secs_f64(),
        failure.as_ref().map(|f| match f {
            Failure::Step(e) => e.to_string(),
            Failure::Record(e) => e.to_string(),
        }),
    );
    let finished = recorder.finish(&summary);
    match (failure, finished) {
        (Some(Failure::Step(error)), _) => Err(RunError::Step {
            error,
            summary: Box::new(summary),
        }),
        (Some(Failure::Record(error)), _) | (None, Err(error)) => Err(RunError::Record {
            error,
            summary: Box::new(summary),
        }),
        (None, Ok(())) => Ok(RunResult { summary, history }),
    }
}

/// What stopped a run early.
enum Failure {
    Step(StepError),
    Record(RecordError),
}

/// Record the current state of `sim`: its history row, and the frame to `recorder`.
fn record(
    sim: &Simulation,
    probe: Option<&PenetrationProbe>,
    recorder: &mut dyn Recorder,
    history: &mut Vec<HistoryRow>,
) -> Result<(), RecordError> {
    let mut frame = Frame::new(
        sim.step,
        sim.time,
        &sim.particles,
        &sim.bodies,
        sim.energies(),
    );
    if let Some(probe) = probe {
        frame.history.penetration_depth = probe.depth(&sim.particles, &sim.bodies);
        frame.history.projectile_velocity = probe.velocity(&sim.particles, &sim.bodies);
    }
    history.push(frame.history);
    recorder.record(&frame)
}

fn progress_bar(quiet: bool) -> ProgressBar {
    let target = if quiet {
        ProgressDrawTarget::hidden()
    } else {
        // Hidden by indicatif itself when stderr is not a terminal.
        ProgressDrawTarget::stderr()
    };
    let bar = ProgressBar::with_draw_target(Some(1000), target);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} [{elapsed_precise}, ETA {eta}]")
            .expect("the template is valid"),
    );
    bar
}

fn summarise(
    scenario: &Scenario,
    sim: &Simulation,
    probe: Option<&PenetrationProbe>,
    history: &[HistoryRow],
    wall_seconds: f64,
    error: Option<String>,
) -> Summary {
    let threads = rayon::current_num_threads();
    let node_steps = sim.nodes() as f64 * sim.step as f64;
    let rate = node_steps / wall_seconds.max(1e-12);
    let last = sim.energies();
    Summary {
        scenario: scenario.name.clone(),
        integration: format!("{:?}", scenario.discretisation.integration),
        status: if error.is_some() {
            "failed"
        } else {
            "completed"
        }
        .into(),
        error,
        nodes: sim.nodes(),
        body_nodes: sim
            .bodies
            .iter()
            .map(|b| (b.name.clone(), b.nodes.len()))
            .collect(),
        steps: sim.step,
        simulated_time: sim.time,
        wall_seconds,
        threads,
        node_steps_per_second: rate,
        node_steps_per_second_per_thread: rate / threads as f64,
        stage_seconds: sim
            .stage_times
            .named()
            .into_iter()
            .map(|(n, s)| (n.to_string(), s))
            .collect(),
        mean_neighbours: sim.neighbour_pairs() as f64 / sim.nodes().max(1) as f64,
        neighbour_searches: sim.neighbour_searches(),
        contact_searches: sim.contact.searches(),
        metrics: sim
            .bodies
            .iter()
            .filter_map(|b| cylinder_metrics(&sim.particles, b).map(|m| (b.name.clone(), m.into())))
            .collect(),
        energy: EnergyBalance {
            initial_kinetic: sim.initial_kinetic,
            last,
            relative_error: (last.total - sim.initial_kinetic) / sim.initial_kinetic,
            wall_share: last.wall / sim.initial_kinetic,
            vc_correction_share: last.vc_correction / sim.initial_kinetic,
        },
        penetration: probe.map(|probe| penetration_summary(scenario, sim, probe, history)),
        stage_milliseconds_per_step: sim
            .stage_times
            .named()
            .into_iter()
            .map(|(n, s)| (n.to_string(), 1e3 * s / sim.step.max(1) as f64))
            .collect(),
        contact_pairs: sim.contact.pairs(),
        constant_basis_nodes: sim.constant_basis_nodes(),
        constant_basis_nodes_max: sim.constant_basis_nodes_max,
    }
}

/// The penetration results from the recorded history and the final state.
fn penetration_summary(
    scenario: &Scenario,
    sim: &Simulation,
    probe: &PenetrationProbe,
    history: &[HistoryRow],
) -> PenetrationSummary {
    let (projectile, target) = (
        &scenario.bodies[probe.projectile],
        &scenario.bodies[probe.target],
    );
    let depth = probe.depth(&sim.particles, &sim.bodies);
    let striking = -projectile.velocity.z;
    let diameter = match projectile.shape {
        Shape::NosedRod { diameter, .. } => Some(diameter),
        _ => None,
    };
    let m = &target.material;
    let model = diameter.map(|d| {
        let model = CavityExpansion {
            mass: projectile.material.density * geometry::volume(&projectile.shape),
            nose_radius: 0.5 * d,
            yield_stress: m.yield_stress,
            youngs_modulus: m.youngs_modulus,
            density: m.density,
        };
        (d, model)
    });
    let thickness = match target.shape {
        Shape::Cylinder { height, .. } => Some(height),
        Shape::Box { min, max } => Some(max.z - min.z),
        _ => None,
    };
    PenetrationSummary {
        projectile: projectile.name.clone(),
        target: target.name.clone(),
        depth_m: depth,
        max_depth_m: history
            .iter()
            .map(|r| r.penetration_depth)
            .fold(depth, f64::max),
        depth_over_diameter: diameter.map(|d| depth / d),
        cavity_expansion_depth_over_diameter: model.map(|(d, model)| model.depth(striking) / d),
        striking_velocity_m_s: striking,
        residual_velocity_m_s: probe.velocity(&sim.particles, &sim.bodies),
        target_thickness_m: thickness,
        perforated: thickness.is_some_and(|h| depth > h),
        cavity_expansion_residual_velocity_m_s: model
            .zip(thickness)
            .map(|((_, model), h)| model.residual_velocity(striking, h)),
        history: history
            .iter()
            .map(|r| [r.time, r.projectile_velocity, r.penetration_depth])
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn balance(relative_error: f64, vc_correction_share: f64) -> EnergyBalance {
        EnergyBalance {
            initial_kinetic: 1.0,
            last: Energies::default(),
            relative_error,
            wall_share: 0.0,
            vc_correction_share,
        }
    }

    /// The measured balances of the README: SNNI's coarse bar at CFL 0.8 (+5.4 %) warns,
    /// the coarse VC-NSNI bar (+1.71 % with the VC correction's −1.48 %) and VC-NSNI's full
    /// bar on the kernel-contact wall (−0.02 %, +0.12 %) do not; a VC run whose raw balance
    /// is outside the band but whose correction accounts for it does not either, and a run
    /// that started at rest (NaN) cannot.
    #[test]
    fn energy_warning_outside_the_band_only() {
        let warning = balance(0.054, 0.0).warning().expect("+5.4 % warns");
        assert!(warning.contains("+5.40 %"), "{warning}");
        assert!(warning.contains("outside the 2 %"), "{warning}");
        assert!(balance(-0.054, 0.0).warning().is_some());
        assert_eq!(balance(0.0171, -0.0148).warning(), None);
        assert_eq!(balance(-0.0002, 0.0012).warning(), None);
        assert_eq!(balance(0.035, -0.03).warning(), None);
        assert!(balance(0.01, 0.015).warning().is_some());
        assert_eq!(balance(f64::NAN, 0.0).warning(), None);
    }
}
