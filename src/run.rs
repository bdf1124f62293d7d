//! Running a scenario to its end time: the time loop, progress, `history.csv` and
//! `summary.json` (DESIGN.md §1).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use crate::metrics::{cylinder_metrics, CylinderMetrics};
use crate::scenario::Scenario;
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
    /// Cylinder (Taylor-bar) metrics per body.
    pub metrics: BTreeMap<String, BodyMetricsCm>,
    /// Energy balance.
    pub energy: EnergyBalance,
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
    /// An output could not be written.
    #[error("cannot write {path}: {source}")]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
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
/// velocity field) to the scenario's end time.
pub fn run_simulation(
    mut sim: Simulation,
    scenario: &Scenario,
    options: &RunOptions,
) -> Result<RunResult, RunError> {
    let mut history = vec![history_row(&sim)];
    let progress = progress_bar(options.quiet);
    let start = Instant::now();
    let mut next_output = scenario.output_interval;
    let mut failure = None;
    // The solver shortens the last step to land on the end time; stop within a sliver of it.
    while !sim.finished() {
        if let Err(e) = sim.step() {
            failure = Some(e);
            break;
        }
        if sim.time >= next_output || sim.finished() {
            history.push(history_row(&sim));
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
        start.elapsed().as_secs_f64(),
        failure.as_ref(),
    );
    if let Some(dir) = &options.out_dir {
        write_outputs(dir, &summary, &history)?;
    }
    match failure {
        Some(error) => Err(RunError::Step {
            error,
            summary: Box::new(summary),
        }),
        None => Ok(RunResult { summary, history }),
    }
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

fn history_row(sim: &Simulation) -> HistoryRow {
    let first = sim
        .bodies
        .iter()
        .find_map(|b| cylinder_metrics(&sim.particles, b));
    HistoryRow {
        time: sim.time,
        height: first.map_or(f64::NAN, |m| m.height),
        radius: first.map_or(f64::NAN, |m| m.radius),
        energies: sim.energies(),
    }
}

fn summarise(
    scenario: &Scenario,
    sim: &Simulation,
    wall_seconds: f64,
    failure: Option<&StepError>,
) -> Summary {
    let threads = rayon::current_num_threads();
    let node_steps = sim.nodes() as f64 * sim.step as f64;
    let rate = node_steps / wall_seconds.max(1e-12);
    let last = sim.energies();
    Summary {
        scenario: scenario.name.clone(),
        integration: format!("{:?}", scenario.discretisation.integration),
        status: if failure.is_some() {
            "failed"
        } else {
            "completed"
        }
        .into(),
        error: failure.map(|e| e.to_string()),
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
        },
    }
}

/// Write `summary.json` and `history.csv` into `dir` (created if missing). Each file is
/// written to a temporary name and renamed, so a failed write never leaves a half file.
pub fn write_outputs(
    dir: &Path,
    summary: &Summary,
    history: &[HistoryRow],
) -> Result<(), RunError> {
    let err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RunError::Output { path, source }
    };
    std::fs::create_dir_all(dir).map_err(err(dir))?;
    let mut csv = String::from(
        "time_s,height_m,radius_m,kinetic_J,elastic_J,plastic_J,internal_J,wall_J,total_J\n",
    );
    for r in history {
        let e = &r.energies;
        csv.push_str(&format!(
            "{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}\n",
            r.time,
            r.height,
            r.radius,
            e.kinetic,
            e.elastic,
            e.plastic,
            e.elastic + e.plastic,
            e.wall,
            e.total
        ));
    }
    let json = serde_json::to_string_pretty(summary).expect("the summary serialises");
    for (name, text) in [("history.csv", csv), ("summary.json", json)] {
        let path = dir.join(name);
        let tmp = dir.join(format!(".{name}.partial"));
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()?;
            std::fs::rename(&tmp, &path)
        };
        if let Err(source) = write() {
            let _ = std::fs::remove_file(&tmp);
            return Err(RunError::Output { path, source });
        }
    }
    Ok(())
}
