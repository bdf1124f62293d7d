//! `history.csv` (metrics and energies at every recorded step) and `summary.json` (the
//! run's counts, timings, metrics and energy balance).
//!
//! `history.csv` is written as the run goes, one row per recorded step, each handed to the
//! operating system before the step after it is taken: a run that is killed leaves every
//! row it completed. `summary.json` is written when the run ends, completed, failed or
//! interrupted.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{Frame, RecordError, Recorder};
use crate::report::{HistoryRow, Summary};

/// Writes `history.csv` row by row and `summary.json` at the end, into its directory.
#[derive(Debug)]
pub struct SummaryRecorder {
    dir: PathBuf,
    /// `history.csv`, open once its header is written.
    history: Option<File>,
}

impl SummaryRecorder {
    /// A recorder writing into `dir` (created with the first row if missing).
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
            history: None,
        }
    }

    /// Append `rows` to `history.csv`, creating it with its header first if needed.
    fn append(&mut self, rows: &[HistoryRow]) -> Result<(), RecordError> {
        let path = self.dir.join("history.csv");
        if self.history.is_none() {
            std::fs::create_dir_all(&self.dir).map_err(|e| RecordError::file(&self.dir, e))?;
            let mut file = File::create(&path).map_err(|e| RecordError::file(&path, e))?;
            file.write_all(format!("{HISTORY_HEADER}\n").as_bytes())
                .map_err(|e| RecordError::file(&path, e))?;
            self.history = Some(file);
        }
        let file = self.history.as_mut().expect("opened above");
        let text: String = rows.iter().map(history_line).collect();
        file.write_all(text.as_bytes())
            .map_err(|e| RecordError::file(&path, e))
    }
}

impl Recorder for SummaryRecorder {
    fn record(&mut self, frame: &Frame<'_>) -> Result<(), RecordError> {
        self.append(std::slice::from_ref(&frame.history))
    }

    fn continue_from(&mut self, history: &[HistoryRow]) -> Result<(), RecordError> {
        self.append(history)
    }

    fn finish(&mut self, summary: &Summary) -> Result<(), RecordError> {
        self.append(&[])?;
        if let Some(file) = self.history.take() {
            file.sync_all()
                .map_err(|e| RecordError::file(&self.dir.join("history.csv"), e))?;
        }
        let json = serde_json::to_string_pretty(summary).expect("the summary serialises");
        write_atomically(&self.dir.join("summary.json"), json.as_bytes())
    }
}

/// The header of `history.csv`.
pub const HISTORY_HEADER: &str =
    "time_s,height_m,radius_m,penetration_depth_m,projectile_velocity_m_s,kinetic_J,elastic_J,\
plastic_J,internal_J,stabilisation_J,wall_J,contact_J,gravity_J,viscous_J,vc_correction_J,total_J,\
max_temperature_K,max_plastic_strain_rate_1_s,max_damage";

/// One line of `history.csv`: the row's metrics, then its energies
/// ([`crate::solver::Energies::named`], one column each, named with the suffix `_J`), then
/// the largest temperature, plastic strain rate and damage over the nodes
/// ([`crate::report::MaterialMaxima`]).
pub fn history_line(r: &HistoryRow) -> String {
    let metrics = [
        r.time,
        r.height,
        r.radius,
        r.penetration_depth,
        r.projectile_velocity,
    ];
    let energies = r.energies.named().map(|(_, value)| value);
    let maxima = [
        r.maxima.temperature_k,
        r.maxima.plastic_strain_rate_per_s,
        r.maxima.damage,
    ];
    let row: Vec<String> = metrics
        .iter()
        .chain(&energies)
        .chain(&maxima)
        .map(|v| format!("{v:.9e}"))
        .collect();
    format!("{}\n", row.join(","))
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), RecordError> {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.partial"));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        RecordError::file(path, e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Energies;

    /// The header names the energies as [`Energies::named`] orders them, then the material
    /// maxima.
    #[test]
    fn header_names_every_energy_in_order() {
        let energies: Vec<String> = Energies::default()
            .named()
            .iter()
            .map(|(name, _)| format!("{name}_J"))
            .collect();
        let expected = format!(
            "time_s,height_m,radius_m,penetration_depth_m,projectile_velocity_m_s,{},\
             max_temperature_K,max_plastic_strain_rate_1_s,max_damage",
            energies.join(",")
        );
        assert_eq!(HISTORY_HEADER, expected);
    }
}
