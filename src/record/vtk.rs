//! The VTK recording (`slrkpm run --vtk DIR`): one VTK XML UnstructuredGrid file (`.vtu`)
//! per body and recorded step, and a VTK collection (`.pvd`) that lists them with their
//! simulated times, for ParaView, VisIt, PyVista, meshio and anything else built on VTK's
//! readers.
//!
//! The formats are Kitware's: "VTK File Formats", in *The VTK User's Guide* (Kitware Inc.,
//! 11th ed., 2010), section "XML File Formats" (serial `UnstructuredGrid` files, appended
//! data, and the `Collection` file type of ParaView's `.pvd`); online at
//! <https://docs.vtk.org/en/latest/design_documents/VTKFileFormats.html>.
//!
//! # Files
//!
//! | file | content |
//! |---|---|
//! | `DIR/<body>_<frame>.vtu` | body `<body>` at recorded step number `<frame>` (0, 1, 2, ..., zero-padded to 5 digits) |
//! | `DIR/<scenario>.pvd` | a `Collection` with one `DataSet` per `.vtu`: `timestep` (s), `part` (body index), `file` |
//!
//! Body and scenario names are made file-safe (characters other than ASCII letters,
//! digits, `-` and `_` become `_`). Every body gets its files, deformable and rigid alike.
//!
//! # `.vtu` layout
//!
//! One `Piece` with one point per node of the body and one `VTK_VERTEX` cell (type 1) per
//! point, so that readers that draw cells show the nodes. Data is binary, in the
//! **appended** format with `encoding="raw"`, `header_type="UInt64"` and
//! `byte_order="LittleEndian"`: after `<AppendedData encoding="raw">`, whitespace and the
//! marker `_`, the arrays follow one another as blocks, each an 8-byte little-endian byte
//! count and then the raw little-endian values; each `DataArray`'s `offset` counts bytes
//! from the byte after `_`. A newline closes the data before `</AppendedData>`.
//!
//! | array | element | `VTK type` x components | what |
//! |---|---|---|---|
//! | `FieldData/TimeValue` | 1 tuple | `Float64` | simulated time `t^n` (s) |
//! | `PointData/eps_p` | node | `Float64` | equivalent plastic strain (-) |
//! | `PointData/von_mises` | node | `Float64` | von Mises stress (Pa) |
//! | `PointData/pressure` | node | `Float64` | pressure, positive in compression (Pa) |
//! | `PointData/temperature` | node | `Float64` | temperature (K), zero without a thermal model |
//! | `PointData/plastic_strain_rate` | node | `Float64` | equivalent plastic strain rate (1/s) |
//! | `PointData/damage` | node | `Float64` | Johnson–Cook damage (-), zero without a damage model |
//! | `PointData/velocity` | node | `Float64` x 3 | full-step velocity `v^n` (m/s) |
//! | `PointData/body` | node | `Int32` | body index in the scenario |
//! | `Points/Points` | node | `Float64` x 3 | current position (m) |
//! | `Cells/connectivity`, `offsets` | cell | `Int64` | `i` and `i + 1` |
//! | `Cells/types` | cell | `UInt8` | 1 (`VTK_VERTEX`) |
//!
//! The values are those of the recorded [`Frame`] at full precision, bit for bit the
//! `f64`s of the MCAP recording's full-precision channel ([`super::cdr::ParticleFrame`]).
//!
//! # Writing and failure
//!
//! Each `.vtu` is written once, with buffered writes that are all checked; one that cannot be
//! written whole is removed and the error stops the run. The `.pvd` is rewritten (to a
//! temporary name, then renamed over the old one) at creation, after every recorded step and
//! at the end, so it is valid XML at every moment and lists exactly the `.vtu` files written
//! whole: a run that stops early leaves a readable collection. Only the last rewrite is
//! flushed to the disk (`fsync`); the `.vtu` files are left to the operating system.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{file_stem, Frame, RecordError, Recorder};
use crate::particles::Body;
use crate::report::Summary;

/// `VTK_VERTEX`, the cell type of one point.
pub const VTK_VERTEX: u8 = 1;

/// One data array of a `.vtu` file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArrayLayout {
    /// The `Name` attribute.
    pub name: &'static str,
    /// The VTK element type (`type` attribute).
    pub kind: &'static str,
    /// `NumberOfComponents`.
    pub components: usize,
    /// Bytes of one component.
    pub size: usize,
}

impl ArrayLayout {
    const fn new(name: &'static str, kind: &'static str, components: usize, size: usize) -> Self {
        Self {
            name,
            kind,
            components,
            size,
        }
    }

    /// Bytes of the block of `tuples` tuples: the 8-byte count and the values.
    pub fn block_bytes(&self, tuples: usize) -> u64 {
        8 + (tuples * self.components * self.size) as u64
    }
}

/// The field data (one tuple): the simulated time.
pub const FIELD_DATA: [ArrayLayout; 1] = [ArrayLayout::new("TimeValue", "Float64", 1, 8)];

/// The point data, one tuple per node, in file order.
pub const POINT_DATA: [ArrayLayout; 8] = [
    ArrayLayout::new("eps_p", "Float64", 1, 8),
    ArrayLayout::new("von_mises", "Float64", 1, 8),
    ArrayLayout::new("pressure", "Float64", 1, 8),
    ArrayLayout::new("temperature", "Float64", 1, 8),
    ArrayLayout::new("plastic_strain_rate", "Float64", 1, 8),
    ArrayLayout::new("damage", "Float64", 1, 8),
    ArrayLayout::new("velocity", "Float64", 3, 8),
    ArrayLayout::new("body", "Int32", 1, 4),
];

/// The points: node positions.
pub const POINTS: ArrayLayout = ArrayLayout::new("Points", "Float64", 3, 8);

/// The cell arrays, one tuple per cell (= per node), in file order.
pub const CELLS: [ArrayLayout; 3] = [
    ArrayLayout::new("connectivity", "Int64", 1, 8),
    ArrayLayout::new("offsets", "Int64", 1, 8),
    ArrayLayout::new("types", "UInt8", 1, 1),
];

/// Bytes of one node's data in a `.vtu` file (points, point data and its vertex cell).
pub const BYTES_PER_NODE: usize = {
    let mut total = POINTS.components * POINTS.size;
    let mut i = 0;
    while i < POINT_DATA.len() {
        total += POINT_DATA[i].components * POINT_DATA[i].size;
        i += 1;
    }
    let mut i = 0;
    while i < CELLS.len() {
        total += CELLS[i].components * CELLS[i].size;
        i += 1;
    }
    total
};

/// The `.vtu` file name of body `stem` at recorded step number `frame`.
pub fn vtu_name(stem: &str, frame: usize) -> String {
    format!("{stem}_{frame:05}.vtu")
}

/// One `DataSet` of the `.pvd` collection.
#[derive(Clone, Debug, PartialEq)]
struct Entry {
    time: f64,
    part: usize,
    file: String,
}

/// Writes the `.vtu` files and the `.pvd` collection of a run into one directory.
#[derive(Debug)]
pub struct VtkRecorder {
    dir: PathBuf,
    pvd: PathBuf,
    stems: Vec<String>,
    frame: usize,
    entries: Vec<Entry>,
    header: String,
}

impl VtkRecorder {
    /// Create `dir` if missing and an empty collection `dir/<scenario>.pvd` in it, for the
    /// run of `scenario` with `bodies`. Fails, naming `dir`, if the directory cannot be
    /// created or written, or if two bodies' names would give the same file names.
    pub fn create(dir: &Path, scenario: &str, bodies: &[Body]) -> Result<Self, RecordError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| RecordError::file(dir, format!("cannot create the directory: {e}")))?;
        let stems: Vec<String> = bodies.iter().map(|b| file_stem(&b.name)).collect();
        for (i, a) in stems.iter().enumerate() {
            if let Some(j) = stems[..i].iter().position(|b| b == a) {
                return Err(RecordError::file(
                    dir,
                    format!(
                        "bodies '{}' and '{}' would share the file names {a}_*.vtu",
                        bodies[j].name, bodies[i].name
                    ),
                ));
            }
        }
        let recorder = Self {
            dir: dir.to_path_buf(),
            pvd: dir.join(format!("{}.pvd", file_stem(scenario))),
            stems,
            frame: 0,
            entries: Vec::new(),
            header: String::new(),
        };
        // The empty collection is the probe that the directory is writable.
        recorder.write_pvd(false).map_err(|e| {
            RecordError::file(dir, format!("the directory is not writable: {}", e.reason))
        })?;
        Ok(recorder)
    }

    /// The directory written into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path of the `.pvd` collection.
    pub fn pvd_path(&self) -> &Path {
        &self.pvd
    }

    /// The text of the collection listing every `.vtu` written so far.
    fn pvd_text(&self) -> String {
        let mut text = String::from(
            "<?xml version=\"1.0\"?>\n\
             <VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  \
             <Collection>\n",
        );
        for e in &self.entries {
            // `{:e}` of an f64 is the shortest text that reads back to the same f64.
            text.push_str(&format!(
                "    <DataSet timestep=\"{:e}\" group=\"\" part=\"{}\" file=\"{}\"/>\n",
                e.time, e.part, e.file
            ));
        }
        text.push_str("  </Collection>\n</VTKFile>\n");
        text
    }

    /// Rewrite the `.pvd` through a temporary file and a rename; flushed to the disk first
    /// if `sync`.
    fn write_pvd(&self, sync: bool) -> Result<(), RecordError> {
        let name = self.pvd.file_name().unwrap_or_default().to_string_lossy();
        let tmp = self.pvd.with_file_name(format!(".{name}.partial"));
        let text = self.pvd_text();
        let write = || -> std::io::Result<()> {
            let mut f = File::create(&tmp)?;
            f.write_all(text.as_bytes())?;
            if sync {
                f.sync_all()?;
            }
            drop(f);
            std::fs::rename(&tmp, &self.pvd)
        };
        write().map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            RecordError::file(&self.pvd, e)
        })
    }

    /// Write body `body` of `frame` to `path`; a file that cannot be written whole is
    /// removed.
    fn write_vtu(
        &mut self,
        path: &Path,
        frame: &Frame<'_>,
        body: usize,
    ) -> Result<(), RecordError> {
        let write = |header: &mut String| -> std::io::Result<()> {
            let file = File::create(path)?;
            let mut w = BufWriter::with_capacity(1 << 20, file);
            write_vtu(&mut w, header, frame, body)?;
            w.into_inner().map_err(|e| e.into_error())?;
            Ok(())
        };
        write(&mut self.header).map_err(|e| {
            let _ = std::fs::remove_file(path);
            RecordError::file(path, e)
        })
    }
}

impl Recorder for VtkRecorder {
    fn record(&mut self, frame: &Frame<'_>) -> Result<(), RecordError> {
        if frame.bodies.len() != self.stems.len() {
            return Err(RecordError::file(
                &self.dir,
                format!(
                    "the frame has {} bodies, the recording was created for {}",
                    frame.bodies.len(),
                    self.stems.len()
                ),
            ));
        }
        for b in 0..frame.bodies.len() {
            let file = vtu_name(&self.stems[b], self.frame);
            let path = self.dir.join(&file);
            self.write_vtu(&path, frame, b)?;
            self.entries.push(Entry {
                time: frame.time,
                part: b,
                file,
            });
        }
        self.frame += 1;
        self.write_pvd(false)
    }

    fn finish(&mut self, _summary: &Summary) -> Result<(), RecordError> {
        self.write_pvd(true)
    }
}

/// The XML part of a `.vtu` file of `n` nodes, up to and including the `_` that starts the
/// appended data, into `out`.
fn vtu_header(out: &mut String, n: usize) {
    use std::fmt::Write as _;
    let mut offset = 0u64;
    let mut array = |out: &mut String, a: &ArrayLayout, tuples: usize, indent: &str| {
        let components = if a.components == 1 {
            String::new()
        } else {
            format!(" NumberOfComponents=\"{}\"", a.components)
        };
        // Field data has no piece to take its length from: VTK reads it from NumberOfTuples.
        let _ = writeln!(
            out,
            "{indent}<DataArray type=\"{}\" Name=\"{}\"{components} NumberOfTuples=\"{tuples}\" \
             format=\"appended\" offset=\"{offset}\"/>",
            a.kind, a.name
        );
        offset += a.block_bytes(tuples);
    };
    out.clear();
    out.push_str(
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n  <UnstructuredGrid>\n    <FieldData>\n",
    );
    for a in &FIELD_DATA {
        array(out, a, 1, "      ");
    }
    let _ = write!(
        out,
        "    </FieldData>\n    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n      \
         <PointData Scalars=\"eps_p\" Vectors=\"velocity\">\n"
    );
    for a in &POINT_DATA {
        array(out, a, n, "        ");
    }
    out.push_str("      </PointData>\n      <Points>\n");
    array(out, &POINTS, n, "        ");
    out.push_str("      </Points>\n      <Cells>\n");
    for a in &CELLS {
        array(out, a, n, "        ");
    }
    out.push_str(
        "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n  \
         <AppendedData encoding=\"raw\">\n   _",
    );
}

/// The whole `.vtu` file of body `body` of `frame` into `w` (`header` is scratch space).
fn write_vtu(
    w: &mut impl Write,
    header: &mut String,
    frame: &Frame<'_>,
    body: usize,
) -> std::io::Result<()> {
    let nodes = frame.bodies[body].nodes.clone();
    let n = nodes.len();
    let p = frame.particles;
    let f = &frame.fields;
    vtu_header(header, n);
    w.write_all(header.as_bytes())?;
    // Field data: TimeValue.
    block(w, &FIELD_DATA[0], 1)?;
    w.write_all(&frame.time.to_le_bytes())?;
    // Point data, in the order of POINT_DATA.
    for (a, values) in POINT_DATA[..6].iter().zip([
        &f.eps_p,
        &f.von_mises,
        &f.pressure,
        &f.temperature,
        &f.plastic_strain_rate,
        &f.damage,
    ]) {
        block(w, a, n)?;
        f64s(w, &values[nodes.clone()])?;
    }
    block(w, &POINT_DATA[6], n)?;
    vectors(w, &f.velocity[nodes.clone()])?;
    block(w, &POINT_DATA[7], n)?;
    p.body[nodes.clone()]
        .iter()
        .try_for_each(|&b| w.write_all(&(b as i32).to_le_bytes()))?;
    // Points.
    block(w, &POINTS, n)?;
    vectors(w, &p.position[nodes])?;
    // Cells: vertex i holds point i.
    block(w, &CELLS[0], n)?;
    (0..n as i64).try_for_each(|i| w.write_all(&i.to_le_bytes()))?;
    block(w, &CELLS[1], n)?;
    (1..=n as i64).try_for_each(|i| w.write_all(&i.to_le_bytes()))?;
    block(w, &CELLS[2], n)?;
    (0..n).try_for_each(|_| w.write_all(&[VTK_VERTEX]))?;
    w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")?;
    w.flush()
}

/// The 8-byte byte count of the block of array `a` with `tuples` tuples.
fn block(w: &mut impl Write, a: &ArrayLayout, tuples: usize) -> std::io::Result<()> {
    w.write_all(&(a.block_bytes(tuples) - 8).to_le_bytes())
}

/// `values`, little-endian.
fn f64s(w: &mut impl Write, values: &[f64]) -> std::io::Result<()> {
    values
        .iter()
        .try_for_each(|v| w.write_all(&v.to_le_bytes()))
}

/// `values` as x0 y0 z0 x1 y1 z1 ..., little-endian.
fn vectors(w: &mut impl Write, values: &[glam::DVec3]) -> std::io::Result<()> {
    values.iter().try_for_each(|v| {
        w.write_all(&v.x.to_le_bytes())?;
        w.write_all(&v.y.to_le_bytes())?;
        w.write_all(&v.z.to_le_bytes())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A node carries 117 bytes: position, velocity (24 each), six scalars, the body
    /// index, and its vertex cell (connectivity, offset, type).
    #[test]
    fn bytes_per_node_counts_every_array() {
        assert_eq!(BYTES_PER_NODE, 24 + 24 + 6 * 8 + 4 + 8 + 8 + 1);
    }

    /// The header declares each block at the sum of the sizes of the blocks before it.
    #[test]
    fn offsets_follow_the_blocks() {
        let mut header = String::new();
        vtu_header(&mut header, 10);
        let offsets: Vec<u64> = header
            .split("offset=\"")
            .skip(1)
            .map(|s| s[..s.find('"').unwrap()].parse().unwrap())
            .collect();
        let mut expected = vec![0, 16];
        for a in POINT_DATA.iter().chain([&POINTS]).chain(&CELLS) {
            expected.push(expected.last().unwrap() + a.block_bytes(10));
        }
        expected.pop();
        assert_eq!(offsets, expected);
        assert!(header.ends_with("<AppendedData encoding=\"raw\">\n   _"));
    }

    /// Names become file-safe.
    #[test]
    fn file_stems_are_safe() {
        assert_eq!(file_stem("bar"), "bar");
        assert_eq!(file_stem("a b/c<d>"), "a_b_c_d_");
        assert_eq!(file_stem(""), "_");
        assert_eq!(vtu_name("bar", 7), "bar_00007.vtu");
    }
}
