//! The command line as a user meets it: `check` reports the cost of a run, `run` writes its
//! outputs, bad input gets one clear message and a non-zero exit (never a panic), and
//! non-finite state stops the run naming the step, body and particle.

mod common;
use common::{scratch, slrkpm};
use std::path::Path;

use slrkpm::report::Status;
use slrkpm::run::{run_simulation, RunError, RunOptions};
use slrkpm::scenario::load;
use slrkpm::solver::{Simulation, StepError};

/// `check` prints nodes per body, first time step, steps and memory, and runs nothing.
#[test]
fn check_reports_cost() {
    let (code, out, err) = slrkpm(&["check", "scenarios/taylor_bar.ron"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("body 'bar': 30104 nodes"), "{out}");
    assert!(out.contains("first time step:"), "{out}");
    assert!(out.contains("steps to end time"), "{out}");
    assert!(out.contains("estimated memory:"), "{out}");
    let (code, out, _) = slrkpm(&[
        "check",
        "scenarios/taylor_bar.ron",
        "--set",
        "bodies[bar].spacing=0.00065",
    ]);
    assert_eq!(code, 0);
    assert!(out.contains("3456 nodes"), "{out}");
}

/// A short run writes summary.json and history.csv with the promised fields.
#[test]
fn run_writes_summary_and_history() {
    let dir = scratch("cli_run");
    let (code, out, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "end_time=2e-6",
        "--threads",
        "1",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("height"), "{out}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["threads"], 1);
    assert_eq!(summary["nodes"], 8460);
    for key in ["wall_seconds", "node_steps_per_second", "simulated_time"] {
        assert!(summary[key].as_f64().unwrap() > 0.0, "{key}");
    }
    for stage in ["neighbours", "shape_functions", "stress", "internal_force"] {
        assert!(
            summary["stage_seconds"][stage].as_f64().is_some(),
            "{stage}"
        );
    }
    let bar = &summary["metrics"]["bar"];
    assert!(
        bar["height_cm"].as_f64().unwrap() < 2.346 && bar["radius_cm"].as_f64().unwrap() > 0.391
    );
    let history = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let mut lines = history.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("time_s,height_m,radius_m,penetration_depth_m"));
    assert!(
        header.ends_with(
            "viscous_J,vc_correction_J,total_J,max_temperature_K,max_plastic_strain_rate_1_s,max_damage"
        ),
        "{header}"
    );
    let columns = header.split(',').count();
    assert!(history.lines().all(|l| l.split(',').count() == columns));
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // At t = 0 the metrics equal the geometry (2.346 cm, 0.391 cm).
    assert_eq!(first[0], 0.0);
    assert!((first[1] - 0.02346).abs() < 1e-12 && (first[2] - 0.00391).abs() < 1e-12);
    assert!(lines.count() >= 2);
}

/// Bad input: one message naming file and place, exit code 1, no panic.
#[test]
fn bad_input_gets_one_clear_error() {
    let dir = scratch("cli_bad");
    let file = dir.join("broken.ron");
    std::fs::write(&file, "Scenario(\n  name: \"x\",\n  end_time: ,\n)").unwrap();
    let (code, _, err) = slrkpm(&["check", file.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("broken.ron:3:"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let (code, _, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "bodies[bar].material.poisson_ratio=0.5",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("poisson_ratio"), "{err}");
    let (code, _, err) = slrkpm(&["run", "no/such/file.ron"]);
    assert_eq!(code, 1);
    assert!(err.contains("no/such/file.ron"), "{err}");
}

/// A NaN in the state stops the run at the first step with the body and particle named,
/// and the summary so far is written with status `failed`.
#[test]
fn non_finite_state_stops_the_run_naming_the_particle() {
    let scenario = load(Path::new("scenarios/taylor_bar_coarse.ron"), &[]).unwrap();
    let mut sim = Simulation::new(&scenario);
    sim.particles.velocity[1234] = glam::DVec3::new(f64::NAN, 0.0, 0.0);
    let dir = scratch("cli_nan");
    let options = RunOptions {
        out_dir: Some(dir.clone()),
        quiet: true,
    };
    match run_simulation(sim, &scenario, &options) {
        Err(RunError::Step { error, summary }) => {
            match &error {
                StepError::NonFinite {
                    body,
                    particle,
                    step,
                    ..
                } => {
                    assert_eq!((body.as_str(), *particle, *step), ("bar", 1234, 1));
                }
                other => panic!("unexpected error {other}"),
            }
            assert!(error.to_string().contains("step 1"));
            assert_eq!(summary.status, Status::Failed);
        }
        other => panic!("expected a failure, got {other:?}"),
    }
    let written = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(written.contains("\"failed\"") && written.contains("particle 1234"));
}

/// A run whose stable step collapses stops at once, naming the node that sets the step,
/// instead of crawling on for hours: here one node's mass is cut 1e8-fold, which shortens its
/// step 1e4-fold (`dt ~ V^(1/3) sqrt(rho / (K + 4G/3))`).
#[test]
fn collapsing_time_step_stops_the_run_naming_the_particle() {
    let scenario = load(Path::new("scenarios/taylor_bar_coarse.ron"), &[]).unwrap();
    let mut sim = Simulation::new(&scenario);
    sim.particles.mass[1234] *= 1e-8;
    let options = RunOptions {
        out_dir: None,
        quiet: true,
    };
    match run_simulation(sim, &scenario, &options) {
        Err(RunError::Step { error, summary }) => {
            match &error {
                StepError::TimeStepCollapse {
                    body,
                    particle,
                    step,
                    dt,
                    initial,
                    ..
                } => {
                    assert_eq!((body.as_str(), *particle, *step), ("bar", 1234, 1));
                    assert!(dt / initial < 1e-3, "{dt} {initial}");
                }
                other => panic!("unexpected error {other}"),
            }
            assert!(error.to_string().contains("particle 1234"), "{error}");
            assert_eq!(summary.status, Status::Failed);
        }
        other => panic!("expected a failure, got {other:?}"),
    }
}

/// A node flung off far faster than anything in the scenario can move (here one node of the
/// coarse Taylor bar given 1e6 m/s) stops the run at once, naming it, instead of the run
/// going on with finite nonsense.
#[test]
fn runaway_node_stops_the_run_naming_the_particle() {
    let scenario = load(Path::new("scenarios/taylor_bar_coarse.ron"), &[]).unwrap();
    let mut sim = Simulation::new(&scenario);
    sim.particles.velocity[1234] = glam::DVec3::new(1e6, 0.0, 0.0);
    let options = RunOptions {
        out_dir: None,
        quiet: true,
    };
    match run_simulation(sim, &scenario, &options) {
        Err(RunError::Step { error, .. }) => match &error {
            StepError::Runaway {
                body,
                particle,
                step,
                signal,
                ..
            } => {
                assert_eq!((body.as_str(), *particle, *step), ("bar", 1234, 1));
                // The 373 m/s impact plus the aluminium's elastic wave speed.
                assert!(*signal > 5000.0 && *signal < 7000.0, "{signal}");
            }
            other => panic!("unexpected error {other}"),
        },
        other => panic!("expected a failure, got {other:?}"),
    }
}

/// A body one layer thick cannot carry a 3-D linear basis: `check` says so up front,
/// naming the support, instead of the run failing at its first step.
#[test]
fn discretisation_that_cannot_work_is_rejected_by_check() {
    let dir = scratch("cli_thin");
    let file = dir.join("thin.ron");
    std::fs::write(
        &file,
        r#"Scenario(
            name: "thin", end_time: 1e-5, cfl: 0.5, output_interval: 1e-6,
            discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: Snni),
            bodies: [(name: "sheet", shape: Box(min: (0.0, 0.0, 0.0), max: (0.01, 0.01, 0.001)),
                      spacing: 0.001,
                      material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                                 yield_stress: 3e8, hardening: Perfect))],
        )"#,
    )
    .unwrap();
    for command in ["check", "run"] {
        let (code, _, err) = slrkpm(
            &[command, file.to_str().unwrap(), "--quiet"][..if command == "check" { 2 } else { 3 }],
        );
        assert_eq!(code, 1, "{command}: {err}");
        assert!(err.contains("thin.ron: discretisation.support"), "{err}");
        assert!(err.contains("body 'sheet'"), "{err}");
    }
}

/// An output directory that cannot be created is reported before the run starts.
#[test]
fn unwritable_output_is_reported_before_running() {
    let dir = scratch("cli_out");
    let blocker = dir.join("a_file");
    std::fs::write(&blocker, b"").unwrap();
    let out = blocker.join("sub");
    let (code, stdout, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("cannot create output directory"), "{err}");
    assert!(stdout.is_empty(), "the run must not have started: {stdout}");
}

/// A spacing that would need more memory than the machine has is refused before any
/// particle is generated (at 0.05 mm the bar has ~9e6 nodes and needs ~60 GiB, more than
/// the machine running the test is assumed to have).
#[test]
fn run_too_large_for_memory_is_refused() {
    let (code, out, err) = slrkpm(&[
        "check",
        "scenarios/taylor_bar.ron",
        "--set",
        "bodies[bar].spacing=0.00005",
    ]);
    assert_eq!(code, 1, "{out}");
    assert!(err.contains("spacing") && err.contains("GiB"), "{err}");
}

/// The value after `key` on the line of `out` that contains `line`, as a number.
fn number_after(out: &str, line: &str, key: &str) -> f64 {
    let l = out
        .lines()
        .find(|l| l.contains(line))
        .unwrap_or_else(|| panic!("no `{line}` in {out}"));
    let rest = &l[l.find(key).unwrap_or_else(|| panic!("no `{key}` in {l}")) + key.len()..];
    let token: String = rest
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | '-' | '+'))
        .collect();
    token.parse().unwrap_or_else(|_| panic!("`{token}` in {l}"))
}

/// An absurd but valid end time is refused by `run` before anything is written, with the
/// file, the field, the estimated step count in scientific notation and the way out.
#[test]
fn absurd_end_time_is_refused_unless_forced() {
    let dir = scratch("cli_absurd");
    let out = dir.join("out");
    let (code, stdout, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "end_time=1e300",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{stdout}{err}");
    assert!(
        err.contains("scenarios/taylor_bar_coarse.ron: end_time: end time 1e300 s"),
        "{err}"
    );
    assert!(
        err.contains("e307 steps, more than the bound of 1.0e8") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!out.exists(), "the run must not have started");
    // `check` refuses it the same way, and reports it with `--force`.
    let (code, _, check_err) = slrkpm(&[
        "check",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "end_time=1e300",
    ]);
    assert_eq!((code, check_err.as_str()), (1, err.as_str()));
    let (code, stdout, err) = slrkpm(&[
        "check",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "end_time=1e300",
        "--force",
    ]);
    assert_eq!(code, 0, "{err}");
    let dt = number_after(&stdout, "first time step", "step: ");
    let steps = number_after(&stdout, "steps to end time", "about ");
    assert!(
        stdout.contains(&format!("about {:.1e} (bound 1.0e8)", (1e300 / dt).ceil())),
        "{stdout}"
    );
    assert!((steps / (1e300 / dt) - 1.0).abs() < 0.05, "{steps} {dt}");
    assert!(stdout.contains("over a bound (forced)"), "{stdout}");
    // 8,460 nodes at the stated cost per node-step, shared by the threads.
    let years = number_after(&stdout, "estimated wall time", "time: ");
    let threads = number_after(&stdout, "estimated wall time", "years on ");
    let expected =
        steps * slrkpm::check::SECONDS_PER_NODE_STEP * 8460.0 / threads / (365.25 * 86400.0);
    assert!((years / expected - 1.0).abs() < 0.05, "{stdout}");
}

/// The wall-time estimate is for the scheme the scenario runs: MSNNI's node-step costs what
/// the one-step bench measured against SNNI's (docs/benchmarks.md), and the estimate says
/// which scheme it is for.
#[test]
fn check_estimates_the_wall_time_of_the_scheme() {
    let per_node_step = |scheme: &str| {
        let set = format!("discretisation.integration={scheme}");
        let (code, stdout, err) =
            slrkpm(&["check", "scenarios/taylor_bar_coarse.ron", "--set", &set]);
        assert_eq!(code, 0, "{err}");
        assert!(
            stdout.contains(&format!("one thread, {scheme})")),
            "{stdout}"
        );
        number_after(&stdout, "estimated wall time", "rough: ")
    };
    let (snni, msnni) = (per_node_step("Snni"), per_node_step("Msnni"));
    assert!(
        (snni - 1e6 * slrkpm::check::SECONDS_PER_NODE_STEP).abs() < 0.05,
        "{snni}"
    );
    // 307 k against 55 k node-steps per second.
    assert!((msnni / snni - 307.0 / 55.0).abs() < 0.01, "{msnni} {snni}");
}

/// A normal scenario's counts print as integers, with a wall time from the stated cost, and
/// an output interval that records far more frames than anyone plots is refused naming it.
#[test]
fn check_reports_frames_and_wall_time() {
    let (code, stdout, err) = slrkpm(&["check", "scenarios/taylor_bar_coarse.ron"]);
    assert_eq!(code, 0, "{err}");
    let steps = number_after(&stdout, "steps to end time", "about ");
    assert!(
        steps > 1000.0 && steps < 3000.0 && steps.fract() == 0.0,
        "{stdout}"
    );
    // 80 us every 1 us: t = 0 and 80 frames.
    assert!(
        stdout.contains("recorded frames: about 81 (bound 100000)"),
        "{stdout}"
    );
    assert!(stdout.contains("estimated wall time:"), "{stdout}");
    let (code, _, err) = slrkpm(&[
        "check",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "end_time=0.1",
        "--set",
        "output_interval=1e-12",
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("taylor_bar_coarse.ron: output_interval: the run would record about 2.")
            && err.contains("e6 frames, more than the bound of 100000"),
        "{err}"
    );
}

/// Started by an MPI launcher as one of several processes (the environment `mpirun` sets),
/// slrkpm built without the `mpi` feature refuses: each copy would run the whole scenario
/// into the same outputs. Rank 0 prints the one message; every rank exits non-zero.
#[cfg(not(feature = "mpi"))]
#[test]
fn several_processes_under_a_launcher_are_refused() {
    let launched = |vars: &[(&str, &str)]| {
        let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_slrkpm"));
        command.args(["check", "scenarios/taylor_bar_coarse.ron"]);
        for name in [
            "OMPI_COMM_WORLD_SIZE",
            "OMPI_COMM_WORLD_RANK",
            "PMI_SIZE",
            "PMI_RANK",
        ] {
            command.env_remove(name);
        }
        let out = command.envs(vars.iter().copied()).output().expect("runs");
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = launched(&[("OMPI_COMM_WORLD_SIZE", "2"), ("OMPI_COMM_WORLD_RANK", "0")]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    assert!(
        err.contains("one of 2 processes (OMPI_COMM_WORLD_SIZE=2)") && err.contains("-np 1"),
        "{err}"
    );
    let (code, err) = launched(&[("OMPI_COMM_WORLD_SIZE", "2"), ("OMPI_COMM_WORLD_RANK", "1")]);
    assert_eq!((code, err.as_str()), (1, ""));
    let (code, err) = launched(&[("PMI_SIZE", "3"), ("PMI_RANK", "0")]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("one of 3 processes (PMI_SIZE=3)"), "{err}");
    let (code, err) = launched(&[("OMPI_COMM_WORLD_SIZE", "1"), ("OMPI_COMM_WORLD_RANK", "0")]);
    assert_eq!(code, 0, "a launch of one process runs: {err}");
}
