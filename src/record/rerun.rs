//! The Rerun recording: a live stream to a viewer over gRPC and/or an `.rrd` file.
//!
//! Each body is the entity `bodies/<name>`, a `Points3D` with radii of half the body's
//! spacing and colours from the chosen field ([`ColorBy`]); each cylindrical body's metrics
//! ([`CylinderMetrics`], every field) are scalar series under `metrics/<name>/…` (lengths in
//! cm, the face roughness per lattice step) and the energies
//! ([`crate::solver::Energies::named`]: every field, and `internal`) under `energies/…` (J).
//! Everything is logged on the `sim_time` timeline (simulated seconds) and the `step`
//! sequence.

use std::net::{TcpStream, ToSocketAddrs};
use std::path::Path;
use std::time::Duration;

use rerun::external::re_uri;
use rerun::sink::{FileSink, GrpcSink, LogSink};
use rerun::{Color, Points3D, RecordingStream, RecordingStreamBuilder, Scalars};

use super::{ColorBy, Frame, RecordError, Recorder};
use crate::colour::turbo;
use crate::metrics::CylinderMetrics;
use crate::particles::Body;
use crate::report::Summary;

/// How long the end of the run waits for the viewer or file to take the last messages.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(30);

/// Check that something listens at the gRPC proxy `url` (a TCP connection within a second).
pub fn probe_viewer(url: &str) -> Result<(), String> {
    let uri: re_uri::ProxyUri = url
        .parse()
        .map_err(|e| format!("not a Rerun proxy URL: {e}"))?;
    let origin = &uri.origin;
    let addrs: Vec<_> = (origin.host.to_string().as_str(), origin.port)
        .to_socket_addrs()
        .map_err(|e| e.to_string())?
        .collect();
    let mut last = String::from("no address");
    for addr in addrs {
        match TcpStream::connect_timeout(&addr, Duration::from_secs(1)) {
            Ok(_) => return Ok(()),
            Err(e) => last = e.to_string(),
        }
    }
    Err(last)
}

/// Logs frames to Rerun.
pub struct RerunRecorder {
    stream: RecordingStream,
    target: String,
    /// Whether an `.rrd` file is written: then an incomplete recording is an error;
    /// a live stream alone that the viewer did not take whole is only a warning.
    saves_file: bool,
    bodies: Vec<(String, f32)>,
    color_by: ColorBy,
    /// Largest value of the colour field seen so far: the top of the colour scale, so that
    /// a colour means the same value from frame to frame.
    scale_max: f64,
}

impl RerunRecorder {
    /// Open a recording of the run of `scenario` streaming to `url` and/or saving to `rrd`.
    pub fn open(
        scenario: &str,
        bodies: &[Body],
        url: Option<&str>,
        rrd: Option<&Path>,
        color_by: ColorBy,
    ) -> Result<Self, RecordError> {
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        let mut targets = Vec::new();
        if let Some(url) = url {
            let uri: re_uri::ProxyUri = url.parse().map_err(|e| RecordError {
                target: url.to_string(),
                reason: format!("not a Rerun proxy URL: {e}"),
            })?;
            sinks.push(Box::new(GrpcSink::new(uri)));
            targets.push(url.to_string());
        }
        if let Some(path) = rrd {
            let sink = FileSink::new(path).map_err(|e| RecordError::file(path, e))?;
            sinks.push(Box::new(sink));
            targets.push(path.display().to_string());
        }
        let target = targets.join(" and ");
        let stream = RecordingStreamBuilder::new("slrkpm")
            .recording_name(scenario)
            .set_sinks(sinks)
            .map_err(|e| RecordError {
                target: target.clone(),
                reason: e.to_string(),
            })?;
        Ok(Self {
            stream,
            target,
            saves_file: rrd.is_some(),
            bodies: bodies
                .iter()
                .map(|b| (b.name.clone(), 0.5 * b.spacing as f32))
                .collect(),
            color_by,
            scale_max: 0.0,
        })
    }

    fn fail(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError {
            target: self.target.clone(),
            reason: e.to_string(),
        }
    }

    /// The colour of every node of `frame`.
    fn colors(&mut self, frame: &Frame<'_>) -> Vec<Color> {
        let p = frame.particles;
        let field: &[f64] = match self.color_by {
            ColorBy::Eps => &frame.fields.eps_p,
            ColorBy::Vm => &frame.fields.von_mises,
            ColorBy::Speed => &frame.fields.speed,
            ColorBy::Temperature => &frame.fields.temperature,
            ColorBy::Rate => &frame.fields.plastic_strain_rate,
            ColorBy::Damage => &frame.fields.damage,
            ColorBy::Body => {
                return p.body.iter().map(|&b| body_color(b)).collect();
            }
        };
        self.scale_max = field.iter().copied().fold(self.scale_max, f64::max);
        let scale = if self.scale_max > 0.0 {
            1.0 / self.scale_max
        } else {
            0.0
        };
        field.iter().map(|&v| turbo_color(v * scale)).collect()
    }
}

/// A distinct colour per body index.
fn body_color(b: u32) -> Color {
    const PALETTE: [[u8; 3]; 6] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
    ];
    let [r, g, b] = PALETTE[b as usize % PALETTE.len()];
    Color::from_rgb(r, g, b)
}

/// [`turbo`] as a Rerun colour.
fn turbo_color(t: f64) -> Color {
    let [r, g, b] = turbo(t);
    Color::from_rgb(r, g, b)
}

impl Recorder for RerunRecorder {
    fn record(&mut self, frame: &Frame<'_>) -> Result<(), RecordError> {
        let s = &self.stream;
        s.set_duration_secs("sim_time", frame.time);
        s.set_time_sequence("step", frame.step as i64);
        let colors = self.colors(frame);
        let s = &self.stream;
        for (b, body) in frame.bodies.iter().enumerate() {
            let nodes = body.nodes.clone();
            let positions = frame.particles.position[nodes.clone()]
                .iter()
                .map(|x| [x.x as f32, x.y as f32, x.z as f32]);
            let points = Points3D::new(positions)
                .with_radii(std::iter::repeat_n(self.bodies[b].1, nodes.len()))
                .with_colors(colors[nodes].iter().copied());
            s.log(format!("bodies/{}", self.bodies[b].0), &points)
                .map_err(|e| self.fail(e))?;
        }
        for (b, m) in &frame.metrics {
            let name = &self.bodies[*b].0;
            // Every field, named as in `summary.json` (lengths in cm): the pattern lists them
            // all, so a new metric does not compile until it is streamed too.
            let CylinderMetrics {
                height,
                radius,
                height_centres,
                radius_centres,
                radius_max,
                radius_bottom_layer,
                radius_rim,
                face_roughness,
            } = *m;
            for (quantity, value) in [
                ("height_cm", 100.0 * height),
                ("radius_cm", 100.0 * radius),
                ("height_centres_cm", 100.0 * height_centres),
                ("radius_centres_cm", 100.0 * radius_centres),
                ("radius_max_cm", 100.0 * radius_max),
                ("radius_bottom_layer_cm", 100.0 * radius_bottom_layer),
                ("radius_rim_cm", 100.0 * radius_rim),
                ("face_roughness", face_roughness),
            ] {
                s.log(
                    format!("metrics/{name}/{quantity}"),
                    &Scalars::single(value),
                )
                .map_err(|e| self.fail(e))?;
            }
        }
        for (quantity, value) in frame.history.energies.named() {
            s.log(format!("energies/{quantity}"), &Scalars::single(value))
                .map_err(|e| self.fail(e))?;
        }
        Ok(())
    }

    fn finish(&mut self, _summary: &Summary) -> Result<(), RecordError> {
        let flushed = self.stream.flush_with_timeout(FLUSH_TIMEOUT);
        self.stream.disconnect();
        match flushed {
            Ok(()) => Ok(()),
            Err(e) if self.saves_file => {
                Err(self.fail(format!("the recording could not be completed ({e})")))
            }
            Err(e) => {
                eprintln!(
                    "warning: the Rerun viewer at {} did not take the whole recording ({e})",
                    self.target
                );
                Ok(())
            }
        }
    }
}
