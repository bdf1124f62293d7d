//! `slrkpm`: run or check an SL-RKPM scenario, or plot a finished run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use slrkpm::check::{self, prepare};
use slrkpm::plot::plot;
use slrkpm::record::{self, ColorBy, RecordOptions, DEFAULT_RERUN_URL};
use slrkpm::run::{run_recorded, RunError};
use slrkpm::scenario;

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
    /// recording, VTK files and a Rerun stream if asked.
    Run {
        /// Scenario file (RON).
        file: PathBuf,
        /// Output directory [default: out/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scalar of the scenario, e.g. `--set bodies[bar].velocity.z=-300`
        /// (repeatable; the path syntax is in docs/scenarios.md).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        overrides: Vec<String>,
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
        /// Run even if the run exceeds a bound on its size: more than 1e8 steps, 1e5
        /// recorded frames or 100 GB of MCAP recording (see `slrkpm check`).
        #[arg(long)]
        force: bool,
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

fn main() -> ExitCode {
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn real_main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            file,
            out,
            overrides,
            threads,
            quiet,
            mcap,
            no_mcap,
            rerun,
            rerun_url,
            rrd,
            color_by,
            vtk,
            plot: plot_after,
            force,
        } => {
            if let Some(n) = threads {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .context("cannot set up the thread pool")?;
            }
            let scenario = scenario::load(&file, &overrides)?;
            let sim = prepare(&file.display().to_string(), &scenario, force, !no_mcap)?;
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(file_name(&scenario.name)));
            prepare_output_dir(&out)?;
            let mcap = (!no_mcap).then(|| mcap.unwrap_or_else(|| out.join("particles.mcap")));
            let options = RecordOptions {
                out_dir: Some(out.clone()),
                mcap: mcap.clone(),
                rerun_url: rerun_url.or_else(|| rerun.then(|| DEFAULT_RERUN_URL.to_string())),
                rrd,
                color_by,
                vtk,
            };
            let mut recorders = record::open(&options, &scenario.name, &sim.bodies)?;
            match run_recorded(sim, &scenario, quiet, &mut recorders) {
                Ok(result) => {
                    let s = &result.summary;
                    println!(
                        "{}: {} nodes, {} steps to t = {:.3e} s in {:.1} s ({:.3e} node-steps/s on {} threads)",
                        s.scenario, s.nodes, s.steps, s.simulated_time, s.wall_seconds,
                        s.node_steps_per_second, s.threads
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
                                        " (thick-target cavity expansion over the \
                                         thickness, rigid: {v:.1} m/s)"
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
                    println!("  wrote {}", out.display());
                    if plot_after {
                        for png in plot(&out, mcap.as_deref())? {
                            println!("  plotted {}", png.display());
                        }
                    }
                    Ok(())
                }
                Err(e @ (RunError::Step { .. } | RunError::Record { .. })) => {
                    Err(anyhow::anyhow!("{e} (summary so far in {})", out.display()))
                }
            }
        }
        Command::Plot { dir, mcap } => {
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
            Ok(())
        }
        Command::Check {
            file,
            overrides,
            force,
        } => {
            println!("{}", check::check(&file, &overrides, force)?);
            Ok(())
        }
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
