//! Runs spread over MPI ranks (`--features mpi`, docs/parallel.md): `mpirun -np 2` and
//! `-np 3` give the single process's `history.csv`, the failure of a step on some rank ends
//! every rank with one message, and what cannot be spread is refused with one message.
//!
//! Needs `mpirun` (Open MPI) on the PATH; `.ci/run` installs it and runs these with
//! `cargo test --release --features mpi --test mpi`.
#![cfg(feature = "mpi")]

mod common;
use common::{output, scratch, slrkpm};
use std::path::Path;
use std::process::Command;

/// `slrkpm ARGS` under `mpirun -np RANKS`, with a time limit so that a hang fails the test
/// instead of stalling it: exit code, stdout, stderr.
fn mpirun(ranks: usize, args: &[&str]) -> (i32, String, String) {
    output(
        Command::new("mpirun")
            .args(["--allow-run-as-root", "--oversubscribe", "--timeout", "300"])
            .args(["-np", &ranks.to_string()])
            .arg(env!("CARGO_BIN_EXE_slrkpm"))
            .args(args),
    )
}

/// The columns and rows of a `history.csv`.
fn history(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("history.csv")).expect("history.csv");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect();
    (header, rows)
}

/// The energies booked step by step in each rank's ledger and summed over the ranks at
/// each output: their sum is in another order than one process's, so their last bits may
/// differ (docs/parallel.md, "Same results"). Every other column is a function of the
/// gathered node states, which are the single process's bit for bit.
const LEDGER_COLUMNS: [&str; 6] = [
    "wall_J",
    "contact_J",
    "gravity_J",
    "viscous_J",
    "vc_correction_J",
    "total_J",
];

/// The node states of the last checkpoint in `dir` (particles, stress points, contact
/// stresses, VC boundary points), as text that holds every bit (JSON prints each `f64` so
/// that it reads back the same).
fn final_state(dir: &Path) -> [String; 4] {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| Some(e.ok()?.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "slrkpm"))
        .collect();
    files.sort();
    let c = slrkpm::checkpoint::read(files.last().expect("a checkpoint")).unwrap();
    [
        serde_json::to_string(&c.state.particles).unwrap(),
        serde_json::to_string(&c.state.stabilisation).unwrap(),
        serde_json::to_string(&c.state.contact.stress).unwrap(),
        serde_json::to_string(&c.state.facets).unwrap(),
    ]
}

/// Run `scenario` with `args` to `end` in one process and on each of `ranks`, and compare:
/// the final node states bit for bit (from a checkpoint at the end time), every column of
/// `history.csv` within 1e-10 of its largest magnitude and the node-state columns as
/// printed, and the same printed results.
fn same_on_ranks(name: &str, scenario: &str, end: &str, args: &[&str], ranks: &[usize]) {
    let end_time = format!("end_time={end}");
    let run = |dir: &Path| -> Vec<String> {
        let mut a = vec!["run", scenario, "--quiet", "--no-mcap", "--threads", "1"];
        a.extend_from_slice(&["--out", dir.to_str().unwrap(), "--checkpoint-every", end]);
        a.extend_from_slice(&["--set", &end_time]);
        a.extend_from_slice(args);
        a.into_iter().map(str::to_string).collect()
    };
    let one = scratch(&format!("mpi_{name}_1"));
    let args_one = run(&one);
    let args_one: Vec<&str> = args_one.iter().map(String::as_str).collect();
    let (code, out_one, err) = slrkpm(&args_one);
    assert_eq!(code, 0, "{err}");
    let (header, rows) = history(&one);
    assert!(rows.len() > 3, "{} rows", rows.len());
    let expected = final_state(&one);
    for &n in ranks {
        let dir = scratch(&format!("mpi_{name}_{n}"));
        let args_n = run(&dir);
        let args_n: Vec<&str> = args_n.iter().map(String::as_str).collect();
        let (code, out, err) = mpirun(n, &args_n);
        assert_eq!(code, 0, "-np {n}: {err}");
        let state = final_state(&dir);
        for (k, what) in [
            "node states",
            "stress points",
            "contact stresses",
            "VC boundary points",
        ]
        .iter()
        .enumerate()
        {
            assert!(state[k] == expected[k], "-np {n}: the {what} differ");
        }
        let (header_n, rows_n) = history(&dir);
        assert_eq!(header_n, header);
        assert_eq!(rows_n.len(), rows.len(), "-np {n}");
        for (c, column) in header.iter().enumerate() {
            let scale = rows.iter().map(|r| r[c].abs()).fold(0.0, f64::max);
            for (a, b) in rows.iter().zip(&rows_n) {
                let (a, b) = (a[c], b[c]);
                if LEDGER_COLUMNS.contains(&column.as_str()) {
                    assert!(
                        (a - b).abs() <= 1e-10 * scale,
                        "-np {n}, {column}: {a} against {b}"
                    );
                } else {
                    assert_eq!(
                        a.to_bits(),
                        b.to_bits(),
                        "-np {n}, {column}: {a} against {b}"
                    );
                }
            }
        }
        // The printed results after the first line (wall time and rates differ).
        let results = |s: &str| s.lines().skip(1).map(str::to_string).collect::<Vec<_>>();
        let (ours, theirs) = (results(&out_one), results(&out));
        assert_eq!(ours.len(), theirs.len(), "-np {n}: {out}");
        for (a, b) in ours.iter().zip(&theirs) {
            if !a.contains("wrote") && !a.contains("energy") {
                assert_eq!(a, b, "-np {n}");
            }
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let parallel = &summary["parallel"];
        assert_eq!(parallel["ranks"], n, "{summary}");
        assert!(parallel["ghosts"].as_u64().unwrap() > 0, "{summary}");
        assert!(
            parallel["velocity_bytes"].as_f64().unwrap() > 0.0,
            "{summary}"
        );
    }
}

/// The coarse Taylor bar (SNNI, 8,460 nodes, kinematic plane) to 8 µs, through the impact
/// and the first candidate searches and migrations, on 2 and 3 ranks.
#[test]
fn coarse_taylor_bar_snni_is_the_single_process_run() {
    same_on_ranks(
        "snni",
        "scenarios/taylor_bar_coarse.ron",
        "8e-6",
        &[],
        &[2, 3],
    );
}

/// The same with NSNI: the stabilisation's stress points travel with their nodes.
#[test]
fn coarse_taylor_bar_nsni_is_the_single_process_run() {
    same_on_ranks(
        "nsni",
        "scenarios/taylor_bar_coarse.ron",
        "4e-6",
        &["--set", "discretisation.integration=Nsni"],
        &[2],
    );
}

/// The same with VC-NSNI: the boundary points travel with their nodes, the correction's sums
/// are cut by global index and the ghosts take their owners' correction `xi`.
#[test]
fn coarse_taylor_bar_vc_nsni_is_the_single_process_run() {
    same_on_ranks(
        "vc_nsni",
        "scenarios/taylor_bar_coarse.ron",
        "4e-6",
        &["--set", "discretisation.integration=VcNsni"],
        &[2, 3],
    );
}

/// The coarse bar on its kernel-contact wall (SNNI, 8,460 bar and 6,912 wall nodes, the wall
/// a prescribed rigid body) to 8 µs, through the impact, on 2 and 3 ranks.
#[test]
fn coarse_wall_is_the_single_process_run() {
    same_on_ranks(
        "wall",
        "scenarios/taylor_bar_coarse_wall.ron",
        "8e-6",
        &[],
        &[2, 3],
    );
}

/// A squat bar (radius 7 mm, height 8 mm) on the same wall: its longest extent is across, so
/// the cuts run through the contact face and the wall's nodes and contact pairs are split
/// between the ranks. To 8 µs on 2 ranks.
#[test]
fn contact_across_ranks_is_the_single_process_run() {
    same_on_ranks(
        "disc",
        "scenarios/taylor_bar_coarse_wall.ron",
        "8e-6",
        &[
            "--set",
            "bodies[bar].shape.radius=0.007",
            "--set",
            "bodies[bar].shape.height=0.008",
        ],
        &[2],
    );
}

/// A squat bar (radius 5.5 mm, height 6 mm, NSNI) on a plane of symmetry, to 5 µs on 2 and 3
/// ranks: the cuts run across the plane, so every rank keeps images of its own nodes and of
/// its ghosts, and folds the images' forces onto its owned nodes.
#[test]
fn plane_of_symmetry_across_ranks_is_the_single_process_run() {
    same_on_ranks(
        "symmetry",
        "scenarios/taylor_bar_symmetry.ron",
        "5e-6",
        &[
            "--set",
            "bodies[bar].spacing=0.0005",
            "--set",
            "bodies[bar].shape.radius=0.0055",
            "--set",
            "bodies[bar].shape.height=0.006",
        ],
        &[2, 3],
    );
}

/// Two elastic steel spheres (radius 5 mm, 1 mm spacing, 0.6 mm apart) meet head-on at 50 m/s
/// each (`tests/common/spheres.ron`, as in `tests/contact.rs`), to 20 µs on 2 and 3 ranks:
/// kernel contact between deformable bodies, its level-set normals and contact pairs across
/// the cut.
#[test]
fn deformable_bodies_in_contact_are_the_single_process_run() {
    same_on_ranks("spheres", "tests/common/spheres.ron", "20e-6", &[], &[2, 3]);
}

/// The coarse penetration (a free rigid rod at 600 m/s into an aluminium target) to 10 µs on
/// 2 and 3 ranks: the rod's force, torque and inertia are summed over its nodes gathered in
/// global order on every rank.
#[test]
fn coarse_penetration_is_the_single_process_run() {
    same_on_ranks(
        "penetration",
        "scenarios/penetration_coarse.ron",
        "10e-6",
        &[],
        &[2, 3],
    );
}

/// The coarse perforation (the rigid rod at 900 m/s through a free plate, `ConstantBasis` at
/// the points the plate's torn edge leaves unresolved) to 20 µs on 2 and 3 ranks: the count
/// of nodes on the constant basis is summed over the owned nodes of the ranks.
#[test]
fn coarse_perforation_is_the_single_process_run() {
    same_on_ranks(
        "perforation",
        "scenarios/perforation_coarse.ron",
        "20e-6",
        &[],
        &[2, 3],
    );
}

/// A step that fails on one rank ends every rank within the time limit, with the failing
/// rank's error printed once by rank 0 and a `failed` summary. The failure: the coarse bar
/// driven at 3 km/s up into a plane at its top face, whose nodes lose their neighbours (at
/// step 15 under SNNI, 18 under VC-NSNI, as in one process); the bisection puts the top third
/// on rank 2 of 3. Under VC-NSNI the shape functions fail on rank 2 before the exchange of
/// the VC correction, which the other ranks would otherwise wait in.
#[test]
fn a_step_failed_on_one_rank_ends_every_rank_with_one_message() {
    let top_plane = [
        "--set",
        "boundaries[0].point[2]=0.02346",
        "--set",
        "boundaries[0].normal[2]=-1",
        "--set",
        "bodies[bar].velocity[2]=3e3",
    ];
    for (integration, step) in [("Snni", 15), ("VcNsni", 18)] {
        let scheme = format!("discretisation.integration={integration}");
        let run = |dir: &Path| {
            let mut a = vec![
                "run",
                "scenarios/taylor_bar_coarse.ron",
                "--quiet",
                "--no-mcap",
            ];
            a.extend_from_slice(&["--threads", "1", "--out", dir.to_str().unwrap()]);
            a.extend_from_slice(&top_plane);
            a.extend_from_slice(&["--set", &scheme]);
            a.into_iter().map(str::to_string).collect::<Vec<_>>()
        };
        let one = scratch(&format!("mpi_failure_{integration}_1"));
        let args = run(&one);
        let (code, _, err_one) = slrkpm(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_ne!(code, 0);
        let single = err_one
            .lines()
            .next()
            .unwrap()
            .replace(" (summary so far in", "|");
        let single = single.split('|').next().unwrap();
        assert!(single.contains(&format!("at step {step}")), "{err_one}");
        let dir = scratch(&format!("mpi_failure_{integration}_3"));
        let args = run(&dir);
        let (code, _, err) = mpirun(3, &args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_ne!(code, 0, "{integration}: {err}");
        assert_eq!(err.matches("error:").count(), 1, "{integration}: {err}");
        assert!(
            err.contains(&format!("{single} (on rank 2)")),
            "{integration}: {err}"
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["status"], "failed", "{summary}");
    }
}

/// Rank 0's recording outgrowing what the file system allows mid-run (a 500 KiB file-size
/// limit on every rank, `ulimit -f`, with `SIGXFSZ` ignored, as in `tests/recording.rs`;
/// only rank 0 writes), and a checkpoint that is not one: every rank ends, the error is
/// printed once, and the summary of the first says `failed`.
#[test]
fn an_io_failure_and_a_bad_checkpoint_end_every_rank_with_one_message() {
    let dir = scratch("mpi_fsize");
    let (code, _, err) = output(
        Command::new("mpirun")
            .args(["--allow-run-as-root", "--oversubscribe", "--timeout", "300"])
            .args(["-np", "2", "bash", "-c"])
            .arg(r#"trap "" XFSZ; ulimit -f 500; exec "$0" "$@""#)
            .arg(env!("CARGO_BIN_EXE_slrkpm"))
            .args([
                "run",
                "scenarios/taylor_bar_coarse.ron",
                "--quiet",
                "--threads",
                "1",
            ])
            .args(["--out", dir.to_str().unwrap(), "--set", "end_time=3e-6"]),
    );
    assert_ne!(code, 0, "{err}");
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    assert!(err.contains("File too large"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed", "{summary}");
    assert!(
        summary["simulated_time"].as_f64().unwrap() < 3e-6,
        "{summary}"
    );
    let bad = dir.join("bad.slrkpm");
    std::fs::write(&bad, b"not a checkpoint").unwrap();
    let (code, _, err) = mpirun(2, &["resume", bad.to_str().unwrap(), "--quiet"]);
    assert_ne!(code, 0, "{err}");
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    assert!(err.contains("bad.slrkpm"), "{err}");
}

/// More ranks than a body's nodes, and `check`, get one message each.
#[test]
fn more_ranks_than_nodes_and_check_are_refused_once() {
    let dir = scratch("mpi_refused");
    let speck = [
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--set",
        "bodies[bar].shape.radius=0.0002",
        "--set",
        "bodies[bar].shape.height=0.001",
        "--quiet",
        "--no-mcap",
        "--out",
        dir.to_str().unwrap(),
    ];
    let (code, _, err) = mpirun(3, &speck);
    assert_ne!(code, 0, "{err}");
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    assert!(err.contains("fewer than the ranks"), "{err}");
    let (code, _, err) = mpirun(2, &["check", "scenarios/taylor_bar_coarse.ron"]);
    assert_ne!(code, 0);
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    assert!(err.contains("runs in one process"), "{err}");
}

/// A checkpoint written on ranks resumes in one process, and one written by one process
/// resumes on ranks, each to the state of the uninterrupted single-process run, bit for bit:
/// runs to 4 µs with a checkpoint every 2 µs, resumed from the first.
#[test]
fn checkpoints_move_between_one_process_and_ranks() {
    let common = [
        "--quiet",
        "--no-mcap",
        "--threads",
        "1",
        "--checkpoint-every",
        "2e-6",
        "--set",
        "end_time=4e-6",
    ];
    let run = |dir: &Path| {
        let mut a = vec!["run", "scenarios/taylor_bar_coarse.ron"];
        a.extend_from_slice(&common);
        a.extend_from_slice(&["--out", dir.to_str().unwrap()]);
        a.into_iter().map(str::to_string).collect::<Vec<_>>()
    };
    let on = |ranks: usize, args: &[&str]| {
        if ranks == 1 {
            slrkpm(args)
        } else {
            mpirun(ranks, args)
        }
    };
    let whole = scratch("mpi_resume_whole");
    let args = run(&whole);
    let (code, _, err) = slrkpm(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let expected = final_state(&whole);
    for (first, then) in [(2, 1), (1, 3)] {
        let dir = scratch(&format!("mpi_resume_{first}_{then}"));
        let args = run(&dir);
        let (code, _, err) = on(first, &args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(code, 0, "{err}");
        let mut checkpoints: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| Some(e.ok()?.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "slrkpm"))
            .collect();
        checkpoints.sort();
        assert_eq!(checkpoints.len(), 2, "{checkpoints:?}");
        let resumed = dir.join("resumed");
        let mut args = vec!["resume", checkpoints[0].to_str().unwrap()];
        args.extend_from_slice(&common[..6]);
        args.extend_from_slice(&["--out", resumed.to_str().unwrap()]);
        let (code, _, err) = on(then, &args);
        assert_eq!(code, 0, "{err}");
        assert!(
            final_state(&resumed) == expected,
            "-np {first} then -np {then}: the resumed state differs"
        );
    }
}
