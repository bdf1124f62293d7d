//! Recording a run: the MCAP file holds every recorded step of every body with the values
//! the simulation had in memory, in the promised topics and schemas; the `.rrd` file is a
//! complete Rerun stream; plots are written; and a recorder that cannot write (missing
//! directory, full disk, a file that may not grow) gives one clear error, never a panic and
//! never a half-written summary.

mod common;
use common::{scratch, slrkpm};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use base64::Engine;
use glam::DVec3;
use slrkpm::material::{pressure, von_mises};
use slrkpm::metrics::CylinderMetrics;
use slrkpm::record::cdr::{self, ParticleFrame};
use slrkpm::record::mcap::{
    metrics_topic, points_topic, state_topic, McapRecorder, ENERGIES_TOPIC, POINT_STRIDE,
};
use slrkpm::record::summary::SummaryRecorder;
use slrkpm::record::vtk::VtkRecorder;
use slrkpm::record::{Frame, RecordError, Recorder, Recorders};
use slrkpm::report::{Status, Summary};
use slrkpm::run::{run_recorded, RunError};
use slrkpm::scenario::{load, Scenario};
use slrkpm::solver::{Energies, Simulation};

/// The coarse Taylor bar, 3 µs: the frames at 0, 1, 2 and 3 µs.
fn short_bar() -> Scenario {
    load(
        Path::new("scenarios/taylor_bar_coarse.ron"),
        &["end_time=3e-6".into()],
    )
    .expect("the coarse scenario loads")
}

/// A copy of the in-memory state at each recorded step, taken independently of the
/// recorders' own conversions.
#[derive(Clone, Debug, Default)]
struct Snapshot {
    step: u64,
    time: f64,
    position: Vec<DVec3>,
    velocity: Vec<DVec3>,
    eps_p: Vec<f64>,
    von_mises: Vec<f64>,
    pressure: Vec<f64>,
    temperature: Vec<f64>,
    plastic_strain_rate: Vec<f64>,
    damage: Vec<f64>,
    body: Vec<u32>,
    energies: Energies,
    metrics: Vec<(usize, CylinderMetrics)>,
}

/// Records snapshots into a shared vector.
struct Capture(std::rc::Rc<std::cell::RefCell<Vec<Snapshot>>>);

impl Recorder for Capture {
    fn record(&mut self, frame: &Frame<'_>) -> Result<(), RecordError> {
        let p = frame.particles;
        self.0.borrow_mut().push(Snapshot {
            step: frame.step,
            time: frame.time,
            position: p.position.clone(),
            velocity: p
                .velocity
                .iter()
                .zip(&p.previous_velocity)
                .map(|(a, b)| 0.5 * (*a + *b))
                .collect(),
            eps_p: p.material_state.iter().map(|s| s.eps_p).collect(),
            temperature: p.material_state.iter().map(|s| s.temperature).collect(),
            plastic_strain_rate: p
                .material_state
                .iter()
                .map(|s| s.plastic_strain_rate)
                .collect(),
            damage: p.material_state.iter().map(|s| s.damage).collect(),
            von_mises: p.stress.iter().map(von_mises).collect(),
            pressure: p.stress.iter().map(pressure).collect(),
            body: p.body.clone(),
            energies: frame.history.energies,
            metrics: frame.metrics.clone(),
        });
        Ok(())
    }

    fn finish(&mut self, _summary: &Summary) -> Result<(), RecordError> {
        Ok(())
    }
}

/// Fails on its `fail_at`-th frame (counting from 0).
struct Failing {
    seen: usize,
    fail_at: usize,
}

impl Recorder for Failing {
    fn record(&mut self, _frame: &Frame<'_>) -> Result<(), RecordError> {
        self.seen += 1;
        if self.seen > self.fail_at {
            return Err(RecordError::file(
                Path::new("/full/disk.mcap"),
                "No space left on device",
            ));
        }
        Ok(())
    }

    fn finish(&mut self, _summary: &Summary) -> Result<(), RecordError> {
        Ok(())
    }
}

fn json_f64(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// JSON carries f64 to ~1 ulp; the binary channels are compared bit for bit.
fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

/// An MCAP file of a short run, read back with the `mcap` crate: one point cloud and one
/// full-precision state message per body and recorded step, one metrics message per
/// cylindrical body and step, one energies message per step, in the promised topics,
/// schemas and encodings, with the values the simulation held at each recorded step.
#[test]
fn mcap_holds_every_recorded_step_as_in_memory() {
    let scenario = short_bar();
    let dir = scratch("rec_mcap");
    let path = dir.join("particles.mcap");
    let sim = Simulation::new(&scenario);
    let snapshots = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    let mut recorders = Recorders::new();
    recorders.push(Box::new(
        McapRecorder::create(&path, &scenario.name, &sim.bodies).unwrap(),
    ));
    recorders.push(Box::new(Capture(snapshots.clone())));
    let result = run_recorded(sim, &scenario, true, &mut recorders).expect("the run completes");
    let snapshots = snapshots.borrow();
    assert_eq!(snapshots.len(), result.history.len());
    assert!(snapshots.len() >= 4, "frames at 0, 1, 2, 3 µs");
    assert_eq!(snapshots.last().unwrap().step, result.summary.steps);

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let topics: BTreeMap<String, (String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.clone(),
                (
                    s.name.clone(),
                    s.encoding.clone(),
                    c.message_encoding.clone(),
                ),
            )
        })
        .collect();
    let expected: BTreeMap<String, (String, String, String)> = [
        (
            points_topic("bar"),
            ("foxglove.PointCloud", "jsonschema", "json"),
        ),
        (state_topic("bar"), (cdr::SCHEMA_NAME, "ros2msg", "cdr")),
        (
            metrics_topic("bar"),
            ("slrkpm.CylinderMetrics", "jsonschema", "json"),
        ),
        (
            ENERGIES_TOPIC.to_string(),
            ("slrkpm.Energies", "jsonschema", "json"),
        ),
    ]
    .into_iter()
    .map(|(t, (a, b, c))| (t, (a.into(), b.into(), c.into())))
    .collect();
    assert_eq!(topics, expected);
    for s in summary.schemas.values() {
        if s.encoding == "jsonschema" {
            let schema: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
            assert_eq!(schema["title"], s.name.as_str());
        }
    }
    let stats = summary.stats.as_ref().expect("statistics");
    let n = snapshots.len() as u64;
    assert_eq!(stats.message_count, 4 * n);
    for count in stats.channel_message_counts.values() {
        assert_eq!(*count, n);
    }
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd"),
        "chunks are zstd-compressed"
    );

    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let topic = message.channel.topic.clone();
        let k = *seen.entry(topic.clone()).or_insert(0);
        *seen.get_mut(&topic).unwrap() += 1;
        let snap = &snapshots[k];
        assert_eq!(message.log_time, (snap.time * 1e9).round() as u64);
        assert_eq!(message.sequence as usize, k);
        if topic == state_topic("bar") {
            let f = ParticleFrame::decode(&message.data).unwrap();
            assert_eq!(
                (f.step, f.time, f.body, f.body_name.as_str()),
                (snap.step, snap.time, 0, "bar")
            );
            assert_eq!(f.position, snap.position);
            assert_eq!(f.velocity, snap.velocity);
            assert_eq!(f.eps_p, snap.eps_p);
            assert_eq!(f.von_mises, snap.von_mises);
            assert_eq!(f.pressure, snap.pressure);
            assert_eq!(f.temperature, snap.temperature);
            assert_eq!(f.plastic_strain_rate, snap.plastic_strain_rate);
            assert_eq!(f.damage, snap.damage);
        } else if topic == points_topic("bar") {
            let m: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
            assert_eq!(m["point_stride"], POINT_STRIDE);
            let names: Vec<&str> = m["fields"]
                .as_array()
                .unwrap()
                .iter()
                .map(|f| f["name"].as_str().unwrap())
                .collect();
            assert_eq!(
                names,
                [
                    "x",
                    "y",
                    "z",
                    "eps_p",
                    "von_mises",
                    "pressure",
                    "speed",
                    "temperature",
                    "plastic_strain_rate",
                    "damage",
                    "body"
                ]
            );
            let data = base64::engine::general_purpose::STANDARD
                .decode(m["data"].as_str().unwrap())
                .unwrap();
            assert_eq!(data.len(), POINT_STRIDE * snap.position.len());
            let f32_at = |i: usize, off: usize| {
                let at = i * POINT_STRIDE + off;
                f32::from_le_bytes(data[at..at + 4].try_into().unwrap())
            };
            for i in (0..snap.position.len()).step_by(97) {
                let x = snap.position[i];
                assert_eq!(
                    [f32_at(i, 0), f32_at(i, 4), f32_at(i, 8)],
                    [x.x as f32, x.y as f32, x.z as f32]
                );
                assert_eq!(f32_at(i, 12), snap.eps_p[i] as f32);
                assert_eq!(f32_at(i, 16), snap.von_mises[i] as f32);
                assert_eq!(f32_at(i, 20), snap.pressure[i] as f32);
                assert_eq!(f32_at(i, 24), snap.velocity[i].length() as f32);
                assert_eq!(f32_at(i, 28), snap.temperature[i] as f32);
                assert_eq!(f32_at(i, 32), snap.plastic_strain_rate[i] as f32);
                assert_eq!(f32_at(i, 36), snap.damage[i] as f32);
                let at = i * POINT_STRIDE + 40;
                let body = u32::from_le_bytes(data[at..at + 4].try_into().unwrap());
                assert_eq!(body, snap.body[i]);
            }
            let ns = message.log_time;
            assert_eq!(m["timestamp"]["sec"], ns / 1_000_000_000);
            assert_eq!(m["timestamp"]["nsec"], ns % 1_000_000_000);
        } else if topic == metrics_topic("bar") {
            let m: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
            let (b, want) = snap.metrics[0];
            assert_eq!(b, 0);
            assert!(close(json_f64(&m, "height"), want.height));
            assert!(close(json_f64(&m, "radius"), want.radius));
            assert!(close(json_f64(&m, "radius_max"), want.radius_max));
            assert!(close(json_f64(&m, "time"), snap.time));
        } else {
            assert_eq!(topic, ENERGIES_TOPIC);
            let m: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
            let e = &snap.energies;
            assert!(close(json_f64(&m, "kinetic"), e.kinetic));
            assert!(close(json_f64(&m, "plastic"), e.plastic));
            assert!(close(json_f64(&m, "total"), e.total));
            assert!(close(json_f64(&m, "internal"), e.elastic + e.plastic));
            assert_eq!(m["step"], snap.step);
        }
    }
    assert_eq!(seen.values().sum::<usize>() as u64, 4 * n);
    // The bar moves between frames: the test would notice a recorder that wrote the first
    // state again.
    assert_ne!(snapshots[0].position, snapshots[n as usize - 1].position);
    let last = slrkpm::record::mcap::read_last_frames(&path).unwrap();
    assert_eq!(last.frames.len(), 1);
    assert_eq!(last.cylinders, ["bar"]);
    assert_eq!(last.frames[0].position, snapshots.last().unwrap().position);
}

/// A recorder that fails mid-run stops it with its error, the other recorders still close
/// their files, and `summary.json` is written whole with status `failed` naming the file.
#[test]
fn failing_recorder_stops_the_run_and_the_summary_says_why() {
    let scenario = short_bar();
    let dir = scratch("rec_fail");
    let sim = Simulation::new(&scenario);
    let mut recorders = Recorders::new();
    recorders.push(Box::new(SummaryRecorder::new(&dir)));
    recorders.push(Box::new(Failing {
        seen: 0,
        fail_at: 2,
    }));
    match run_recorded(sim, &scenario, true, &mut recorders) {
        Err(RunError::Record { error, summary }) => {
            assert_eq!(error.target, "/full/disk.mcap");
            assert_eq!(summary.status, Status::Failed);
            assert!(summary.simulated_time < scenario.end_time);
        }
        other => panic!("expected a recorder failure, got {other:?}"),
    }
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
            .expect("summary.json is whole");
    assert_eq!(written["status"], "failed");
    let error = written["error"].as_str().unwrap();
    assert!(
        error.contains("cannot write /full/disk.mcap: No space left on device"),
        "{error}"
    );
    let history = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert_eq!(
        history.lines().count(),
        1 + 3,
        "header and the three frames recorded"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// An MCAP path in a missing directory is refused before the run starts, naming the file;
/// `summary.json` says the run failed, and why.
#[test]
fn unwritable_mcap_path_is_one_clear_error() {
    let dir = scratch("rec_unwritable");
    let mcap = dir.join("no/such/dir/run.mcap");
    let (code, out, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--out",
        dir.to_str().unwrap(),
        "--mcap",
        mcap.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(&format!("cannot write {}", mcap.display())) && err.contains("No such file"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.is_empty(), "the run must not have started: {out}");
    assert_failed_before_start(&dir, &mcap.display().to_string());
}

/// `dir/summary.json` is whole and says the run failed at step 0 with an error naming
/// `path`.
fn assert_failed_before_start(dir: &Path, path: &str) {
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
            .expect("summary.json is whole");
    assert_eq!(written["status"], "failed");
    assert_eq!(written["steps"], 0);
    assert!(
        written["error"].as_str().unwrap().contains(path),
        "{written}"
    );
}

/// A full disk (`/dev/full`) under the MCAP recording is found when the file is opened,
/// before the run starts: exit code 1 and one message naming the file and the reason.
#[test]
fn full_disk_under_the_recording_is_one_clear_error() {
    let dir = scratch("rec_full");
    let (code, out, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--out",
        dir.to_str().unwrap(),
        "--mcap",
        "/dev/full",
        "--set",
        "end_time=2e-6",
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("cannot write /dev/full: ") && err.contains("No space left on device"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.is_empty(), "the run must not have started: {out}");
}

/// The recording outgrowing what the file system allows mid-run (a 500 KiB file-size
/// limit, `ulimit -f`, with `SIGXFSZ` ignored so that the write fails with `EFBIG` as on a
/// full disk): the run stops with exit code 1 and one message naming the file and the
/// reason, and `summary.json` is whole and says the run failed and why.
#[test]
fn recording_that_cannot_grow_stops_the_run_with_a_whole_summary() {
    let dir = scratch("rec_fsize");
    let out = Command::new("bash")
        .args([
            "-c",
            r#"trap "" XFSZ; ulimit -f 500; exec "$0" "$@""#,
            env!("CARGO_BIN_EXE_slrkpm"),
            "run",
            "scenarios/taylor_bar_coarse.ron",
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "end_time=3e-6",
            "--quiet",
        ])
        .output()
        .expect("bash runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let mcap = dir.join("particles.mcap");
    assert!(
        err.contains(&format!("cannot write {}", mcap.display())) && err.contains("File too large"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
            .expect("summary.json is whole");
    assert_eq!(written["status"], "failed");
    assert!(written["error"]
        .as_str()
        .unwrap()
        .contains("particles.mcap"));
    assert!(written["simulated_time"].as_f64().unwrap() < 3e-6);
}

/// `run --plot` writes the five PNGs; `plot` on a directory without `history.csv` is one
/// clear error naming the file.
#[test]
fn plots_are_written_and_missing_history_is_reported() {
    let dir = scratch("rec_plot");
    let (code, out, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "end_time=2e-6",
        "--quiet",
        "--plot",
    ]);
    assert_eq!(code, 0, "{err}");
    for png in [
        "height.png",
        "radius.png",
        "energies.png",
        "profile.png",
        "section.png",
    ] {
        let bytes = std::fs::read(dir.join(png)).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png}");
        assert!(
            bytes.len() > 5_000,
            "{png} has something drawn: {}",
            bytes.len()
        );
        assert!(out.contains(png), "{out}");
    }
    let empty = scratch("rec_plot_empty");
    let (code, _, err) = slrkpm(&["plot", empty.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("history.csv") && !err.contains("panicked"),
        "{err}"
    );
}

#[cfg(feature = "rerun")]
mod rerun {
    use super::*;

    /// A short run saved to `.rrd` leaves a complete Rerun stream: the RRD header at the
    /// start and the stream footer (`RRF2FOOT`) that closes a finished recording, and the
    /// size of the points it holds. (`scripts/check_recordings.sh` re-reads such a file with
    /// `rerun rrd verify`.)
    #[test]
    fn rrd_is_a_complete_rerun_stream() {
        let dir = scratch("rec_rrd");
        let rrd = dir.join("run.rrd");
        let (code, _, err) = slrkpm(&[
            "run",
            "scenarios/taylor_bar_coarse.ron",
            "--out",
            dir.to_str().unwrap(),
            "--no-mcap",
            "--rrd",
            rrd.to_str().unwrap(),
            "--set",
            "end_time=2e-6",
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
        let bytes = std::fs::read(&rrd).unwrap();
        assert_eq!(&bytes[..4], b"RRF2");
        let tail = &bytes[bytes.len().saturating_sub(4096)..];
        assert!(
            tail.windows(8).any(|w| w == b"RRF2FOOT"),
            "the stream footer is written"
        );
        // 8,460 points x 3 frames x (12 bytes position + 4 colour) at least, compressed
        // or not, is more than 40 kB of positions alone.
        assert!(bytes.len() > 40_000, "{} bytes", bytes.len());
        assert!(!dir.join("particles.mcap").exists());
    }

    /// Rerun asked for with no viewer listening: one warning, and the run completes with
    /// its other recorders.
    #[test]
    fn unreachable_viewer_is_reported_once_and_the_run_goes_on() {
        let dir = scratch("rec_no_viewer");
        let (code, _, err) = slrkpm(&[
            "run",
            "scenarios/taylor_bar_coarse.ron",
            "--out",
            dir.to_str().unwrap(),
            "--rerun-url",
            "rerun+http://127.0.0.1:1/proxy",
            "--set",
            "end_time=2e-6",
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
        assert_eq!(err.matches("no Rerun viewer at").count(), 1, "{err}");
        assert!(dir.join("particles.mcap").exists());
        assert!(dir.join("summary.json").exists());
    }

    /// A full disk under the `.rrd` file: exit code 1 and one message naming the file.
    #[test]
    fn full_disk_under_the_rrd_is_one_clear_error() {
        let dir = scratch("rec_rrd_full");
        let (code, _, err) = slrkpm(&[
            "run",
            "scenarios/taylor_bar_coarse.ron",
            "--out",
            dir.to_str().unwrap(),
            "--rrd",
            "/dev/full",
            "--set",
            "end_time=2e-6",
            "--quiet",
        ]);
        assert_eq!(code, 1, "{err}");
        assert!(err.contains("cannot write /dev/full"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// The arrays of one `.vtu` file read back from its XML header and appended raw data, by the
/// layout of the VTK file-format document (Kitware, "VTK File Formats": each `DataArray`'s
/// `offset` counts from the byte after `_`, each block is a UInt64 byte count and the values).
fn read_vtu(path: &Path) -> BTreeMap<String, Vec<u8>> {
    let bytes = std::fs::read(path).unwrap();
    let marker = b"<AppendedData encoding=\"raw\">";
    let start = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("appended data");
    let header = std::str::from_utf8(&bytes[..start]).unwrap();
    let underscore = start + bytes[start..].iter().position(|&b| b == b'_').unwrap();
    let data = &bytes[underscore + 1..];
    let attribute = |tag: &str, name: &str| -> String {
        let at = tag.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
        tag[at..at + tag[at..].find('"').unwrap()].to_string()
    };
    header
        .split("<DataArray ")
        .skip(1)
        .map(|tag| {
            let offset: usize = attribute(tag, "offset").parse().unwrap();
            let len = u64::from_le_bytes(data[offset..offset + 8].try_into().unwrap()) as usize;
            (
                attribute(tag, "Name"),
                data[offset + 8..offset + 8 + len].to_vec(),
            )
        })
        .collect()
}

fn le_f64s(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn le_vectors(bytes: &[u8]) -> Vec<DVec3> {
    le_f64s(bytes)
        .chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect()
}

/// The VTK recording of a short run, read back: the `.pvd` lists one `.vtu` per body and
/// recorded step with its time, and each `.vtu` holds the positions, velocities, plastic
/// strain, von Mises stress, pressure and body index the simulation had at that step, bit for
/// bit, with one vertex cell per node.
#[test]
fn vtk_holds_every_recorded_step_as_in_memory() {
    let scenario = short_bar();
    let dir = scratch("rec_vtk");
    let sim = Simulation::new(&scenario);
    let snapshots = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    let mut recorders = Recorders::new();
    recorders.push(Box::new(
        VtkRecorder::create(&dir, &scenario.name, &sim.bodies).unwrap(),
    ));
    recorders.push(Box::new(Capture(snapshots.clone())));
    run_recorded(sim, &scenario, true, &mut recorders).expect("the run completes");
    let snapshots = snapshots.borrow();
    assert!(snapshots.len() >= 4, "frames at 0, 1, 2, 3 µs");

    let pvd = std::fs::read_to_string(dir.join(format!("{}.pvd", scenario.name))).unwrap();
    let datasets: Vec<&str> = pvd.split("<DataSet ").skip(1).collect();
    assert_eq!(
        datasets.len(),
        snapshots.len(),
        "one body, one file per step"
    );
    for (k, (tag, snap)) in datasets.iter().zip(snapshots.iter()).enumerate() {
        let attribute = |name: &str| {
            let at = tag.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
            tag[at..at + tag[at..].find('"').unwrap()].to_string()
        };
        assert_eq!(attribute("timestep").parse::<f64>().unwrap(), snap.time);
        assert_eq!(attribute("part"), "0");
        let file = attribute("file");
        assert_eq!(file, format!("bar_{k:05}.vtu"));
        let arrays = read_vtu(&dir.join(&file));
        let n = snap.position.len();
        assert_eq!(le_f64s(&arrays["TimeValue"]), [snap.time]);
        assert_eq!(le_vectors(&arrays["Points"]), snap.position);
        assert_eq!(le_vectors(&arrays["velocity"]), snap.velocity);
        assert_eq!(le_f64s(&arrays["eps_p"]), snap.eps_p);
        assert_eq!(le_f64s(&arrays["von_mises"]), snap.von_mises);
        assert_eq!(le_f64s(&arrays["pressure"]), snap.pressure);
        let body: Vec<u32> = arrays["body"]
            .chunks_exact(4)
            .map(|c| i32::from_le_bytes(c.try_into().unwrap()) as u32)
            .collect();
        assert_eq!(body, snap.body);
        let ints = |name: &str| -> Vec<i64> {
            arrays[name]
                .chunks_exact(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
                .collect()
        };
        assert_eq!(ints("connectivity"), (0..n as i64).collect::<Vec<_>>());
        assert_eq!(ints("offsets"), (1..=n as i64).collect::<Vec<_>>());
        assert_eq!(arrays["types"], vec![1u8; n]);
    }
    assert_ne!(snapshots[0].position, snapshots.last().unwrap().position);
}

/// A VTK directory that cannot be created is one clear error naming it, before the run
/// starts (as for an MCAP path in a missing directory: nothing is run, and `summary.json`
/// says the run failed, and why).
#[test]
fn unwritable_vtk_directory_is_one_clear_error() {
    let dir = scratch("rec_vtk_unwritable");
    let (code, out, err) = slrkpm(&[
        "run",
        "scenarios/taylor_bar_coarse.ron",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "end_time=1e-6",
        "--quiet",
        "--no-mcap",
        "--vtk",
        "/proc/slrkpm-vtk",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("cannot write /proc/slrkpm-vtk") && err.contains("cannot create"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.is_empty(), "the run must not have started: {out}");
    assert_failed_before_start(&dir, "/proc/slrkpm-vtk");
}

/// The VTK recording outgrowing what the file system allows mid-run (`ulimit -f`, as in
/// [`recording_that_cannot_grow_stops_the_run_with_a_whole_summary`]): exit code 1, one
/// message naming the `.vtu` file, no half file left, a whole `summary.json` with status
/// `failed`, and a `.pvd` that is whole and lists no file that was not written whole.
#[test]
fn vtk_recording_that_cannot_grow_stops_the_run_with_a_whole_summary() {
    let dir = scratch("rec_vtk_fsize");
    let vtk = dir.join("vtk");
    let out = Command::new("bash")
        .args([
            "-c",
            // 8,460 nodes at 93 bytes: a .vtu is about 770 KiB, over the 500 KiB allowed.
            r#"trap "" XFSZ; ulimit -f 500; exec "$0" "$@""#,
            env!("CARGO_BIN_EXE_slrkpm"),
            "run",
            "scenarios/taylor_bar_coarse.ron",
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "end_time=5e-6",
            "--quiet",
            "--no-mcap",
            "--vtk",
            vtk.to_str().unwrap(),
        ])
        .output()
        .expect("bash runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("bar_00000.vtu") && err.contains("File too large"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !vtk.join("bar_00002.vtu").exists(),
        "the half file is removed"
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
            .expect("summary.json is whole");
    assert_eq!(written["status"], "failed");
    assert!(written["error"].as_str().unwrap().contains(".vtu"));
    let pvd = std::fs::read_to_string(vtk.join("taylor_bar_coarse.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet ").count(), 0, "{pvd}");
    assert!(pvd.trim_end().ends_with("</VTKFile>"));
}
