//! Running a scenario to its end time: the time loop, progress, and the recorded steps
//! handed to the recorders ([`crate::record`]) (docs/method.md, "One time step").

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::checkpoint::{self, Checkpoint, CheckpointError, RunProgress, ScenarioSource};
use crate::geometry;
use crate::geometry::Shape;
use crate::metrics::{cylinder_metrics, CavityExpansion, PenetrationProbe};
use crate::record::summary::SummaryRecorder;
use crate::record::{Frame, RecordError, Recorder, Recorders};
use crate::report::{
    signal_name, utc_timestamp, EnergyBalance, HistoryRow, MaterialMaxima, PenetrationSummary,
    ResumedFrom, Status, Summary, COMMIT, VERSION,
};
use crate::scenario::Scenario;
use crate::solver::{Comm, Simulation, StepError};

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Where `summary.json` and `history.csv` go (none: nothing is written).
    pub out_dir: Option<PathBuf>,
    /// Hide the progress bar even on a terminal.
    pub quiet: bool,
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
    /// A checkpoint could not be written; the run stopped there (the checkpoints written
    /// before stay).
    #[error("checkpoint {error}")]
    Checkpoint {
        /// What failed.
        error: CheckpointError,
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
    /// The signal number of the stop request that ended the run early, if one did
    /// ([`RunControl::stop`]).
    pub stopped_by: Option<i32>,
    /// The last checkpoint written, if any.
    pub checkpoint: Option<PathBuf>,
    /// The simulation as the run left it.
    pub simulation: Simulation,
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
    sim: Simulation,
    scenario: &Scenario,
    quiet: bool,
    recorder: &mut dyn Recorder,
) -> Result<RunResult, RunError> {
    run_controlled(sim, scenario, quiet, &RunControl::default(), recorder)
}

/// What the time loop does beside stepping to the end time: stop when asked, write
/// checkpoints, continue from one.
#[derive(Clone, Debug, Default)]
pub struct RunControl {
    /// A stop request: a signal number (`SIGINT` 2, `SIGTERM` 15) stored here by a signal
    /// handler (or anything else) ends the run after the step in progress, with a
    /// checkpoint if [`Self::checkpoints`] says where; 0 runs on.
    pub stop: Option<Arc<AtomicUsize>>,
    /// Where and how often to write checkpoints (none: never, not even when stopped).
    pub checkpoints: Option<CheckpointPolicy>,
    /// The checkpointed run this one continues (none: it starts at t = 0).
    pub resume: Option<Resume>,
}

/// Where and how often a run writes checkpoints ([`crate::checkpoint`]); it always writes
/// one when it is stopped.
#[derive(Clone, Debug)]
pub struct CheckpointPolicy {
    /// Directory of the checkpoint files.
    pub dir: PathBuf,
    /// Every this much simulated time (s).
    pub every: Option<f64>,
    /// Every this much wall time (s).
    pub every_wall: Option<f64>,
    /// The scenario as the user gave it, stored in each checkpoint.
    pub scenario: ScenarioSource,
}

/// A run continued from a checkpoint: its file, and the progress the checkpoint holds
/// (the simulation given to the loop holds its state, [`Simulation::restore`], and with it
/// the checkpoint's step and time).
#[derive(Clone, Debug)]
pub struct Resume {
    /// The checkpoint file.
    pub checkpoint: PathBuf,
    /// The time loop's progress at the checkpoint.
    pub progress: RunProgress,
}

/// Run `sim` as [`run_recorded`] does, under `control`. A stopped run ends with status
/// [`Status::Interrupted`], its checkpoint written and every recorder finished.
///
/// A resumed run records no frame at its start (the checkpoint's step was recorded, if it
/// was a recorded step, by the run that wrote it): its first frame is the first output
/// after the checkpoint. The recorders are told the history before it
/// ([`Recorder::continue_from`]).
pub fn run_controlled(
    mut sim: Simulation,
    scenario: &Scenario,
    quiet: bool,
    control: &RunControl,
    recorder: &mut dyn Recorder,
) -> Result<RunResult, RunError> {
    // Spread over ranks, rank 0 records, writes the checkpoints and shows the progress;
    // every decision to stop is taken by all ranks together.
    let comm = sim.domain().shared_comm();
    let root = comm.rank() == 0;
    let progress = progress_bar(quiet || !root);
    let start = Instant::now();
    let policy = control.checkpoints.as_ref();
    let mut run = match &control.resume {
        Some(resume) => resume.progress.clone(),
        None => RunProgress {
            history: Vec::new(),
            next_output: scenario.output_interval,
            wall_seconds: 0.0,
            started: now(),
        },
    };
    let wall_before = run.wall_seconds;
    let resumed_from = control.resume.as_ref().map(|r| ResumedFrom {
        checkpoint: r.checkpoint.display().to_string(),
        step: sim.step,
        time: sim.time,
    });
    // This run's own checkpoint schedule, whatever the resumed one's was.
    let checkpoint_after = |t: f64| {
        policy
            .and_then(|p| p.every)
            .map_or(f64::INFINITY, |every| ((t / every).floor() + 1.0) * every)
    };
    let mut next_checkpoint = checkpoint_after(sim.time);
    let probe = scenario.penetration.as_ref().and_then(|spec| {
        let whole = sim.assembled()?;
        let index = |name: &str| {
            whole
                .bodies
                .iter()
                .position(|b| b.name == name)
                .expect("validated body name")
        };
        Some(PenetrationProbe::new(
            &whole.particles,
            &whole.bodies,
            index(&spec.projectile),
            index(&spec.target),
        ))
    });
    let probe = probe.as_ref();
    let started = match &control.resume {
        Some(_) if root => recorder.continue_from(&run.history),
        Some(_) => Ok(()),
        None => record(&sim, probe, recorder, &mut run.history),
    };
    let mut failure = agree(&*comm, started.err().map(Failure::Record));
    let mut recorded_step = sim.step;
    let mut checkpoints = Checkpoints::default();
    let mut last_checkpoint_wall = Instant::now();
    let mut stopped_by = None;
    // The solver shortens the last step to land on the end time; stop within a sliver of it.
    while failure.is_none() && !sim.finished() {
        // A failed step fails on every rank at once ([`Simulation::step`]).
        if let Err(e) = sim.step() {
            failure = Some(Failure::Step(e));
            break;
        }
        if sim.time >= run.next_output || sim.finished() {
            let recorded = record(&sim, probe, recorder, &mut run.history);
            failure = agree(&*comm, recorded.err().map(Failure::Record));
            if failure.is_some() {
                break;
            }
            recorded_step = sim.step;
            run.next_output =
                ((sim.time / scenario.output_interval).floor() + 1.0) * scenario.output_interval;
            let elapsed = start.elapsed().as_secs_f64();
            progress.set_position((1000.0 * sim.time / scenario.end_time) as u64);
            progress.set_message(format!(
                "t = {:.3e} s, {:.0} steps/s",
                sim.time,
                sim.step as f64 / elapsed.max(1e-9)
            ));
        }
        let signal = control
            .stop
            .as_ref()
            .map_or(0, |s| s.load(Ordering::SeqCst));
        let signal = comm.max(signal as f64) as usize;
        if let Some(policy) = policy {
            let due = sim.time >= next_checkpoint
                || policy
                    .every_wall
                    .is_some_and(|s| last_checkpoint_wall.elapsed().as_secs_f64() >= s);
            if comm.any(due) || signal != 0 {
                if sim.time >= next_checkpoint {
                    next_checkpoint = checkpoint_after(sim.time);
                }
                run.wall_seconds = wall_before + start.elapsed().as_secs_f64();
                let written = match sim.assembled() {
                    Some(whole) => checkpoints.write(policy, &whole, &run),
                    None => Ok(()),
                };
                failure = agree(&*comm, written.err().map(Failure::Checkpoint));
                if failure.is_some() {
                    break;
                }
                last_checkpoint_wall = Instant::now();
            }
        }
        if signal != 0 {
            stopped_by = Some(signal as i32);
            if recorded_step != sim.step {
                let recorded = record(&sim, probe, recorder, &mut run.history);
                failure = agree(&*comm, recorded.err().map(Failure::Record));
            }
            break;
        }
    }
    progress.finish_and_clear();
    let outcome = Outcome {
        error: failure.as_ref().map(|f| match f {
            Failure::Step(e) => e.to_string(),
            Failure::Record(e) => e.to_string(),
            Failure::Checkpoint(e) => e.to_string(),
        }),
        stopped_by,
        checkpoint: checkpoints.last().map(|p| p.display().to_string()),
        resumed_from,
    };
    let whole = sim.assembled();
    let summary = summarise(
        scenario,
        &run.started,
        whole.as_deref().unwrap_or(&sim),
        probe,
        &run.history,
        wall_before + start.elapsed().as_secs_f64(),
        outcome,
    );
    drop(whole);
    let finished = if root {
        recorder.finish(&summary)
    } else {
        Ok(())
    };
    match (failure, finished) {
        (Some(Failure::Step(error)), _) => Err(RunError::Step {
            error,
            summary: Box::new(summary),
        }),
        (Some(Failure::Checkpoint(error)), _) => Err(RunError::Checkpoint {
            error,
            summary: Box::new(summary),
        }),
        (Some(Failure::Record(error)), _) | (None, Err(error)) => Err(RunError::Record {
            error,
            summary: Box::new(summary),
        }),
        (None, Ok(())) => Ok(RunResult {
            summary,
            history: run.history,
            stopped_by,
            checkpoint: checkpoints.last().map(Path::to_path_buf),
            simulation: sim,
        }),
    }
}

/// The `summary.json` of a run of `scenario` that failed before its first step, with
/// `error` (a recorder that could not be opened): status [`Status::Failed`], the set-up
/// state of `sim` (its counts, initial metrics and energies), no history.
pub fn summary_before_start(scenario: &Scenario, sim: &Simulation, error: String) -> Summary {
    let outcome = Outcome {
        error: Some(error),
        stopped_by: None,
        checkpoint: None,
        resumed_from: None,
    };
    summarise(scenario, &now(), sim, None, &[], 0.0, outcome)
}

/// The current time as [`utc_timestamp`] writes it.
fn now() -> String {
    utc_timestamp(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
    )
}

/// The checkpoints a run has written, oldest first; only the last
/// [`checkpoint::KEPT`] stay on disk.
#[derive(Default)]
struct Checkpoints {
    written: VecDeque<PathBuf>,
}

impl Checkpoints {
    /// Write the checkpoint of `sim` and `run` into the policy's directory, then delete the
    /// oldest beyond [`checkpoint::KEPT`].
    fn write(
        &mut self,
        policy: &CheckpointPolicy,
        sim: &Simulation,
        run: &RunProgress,
    ) -> Result<(), CheckpointError> {
        let path = checkpoint::file_name(&policy.dir, sim.step);
        if self.written.back() == Some(&path) {
            return Ok(());
        }
        let c = Checkpoint::new(policy.scenario.clone(), run.clone(), sim.state());
        checkpoint::write(&path, &c)?;
        self.written.push_back(path);
        while self.written.len() > checkpoint::KEPT {
            if let Some(old) = self.written.pop_front() {
                let _ = std::fs::remove_file(old);
            }
        }
        Ok(())
    }

    /// The newest.
    fn last(&self) -> Option<&Path> {
        self.written.back().map(PathBuf::as_path)
    }
}

/// What stopped a run early.
enum Failure {
    Step(StepError),
    Record(RecordError),
    Checkpoint(CheckpointError),
}

/// `failure` of rank 0's recorders or checkpoints made known to every rank (collective):
/// the others stop with the note that rank 0 failed (rank 0 reports its own error).
fn agree(comm: &dyn Comm, failure: Option<Failure>) -> Option<Failure> {
    if !comm.any(failure.is_some()) {
        return None;
    }
    failure.or_else(|| {
        Some(Failure::Record(RecordError {
            target: "the outputs of rank 0".into(),
            reason: "rank 0 could not write them".into(),
        }))
    })
}

/// How the loop ended, for the summary.
struct Outcome {
    error: Option<String>,
    stopped_by: Option<i32>,
    checkpoint: Option<String>,
    resumed_from: Option<ResumedFrom>,
}

/// Record the current state of `sim`: its history row, and the frame to `recorder` (spread
/// over ranks, the state gathered on rank 0, which records it; collective).
fn record(
    sim: &Simulation,
    probe: Option<&PenetrationProbe>,
    recorder: &mut dyn Recorder,
    history: &mut Vec<HistoryRow>,
) -> Result<(), RecordError> {
    let Some(sim) = sim.assembled() else {
        return Ok(());
    };
    let mut frame = Frame::new(
        sim.step,
        sim.time,
        &sim.particles,
        &sim.bodies,
        sim.energies(),
        sim.symmetry_floor(),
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
    started: &str,
    sim: &Simulation,
    probe: Option<&PenetrationProbe>,
    history: &[HistoryRow],
    wall_seconds: f64,
    outcome: Outcome,
) -> Summary {
    let threads = rayon::current_num_threads();
    let node_steps = sim.nodes() as f64 * sim.step as f64;
    let rate = node_steps / wall_seconds.max(1e-12);
    let last = sim.energies();
    Summary {
        scenario: scenario.name.clone(),
        version: VERSION,
        commit: COMMIT,
        started: started.to_string(),
        integration: scenario.discretisation.integration,
        status: match (&outcome.error, outcome.stopped_by) {
            (Some(_), _) => Status::Failed,
            (None, Some(_)) => Status::Interrupted,
            (None, None) => Status::Completed,
        },
        error: outcome.error,
        stopped_by: outcome.stopped_by.map(signal_name),
        checkpoint: outcome.checkpoint,
        resumed_from: outcome.resumed_from,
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
        contact_searches: sim.contact_searches(),
        metrics: sim
            .bodies
            .iter()
            .filter_map(|b| {
                cylinder_metrics(&sim.particles, b, sim.symmetry_floor())
                    .map(|m| (b.name.clone(), m.into()))
            })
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
        contact_pairs: sim.contact_pairs(),
        material_maxima: history
            .iter()
            .fold(MaterialMaxima::default(), |m, r| m.max(r.maxima)),
        constant_basis_nodes: sim.constant_basis_nodes(),
        constant_basis_nodes_max: sim.constant_basis_nodes_max,
        parallel: sim.domain().totals.map(|t| t.counters),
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
