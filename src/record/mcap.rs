//! The MCAP recording (`particles.mcap`): particle frames, metrics and energies in schemas
//! and encodings that standard MCAP tools read without slrkpm's help. Chunks are zstd
//! compressed, one chunk per recorded step, each ended and flushed before the run goes on (a
//! run that is killed leaves every earlier frame readable). Message log and publish times are the simulated time in integer
//! nanoseconds; every message also carries the exact `f64` time.
//!
//! | topic | schema (encoding) | message encoding | one message per |
//! |---|---|---|---|
//! | `/bodies/<name>/points` | `foxglove.PointCloud` (`jsonschema`) | `json` | body and recorded step |
//! | `/bodies/<name>/state` | `slrkpm/msg/ParticleFrame` (`ros2msg`, [`super::cdr`]) | `cdr` | body and recorded step |
//! | `/bodies/<name>/metrics` | `slrkpm.CylinderMetrics` (`jsonschema`) | `json` | cylindrical body and recorded step |
//! | `/energies` | `slrkpm.Energies` (`jsonschema`) | `json` | recorded step |
//!
//! The point cloud packs, per node, `f32` fields `x, y, z` (m), `eps_p`, `von_mises` (Pa),
//! `pressure` (Pa), `speed` (m/s), `temperature` (K), `plastic_strain_rate` (1/s), `damage`
//! and a `u32` `body`, 44 bytes a point. The `state` channel
//! holds the same nodes at full precision, with velocities. At the end, a metadata record
//! `slrkpm` names the scenario and bodies, and one named `summary` holds `summary.json`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use base64::Engine;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde_json::{json, Map, Value};

use super::cdr::{self, ParticleFrame};
use super::{Frame, RecordError, Recorder};
use crate::metrics::CylinderMetrics;
use crate::particles::Body;
use crate::report::Summary;
use crate::solver::Energies;

/// Name of the point-cloud schema, Foxglove's.
pub const POINT_CLOUD_SCHEMA: &str = "foxglove.PointCloud";
/// Name of the metrics schema.
pub const METRICS_SCHEMA: &str = "slrkpm.CylinderMetrics";
/// Name of the energies schema.
pub const ENERGIES_SCHEMA: &str = "slrkpm.Energies";
/// Topic of the energies.
pub const ENERGIES_TOPIC: &str = "/energies";

/// Topic of body `name`'s point cloud.
pub fn points_topic(name: &str) -> String {
    format!("/bodies/{name}/points")
}

/// Topic of body `name`'s full-precision state.
pub fn state_topic(name: &str) -> String {
    format!("/bodies/{name}/state")
}

/// Topic of body `name`'s cylinder metrics.
pub fn metrics_topic(name: &str) -> String {
    format!("/bodies/{name}/metrics")
}

/// The fields of a point, as `(name, byte offset, foxglove.NumericType)`: `FLOAT32` = 7,
/// `UINT32` = 5.
pub const POINT_FIELDS: [(&str, u32, u32); 11] = [
    ("x", 0, 7),
    ("y", 4, 7),
    ("z", 8, 7),
    ("eps_p", 12, 7),
    ("von_mises", 16, 7),
    ("pressure", 20, 7),
    ("speed", 24, 7),
    ("temperature", 28, 7),
    ("plastic_strain_rate", 32, 7),
    ("damage", 36, 7),
    ("body", 40, 5),
];

/// Bytes per point of the point cloud.
pub const POINT_STRIDE: usize = 44;

/// `foxglove.PointCloud` as a JSON schema (Foxglove's definition, without its optional
/// `uuid` and `lineage` fields).
const POINT_CLOUD_JSON_SCHEMA: &str = r#"{
  "title": "foxglove.PointCloud",
  "description": "A collection of N-dimensional points, which may contain additional fields with information like normals, intensity, etc.",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}, "description": "Timestamp of point cloud"},
    "frame_id": {"type": "string", "description": "Frame of reference"},
    "pose": {"title": "foxglove.Pose", "description": "The origin of the point cloud relative to the frame of reference", "type": "object", "properties": {
      "position": {"title": "foxglove.Vector3", "description": "Point denoting position in 3D space", "type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]},
      "orientation": {"title": "foxglove.Quaternion", "description": "Quaternion denoting orientation in 3D space", "type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]}
    }, "required": ["position", "orientation"]},
    "point_stride": {"type": "integer", "minimum": 0, "description": "Number of bytes between points in the `data`"},
    "fields": {"type": "array", "items": {"title": "foxglove.PackedElementField", "description": "A field present within each element in a byte array of packed elements.", "type": "object", "properties": {
      "name": {"type": "string", "description": "Name of the field"},
      "offset": {"type": "integer", "minimum": 0, "description": "Byte offset from start of data buffer"},
      "type": {"title": "foxglove.NumericType", "description": "Type of data in the field. Integers are stored using little-endian byte order.", "oneOf": [
        {"title": "UNKNOWN", "const": 0}, {"title": "UINT8", "const": 1}, {"title": "INT8", "const": 2}, {"title": "UINT16", "const": 3}, {"title": "INT16", "const": 4},
        {"title": "UINT32", "const": 5}, {"title": "INT32", "const": 6}, {"title": "FLOAT32", "const": 7}, {"title": "FLOAT64", "const": 8}]}
    }, "required": ["name", "offset", "type"]}, "description": "Fields in `data`."},
    "data": {"type": "string", "contentEncoding": "base64", "description": "Point data, interpreted using `fields`"}
  },
  "required": ["timestamp", "frame_id", "pose", "point_stride", "fields", "data"]
}"#;

/// A JSON schema of an object with `time` (s), `step` and the number-valued `fields`.
fn numbers_schema(title: &str, description: &str, fields: &[String]) -> String {
    let mut properties = Map::new();
    properties.insert(
        "time".into(),
        json!({"type": "number", "description": "simulated time (s)"}),
    );
    properties.insert(
        "step".into(),
        json!({"type": "integer", "minimum": 0, "description": "steps taken"}),
    );
    for f in fields {
        properties.insert(f.clone(), json!({"type": "number"}));
    }
    let mut required = vec!["time".to_string(), "step".to_string()];
    required.extend(fields.iter().cloned());
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
    .to_string()
}

/// The field names of a serialisable record of numbers, in serialisation order.
fn field_names<T: serde::Serialize>(value: &T) -> Vec<String> {
    match serde_json::to_value(value).expect("the record serialises") {
        Value::Object(map) => map.keys().cloned().collect(),
        _ => unreachable!("records of numbers serialise as objects"),
    }
}

/// The energies as the `/energies` message fields, as in `history.csv`
/// ([`Energies::named`]: every field plus `internal` = elastic + plastic).
fn energies_value(e: &Energies) -> Map<String, Value> {
    e.named()
        .into_iter()
        .map(|(name, value)| (name.to_string(), json!(value)))
        .collect()
}

/// Channel ids of one body.
#[derive(Clone, Copy, Debug)]
struct BodyChannels {
    points: u16,
    state: u16,
    metrics: Option<u16>,
}

/// Writes `particles.mcap`.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    bodies: Vec<BodyChannels>,
    energies: u16,
    sequence: BTreeMap<u16, u32>,
    points: Vec<u8>,
    /// The `slrkpm` metadata record, written with the summary at the end.
    run_metadata: BTreeMap<String, String>,
}

/// The `slrkpm` metadata record: scenario, version and body names.
fn run_metadata(scenario: &str, bodies: &[Body]) -> BTreeMap<String, String> {
    let mut run = BTreeMap::from([
        ("scenario".to_string(), scenario.to_string()),
        (
            "slrkpm_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
    ]);
    for (b, body) in bodies.iter().enumerate() {
        run.insert(format!("body.{b}"), body.name.clone());
    }
    run
}

impl McapRecorder {
    /// Create the file at `path` and declare its schemas and channels for `bodies`.
    pub fn create(path: &Path, scenario: &str, bodies: &[Body]) -> Result<Self, RecordError> {
        let fail = |e: mcap::McapError| RecordError::caused(path, &e);
        let file = File::create(path).map_err(|e| RecordError::file(path, e))?;
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile("")
            .library(concat!("slrkpm ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(fail)?;
        let no_metadata = BTreeMap::new();
        let cloud = w
            .add_schema(
                POINT_CLOUD_SCHEMA,
                "jsonschema",
                POINT_CLOUD_JSON_SCHEMA.as_bytes(),
            )
            .map_err(fail)?;
        let state = w
            .add_schema(cdr::SCHEMA_NAME, "ros2msg", cdr::SCHEMA.as_bytes())
            .map_err(fail)?;
        let metrics_schema = numbers_schema(
            METRICS_SCHEMA,
            "Taylor-bar metrics of one cylindrical body (m); see slrkpm::metrics::CylinderMetrics",
            &field_names(&CylinderMetrics::default()),
        );
        let metrics = w
            .add_schema(METRICS_SCHEMA, "jsonschema", metrics_schema.as_bytes())
            .map_err(fail)?;
        let energies_schema = numbers_schema(
            ENERGIES_SCHEMA,
            "Energies of all bodies (J); internal = elastic + plastic",
            &energies_value(&Energies::default())
                .keys()
                .cloned()
                .collect::<Vec<_>>(),
        );
        let energies_id = w
            .add_schema(ENERGIES_SCHEMA, "jsonschema", energies_schema.as_bytes())
            .map_err(fail)?;
        let mut channels = Vec::with_capacity(bodies.len());
        for (b, body) in bodies.iter().enumerate() {
            let meta: BTreeMap<String, String> = [
                ("body".to_string(), b.to_string()),
                ("spacing_m".to_string(), format!("{:e}", body.spacing)),
                ("nodes".to_string(), body.nodes.len().to_string()),
            ]
            .into();
            let is_cylinder = matches!(body.shape, crate::geometry::Shape::Cylinder { .. });
            channels.push(BodyChannels {
                points: w
                    .add_channel(cloud, &points_topic(&body.name), "json", &meta)
                    .map_err(fail)?,
                state: w
                    .add_channel(state, &state_topic(&body.name), "cdr", &meta)
                    .map_err(fail)?,
                metrics: if is_cylinder {
                    Some(
                        w.add_channel(metrics, &metrics_topic(&body.name), "json", &meta)
                            .map_err(fail)?,
                    )
                } else {
                    None
                },
            });
        }
        let energies = w
            .add_channel(energies_id, ENERGIES_TOPIC, "json", &no_metadata)
            .map_err(fail)?;
        w.flush().map_err(fail)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(w),
            run_metadata: run_metadata(scenario, bodies),
            bodies: channels,
            energies,
            sequence: BTreeMap::new(),
            points: Vec::new(),
        })
    }

    fn write(&mut self, channel: u16, time: f64, data: &[u8]) -> Result<(), RecordError> {
        let sequence = self.sequence.entry(channel).or_insert(0);
        let ns = (time * 1e9).round().max(0.0) as u64;
        let header = MessageHeader {
            channel_id: channel,
            sequence: *sequence,
            log_time: ns,
            publish_time: ns,
        };
        *sequence += 1;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| RecordError::file(&self.path, "the recording is already closed"))?;
        w.write_to_known_channel(&header, data)
            .map_err(|e| RecordError::caused(&self.path, &e))
    }

    /// The `foxglove.PointCloud` JSON of body `body` of `frame`.
    fn point_cloud(&mut self, frame: &Frame<'_>, body: usize) -> Vec<u8> {
        let nodes = frame.bodies[body].nodes.clone();
        let p = frame.particles;
        let f = &frame.fields;
        self.points.clear();
        self.points.reserve(POINT_STRIDE * nodes.len());
        for i in nodes {
            let x = p.position[i];
            for v in [
                x.x,
                x.y,
                x.z,
                f.eps_p[i],
                f.von_mises[i],
                f.pressure[i],
                f.speed[i],
                f.temperature[i],
                f.plastic_strain_rate[i],
                f.damage[i],
            ] {
                self.points.extend_from_slice(&(v as f32).to_le_bytes());
            }
            self.points.extend_from_slice(&p.body[i].to_le_bytes());
        }
        let ns = (frame.time * 1e9).round().max(0.0) as u64;
        let fields: Vec<Value> = POINT_FIELDS
            .iter()
            .map(|(name, offset, kind)| json!({"name": name, "offset": offset, "type": kind}))
            .collect();
        let message = json!({
            "timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
            "frame_id": "world",
            "pose": {
                "position": {"x": 0.0, "y": 0.0, "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
            },
            "point_stride": POINT_STRIDE,
            "fields": fields,
            "data": base64::engine::general_purpose::STANDARD.encode(&self.points),
        });
        serde_json::to_vec(&message).expect("the point cloud serialises")
    }
}

impl Recorder for McapRecorder {
    fn record(&mut self, frame: &Frame<'_>) -> Result<(), RecordError> {
        for b in 0..frame.bodies.len() {
            let channels = self.bodies[b];
            let cloud = self.point_cloud(frame, b);
            self.write(channels.points, frame.time, &cloud)?;
            let state = ParticleFrame::from_frame(frame, b).encode();
            self.write(channels.state, frame.time, &state)?;
        }
        for (b, m) in &frame.metrics {
            if let Some(channel) = self.bodies[*b].metrics {
                let Value::Object(mut map) = serde_json::to_value(m).expect("metrics serialise")
                else {
                    unreachable!("metrics serialise as an object")
                };
                map.insert("time".into(), json!(frame.time));
                map.insert("step".into(), json!(frame.step));
                let bytes = serde_json::to_vec(&map).expect("metrics serialise");
                self.write(channel, frame.time, &bytes)?;
            }
        }
        let mut energies = energies_value(&frame.history.energies);
        energies.insert("time".into(), json!(frame.time));
        energies.insert("step".into(), json!(frame.step));
        let bytes = serde_json::to_vec(&energies).expect("energies serialise");
        self.write(self.energies, frame.time, &bytes)?;
        // One chunk per recorded step, ended and handed to the operating system here: a run
        // killed later leaves every frame before it readable.
        self.writer
            .as_mut()
            .expect("open while recording")
            .flush()
            .map_err(|e| RecordError::caused(&self.path, &e))
    }

    fn finish(&mut self, summary: &Summary) -> Result<(), RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(());
        };
        let fail = |e: mcap::McapError| RecordError::caused(&self.path, &e);
        w.write_metadata(&Metadata {
            name: "slrkpm".into(),
            metadata: std::mem::take(&mut self.run_metadata),
        })
        .map_err(fail)?;
        let text = serde_json::to_string(summary).expect("the summary serialises");
        w.write_metadata(&Metadata {
            name: "summary".into(),
            metadata: BTreeMap::from([("summary.json".to_string(), text)]),
        })
        .map_err(fail)?;
        w.finish().map_err(fail)?;
        let file = w
            .into_inner()
            .into_inner()
            .map_err(|e| RecordError::file(&self.path, e.into_error()))?;
        file.sync_all()
            .map_err(|e| RecordError::caused(&self.path, &e))
    }
}

/// An MCAP recording that could not be read: the file and why.
#[derive(Debug, thiserror::Error)]
#[error("cannot read {}: {reason}", path.display())]
pub struct ReadError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

/// The last recorded full-precision frame of every body in an MCAP recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LastFrames {
    /// One frame per body, by body index.
    pub frames: Vec<ParticleFrame>,
    /// Names of the bodies that have a metrics channel (the cylindrical ones).
    pub cylinders: Vec<String>,
}

/// The last recorded full-precision frame of every body in the MCAP file at `path` (what
/// `slrkpm plot` draws the final profile from).
pub fn read_last_frames(path: &Path) -> Result<LastFrames, ReadError> {
    let fail = |e: &dyn std::fmt::Display| ReadError {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let bytes = std::fs::read(path).map_err(|e| fail(&e))?;
    let mut last: BTreeMap<u32, ParticleFrame> = BTreeMap::new();
    let mut cylinders = std::collections::BTreeSet::new();
    for message in mcap::MessageStream::new(&bytes).map_err(|e| fail(&e))? {
        let message = message.map_err(|e| fail(&e))?;
        let topic = &message.channel.topic;
        if let Some(name) = topic
            .strip_prefix("/bodies/")
            .and_then(|t| t.strip_suffix("/metrics"))
        {
            cylinders.insert(name.to_string());
        }
        let is_state = message
            .channel
            .schema
            .as_ref()
            .is_some_and(|s| s.name == cdr::SCHEMA_NAME);
        if is_state {
            let frame = ParticleFrame::decode(&message.data).map_err(|e| fail(&e))?;
            if last.get(&frame.body).is_none_or(|f| f.step <= frame.step) {
                last.insert(frame.body, frame);
            }
        }
    }
    Ok(LastFrames {
        frames: last.into_values().collect(),
        cylinders: cylinders.into_iter().collect(),
    })
}
