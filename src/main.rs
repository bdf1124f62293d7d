//! `slrkpm`: run, resume or check an SL-RKPM scenario, or plot a finished run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use signal_hook::consts::{SIGINT, SIGTERM};
use slrkpm::check::{self, prepare, Placement};
use slrkpm::checkpoint::{self, ScenarioSource};
use slrkpm::plot::plot;
use slrkpm::record::summary::SummaryRecorder;
use slrkpm::record::Recorder;
use slrkpm::record::{self, ColorBy, RecordOptions, DEFAULT_RERUN_URL};
use slrkpm::report::{signal_name, Summary, COMMIT, VERSION};
use slrkpm::run::{run_controlled, summary_before_start, CheckpointPolicy, Resume, RunControl};
use slrkpm::scenario;
use slrkpm::solver::{Comm, Simulation};

/// Explicit semi-Lagrangian RKPM for impact and penetration of solids.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario to its end time; write summary.json, history.csv and an MCAP
    /// recording, VTK files and a Rerun stream if asked. Ctrl-C (SIGINT) or SIGTERM stops
    /// it after the step in progress with a checkpoint to resume from; a second signal
    /// ends it at once.
    Run {
        /// Scenario file (RON).
        file: PathBuf,
        /// Override a scalar of the scenario, e.g. `--set bodies[bar].velocity.z=-300`
        /// (repeatable; the path syntax is in docs/scenarios.md).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        overrides: Vec<String>,
        #[command(flatten)]
        outputs: Outputs,
    },
    /// Continue a run from a checkpoint, bitwise as if it had never stopped. The outputs
    /// are new files in --out; its history.csv holds the rows before the checkpoint too.
    Resume {
        /// Checkpoint file (`checkpoint-<step>.slrkpm` in a run's output directory).
        checkpoint: PathBuf,
        /// Change `end_time` or `output_interval` (repeatable); nothing else can change
        /// on resume.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        overrides: Vec<String>,
        #[command(flatten)]
        outputs: Outputs,
    },
    /// Write PNG plots of a finished run: height, radius and energies against time, and
    /// the final profile and plastic-strain section of each cylindrical body.
    Plot {
        /// The run's output directory (with history.csv).
        dir: PathBuf,
        /// The run's MCAP recording, for the final profile [default: <dir>/particles.mcap].
        #[arg(long, value_name = "FILE")]
        mcap: Option<PathBuf>,
    },
    /// Validate a scenario and print what a run would cost, without running it: nodes,
    /// time step, steps, recorded frames, MCAP size, memory and a rough wall time.
    Check {
        /// Scenario file (RON).
        file: PathBuf,
        /// Override a scalar of the scenario (repeatable).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        overrides: Vec<String>,
        /// Report a run that exceeds a bound on its size (as `run --force` would run it)
        /// instead of refusing it.
        #[arg(long)]
        force: bool,
    },
}

/// What a run writes and how it runs: the options `run` and `resume` share.
#[derive(clap::Args, Debug)]
struct Outputs {
    /// Output directory [default: out/<scenario name>; for resume,
    /// <checkpoint's directory>/resumed-<step>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Rayon threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// MCAP recording of particle frames, metrics and energies [default: <out>/particles.mcap].
    #[arg(long, value_name = "FILE", conflicts_with = "no_mcap")]
    mcap: Option<PathBuf>,
    /// Write no MCAP recording.
    #[arg(long)]
    no_mcap: bool,
    /// Stream live to a running Rerun viewer (at the default address unless --rerun-url).
    #[arg(long)]
    rerun: bool,
    /// Address of the Rerun viewer to stream to (implies --rerun).
    #[arg(long, value_name = "URL")]
    rerun_url: Option<String>,
    /// Save a Rerun recording (.rrd) to this file.
    #[arg(long, value_name = "FILE")]
    rrd: Option<PathBuf>,
    /// Field that colours the particles in Rerun.
    #[arg(long, value_enum, default_value_t = ColorBy::Eps)]
    color_by: ColorBy,
    /// Write VTK files into this directory (created if missing): one `.vtu` per body and
    /// recorded step and a `.pvd` collection of them with their times, for ParaView.
    #[arg(long, value_name = "DIR")]
    vtk: Option<PathBuf>,
    /// After the run, write the plots of `slrkpm plot` into the output directory.
    #[arg(long)]
    plot: bool,
    /// Write a checkpoint into the output directory every this many simulated seconds
    /// (the last two are kept).
    #[arg(long, value_name = "SECONDS")]
    checkpoint_every: Option<f64>,
    /// Write a checkpoint every this many wall-clock seconds (the last two are kept).
    #[arg(long, value_name = "SECONDS")]
    checkpoint_every_wall: Option<f64>,
    /// Run even if the run exceeds a bound on its size: more than 1e8 steps, 1e5
    /// recorded frames or 100 GB of MCAP recording (see `slrkpm check`).
    #[arg(long)]
    force: bool,
}

/// This process's rank (0 in a single process): only rank 0 prints.
static RANK: AtomicUsize = AtomicUsize::new(0);

fn main() -> ExitCode {
    if let Some(launch) = ParallelLaunch::from_env() {
        RANK.store(launch.rank as usize, Ordering::Relaxed);
    }
    // A usage error (or --help) is printed by rank 0 only.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            if RANK.load(Ordering::Relaxed) == 0 {
                let _ = e.print();
            }
            return ExitCode::from(e.exit_code() as u8);
        }
    };
    let ranks = match Ranks::start() {
        Ok(ranks) => ranks,
        Err(e) => {
            if RANK.load(Ordering::Relaxed) == 0 {
                eprintln!("error: {e:#}");
            }
            return ExitCode::FAILURE;
        }
    };
    match real_main(cli, &ranks) {
        Ok(code) => code,
        Err(e) => {
            if RANK.load(Ordering::Relaxed) == 0 {
                eprintln!("error: {e:#}");
            }
            ExitCode::FAILURE
        }
    }
}

/// The processes this one runs among: itself alone, or, built with `--features mpi` and
/// started by `mpirun -np N` with `N > 1`, the ranks of MPI's world (docs/parallel.md).
struct Ranks {
    comm: Option<Arc<dyn Comm>>,
    /// The MPI environment, finalised when dropped (at the end of `main`).
    #[cfg(feature = "mpi")]
    _universe: Option<mpi::environment::Universe>,
}

impl Ranks {
    /// Start MPI if a launcher started this process among others; without the `mpi`
    /// feature that is an error (each process would run the whole scenario into the same
    /// outputs).
    fn start() -> anyhow::Result<Self> {
        let Some(launch) = ParallelLaunch::from_env() else {
            return Ok(Ranks {
                comm: None,
                #[cfg(feature = "mpi")]
                _universe: None,
            });
        };
        Self::start_among(launch)
    }

    #[cfg(not(feature = "mpi"))]
    fn start_among(launch: ParallelLaunch) -> anyhow::Result<Self> {
        RANK.store(launch.rank as usize, Ordering::Relaxed);
        anyhow::bail!(
            "started as one of {} processes ({}={}), but this slrkpm was built without MPI: \
             each process would run the whole scenario and write the same outputs. Build it \
             with `cargo build --release --features mpi` (docs/parallel.md), or run it without \
             mpirun, or with -np 1",
            launch.size,
            launch.variable,
            launch.size
        )
    }

    #[cfg(feature = "mpi")]
    fn start_among(launch: ParallelLaunch) -> anyhow::Result<Self> {
        use slrkpm::solver::mpi_comm::MpiComm;
        RANK.store(launch.rank as usize, Ordering::Relaxed);
        let universe = mpi::initialize()
            .with_context(|| format!("cannot start MPI ({}={})", launch.variable, launch.size))?;
        let comm = MpiComm::new(&universe);
        RANK.store(comm.rank(), Ordering::Relaxed);
        // A rank that panics would leave the others waiting in an exchange: end them all.
        let report = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            report(info);
            MpiComm::abort(101);
        }));
        Ok(Ranks {
            comm: Some(Arc::new(comm)),
            _universe: Some(universe),
        })
    }

    /// Whether this process prints (rank 0, or a single process).
    fn root(&self) -> bool {
        self.comm.as_ref().is_none_or(|c| c.rank() == 0)
    }

    /// `result` of a step every rank takes on its own before the ranks share the work (the
    /// set-up: reading files, the memory check of its host), made the same on every rank:
    /// if it failed on any rank, it fails on all, and rank 0 reports the lowest failing
    /// rank's error. Collective; `result` itself in a single process.
    fn agreed<T>(&self, result: anyhow::Result<T>) -> anyhow::Result<T> {
        let Some(comm) = &self.comm else {
            return result;
        };
        if !comm.any(result.is_err()) {
            return result;
        }
        let text = result.as_ref().err().map(|e| format!("{e:#}"));
        let reports = comm.gather_text(text.as_deref().unwrap_or_default());
        let _ = result?;
        let (rank, message) = reports
            .into_iter()
            .enumerate()
            .find(|(_, m)| !m.is_empty())
            .unwrap_or_default();
        anyhow::bail!("{message} (on rank {rank})")
    }

    /// Where the run's nodes are held.
    fn placement(&self) -> Placement {
        match &self.comm {
            Some(comm) => Placement {
                ranks: comm.size(),
                on_host: comm.ranks_on_host(),
            },
            None => Placement::ONE_PROCESS,
        }
    }

    /// `sim` spread over the ranks, or itself in a single process.
    fn distribute(&self, sim: Simulation) -> anyhow::Result<Simulation> {
        match &self.comm {
            Some(comm) => Ok(sim.distribute(comm.clone())?),
            None => Ok(sim),
        }
    }

    /// Refuse `command` on more than one rank.
    fn alone(&self, command: &str) -> anyhow::Result<()> {
        match &self.comm {
            Some(comm) => anyhow::bail!(
                "`slrkpm {command}` runs in one process, not on {} ranks: run it without mpirun",
                comm.size()
            ),
            None => Ok(()),
        }
    }
}

fn real_main(cli: Cli, ranks: &Ranks) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Run {
            file,
            overrides,
            outputs,
        } => {
            set_threads(outputs.threads)?;
            let text = scenario::read_text(&file)?;
            let label = file.display().to_string();
            let scenario = scenario::parse_str(&text, &label, &overrides)?;
            let at = ranks.placement();
            let sim = ranks.agreed(
                prepare(&label, &scenario, outputs.force, !outputs.no_mcap, at).map_err(Into::into),
            )?;
            let mut sim = ranks.distribute(sim)?;
            if at.ranks > 1 {
                // Each rank checks the rows of its own part (collective).
                let checked = check::check_discretisation(&label, &mut sim);
                ranks.agreed(checked.map_err(Into::into))?;
            }
            let out = outputs
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("out").join(file_name(&scenario.name)));
            let source = ScenarioSource {
                file: file.display().to_string(),
                text,
                overrides,
            };
            execute(sim, &scenario, source, &out, &outputs, None, ranks.root())
        }
        Command::Resume {
            checkpoint: path,
            overrides,
            outputs,
        } => {
            set_threads(outputs.threads)?;
            let saved = ranks.agreed(checkpoint::read(&path).map_err(Into::into))?;
            if ranks.root() && (saved.commit != COMMIT || saved.program_version != VERSION) {
                eprintln!(
                    "warning: {} was written by slrkpm {} ({}), this is {VERSION} ({COMMIT}): \
                     the resumed run is bitwise the uninterrupted one only with the same \
                     program",
                    path.display(),
                    saved.program_version,
                    saved.commit
                );
            }
            for spec in &overrides {
                let field = spec.split('=').next().unwrap_or_default().trim();
                if !RESUMABLE_FIELDS.contains(&field) {
                    anyhow::bail!(
                        "{}: --set {spec}: `{field}` cannot change on resume (the checkpoint \
                         holds the state of the scenario as it was); only {} can",
                        path.display(),
                        RESUMABLE_FIELDS.join(" and ")
                    );
                }
            }
            let mut source = saved.scenario;
            source.overrides.extend(overrides);
            let scenario = scenario::parse_str(&source.text, &source.file, &source.overrides)
                .with_context(|| format!("{}: the scenario it holds", path.display()))?;
            let mut sim = ranks.agreed(
                prepare(
                    &source.file,
                    &scenario,
                    outputs.force,
                    !outputs.no_mcap,
                    ranks.placement(),
                )
                .map_err(Into::into),
            )?;
            let step = saved.state.step;
            sim.restore(saved.state)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            let sim = ranks.distribute(sim)?;
            let out = outputs.out.clone().unwrap_or_else(|| {
                path.parent()
                    .unwrap_or(Path::new("."))
                    .join(format!("resumed-{step}"))
            });
            let resume = Resume {
                checkpoint: path,
                progress: saved.progress,
            };
            execute(
                sim,
                &scenario,
                source,
                &out,
                &outputs,
                Some(resume),
                ranks.root(),
            )
        }
        Command::Plot { dir, mcap } => {
            ranks.alone("plot")?;
            let mcap = mcap.unwrap_or_else(|| dir.join("particles.mcap"));
            let mcap = mcap.exists().then_some(mcap);
            if mcap.is_none() {
                eprintln!(
                    "warning: no MCAP recording in {}: no final profile or section plotted",
                    dir.display()
                );
            }
            for png in plot(&dir, mcap.as_deref())? {
                println!("wrote {}", png.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Check {
            file,
            overrides,
            force,
        } => {
            ranks.alone("check")?;
            println!("{}", check::check(&file, &overrides, force)?);
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The scenario fields `slrkpm resume --set` may change: they decide when the run stops and
/// what it records, not what a step computes.
const RESUMABLE_FIELDS: [&str; 2] = ["end_time", "output_interval"];

/// This process's place among the processes an MPI launcher (`mpirun`, `mpiexec`) started
/// together, read from the environment the launcher sets: Open MPI's
/// `OMPI_COMM_WORLD_SIZE` / `OMPI_COMM_WORLD_RANK`, or `PMI_SIZE` / `PMI_RANK` of the PMI
/// launchers (MPICH's Hydra, Intel MPI).
struct ParallelLaunch {
    /// The number of processes started together (more than one).
    size: u64,
    /// This process's rank among them (0 if the launcher does not say).
    rank: u64,
    /// The variable that gave `size`.
    variable: &'static str,
}

impl ParallelLaunch {
    /// The launch this process is part of, if a launcher started more than one process.
    fn from_env() -> Option<Self> {
        let number = |name: &str| std::env::var(name).ok()?.trim().parse::<u64>().ok();
        [
            ("OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK"),
            ("PMI_SIZE", "PMI_RANK"),
        ]
        .into_iter()
        .find_map(|(size, rank)| {
            let n = number(size).filter(|&n| n > 1)?;
            Some(Self {
                size: n,
                rank: number(rank).unwrap_or(0),
                variable: size,
            })
        })
    }
}

/// Use `threads` rayon threads, if given.
fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("cannot set up the thread pool")?;
    }
    Ok(())
}

/// The stop request SIGINT and SIGTERM set (their signal number), for the time loop to
/// end the run after the step in progress; a second one of either ends the process at once
/// with the shell's code for the signal (128 + its number).
fn stop_on_signals() -> anyhow::Result<Arc<AtomicUsize>> {
    let stop = Arc::new(AtomicUsize::new(0));
    let asked = Arc::new(AtomicBool::new(false));
    for signal in [SIGINT, SIGTERM] {
        // Handlers run in the order registered: the exit only fires once `asked` is set.
        signal_hook::flag::register_conditional_shutdown(signal, 128 + signal, asked.clone())
            .and_then(|_| signal_hook::flag::register_usize(signal, stop.clone(), signal as usize))
            .and_then(|_| signal_hook::flag::register(signal, asked.clone()))
            .context("cannot install the signal handlers")?;
    }
    Ok(stop)
}

/// Run (or resume) `sim` of `scenario` into `out` with `outputs`' recorders and checkpoints,
/// stopping on SIGINT or SIGTERM, and print the results. Spread over ranks, only rank 0
/// (`root`) writes and prints.
fn execute(
    sim: Simulation,
    scenario: &scenario::Scenario,
    source: ScenarioSource,
    out: &Path,
    outputs: &Outputs,
    resume: Option<Resume>,
    root: bool,
) -> anyhow::Result<ExitCode> {
    for (flag, value) in [
        ("--checkpoint-every", outputs.checkpoint_every),
        ("--checkpoint-every-wall", outputs.checkpoint_every_wall),
    ] {
        if value.is_some_and(|v| !(v.is_finite() && v > 0.0)) {
            anyhow::bail!("{flag}: must be a positive number of seconds");
        }
    }
    let comm = sim.domain().shared_comm();
    // Rank 0 makes the directory and opens the recorders; the others record nothing.
    let opened = if root {
        prepare_output_dir(out).err()
    } else {
        None
    };
    if comm.any(opened.is_some()) {
        return Err(
            opened.unwrap_or_else(|| anyhow::anyhow!("rank 0 cannot write {}", out.display()))
        );
    }
    let mcap = (!outputs.no_mcap).then(|| {
        outputs
            .mcap
            .clone()
            .unwrap_or_else(|| out.join("particles.mcap"))
    });
    let options = RecordOptions {
        out_dir: Some(out.to_path_buf()),
        mcap: mcap.clone(),
        rerun_url: outputs
            .rerun_url
            .clone()
            .or_else(|| outputs.rerun.then(|| DEFAULT_RERUN_URL.to_string())),
        rrd: outputs.rrd.clone(),
        color_by: outputs.color_by,
        vtk: outputs.vtk.clone(),
    };
    let opened = if root {
        record::open(&options, &scenario.name, &sim.whole().bodies)
    } else {
        Ok(record::Recorders::new())
    };
    if comm.any(opened.is_err()) && opened.is_ok() {
        anyhow::bail!("rank 0 cannot open the recorders in {}", out.display());
    }
    let mut recorders = match opened {
        Ok(recorders) => recorders,
        Err(e) => {
            // Nothing has run; the summary says why, like that of a run that failed later.
            let summary = summary_before_start(scenario, sim.whole(), e.to_string());
            SummaryRecorder::new(out)
                .finish(&summary)
                .with_context(|| format!("{e}; and cannot write its summary"))?;
            anyhow::bail!("{e} (summary in {})", out.display());
        }
    };
    let control = RunControl {
        stop: Some(stop_on_signals()?),
        checkpoints: Some(CheckpointPolicy {
            dir: out.to_path_buf(),
            every: outputs.checkpoint_every,
            every_wall: outputs.checkpoint_every_wall,
            scenario: source,
        }),
        resume,
    };
    let result = match run_controlled(sim, scenario, outputs.quiet, &control, &mut recorders) {
        Ok(result) => result,
        Err(e) => anyhow::bail!("{e} (summary so far in {})", out.display()),
    };
    if !root {
        return Ok(result.stopped_by.map_or(ExitCode::SUCCESS, |signal| {
            ExitCode::from(128 + signal as u8)
        }));
    }
    let s = &result.summary;
    if let Some(signal) = result.stopped_by {
        eprintln!(
            "{}: stopped by {} at t = {:.4e} s after {} steps; summary and recordings up to \
             here in {}",
            s.scenario,
            signal_name(signal),
            s.simulated_time,
            s.steps,
            out.display()
        );
        if let Some(c) = &result.checkpoint {
            eprintln!(
                "  checkpoint {}; continue with `slrkpm resume {}`",
                c.display(),
                c.display()
            );
        }
        return Ok(ExitCode::from(128 + signal as u8));
    }
    print_results(s);
    println!("  wrote {}", out.display());
    if outputs.plot {
        for png in plot(out, mcap.as_deref())? {
            println!("  plotted {}", png.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The results of a completed run on stdout (and the energy warning on stderr).
fn print_results(s: &Summary) {
    println!(
        "{}: {} nodes, {} steps to t = {:.3e} s in {:.1} s ({:.3e} node-steps/s on {} threads)",
        s.scenario,
        s.nodes,
        s.steps,
        s.simulated_time,
        s.wall_seconds,
        s.node_steps_per_second,
        s.threads
    );
    for (body, m) in &s.metrics {
        println!(
            "  {body}: height {:.4} cm, impact-face radius {:.4} cm",
            m.height_cm, m.radius_cm
        );
    }
    if let Some(p) = &s.penetration {
        if p.perforated {
            println!(
                "  {} through {}: perforated, residual velocity {:.1} m/s{}",
                p.projectile,
                p.target,
                p.residual_velocity_m_s,
                p.cavity_expansion_residual_velocity_m_s
                    .map(|v| format!(
                        " (thick-target cavity expansion over the thickness, rigid: {v:.1} m/s)"
                    ))
                    .unwrap_or_default()
            );
        } else {
            println!(
                "  {} into {}: depth {:.2} mm{}, residual velocity {:.1} m/s",
                p.projectile,
                p.target,
                1e3 * p.depth_m,
                match (
                    p.depth_over_diameter,
                    p.cavity_expansion_depth_over_diameter
                ) {
                    (Some(d), Some(c)) => {
                        format!(" (P/D {d:.3}; cavity expansion, rigid: {c:.3})")
                    }
                    _ => String::new(),
                },
                p.residual_velocity_m_s
            );
        }
    }
    println!(
        "  energy balance error {:.3} % of initial kinetic (wall took {:.1} %{})",
        100.0 * s.energy.relative_error,
        100.0 * s.energy.wall_share,
        if s.energy.vc_correction_share == 0.0 {
            String::new()
        } else {
            format!(
                ", VC correction {:.3} %",
                100.0 * s.energy.vc_correction_share
            )
        }
    );
    if let Some(warning) = s.energy.warning() {
        eprintln!("warning: {warning}");
    }
}

/// A scenario name made safe as a directory name under `out/` ([`record::file_stem`];
/// `scenario` for an empty name).
fn file_name(name: &str) -> String {
    if name.is_empty() {
        "scenario".into()
    } else {
        record::file_stem(name)
    }
}

/// Create the output directory and make sure it is writable before the run starts.
fn prepare_output_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let probe = dir.join(".slrkpm-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}
