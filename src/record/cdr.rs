//! The full-precision particle frame of the MCAP recording: a ROS 2 message definition
//! (`ros2msg` schema) encoded as little-endian CDR, the encoding ROS 2 tools, Foxglove and
//! the `mcap-ros2-support` Python decoder read without slrkpm's help.
//!
//! CDR (OMG XCDR1, as ROS 2 writes it): a four-byte encapsulation header `00 01 00 00`
//! (CDR, little-endian), then the fields in order, each primitive aligned to its own size
//! (at most 8) from the end of the header; a string is a `uint32` length that counts a
//! closing NUL, then the bytes and the NUL; a sequence `T[]` is a `uint32` element count,
//! then the elements (aligned only if there are any; slrkpm never writes an empty body).

use glam::DVec3;

use super::Frame;

/// Schema name of [`ParticleFrame`] (ROS 2 `package/msg/Type` form).
pub const SCHEMA_NAME: &str = "slrkpm/msg/ParticleFrame";

/// The ROS 2 message definition of [`ParticleFrame`], the schema data of its channel.
pub const SCHEMA: &str = "\
# One body's nodes at one recorded step of an slrkpm run, SI units. Element i of each
# array belongs to node i of the body; vectors are interleaved x0 y0 z0 x1 y1 z1 ...
float64 time        # simulated time t^n (s)
uint64 step         # steps taken
uint32 body         # body index in the scenario
string body_name    # body name in the scenario
float64[] position  # current position (m), 3 per node
float64[] velocity  # full-step velocity v^n (m/s), 3 per node
float64[] eps_p     # equivalent plastic strain (-)
float64[] von_mises # von Mises stress (Pa)
float64[] pressure  # pressure, positive in compression (Pa)
float64[] temperature          # temperature (K), zero without a thermal model
float64[] plastic_strain_rate  # equivalent plastic strain rate (1/s)
float64[] damage               # Johnson-Cook damage (-), zero without a damage model
";

/// One body's nodes at one recorded step, at full (`f64`) precision.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleFrame {
    /// Simulated time `t^n` (s).
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Body index.
    pub body: u32,
    /// Body name.
    pub body_name: String,
    /// Current positions (m).
    pub position: Vec<DVec3>,
    /// Full-step velocities `v^n` (m/s).
    pub velocity: Vec<DVec3>,
    /// Equivalent plastic strain (-).
    pub eps_p: Vec<f64>,
    /// Von Mises stress (Pa).
    pub von_mises: Vec<f64>,
    /// Pressure, positive in compression (Pa).
    pub pressure: Vec<f64>,
    /// Temperature (K).
    pub temperature: Vec<f64>,
    /// Equivalent plastic strain rate (1/s).
    pub plastic_strain_rate: Vec<f64>,
    /// Johnson–Cook damage (-).
    pub damage: Vec<f64>,
}

/// A message that is not a well-formed [`ParticleFrame`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("malformed {SCHEMA_NAME} message: {0}")]
pub struct CdrError(String);

impl ParticleFrame {
    /// Body `body` of `frame`.
    pub fn from_frame(frame: &Frame<'_>, body: usize) -> Self {
        let b = &frame.bodies[body];
        let nodes = b.nodes.clone();
        let p = frame.particles;
        Self {
            time: frame.time,
            step: frame.step,
            body: body as u32,
            body_name: b.name.clone(),
            position: p.position[nodes.clone()].to_vec(),
            velocity: frame.fields.velocity[nodes.clone()].to_vec(),
            eps_p: frame.fields.eps_p[nodes.clone()].to_vec(),
            von_mises: frame.fields.von_mises[nodes.clone()].to_vec(),
            pressure: frame.fields.pressure[nodes.clone()].to_vec(),
            temperature: frame.fields.temperature[nodes.clone()].to_vec(),
            plastic_strain_rate: frame.fields.plastic_strain_rate[nodes.clone()].to_vec(),
            damage: frame.fields.damage[nodes].to_vec(),
        }
    }

    /// The CDR bytes of this message.
    pub fn encode(&self) -> Vec<u8> {
        let n = self.position.len();
        let mut w = Writer(Vec::with_capacity(
            64 + self.body_name.len() + 14 * 8 * n + 52,
        ));
        w.0.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        w.f64(self.time);
        w.u64(self.step);
        w.u32(self.body);
        w.u32(self.body_name.len() as u32 + 1);
        w.0.extend_from_slice(self.body_name.as_bytes());
        w.0.push(0);
        w.vectors(&self.position);
        w.vectors(&self.velocity);
        for s in [
            &self.eps_p,
            &self.von_mises,
            &self.pressure,
            &self.temperature,
            &self.plastic_strain_rate,
            &self.damage,
        ] {
            w.scalars(s);
        }
        w.0
    }

    /// Decode CDR bytes written by [`ParticleFrame::encode`] (or any CDR writer of
    /// [`SCHEMA`]).
    pub fn decode(bytes: &[u8]) -> Result<Self, CdrError> {
        let header = bytes
            .get(..4)
            .ok_or_else(|| CdrError("shorter than the CDR header".into()))?;
        if header[..2] != [0x00, 0x01] {
            return Err(CdrError(format!(
                "encapsulation {:02x}{:02x} is not little-endian CDR (0001)",
                header[0], header[1]
            )));
        }
        let mut r = Reader { bytes, at: 4 };
        let time = r.f64()?;
        let step = r.u64()?;
        let body = r.u32()?;
        let len = r.u32()? as usize;
        let name = r.take(len)?;
        let body_name = String::from_utf8(name[..len.saturating_sub(1)].to_vec())
            .map_err(|_| CdrError("body_name is not UTF-8".into()))?;
        Ok(Self {
            time,
            step,
            body,
            body_name,
            position: r.vectors()?,
            velocity: r.vectors()?,
            eps_p: r.scalars()?,
            von_mises: r.scalars()?,
            pressure: r.scalars()?,
            temperature: r.scalars()?,
            plastic_strain_rate: r.scalars()?,
            damage: r.scalars()?,
        })
    }
}

/// CDR output with alignment counted from the end of the 4-byte header.
struct Writer(Vec<u8>);

impl Writer {
    fn align(&mut self, size: usize) {
        while !(self.0.len() - 4).is_multiple_of(size) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, x: u32) {
        self.align(4);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn u64(&mut self, x: u64) {
        self.align(8);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.align(8);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn scalars(&mut self, xs: &[f64]) {
        self.u32(xs.len() as u32);
        if !xs.is_empty() {
            self.align(8);
        }
        for x in xs {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn vectors(&mut self, xs: &[DVec3]) {
        self.u32(3 * xs.len() as u32);
        if !xs.is_empty() {
            self.align(8);
        }
        for x in xs {
            for c in x.to_array() {
                self.0.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
}

/// CDR input, the twin of [`Writer`].
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], CdrError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| {
            CdrError(format!(
                "{n} bytes wanted at offset {} of {}",
                self.at,
                self.bytes.len()
            ))
        })?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }
    fn align(&mut self, size: usize) {
        while !(self.at - 4).is_multiple_of(size) {
            self.at += 1;
        }
    }
    fn u32(&mut self) -> Result<u32, CdrError> {
        self.align(4);
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, CdrError> {
        self.align(8);
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, CdrError> {
        self.align(8);
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn scalars(&mut self) -> Result<Vec<f64>, CdrError> {
        let n = self.u32()? as usize;
        if n > 0 {
            self.align(8);
        }
        let raw = self.take(n.checked_mul(8).ok_or_else(|| CdrError("length".into()))?)?;
        Ok(raw
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }
    fn vectors(&mut self) -> Result<Vec<DVec3>, CdrError> {
        let flat = self.scalars()?;
        if flat.len() % 3 != 0 {
            return Err(CdrError(format!(
                "a vector array of {} numbers is not a multiple of 3",
                flat.len()
            )));
        }
        Ok(flat
            .chunks_exact(3)
            .map(|c| DVec3::new(c[0], c[1], c[2]))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Encoding then decoding gives the message back bit for bit, for names whose length
    /// puts the arrays at every alignment.
    #[test]
    fn round_trip() {
        for name in ["", "a", "bar", "long_name"] {
            let m = ParticleFrame {
                time: 1.25e-6,
                step: 42,
                body: 3,
                body_name: name.into(),
                position: vec![DVec3::new(1.0, -2.0, 3.5), DVec3::new(0.1, 0.2, 0.3)],
                velocity: vec![DVec3::new(-373.0, 0.0, 1e-300), DVec3::ZERO],
                eps_p: vec![0.0, 1.5],
                von_mises: vec![2.9e8, 3.1e8],
                pressure: vec![-1e9, 4e9],
                temperature: vec![295.0, 412.5],
                plastic_strain_rate: vec![0.0, 3.2e4],
                damage: vec![0.0, 1.0],
            };
            let bytes = m.encode();
            assert_eq!(ParticleFrame::decode(&bytes), Ok(m.clone()));
            assert!(ParticleFrame::decode(&bytes[..bytes.len() - 1]).is_err());
        }
    }

    /// The layout is CDR's: header, then `time` at payload offset 0, `step` at 8, `body` at
    /// 16, the name's length at 20.
    #[test]
    fn layout_is_cdr() {
        let m = ParticleFrame {
            time: 2.0,
            step: 7,
            body: 1,
            body_name: "ab".into(),
            eps_p: vec![0.5],
            ..Default::default()
        };
        let b = m.encode();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(f64::from_le_bytes(b[4..12].try_into().unwrap()), 2.0);
        assert_eq!(u64::from_le_bytes(b[12..20].try_into().unwrap()), 7);
        assert_eq!(u32::from_le_bytes(b[20..24].try_into().unwrap()), 1);
        assert_eq!(u32::from_le_bytes(b[24..28].try_into().unwrap()), 3);
        assert_eq!(&b[28..31], b"ab\0");
        // position and velocity: empty sequences at payload offsets 28 and 32.
        assert_eq!(u32::from_le_bytes(b[32..36].try_into().unwrap()), 0);
        assert_eq!(u32::from_le_bytes(b[36..40].try_into().unwrap()), 0);
        // eps_p: count at 36, its f64 at 40 (8-aligned).
        assert_eq!(u32::from_le_bytes(b[40..44].try_into().unwrap()), 1);
        assert_eq!(f64::from_le_bytes(b[44..52].try_into().unwrap()), 0.5);
    }
}
