//! What a run reports: the rows of `history.csv`, the contents of `summary.json` (metrics,
//! energy balance, penetration results, costs) and the run's status. The driver
//! ([`crate::run`]) fills them in; the recorders ([`crate::record`]) write them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::integration::IntegrationKind;
use crate::metrics::CylinderMetrics;
use crate::solver::Energies;

/// The git commit this program was built from (`unknown` outside a git checkout).
pub const COMMIT: &str = env!("SLRKPM_COMMIT");

/// The program's version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The UTC date and time `seconds` after the Unix epoch, `YYYY-MM-DDThh:mm:ssZ` (the civil
/// date from the day count by Howard Hinnant's `civil_from_days`).
pub fn utc_timestamp(seconds: u64) -> String {
    let days = (seconds / 86_400) as i64;
    let rest = seconds % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rest / 3_600,
        rest / 60 % 60,
        rest % 60
    )
}

/// How a run ended, as `summary.json` gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// The run reached its end time.
    Completed,
    /// The physics or a recorder stopped it ([`Summary::error`] says why).
    Failed,
    /// A stop request (SIGINT, SIGTERM) ended it after a step, with a checkpoint
    /// ([`Summary::checkpoint`]) to resume from.
    Interrupted,
}

/// The name of signal `signal` (`SIGINT`, `SIGTERM`; else `signal N`).
pub fn signal_name(signal: i32) -> String {
    match signal {
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// The checkpoint a resumed run continued from (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResumedFrom {
    /// The checkpoint file.
    pub checkpoint: String,
    /// Its step.
    pub step: u64,
    /// Its simulated time (s).
    pub time: f64,
}

/// One row of `history.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryRow {
    /// Simulated time (s).
    pub time: f64,
    /// Height of the first cylindrical body (m), NaN if there is none.
    pub height: f64,
    /// Impact-face radius of the first cylindrical body (m), NaN if there is none.
    pub radius: f64,
    /// Depth of penetration (m), NaN without a penetration spec
    /// ([`PenetrationProbe`](crate::metrics::PenetrationProbe)).
    pub penetration_depth: f64,
    /// Projectile velocity along -z (m/s), NaN without a penetration spec.
    pub projectile_velocity: f64,
    /// Energies (J).
    pub energies: Energies,
    /// Largest temperature, plastic strain rate and damage over the nodes.
    pub maxima: MaterialMaxima,
}

/// The largest temperature, equivalent plastic strain rate and damage over the nodes of a
/// recorded step (`history.csv`), or over the run (`summary.json`); zero where the
/// materials have no thermal or damage model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MaterialMaxima {
    /// Temperature (K).
    pub temperature_k: f64,
    /// Equivalent plastic strain rate (1/s).
    pub plastic_strain_rate_per_s: f64,
    /// Johnson–Cook damage (-).
    pub damage: f64,
}

impl MaterialMaxima {
    /// The maxima of per-node `temperature`, `plastic_strain_rate` and `damage`.
    pub fn of(temperature: &[f64], plastic_strain_rate: &[f64], damage: &[f64]) -> Self {
        let max = |x: &[f64]| x.iter().copied().fold(0.0, f64::max);
        Self {
            temperature_k: max(temperature),
            plastic_strain_rate_per_s: max(plastic_strain_rate),
            damage: max(damage),
        }
    }

    /// The larger of `self` and `other`, field by field.
    pub fn max(self, other: Self) -> Self {
        Self {
            temperature_k: self.temperature_k.max(other.temperature_k),
            plastic_strain_rate_per_s: self
                .plastic_strain_rate_per_s
                .max(other.plastic_strain_rate_per_s),
            damage: self.damage.max(other.damage),
        }
    }
}

/// Metrics of one body, in centimetres as the Taylor-bar literature reports them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BodyMetricsCm {
    /// Final height (cm): extent of centres plus one lattice step.
    pub height_cm: f64,
    /// Impact-face radius (cm): x and y extents of the face nodes plus half a lattice step
    /// each side, averaged and halved.
    pub radius_cm: f64,
    /// Extent of particle centres (cm).
    pub height_centres_cm: f64,
    /// Impact-face radius from the particle-centre extents alone (cm).
    pub radius_centres_cm: f64,
    /// Largest node distance from the axis plus half a step (cm).
    pub radius_max_cm: f64,
    /// Radius of the initial bottom layer (cm), see
    /// [`CylinderMetrics::radius_bottom_layer`].
    pub radius_bottom_layer_cm: f64,
    /// Footprint radius averaged around the rim (cm), see [`CylinderMetrics::radius_rim`].
    pub radius_rim_cm: f64,
    /// Impact-face roughness (per lattice step), see [`CylinderMetrics::face_roughness`].
    pub face_roughness: f64,
}

impl From<CylinderMetrics> for BodyMetricsCm {
    fn from(m: CylinderMetrics) -> Self {
        Self {
            height_cm: m.height * 100.0,
            radius_cm: m.radius * 100.0,
            height_centres_cm: m.height_centres * 100.0,
            radius_centres_cm: m.radius_centres * 100.0,
            radius_max_cm: m.radius_max * 100.0,
            radius_bottom_layer_cm: m.radius_bottom_layer * 100.0,
            radius_rim_cm: m.radius_rim * 100.0,
            face_roughness: m.face_roughness,
        }
    }
}

/// The energy balance at the end of the run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EnergyBalance {
    /// Kinetic energy at t = 0 (J).
    pub initial_kinetic: f64,
    /// Final energies (J).
    pub last: Energies,
    /// `(total - initial_kinetic) / initial_kinetic` (NaN if nothing moved at the start).
    pub relative_error: f64,
    /// `wall / initial_kinetic`.
    pub wall_share: f64,
    /// `vc_correction / initial_kinetic`: `relative_error + vc_correction_share` is the
    /// balance with the VC correction's work counted (zero for the other schemes).
    pub vc_correction_share: f64,
}

/// The band within which the energy balance closes in the validation runs and the tests
/// (the energy-balance columns of docs/validation.md; `tests/taylor_bar.rs`,
/// `tests/penetration.rs`), as a fraction of the initial kinetic energy. Every Taylor-bar,
/// penetration and perforation row of those tables that completes closes within it, save
/// the coarse Johnson–Cook plate without damage (+2.07 %, "Perforation with Johnson–Cook
/// strength and damage"). Spurious modes push DNI's full bar on the plane out of it (+4.1 %
/// at f421fa4) and
/// SNNI's coarse bar at CFL 0.8 (+5.4 %, `tests/taylor_bar.rs`). Outside it `slrkpm run`
/// warns ([`EnergyBalance::warning`]).
pub const ENERGY_BALANCE_BAND: f64 = 0.02;

impl EnergyBalance {
    /// What the balance leaves unexplained once the VC correction's work is counted:
    /// `relative_error + vc_correction_share`, `relative_error` for the schemes without the
    /// correction (its work is booked on its own, [`Energies::vc_correction`]).
    pub fn unexplained(&self) -> f64 {
        self.relative_error + self.vc_correction_share
    }

    /// The warning to give when [`Self::unexplained`] is outside [`ENERGY_BALANCE_BAND`]
    /// (none if it is inside, or undefined because nothing moved at the start).
    pub fn warning(&self) -> Option<String> {
        let unexplained = self.unexplained();
        (unexplained.abs() > ENERGY_BALANCE_BAND).then(|| {
            format!(
                "the energy balance is off by {:+.2} % of the initial kinetic energy, outside \
                 the {} % that the validation runs close within: the step may be too long for \
                 this integration (a smaller `cfl`), or spurious modes of an unstabilised one \
                 (Dni, Snni, VcSnni) may be pumping energy (docs/validation.md)",
                100.0 * unexplained,
                100.0 * ENERGY_BALANCE_BAND
            )
        })
    }
}

/// Contents of `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// The program's version ([`VERSION`]).
    pub version: &'static str,
    /// The git commit of the program ([`COMMIT`]).
    pub commit: &'static str,
    /// When the run started (UTC, [`utc_timestamp`]).
    pub started: String,
    /// Nodal integration scheme.
    pub integration: IntegrationKind,
    /// How the run ended.
    pub status: Status,
    /// The error that stopped the run, if any.
    pub error: Option<String>,
    /// The signal whose stop request ended the run, if one did (status `interrupted`).
    pub stopped_by: Option<String>,
    /// The last checkpoint the run wrote, if any (resume with `slrkpm resume FILE`).
    pub checkpoint: Option<String>,
    /// The checkpoint this run continued, if it was resumed; its `history.csv` holds the
    /// rows before it too.
    pub resumed_from: Option<ResumedFrom>,
    /// Total nodes.
    pub nodes: usize,
    /// Nodes per body.
    pub body_nodes: BTreeMap<String, usize>,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached (s).
    pub simulated_time: f64,
    /// Wall time of the loop (s).
    pub wall_seconds: f64,
    /// Rayon threads.
    pub threads: usize,
    /// `nodes * steps / wall_seconds`.
    pub node_steps_per_second: f64,
    /// The same per thread.
    pub node_steps_per_second_per_thread: f64,
    /// Wall seconds per stage.
    pub stage_seconds: BTreeMap<String, f64>,
    /// Neighbour pairs in the last list (mean per node).
    pub mean_neighbours: f64,
    /// Steps whose neighbour stage ran a cell-list search (the others filtered the Verlet
    /// candidates).
    pub neighbour_searches: u64,
    /// Steps whose contact stage ran a cell-list search for its candidates (the others
    /// reused them, or had none, [`crate::contact`]).
    pub contact_searches: u64,
    /// Cylinder (Taylor-bar) metrics per body.
    pub metrics: BTreeMap<String, BodyMetricsCm>,
    /// Energy balance.
    pub energy: EnergyBalance,
    /// Penetration results, if the scenario asks for them.
    pub penetration: Option<PenetrationSummary>,
    /// Mean wall time per step of each stage (ms).
    pub stage_milliseconds_per_step: BTreeMap<String, f64>,
    /// Contact pairs in the last step (each counted from both sides).
    pub contact_pairs: usize,
    /// Nodes whose cell had a point on the constant basis in the last step
    /// ([`crate::shape::UnresolvedBasis::ConstantBasis`]; zero otherwise).
    pub constant_basis_nodes: usize,
    /// The most such nodes in any one step.
    pub constant_basis_nodes_max: usize,
    /// The largest temperature, plastic strain rate and damage of any recorded step.
    pub material_maxima: MaterialMaxima,
    /// Of a run spread over ranks (docs/parallel.md): the ranks, the largest owned count
    /// and the ghosts of the last candidate search, and the bytes sent, summed over the
    /// ranks; absent in a single process.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parallel: Option<crate::solver::ParallelCounters>,
}

/// The penetration results of `summary.json` ([`crate::scenario::PenetrationSpec`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PenetrationSummary {
    /// Projectile body.
    pub projectile: String,
    /// Target body.
    pub target: String,
    /// Final depth of the projectile's lowest point below the target's initial top
    /// surface (m).
    pub depth_m: f64,
    /// The largest depth reached (m).
    pub max_depth_m: f64,
    /// Final depth over the projectile's diameter (if it is a nosed rod).
    pub depth_over_diameter: Option<f64>,
    /// The cavity-expansion depth for a rigid projectile of this mass and nose at the
    /// striking speed, over the diameter
    /// ([`CavityExpansion::depth`](crate::metrics::CavityExpansion::depth); nosed rods only).
    pub cavity_expansion_depth_over_diameter: Option<f64>,
    /// Striking speed along -z (m/s).
    pub striking_velocity_m_s: f64,
    /// Final projectile velocity along -z (m/s): the residual velocity.
    pub residual_velocity_m_s: f64,
    /// The target's thickness along z (m): its height if it is a cylinder or a box.
    pub target_thickness_m: Option<f64>,
    /// Whether the projectile's lowest point has passed the target's initial rear face.
    pub perforated: bool,
    /// The residual velocity of a rigid projectile through the thick-target
    /// cavity-expansion resistance over the target's thickness
    /// ([`CavityExpansion::residual_velocity`](crate::metrics::CavityExpansion::residual_velocity):
    /// a reference for a plate, not a prediction; nosed rods into cylinders or boxes only).
    pub cavity_expansion_residual_velocity_m_s: Option<f64>,
    /// `(time s, velocity along -z m/s, depth m)` at every recorded step.
    pub history: Vec<[f64; 3]>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn balance(relative_error: f64, vc_correction_share: f64) -> EnergyBalance {
        EnergyBalance {
            initial_kinetic: 1.0,
            last: Energies::default(),
            relative_error,
            wall_share: 0.0,
            vc_correction_share,
        }
    }

    /// The epoch, a leap day and a date in 2026, against the calendar.
    #[test]
    fn timestamps_are_civil_dates() {
        assert_eq!(utc_timestamp(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_timestamp(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_timestamp(1_797_532_245), "2026-12-17T18:30:45Z");
    }

    /// Measured balances (SNNI's from `tests/taylor_bar.rs`, VC-NSNI's measured at
    /// f421fa4; the present runs' are in docs/validation.md):
    /// SNNI's coarse bar at CFL 0.8 (+5.4 %) warns,
    /// the coarse VC-NSNI bar (+1.71 % with the VC correction's −1.48 %) and VC-NSNI's full
    /// bar on the kernel-contact wall (−0.02 %, +0.12 %) do not; a VC run whose raw balance
    /// is outside the band but whose correction accounts for it does not either, and a run
    /// that started at rest (NaN) cannot.
    #[test]
    fn energy_warning_outside_the_band_only() {
        let warning = balance(0.054, 0.0).warning().expect("+5.4 % warns");
        assert!(warning.contains("+5.40 %"), "{warning}");
        assert!(warning.contains("outside the 2 %"), "{warning}");
        assert!(balance(-0.054, 0.0).warning().is_some());
        assert_eq!(balance(0.0171, -0.0148).warning(), None);
        assert_eq!(balance(-0.0002, 0.0012).warning(), None);
        assert_eq!(balance(0.035, -0.03).warning(), None);
        assert!(balance(0.01, 0.015).warning().is_some());
        assert_eq!(balance(f64::NAN, 0.0).warning(), None);
    }
}
