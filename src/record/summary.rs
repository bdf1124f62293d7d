//! `history.csv` (metrics and energies at every recorded step) and `summary.json` (the
//! run's counts, timings, metrics and energy balance), written at the end of the run.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::{Frame, RecordError, Recorder};
use crate::report::{HistoryRow, Summary};

/// Collects the history rows and writes both files into its directory when the run ends.
#[derive(Clone, Debug)]
pub struct SummaryRecorder {
    dir: PathBuf,
    history: Vec<HistoryRow>,
}

impl SummaryRecorder {
    /// A recorder writing into `dir` (created at the end if missing).
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
            history: Vec::new(),
        }
    }
}

impl Recorder for SummaryRecorder {
    fn record(&mut self, frame: &Frame<'_>) -> Result<(), RecordError> {
        self.history.push(frame.history);
        Ok(())
    }

    fn finish(&mut self, summary: &Summary) -> Result<(), RecordError> {
        write_outputs(&self.dir, summary, &self.history)
    }
}

/// The header of `history.csv`.
pub const HISTORY_HEADER: &str =
    "time_s,height_m,radius_m,penetration_depth_m,projectile_velocity_m_s,kinetic_J,elastic_J,\
plastic_J,internal_J,stabilisation_J,wall_J,contact_J,gravity_J,viscous_J,vc_correction_J,total_J,\
max_temperature_K,max_plastic_strain_rate_1_s,max_damage";

/// `history` as the text of `history.csv`: the row's metrics, then its energies
/// ([`crate::solver::Energies::named`], one column each, named with the suffix `_J`), then
/// the largest temperature, plastic strain rate and damage over the nodes
/// ([`crate::report::MaterialMaxima`]).
pub fn history_csv(history: &[HistoryRow]) -> String {
    let mut csv = format!("{HISTORY_HEADER}\n");
    for r in history {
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
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    csv
}

/// Write `summary.json` and `history.csv` into `dir` (created if missing). Each file is
/// written to a temporary name and renamed, so a failed write never leaves a half file.
pub fn write_outputs(
    dir: &Path,
    summary: &Summary,
    history: &[HistoryRow],
) -> Result<(), RecordError> {
    std::fs::create_dir_all(dir).map_err(|e| RecordError::file(dir, e))?;
    let json = serde_json::to_string_pretty(summary).expect("the summary serialises");
    for (name, text) in [
        ("history.csv", history_csv(history)),
        ("summary.json", json),
    ] {
        write_atomically(&dir.join(name), text.as_bytes())?;
    }
    Ok(())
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
