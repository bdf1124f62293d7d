//! Checkpoints and resume ([`slrkpm::checkpoint`], [`slrkpm::run::run_controlled`]): a run
//! continued from a checkpoint is bitwise the run that was never stopped, for SNNI and
//! VC-NSNI on the coarse bar, the coarse kernel-contact wall and the coarse penetration, on
//! one and two threads; a stop request ends a run with a checkpoint; a checkpoint does not
//! go into a simulation of another discretisation.

mod common;
use common::{scratch, slrkpm};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicUsize;
use std::sync::Arc;
use std::time::{Duration, Instant};

use slrkpm::checkpoint::{self, ScenarioSource};
use slrkpm::material::MaterialState;
use slrkpm::record::Recorders;
use slrkpm::report::{HistoryRow, Status};
use slrkpm::run::{run_controlled, CheckpointPolicy, Resume, RunControl, RunResult};
use slrkpm::scenario::{self, Scenario};
use slrkpm::solver::Simulation;

/// The shipped scenario `file` with `overrides`, and its source for the checkpoints.
fn load(file: &str, overrides: &[String]) -> (Scenario, ScenarioSource) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let text = std::fs::read_to_string(&path).expect("shipped scenario");
    parse(file, text, overrides)
}

/// The coarse kernel-contact wall with Coulomb friction 0.3 between bar and wall: the
/// contact stresses then carry a tangential traction from step to step.
fn with_friction() -> (Scenario, ScenarioSource) {
    let (_, source) = load("taylor_bar_coarse_wall.ron", &[]);
    let text = source.text.replacen(
        "end_time:",
        "friction: [(bodies: (\"bar\", \"wall\"), mu: 0.3)],\n    end_time:",
        1,
    );
    parse("taylor_bar_coarse_wall.ron (mu 0.3)", text, &[])
}

/// Scenario `text` with `overrides`, named `file`.
fn parse(file: &str, text: String, overrides: &[String]) -> (Scenario, ScenarioSource) {
    let scenario = scenario::parse_str(&text, file, overrides).expect("valid scenario");
    let source = ScenarioSource {
        file: file.into(),
        text,
        overrides: overrides.to_vec(),
    };
    (scenario, source)
}

/// Run `scenario` under `control`, with no recorder.
fn run(sim: Simulation, scenario: &Scenario, control: &RunControl) -> RunResult {
    run_controlled(sim, scenario, true, control, &mut Recorders::new()).expect("the run completes")
}

/// The bits of every float of a history row.
fn row_bits(r: &HistoryRow) -> Vec<u64> {
    let mut bits: Vec<u64> = [
        r.time,
        r.height,
        r.radius,
        r.penetration_depth,
        r.projectile_velocity,
        r.maxima.temperature_k,
        r.maxima.plastic_strain_rate_per_s,
        r.maxima.damage,
    ]
    .iter()
    .map(|v| v.to_bits())
    .collect();
    bits.extend(r.energies.named().iter().map(|(_, v)| v.to_bits()));
    bits
}

/// The bits of every field of a node's material state.
fn state_bits(m: &MaterialState) -> [u64; 6] {
    m.to_array().map(f64::to_bits)
}

/// Assert that `a` and `b` hold bitwise the same positions, velocities, stresses, material
/// states (plastic strain and its rate, temperature, damage, internal energy, relative
/// volume) and volumes.
fn assert_same_nodes(a: &Simulation, b: &Simulation, case: &str) {
    let (p, q) = (&a.particles, &b.particles);
    assert_eq!(p.len(), q.len(), "{case}: node count");
    for i in 0..p.len() {
        let same = p.position[i].to_array().map(f64::to_bits)
            == q.position[i].to_array().map(f64::to_bits)
            && p.velocity[i].to_array().map(f64::to_bits)
                == q.velocity[i].to_array().map(f64::to_bits)
            && p.stress[i].to_cols_array().map(f64::to_bits)
                == q.stress[i].to_cols_array().map(f64::to_bits)
            && state_bits(&p.material_state[i]) == state_bits(&q.material_state[i])
            && p.volume[i].to_bits() == q.volume[i].to_bits();
        assert!(same, "{case}: node {i} differs after the resume");
    }
}

/// Run `file` with `overrides` on `threads` threads to its end, writing a checkpoint every
/// `every` s; resume from the first checkpoint the run wrote (about halfway) and check that
/// the resumed run ends bitwise where the uninterrupted one did: every history row after the
/// checkpoint, and every node.
/// Returns the resumed run's final state.
fn resumed_is_bitwise(file: &str, overrides: &[&str], every: f64, threads: usize) -> Simulation {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let (_, source) = load(file, &[]);
    resumed_source_is_bitwise(source, &overrides, every, threads)
}

/// [`resumed_is_bitwise`] for the scenario of `source` with `overrides` added.
fn resumed_source_is_bitwise(
    source: ScenarioSource,
    overrides: &[String],
    every: f64,
    threads: usize,
) -> Simulation {
    let file = source.file.clone();
    let case = format!("{file} {overrides:?} on {threads} thread(s)");
    let dir = scratch(&format!(
        "checkpoint-{}-{}-{threads}",
        slrkpm::record::file_stem(&file),
        overrides.len()
    ));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let (scenario, source) = parse(&file, source.text, overrides);
        let policy = CheckpointPolicy {
            dir: dir.clone(),
            every: Some(every),
            every_wall: None,
            scenario: source,
        };
        let control = RunControl {
            checkpoints: Some(policy),
            ..RunControl::default()
        };
        let full = run(Simulation::new(&scenario), &scenario, &control);
        assert_eq!(full.summary.status, Status::Completed, "{case}");
        // The run keeps its last two checkpoints; the earlier one is about halfway.
        let written = checkpoint_files(&dir);
        assert_eq!(written.len(), checkpoint::KEPT, "{case}: {written:?}");
        let path = &written[0];
        let saved = checkpoint::read(path).expect("the checkpoint reads back");
        let (step, time) = (saved.state.step, saved.state.time);
        assert!(
            step > 0 && step < full.summary.steps,
            "{case}: checkpoint at step {step} of {}",
            full.summary.steps
        );
        let (scenario, _) = parse(
            &saved.scenario.file,
            saved.scenario.text,
            &saved.scenario.overrides,
        );
        let mut sim = Simulation::new(&scenario);
        sim.restore(saved.state)
            .expect("the state fits its scenario");
        let resume = Resume {
            checkpoint: path.clone(),
            progress: saved.progress,
        };
        let resumed = run(
            sim,
            &scenario,
            &RunControl {
                resume: Some(resume),
                ..RunControl::default()
            },
        );
        assert_eq!(resumed.summary.steps, full.summary.steps, "{case}: steps");
        assert_eq!(
            resumed.history.len(),
            full.history.len(),
            "{case}: history rows"
        );
        for (k, (a, b)) in full.history.iter().zip(&resumed.history).enumerate() {
            assert_eq!(row_bits(a), row_bits(b), "{case}: history row {k}");
        }
        assert_same_nodes(&full.simulation, &resumed.simulation, &case);
        let after = full.history.iter().filter(|r| r.time > time).count();
        assert!(after >= 2, "{case}: only {after} rows after the checkpoint");
        let resumed_from = resumed.summary.resumed_from.expect("says it was resumed");
        assert_eq!((resumed_from.step, resumed_from.time), (step, time));
        let _ = std::fs::remove_dir_all(&dir);
        resumed.simulation
    })
}

/// About 24 steps of the coarse bar, on the kinematic plane (the scenario's) and on its
/// kernel-contact wall, recorded every 4 steps, checkpointed about every 6.
const BAR: [&str; 2] = ["end_time=0.6e-6", "output_interval=0.1e-6"];
/// Checkpoint interval of the bar runs (s).
const BAR_EVERY: f64 = 0.16e-6;

#[test]
fn snni_bar_resumes_bitwise_on_one_and_two_threads() {
    for threads in [1, 2] {
        resumed_is_bitwise("taylor_bar_coarse.ron", &BAR, BAR_EVERY, threads);
    }
}

#[test]
fn vc_nsni_bar_resumes_bitwise_on_one_and_two_threads() {
    let set = [BAR[0], BAR[1], "discretisation.integration=VcNsni"];
    for threads in [1, 2] {
        resumed_is_bitwise("taylor_bar_coarse.ron", &set, BAR_EVERY, threads);
    }
}

#[test]
fn kernel_contact_wall_resumes_bitwise_for_snni_and_vc_nsni() {
    for threads in [1, 2] {
        resumed_is_bitwise("taylor_bar_coarse_wall.ron", &BAR, BAR_EVERY, threads);
        let set = [BAR[0], BAR[1], "discretisation.integration=VcNsni"];
        resumed_is_bitwise("taylor_bar_coarse_wall.ron", &set, BAR_EVERY, threads);
    }
}

/// On a plane of symmetry the checkpoint holds the ghost nodes chosen at the last search:
/// the resumed run must find the same images in its rows (NSNI, whose stabilisation reads
/// their velocities too).
#[test]
fn symmetry_plane_resumes_bitwise() {
    let set = [
        BAR[0],
        BAR[1],
        "bodies[bar].spacing=0.0005",
        "discretisation.integration=Nsni",
    ];
    resumed_is_bitwise("taylor_bar_symmetry.ron", &set, BAR_EVERY, 2);
}

/// With friction the contact stresses carry a tangential traction from step to step, and
/// the checkpoint must hold them.
#[test]
fn frictional_kernel_contact_resumes_bitwise() {
    let (_, source) = with_friction();
    let set: Vec<String> = BAR.iter().map(|s| s.to_string()).collect();
    resumed_source_is_bitwise(source, &set, BAR_EVERY, 2);
}

/// The material states that carry history beyond the plastic strain: a Johnson–Cook plate
/// with adiabatic heating and damage (the coarse `perforation_damage.ron`, to 6 µs, its
/// damage and temperature growing under the nose), and the coarse bar with the
/// Mie–Grüneisen equation of state (internal energy and relative volume), each resumed
/// bitwise on two threads; the resumed run's temperature, damage and internal energy are
/// checked to have moved, so the comparison covers them.
#[test]
fn heating_damage_and_equation_of_state_resume_bitwise() {
    let plate = [
        "bodies[plate].spacing=0.002",
        "end_time=6e-6",
        "output_interval=1e-6",
    ];
    let sim = resumed_is_bitwise("perforation_damage.ron", &plate, 2.5e-6, 2);
    let largest = |f: fn(&MaterialState) -> f64, sim: &Simulation| {
        sim.particles
            .material_state
            .iter()
            .map(f)
            .fold(0.0, f64::max)
    };
    // The plate's nodes start at room temperature (the rod's have no thermal model: 0).
    let coolest = sim
        .particles
        .material_state
        .iter()
        .map(|m| m.temperature)
        .filter(|&t| t > 0.0)
        .fold(f64::INFINITY, f64::min);
    assert!(largest(|m| m.damage, &sim) > 0.0, "no damage to compare");
    assert!(
        largest(|m| m.temperature, &sim) > coolest + 1.0,
        "no heating to compare"
    );
    let (_, source) = load("taylor_bar_coarse.ron", &[]);
    let text = source.text.replacen(
        "hardening: Power(a: 125.0, n: 0.1),",
        "hardening: Power(a: 125.0, n: 0.1),\n equation_of_state: MieGruneisen(c0: 5350.0, s: 1.34, gamma0: 2.0),",
        1,
    );
    assert_ne!(text, source.text, "the bar's hardening line moved");
    let (_, mie) = parse("taylor_bar_coarse.ron (Mie-Gruneisen)", text, &[]);
    let set: Vec<String> = BAR.iter().map(|s| s.to_string()).collect();
    let sim = resumed_source_is_bitwise(mie, &set, BAR_EVERY, 2);
    assert!(
        largest(|m| m.internal_energy.abs(), &sim) > 0.0,
        "no internal energy to compare"
    );
}

#[test]
fn penetration_resumes_bitwise_for_snni_and_vc_nsni() {
    let snni = ["end_time=1.2e-6", "output_interval=0.2e-6"];
    let vc = [snni[0], snni[1], "discretisation.integration=VcNsni"];
    for threads in [1, 2] {
        resumed_is_bitwise("penetration_coarse.ron", &snni, 0.32e-6, threads);
        resumed_is_bitwise("penetration_coarse.ron", &vc, 0.32e-6, threads);
    }
}

/// A stop request already set when the run starts ends it after its first step: status
/// `interrupted`, the signal named, a checkpoint of that step written, and the frame of that
/// step recorded.
#[test]
fn a_stop_request_ends_the_run_with_a_checkpoint() {
    let dir = scratch("checkpoint-stop");
    let (scenario, source) = load("taylor_bar_coarse.ron", &[]);
    let control = RunControl {
        stop: Some(Arc::new(AtomicUsize::new(2))),
        checkpoints: Some(CheckpointPolicy {
            dir: dir.clone(),
            every: None,
            every_wall: None,
            scenario: source,
        }),
        resume: None,
    };
    let result = run(Simulation::new(&scenario), &scenario, &control);
    assert_eq!(result.summary.status, Status::Interrupted);
    assert_eq!(result.summary.stopped_by.as_deref(), Some("SIGINT"));
    assert_eq!(result.stopped_by, Some(2));
    assert_eq!(result.summary.steps, 1);
    let path = result.checkpoint.expect("a checkpoint is written");
    assert_eq!(path, checkpoint::file_name(&dir, 1));
    assert_eq!(
        result.summary.checkpoint.as_deref(),
        Some(path.display().to_string().as_str())
    );
    assert_eq!(checkpoint::read(&path).expect("reads").state.step, 1);
    // The frames of t = 0 and of the step it stopped at.
    assert_eq!(result.history.len(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A checkpoint does not go into a simulation of another spacing or another scheme.
#[test]
fn a_state_does_not_fit_another_discretisation() {
    let (scenario, _) = load("taylor_bar_coarse.ron", &[]);
    let state = Simulation::new(&scenario).state();
    let (finer, _) = load(
        "taylor_bar_coarse.ron",
        &["bodies[0].spacing=0.6e-3".into()],
    );
    let error = Simulation::new(&finer)
        .restore(state.clone())
        .expect_err("another spacing");
    assert!(error.to_string().contains("nodes"), "{error}");
    let (vc, _) = load(
        "taylor_bar_coarse.ron",
        &["discretisation.integration=VcNsni".into()],
    );
    let error = Simulation::new(&vc)
        .restore(state)
        .expect_err("another scheme");
    assert!(error.to_string().contains("scheme"), "{error}");
}

/// The binary running `args` as a child, its output discarded.
fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_slrkpm"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts")
}

/// Wait until `dir/history.csv` has `rows` rows (its header aside), at most two minutes.
fn wait_for_rows(child: &mut Child, dir: &Path, rows: usize) {
    let start = Instant::now();
    loop {
        let text = std::fs::read_to_string(dir.join("history.csv")).unwrap_or_default();
        if text.lines().count() > rows {
            return;
        }
        if let Some(status) = child.try_wait().expect("child status") {
            panic!("the run ended ({status}) before {rows} rows were recorded");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no {rows} rows after two minutes"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Send `signal` (`INT`, `TERM`, `KILL`) to `child` and wait for it: its exit code (`None`
/// if a signal ended it) and stderr.
fn signal(child: Child, signal: &str) -> (Option<i32>, String) {
    let status = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success(), "kill -{signal}");
    let out = child.wait_with_output().expect("the child ends");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The JSON of `dir/summary.json`.
fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json parses")
}

/// The coarse bar to 3 µs on one thread, recorded every 0.25 µs.
const SHORT_BAR: [&str; 10] = [
    "run",
    "scenarios/taylor_bar_coarse.ron",
    "--set",
    "end_time=3e-6",
    "--set",
    "output_interval=0.25e-6",
    "--threads",
    "1",
    "--quiet",
    "--no-mcap",
];

/// Ctrl-C (SIGINT) in the middle of a run: it finishes the step, writes a checkpoint, a
/// complete MCAP file, `history.csv` and `summary.json` with status `interrupted`, says
/// where the checkpoint is and exits with 130; `slrkpm resume` of that checkpoint then ends
/// with the same `history.csv`, line for line, as the run that was never stopped.
#[test]
fn sigint_stops_with_a_checkpoint_and_resume_gives_the_same_history() {
    let reference = scratch("checkpoint-cli-reference");
    let mut args = SHORT_BAR.to_vec();
    args.extend(["--out", reference.to_str().unwrap()]);
    let (code, _, err) = slrkpm(&args);
    assert_eq!(code, 0, "{err}");

    let stopped = scratch("checkpoint-cli-stopped");
    let (vtk, rrd) = (stopped.join("vtk"), stopped.join("run.rrd"));
    let mut args: Vec<&str> = SHORT_BAR[..9].to_vec();
    args.extend([
        "--out",
        stopped.to_str().unwrap(),
        "--vtk",
        vtk.to_str().unwrap(),
    ]);
    if cfg!(feature = "rerun") {
        args.extend(["--rrd", rrd.to_str().unwrap()]);
    }
    let mut child = spawn(&args);
    wait_for_rows(&mut child, &stopped, 2);
    let (code, err) = signal(child, "INT");
    assert_eq!(code, Some(130), "{err}");
    let s = summary(&stopped);
    assert_eq!(s["status"], "interrupted", "{s}");
    assert_eq!(s["stopped_by"], "SIGINT");
    let checkpoint = s["checkpoint"]
        .as_str()
        .expect("a checkpoint is named")
        .to_string();
    assert!(Path::new(&checkpoint).is_file(), "{checkpoint}");
    assert!(
        err.contains(&format!("slrkpm resume {checkpoint}")),
        "{err}"
    );
    let simulated = s["simulated_time"].as_f64().unwrap();
    assert!(simulated > 0.0 && simulated < 3e-6, "{simulated}");
    // The MCAP file is complete: it ends with the MCAP magic after its summary section.
    let mcap = std::fs::read(stopped.join("particles.mcap")).expect("particles.mcap");
    assert!(
        mcap.ends_with(b"\x89MCAP0\r\n"),
        "the MCAP file is not closed"
    );
    let frames = slrkpm::record::mcap::read_last_frames(&stopped.join("particles.mcap"))
        .expect("the MCAP file reads");
    assert_eq!(frames.frames.len(), 1);
    // The VTK collection is closed and lists one whole file per recorded frame.
    let pvd = std::fs::read_to_string(vtk.join("taylor_bar_coarse.pvd")).expect("the .pvd");
    assert!(pvd.trim_end().ends_with("</VTKFile>"), "{pvd}");
    let rows = std::fs::read_to_string(stopped.join("history.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(pvd.matches("<DataSet ").count(), rows, "{pvd}");
    for file in pvd.split("file=\"").skip(1) {
        let name = &file[..file.find('"').unwrap()];
        let vtu = std::fs::read(vtk.join(name)).expect("a listed .vtu");
        assert!(
            vtu.trim_ascii_end().ends_with(b"</VTKFile>"),
            "{name} is not whole"
        );
    }
    // The Rerun stream is finished: its footer is written.
    if cfg!(feature = "rerun") {
        let bytes = std::fs::read(&rrd).expect("the .rrd");
        let tail = &bytes[bytes.len().saturating_sub(4096)..];
        assert!(
            tail.windows(8).any(|w| w == b"RRF2FOOT"),
            "the .rrd has no stream footer"
        );
    }

    let resumed = scratch("checkpoint-cli-resumed");
    let (code, _, err) = slrkpm(&[
        "resume",
        &checkpoint,
        "--out",
        resumed.to_str().unwrap(),
        "--threads",
        "1",
        "--quiet",
        "--no-mcap",
    ]);
    assert_eq!(code, 0, "{err}");
    let history = |dir: &Path| std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert_eq!(history(&resumed), history(&reference));
    let s = summary(&resumed);
    assert_eq!(s["status"], "completed");
    assert_eq!(s["resumed_from"]["checkpoint"], checkpoint.as_str());
    assert_eq!(s["steps"], summary(&reference)["steps"]);
}

/// SIGTERM stops a run as SIGINT does, with exit code 143.
#[test]
fn sigterm_stops_with_a_checkpoint() {
    let dir = scratch("checkpoint-cli-sigterm");
    let mut args = SHORT_BAR.to_vec();
    args.extend(["--out", dir.to_str().unwrap()]);
    let mut child = spawn(&args);
    wait_for_rows(&mut child, &dir, 1);
    let (code, err) = signal(child, "TERM");
    assert_eq!(code, Some(143), "{err}");
    let s = summary(&dir);
    assert_eq!(s["status"], "interrupted");
    assert_eq!(s["stopped_by"], "SIGTERM");
    assert!(Path::new(s["checkpoint"].as_str().unwrap()).is_file());
}

/// After `kill -9` in the middle of a run, every `history.csv` row written is whole and the
/// MCAP file reads, without its summary section, up to the frame of the last row or the one
/// before it (`history.csv` is written first).
#[test]
fn kill_9_leaves_the_rows_and_frames_already_written() {
    let dir = scratch("checkpoint-cli-kill");
    let mut args: Vec<&str> = SHORT_BAR[..9].to_vec();
    args.extend(["--out", dir.to_str().unwrap()]);
    let mut child = spawn(&args);
    wait_for_rows(&mut child, &dir, 4);
    let (code, _) = signal(child, "KILL");
    assert_eq!(code, None, "killed by the signal");
    assert_rows_and_frames_readable(&dir, 4);
}

/// A second signal while the run stops after the first (SIGINT, then SIGTERM every 10 ms,
/// inside the step of about 60 ms that the first lets finish) ends the process at once with
/// the second's code, 143, before `summary.json` is written; the rows and frames already
/// recorded read as after `kill -9`. (Two signals that arrive at the same instant may be
/// handled on two threads at once, each before the other has marked the stop as asked, and
/// both count as the first: hence a SIGTERM every 10 ms until the process is gone.)
#[test]
fn a_second_signal_ends_the_run_at_once() {
    let dir = scratch("checkpoint-cli-second-signal");
    let mut args: Vec<&str> = SHORT_BAR[..9].to_vec();
    args.extend(["--out", dir.to_str().unwrap()]);
    let mut child = spawn(&args);
    wait_for_rows(&mut child, &dir, 4);
    let status = Command::new("bash")
        .args([
            "-c",
            "kill -INT $0; for i in $(seq 100); do sleep 0.01; kill -TERM $0 2>/dev/null || exit 0; done",
            &child.id().to_string(),
        ])
        .status()
        .expect("bash runs");
    assert!(status.success());
    let out = child.wait_with_output().expect("the child ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{err}");
    assert!(
        !dir.join("summary.json").exists(),
        "the run went on to its summary: the second signal did not end it at once"
    );
    assert_rows_and_frames_readable(&dir, 4);
}

/// `dir/history.csv` holds at least `rows` whole rows, and `dir/particles.mcap`, read front
/// to back without its summary section, a frame for each of them but the last at most, at
/// the rows' times.
fn assert_rows_and_frames_readable(dir: &Path, rows: usize) {
    let text = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert!(text.ends_with('\n'), "a half-written row");
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|line| {
            let fields: Vec<f64> = line
                .split(',')
                .map(|f| f.parse().expect("a number"))
                .collect();
            assert_eq!(fields.len(), 19, "{line}");
            fields[0]
        })
        .collect();
    assert!(times.len() >= rows, "{} rows", times.len());
    let bytes = std::fs::read(dir.join("particles.mcap")).unwrap();
    let mut energies = Vec::new();
    for message in mcap::MessageStream::new(&bytes).expect("the MCAP header reads") {
        let Ok(message) = message else { break };
        if message.channel.topic == "/energies" {
            let value: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
            energies.push(value["time"].as_f64().unwrap());
        }
    }
    assert!(
        energies.len() + 1 >= times.len() && energies.len() <= times.len(),
        "{} frames for {} rows",
        energies.len(),
        times.len()
    );
    for (frame, row) in energies.iter().zip(&times) {
        assert!(
            (frame - row).abs() <= 1e-9 * row.abs().max(1e-12),
            "{frame} vs {row}"
        );
    }
}

/// A checkpoint that is truncated, of another format version or not a checkpoint at all,
/// and `--set` of a field that cannot change on resume, each get one clear error naming the
/// file and the reason, and exit 1.
#[test]
fn bad_checkpoints_get_one_clear_error() {
    let dir = scratch("checkpoint-cli-bad");
    let (code, _, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "end_time=0.1e-6",
        "--checkpoint-every",
        "0.05e-6",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
        "--no-mcap",
    ]);
    assert_eq!(code, 0, "{err}");
    let good = summary(&dir)["checkpoint"].as_str().unwrap().to_string();
    let bytes = std::fs::read(&good).unwrap();
    let resume = |file: &Path, extra: &[&str]| {
        let mut args = vec!["resume", file.to_str().unwrap(), "--quiet", "--no-mcap"];
        args.extend_from_slice(extra);
        let out = dir.join("resumed");
        let out = out.to_str().unwrap().to_string();
        args.extend(["--out", &out]);
        slrkpm(&args)
    };
    let truncated = dir.join("truncated.slrkpm");
    std::fs::write(&truncated, &bytes[..bytes.len() / 3]).unwrap();
    let mut other = bytes.clone();
    other[checkpoint::MAGIC.len()] = 99;
    let other_version = dir.join("other.slrkpm");
    std::fs::write(&other_version, &other).unwrap();
    let scenario = Path::new("scenarios/taylor_bar_coarse.ron");
    let missing = dir.join("missing.slrkpm");
    for (file, extra, reason) in [
        (truncated.as_path(), &[][..], "truncated"),
        (other_version.as_path(), &[], "format version 99"),
        (scenario, &[], "not an slrkpm checkpoint"),
        (
            Path::new(&good),
            &["--set", "bodies[bar].spacing=0.4e-3"],
            "cannot change on resume",
        ),
        (missing.as_path(), &[], "No such file"),
    ] {
        let (code, _, err) = resume(file, extra);
        assert_eq!(code, 1, "{}: {err}", file.display());
        assert_eq!(err.lines().count(), 1, "one message: {err}");
        assert!(err.contains(&file.display().to_string()), "{err}");
        assert!(err.contains(reason), "{reason}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // A later end time is a change resume takes; the resumed run writes checkpoints only
    // when asked to (not on the stopped run's schedule) and when stopped.
    let (code, _, err) = resume(Path::new(&good), &["--set", "end_time=0.2e-6"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        checkpoint_files(&dir.join("resumed")),
        Vec::<PathBuf>::new()
    );
}

/// The coarse bar under VC-NSNI to 2 µs on two threads, recorded every 0.25 µs.
const VC_NSNI_BAR: [&str; 12] = [
    "run",
    "scenarios/taylor_bar_coarse.ron",
    "--set",
    "discretisation.integration=VcNsni",
    "--set",
    "end_time=2e-6",
    "--set",
    "output_interval=0.25e-6",
    "--threads",
    "2",
    "--quiet",
    "--out",
];

/// The bits of every number of the last MCAP frame of each body in `dir/particles.mcap`.
fn last_frame_bits(dir: &Path) -> Vec<u64> {
    let last = slrkpm::record::mcap::read_last_frames(&dir.join("particles.mcap"))
        .expect("the MCAP file reads");
    last.frames
        .iter()
        .flat_map(|f| {
            let vectors = f
                .position
                .iter()
                .chain(&f.velocity)
                .flat_map(|v| v.to_array());
            let scalars = [&f.eps_p, &f.von_mises, &f.pressure, &f.temperature]
                .into_iter()
                .chain([&f.plastic_strain_rate, &f.damage])
                .flatten()
                .copied();
            [f.time, f.step as f64]
                .into_iter()
                .chain(vectors)
                .chain(scalars)
                .map(f64::to_bits)
        })
        .collect()
}

/// The checkpoint files in `dir`, by step.
fn checkpoint_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "slrkpm"))
        .collect();
    files.sort_by_key(|p| {
        let stem = p.file_stem().unwrap().to_str().unwrap();
        stem.trim_start_matches("checkpoint-")
            .parse::<u64>()
            .expect("checkpoint-<step>")
    });
    files
}

/// `slrkpm resume` of a checkpoint written by `--checkpoint-every` ends bit for bit where
/// the run that was never checkpointed did, through the whole command-line path (the
/// scenario read back from the checkpoint, the discretisation check, the recorders): the
/// last MCAP frame of every body (positions, velocities, stresses, plastic strain, all
/// material state) compared as bits, and `history.csv` byte for byte, for VC-NSNI on two
/// threads. Writing the checkpoints changes nothing either.
#[test]
fn resume_from_the_command_line_is_bitwise_for_vc_nsni_on_two_threads() {
    let reference = scratch("checkpoint-cli-vc-reference");
    let mut args = VC_NSNI_BAR.to_vec();
    args.push(reference.to_str().unwrap());
    let (code, _, err) = slrkpm(&args);
    assert_eq!(code, 0, "{err}");

    let checkpointed = scratch("checkpoint-cli-vc-checkpointed");
    let mut args = VC_NSNI_BAR.to_vec();
    args.extend([
        checkpointed.to_str().unwrap(),
        "--checkpoint-every",
        "0.8e-6",
    ]);
    let (code, _, err) = slrkpm(&args);
    assert_eq!(code, 0, "{err}");
    let history = |dir: &Path| std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert_eq!(history(&checkpointed), history(&reference));
    assert_eq!(last_frame_bits(&checkpointed), last_frame_bits(&reference));
    // Checkpoints near 0.8 and 1.6 µs: the older one is about 0.4 of the way.
    let files = checkpoint_files(&checkpointed);
    assert_eq!(files.len(), 2, "{files:?}");

    let resumed = scratch("checkpoint-cli-vc-resumed");
    let (code, _, err) = slrkpm(&[
        "resume",
        files[0].to_str().unwrap(),
        "--out",
        resumed.to_str().unwrap(),
        "--threads",
        "2",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(history(&resumed), history(&reference));
    let bits = last_frame_bits(&resumed);
    assert!(!bits.is_empty());
    assert_eq!(bits, last_frame_bits(&reference));
    assert_eq!(summary(&resumed)["steps"], summary(&reference)["steps"]);
}

/// `--checkpoint-every-wall S` with `S` shorter than a step writes a checkpoint after every
/// step and keeps the last two: those of the run's last two steps. A bad interval is one
/// clear error.
#[test]
fn wall_clock_checkpoints_keep_the_last_two() {
    let dir = scratch("checkpoint-cli-wall");
    let (code, _, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "end_time=0.2e-6",
        "--checkpoint-every-wall",
        "1e-9",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
        "--no-mcap",
    ]);
    assert_eq!(code, 0, "{err}");
    let steps = summary(&dir)["steps"].as_u64().unwrap();
    assert!(steps >= 3, "{steps} steps");
    let names: Vec<String> = checkpoint_files(&dir)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [steps - 1, steps].map(|n| format!("checkpoint-{n:010}.slrkpm")),
        "{names:?}"
    );
    for bad in ["0", "inf", "nan"] {
        let (code, _, err) = slrkpm(&[
            "run",
            "scenarios/taylor_bar_coarse.ron",
            "--checkpoint-every-wall",
            bad,
            "--out",
            dir.to_str().unwrap(),
            "--quiet",
        ]);
        assert_eq!(code, 1, "{bad}: {err}");
        assert!(err.contains("--checkpoint-every-wall"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
