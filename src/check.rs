//! What `slrkpm check` reports and what `slrkpm run` verifies before it starts: the memory a
//! run needs against what the machine has, the initial discretisation, and the size of the
//! run (steps, recorded frames, MCAP bytes) against the bounds below, which `--force` lifts.
//!
//! [`prepare`] makes every check and returns the simulation ready to run; [`check_scenario`]
//! is the same plus a [`CheckReport`] of what the run would cost. Every [`CheckError`] names
//! the file and the field.

use std::fmt;
use std::path::Path;

use crate::geometry;
use crate::integration::IntegrationKind;
use crate::scenario::{self, Scenario, ScenarioError};
use crate::solver::{estimated_memory_bytes, Simulation};

/// Largest number of time steps a run may take without `--force`. At the measured cost of
/// [`SECONDS_PER_NODE_STEP`], 1e8 steps of even a 1,000-node body are about 4 days on one
/// thread; more is almost always a mistyped `end_time` (or a `cfl` or spacing far off).
pub const MAX_STEPS: f64 = 1e8;

/// Largest number of recorded frames (MCAP frames, `history.csv` rows, VTK files) a run may
/// write without `--force`: 1e5 frames is a frame every 10 ns over a millisecond, far finer
/// than any plot or animation needs; more is almost always a mistyped `output_interval`.
pub const MAX_FRAMES: f64 = 1e5;

/// Largest MCAP recording (bytes, before zstd) a run may write without `--force`: 100 GB,
/// more than most scratch disks have free.
pub const MAX_MCAP_BYTES: f64 = 1e11;

/// MCAP bytes per node and recorded frame before zstd: the base64 point cloud (44 bytes
/// packed, 59 as base64) and the full-precision CDR state (12 `float64`, 96 bytes); see
/// docs/recording.md.
pub const MCAP_BYTES_PER_NODE_FRAME: f64 = 59.0 + 96.0;

/// Rough wall time of one node-step of SNNI on one thread (s): SNNI on the full Taylor bar
/// with its wall costs 3.1 µs of one core per node-step over the whole run (71.6 ms a step
/// on two threads for 46,091 nodes, commit 79f7494, docs/benchmarks.md); the other schemes
/// cost [`relative_cost`] times this.
pub const SECONDS_PER_NODE_STEP: f64 = 3.1e-6;

/// The cost of a node-step of scheme `kind` relative to SNNI's: SNNI's node-steps per
/// second over the scheme's in the one-step bench of the 3,456-node Taylor bar, every
/// scheme measured in one sitting (docs/benchmarks.md, "One step, per scheme": DNI 351 k,
/// SNNI 307 k, NSNI 159 k, MSNNI 55 k, VC-SNNI 226 k, VC-NSNI 131 k, VC-MSNNI 50 k).
pub fn relative_cost(kind: IntegrationKind) -> f64 {
    let node_steps_per_second = |kind| match kind {
        IntegrationKind::Dni => 351e3,
        IntegrationKind::Snni => 307e3,
        IntegrationKind::Nsni => 159e3,
        IntegrationKind::Msnni => 55e3,
        IntegrationKind::VcSnni => 226e3,
        IntegrationKind::VcNsni => 131e3,
        IntegrationKind::VcMsnni => 50e3,
    };
    node_steps_per_second(IntegrationKind::Snni) / node_steps_per_second(kind)
}

/// Why a scenario cannot run as given.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The scenario could not be read, parsed or validated.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The run would need more memory than the machine has available.
    #[error(
        "{file}: bodies[*].spacing: a run would need about {needed_gib:.1} GiB{place}, more \
         than the {available_gib:.1} GiB available; use a coarser spacing"
    )]
    Memory {
        /// File (label) concerned.
        file: String,
        /// Where, spread over ranks: on this host, by how many ranks (empty in one process).
        place: String,
        /// Estimated need (GiB).
        needed_gib: f64,
        /// `MemAvailable` (GiB).
        available_gib: f64,
    },
    /// The initial configuration cannot carry a linear RK basis.
    #[error(
        "{file}: discretisation.support: the initial configuration cannot carry a linear RK \
         basis: {reason}; increase the support or refine the spacing"
    )]
    Discretisation {
        /// File (label) concerned.
        file: String,
        /// The shape-function failure, naming the body and node.
        reason: String,
    },
    /// The run would exceed one of the bounds on its size ([`MAX_STEPS`], [`MAX_FRAMES`],
    /// [`MAX_MCAP_BYTES`]).
    #[error("{file}: {field}: {reason}; pass --force to run it anyway")]
    TooLarge {
        /// File (label) concerned.
        file: String,
        /// The field to change.
        field: &'static str,
        /// The estimate and the bound it exceeds.
        reason: String,
    },
}

/// Where a run's nodes are held: in one process, or spread over `ranks` MPI ranks of which
/// `on_host` share this host's memory (docs/parallel.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Placement {
    /// The ranks of the run.
    pub ranks: usize,
    /// Those on this host.
    pub on_host: usize,
}

impl Placement {
    /// One process.
    pub const ONE_PROCESS: Placement = Placement {
        ranks: 1,
        on_host: 1,
    };
}

/// Refuse, before any particle is generated, a scenario whose run would need more memory than
/// the machine has available (`MemAvailable` of `/proc/meminfo`, where it can be read): the
/// estimate of one rank times the ranks on this host, spread over ranks.
pub fn check_memory(file: &str, scenario: &Scenario, at: Placement) -> Result<(), CheckError> {
    let needed = scenario_memory_bytes(scenario, at.ranks) * at.on_host as f64;
    let Some(available) = available_memory_bytes() else {
        return Ok(());
    };
    if needed > available {
        let gib = (1u64 << 30) as f64;
        return Err(CheckError::Memory {
            file: file.to_string(),
            place: if at.ranks > 1 {
                format!(" on this host ({} of its {} ranks)", at.on_host, at.ranks)
            } else {
                String::new()
            },
            needed_gib: needed / gib,
            available_gib: available / gib,
        });
    }
    Ok(())
}

/// Estimated peak memory of a run of `scenario` on one of `ranks` ranks (bytes), from the
/// particle count estimates of its bodies ([`estimated_memory_bytes`]).
fn scenario_memory_bytes(scenario: &Scenario, ranks: usize) -> f64 {
    let bodies: Vec<(f64, f64)> = scenario
        .bodies
        .iter()
        .map(|b| (b.spacing, geometry::estimated_count(&b.shape, b.spacing)))
        .collect();
    estimated_memory_bytes(&scenario.discretisation, &bodies, ranks)
}

/// `MemAvailable` from `/proc/meminfo` in bytes, if the system reports it.
fn available_memory_bytes() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Reject, with the file and field named, a discretisation whose shape functions cannot be
/// built in the initial configuration. The neighbour rows and shape functions it builds are
/// rebuilt by the first step; the state is left as it was.
pub fn check_discretisation(file: &str, sim: &mut Simulation) -> Result<(), CheckError> {
    sim.check_initial_discretisation()
        .map_err(|e| CheckError::Discretisation {
            file: file.to_string(),
            reason: e.to_string(),
        })
}

/// The size of a run, estimated from its first time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSize {
    /// Nodes of all bodies.
    pub nodes: usize,
    /// First time step (s).
    pub dt: f64,
    /// End time (s).
    pub end_time: f64,
    /// Steps to the end time at the first time step (the step shortens as bodies deform, so
    /// a run takes somewhat more).
    pub steps: f64,
    /// Recorded frames: t = 0, one per output interval (at most one per step) and the end.
    pub frames: f64,
    /// MCAP recording before zstd (bytes), [`MCAP_BYTES_PER_NODE_FRAME`] per node and frame.
    pub mcap_bytes: f64,
    /// The integration scheme, whose [`relative_cost`] scales the wall time.
    pub integration: IntegrationKind,
}

impl RunSize {
    /// The size of a run of `scenario` from the first step of `sim`.
    pub fn of(scenario: &Scenario, sim: &Simulation) -> Self {
        let steps = (scenario.end_time / sim.dt).ceil();
        // Less a sliver, so that an end time that is a multiple of the interval up to
        // rounding does not count one frame more than the run records.
        let intervals = (scenario.end_time / scenario.output_interval - 1e-9).ceil();
        let frames = 1.0 + intervals.max(1.0).min(steps);
        let nodes = sim.nodes();
        Self {
            nodes,
            dt: sim.dt,
            end_time: scenario.end_time,
            steps,
            frames,
            mcap_bytes: MCAP_BYTES_PER_NODE_FRAME * nodes as f64 * frames,
            integration: scenario.discretisation.integration,
        }
    }

    /// Rough cost of one node-step on one thread (s): [`SECONDS_PER_NODE_STEP`] times the
    /// scheme's [`relative_cost`].
    pub fn seconds_per_node_step(&self) -> f64 {
        SECONDS_PER_NODE_STEP * relative_cost(self.integration)
    }

    /// Rough wall time (s) on `threads` threads at [`Self::seconds_per_node_step`], taking
    /// the threads as perfectly parallel.
    pub fn wall_seconds(&self, threads: usize) -> f64 {
        // The cost first: the product of a huge step count and the nodes could overflow.
        self.steps * self.seconds_per_node_step() * self.nodes as f64 / threads.max(1) as f64
    }

    /// The first bound this run exceeds, as a [`CheckError::TooLarge`] for `file`; the MCAP
    /// bound only if the run records one (`mcap`). A step count that is not a finite number
    /// (a zero or non-finite first step) exceeds the bound.
    pub fn exceeded(&self, file: &str, mcap: bool) -> Option<CheckError> {
        let too_large = |field, reason| CheckError::TooLarge {
            file: file.to_string(),
            field,
            reason,
        };
        if over(self.steps, MAX_STEPS) {
            return Some(too_large(
                "end_time",
                format!(
                    "end time {:e} s at the first time step of {:.3e} s is about {} steps, more \
                     than the bound of {} (MAX_STEPS)",
                    self.end_time,
                    self.dt,
                    count(self.steps),
                    count(MAX_STEPS)
                ),
            ));
        }
        if over(self.frames, MAX_FRAMES) {
            return Some(too_large(
                "output_interval",
                format!(
                    "the run would record about {} frames, more than the bound of {} \
                     (MAX_FRAMES); use a longer output interval",
                    count(self.frames),
                    count(MAX_FRAMES)
                ),
            ));
        }
        if mcap && over(self.mcap_bytes, MAX_MCAP_BYTES) {
            return Some(too_large(
                "output_interval",
                format!(
                    "{} frames of {} nodes make an MCAP recording of about {} before zstd, \
                     more than the bound of {} (MAX_MCAP_BYTES); use a longer output interval \
                     or --no-mcap",
                    count(self.frames),
                    self.nodes,
                    bytes(self.mcap_bytes),
                    bytes(MAX_MCAP_BYTES)
                ),
            ));
        }
        None
    }
}

/// Whether estimate `x` exceeds `bound`; NaN (an estimate that could not be made) does.
fn over(x: f64, bound: f64) -> bool {
    x.is_nan() || x > bound
}

/// Every check a run needs before it starts: memory (`at` where the nodes are held),
/// particles, the size of the run ([`RunSize::exceeded`], skipped if `force`; `mcap` if the
/// run records an MCAP file) and, in one process, the initial discretisation. Returns the
/// simulation ready to run; spread over ranks, ready to spread, after which each rank checks
/// the discretisation of its part ([`check_discretisation`]), so that no rank builds the
/// rows of the whole.
pub fn prepare(
    file: &str,
    scenario: &Scenario,
    force: bool,
    mcap: bool,
    at: Placement,
) -> Result<Simulation, CheckError> {
    check_memory(file, scenario, at)?;
    let mut sim = Simulation::new(scenario);
    if !force {
        if let Some(e) = RunSize::of(scenario, &sim).exceeded(file, mcap) {
            return Err(e);
        }
    }
    if at.ranks == 1 {
        check_discretisation(file, &mut sim)?;
    }
    Ok(sim)
}

/// What `slrkpm check` prints: nodes, time step, steps, frames, memory and rough wall time
/// of a run, and the bound it exceeds if it was forced past one.
#[derive(Debug)]
pub struct CheckReport {
    /// File (label) checked.
    pub file: String,
    /// Each body's name and node count.
    pub bodies: Vec<(String, usize)>,
    /// The run's size.
    pub size: RunSize,
    /// Estimated peak memory (bytes).
    pub memory_bytes: f64,
    /// Threads the wall-time estimate is for.
    pub threads: usize,
    /// The bound the run exceeds (with `--force`), as the message a run without it gets.
    pub exceeded: Option<String>,
}

/// Check `scenario` (read from `file`) as [`prepare`] does for a run recording an MCAP file,
/// and report what the run would cost on the current thread pool.
pub fn check_scenario(
    file: &str,
    scenario: &Scenario,
    force: bool,
) -> Result<CheckReport, CheckError> {
    let sim = prepare(file, scenario, force, true, Placement::ONE_PROCESS)?;
    let size = RunSize::of(scenario, &sim);
    Ok(CheckReport {
        file: file.to_string(),
        bodies: sim
            .bodies
            .iter()
            .map(|b| (b.name.clone(), b.nodes.len()))
            .collect(),
        size,
        memory_bytes: sim.estimated_memory_bytes(),
        threads: rayon::current_num_threads(),
        exceeded: size.exceeded(file, true).map(|e| e.to_string()),
    })
}

/// `slrkpm check FILE --set ...`: load the scenario with its overrides and
/// [`check_scenario`] it.
pub fn check(path: &Path, overrides: &[String], force: bool) -> Result<CheckReport, CheckError> {
    let scenario = scenario::load(path, overrides)?;
    check_scenario(&path.display().to_string(), &scenario, force)
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.size;
        writeln!(f, "{}: valid", self.file)?;
        for (name, nodes) in &self.bodies {
            writeln!(f, "  body '{name}': {nodes} nodes")?;
        }
        writeln!(f, "  nodes: {}", s.nodes)?;
        writeln!(f, "  first time step: {:.4e} s", s.dt)?;
        writeln!(
            f,
            "  steps to end time {:.4e} s: about {} (bound {})",
            s.end_time,
            count(s.steps),
            count(MAX_STEPS)
        )?;
        writeln!(
            f,
            "  recorded frames: about {} (bound {}); MCAP {} before zstd (bound {})",
            count(s.frames),
            count(MAX_FRAMES),
            if s.mcap_bytes.is_infinite() {
                bytes(s.mcap_bytes)
            } else {
                format!("about {}", bytes(s.mcap_bytes))
            },
            bytes(MAX_MCAP_BYTES)
        )?;
        writeln!(
            f,
            "  estimated memory: {:.1} MiB",
            self.memory_bytes / (1u64 << 20) as f64
        )?;
        write!(
            f,
            "  estimated wall time: {} on {} threads (rough: {:.1} us per node-step on one \
             thread, {:?})",
            duration(s.wall_seconds(self.threads)),
            self.threads,
            1e6 * s.seconds_per_node_step(),
            s.integration
        )?;
        if let Some(e) = &self.exceeded {
            write!(f, "\n  over a bound (forced): {e}")?;
        }
        Ok(())
    }
}

/// A count as an integer below a million, in scientific notation (`3.2e12`) above.
pub fn count(x: f64) -> String {
    if x.abs() < 1e6 {
        format!("{x:.0}")
    } else {
        format!("{x:.1e}")
    }
}

/// Bytes in MB, GB or TB (powers of ten), scientific beyond; an estimate past the largest
/// `f64` says so.
fn bytes(x: f64) -> String {
    if x.is_infinite() {
        format!("more than {:.1e} TB", f64::MAX / 1e12)
    } else if x < 1e9 {
        format!("{:.0} MB", x / 1e6)
    } else if x < 1e12 {
        format!("{:.1} GB", x / 1e9)
    } else {
        format!("{} TB", count(x / 1e12))
    }
}

/// A duration in the largest unit that keeps it readable: s, min, h, days, years.
fn duration(seconds: f64) -> String {
    const MINUTE: f64 = 60.0;
    const HOUR: f64 = 3600.0;
    const DAY: f64 = 86400.0;
    const YEAR: f64 = 365.25 * DAY;
    if seconds < 2.0 * MINUTE {
        format!("{seconds:.0} s")
    } else if seconds < 2.0 * HOUR {
        format!("{:.0} min", seconds / MINUTE)
    } else if seconds < 2.0 * DAY {
        format!("{:.1} h", seconds / HOUR)
    } else if seconds < YEAR {
        format!("{:.0} days", seconds / DAY)
    } else {
        format!("{} years", count(seconds / YEAR))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_counts_are_scientific() {
        assert_eq!(count(3120.4), "3120");
        assert_eq!(count(3.2e12), "3.2e12");
        assert_eq!(count(2.4e307), "2.4e307");
        assert_eq!(duration(30.0), "30 s");
        assert_eq!(duration(7.0 * 3600.0), "7.0 h");
        assert_eq!(duration(3.0e300 * 365.25 * 86400.0), "3.0e300 years");
        assert_eq!(bytes(578e6), "578 MB");
        assert_eq!(bytes(2.5e15), "2500 TB");
        assert_eq!(bytes(f64::INFINITY), "more than 1.8e296 TB");
    }

    /// Spread over ranks, one rank's estimate is the whole node state plus the rows of twice
    /// its share of the nodes (all of them on 2 ranks), linear in that share; the host's
    /// need is that times the ranks on it, and a refusal says so.
    #[test]
    fn memory_on_ranks_is_the_node_state_and_a_share_of_the_rows() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios/taylor_bar_coarse.ron");
        let scenario = crate::scenario::load(&path, &[]).expect("a scenario");
        let on = |ranks| scenario_memory_bytes(&scenario, ranks);
        assert_eq!(on(2), on(1));
        let (all, half, quarter) = (on(1), on(4), on(8));
        assert!(all > half && half > quarter, "{all} {half} {quarter}");
        let linear = (all - half) / (2.0 * (half - quarter));
        assert!((linear - 1.0).abs() < 1e-12, "{linear}");
        let crowded = Placement {
            ranks: 2,
            on_host: 1 << 40,
        };
        if available_memory_bytes().is_some() {
            let refused = check_memory("f.ron", &scenario, crowded).unwrap_err();
            assert!(
                refused
                    .to_string()
                    .contains(&format!("on this host ({} of its 2 ranks)", 1u64 << 40)),
                "{refused}"
            );
        }
        assert!(check_memory("f.ron", &scenario, Placement::ONE_PROCESS).is_ok());
    }

    #[test]
    fn bounds_name_the_field() {
        let size = RunSize {
            nodes: 15_000,
            dt: 4e-8,
            end_time: 2e-3,
            steps: 5e4,
            frames: 5e4,
            mcap_bytes: 1.2e11,
            integration: IntegrationKind::Snni,
        };
        let refused = size.exceeded("f.ron", true).expect("over the MCAP bound");
        let msg = refused.to_string();
        assert!(
            msg.starts_with("f.ron: output_interval: 50000 frames"),
            "{msg}"
        );
        assert!(msg.contains("120.0 GB") && msg.contains("--force"), "{msg}");
        assert!(size.exceeded("f.ron", false).is_none());
        let nan = RunSize {
            steps: f64::NAN,
            ..size
        };
        let msg = nan.exceeded("f.ron", false).expect("NaN").to_string();
        assert!(msg.starts_with("f.ron: end_time:"), "{msg}");
        let frames = RunSize {
            frames: 2e5,
            mcap_bytes: 0.0,
            ..size
        };
        let msg = frames.exceeded("f.ron", true).expect("frames").to_string();
        assert!(
            msg.contains("about 200000 frames, more than the bound of 100000"),
            "{msg}"
        );
    }
}
