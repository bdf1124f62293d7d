//! Johnson–Cook damage (Johnson & Cook 1985, "Fracture characteristics of three metals
//! subjected to various strains, strain rates, temperatures and pressures", Eng. Fract.
//! Mech. 21, 31–48): damage accumulates with the plastic strain over a fracture strain that
//! depends on the stress triaxiality, the strain rate and the temperature,
//!
//! ```text
//! D = sum dep / eps_f,
//! eps_f = [D1 + D2 exp(D3 sigma*)] [1 + D4 ln epsdot*] [1 + D5 T*],
//! ```
//!
//! `sigma* = sigma_m / sigma_eq = -p / q` the triaxiality of the stress after the step's
//! return, `epsdot*` the normalised plastic strain rate of the strength model
//! ([`super::StrainRate::normalised`]; the plain rate over 1/s when the material has no rate
//! term) and `T*` its homologous temperature ([`super::Thermal::homologous`]; zero without
//! a thermal model).
//!
//! A node with `D >= 1` has failed: it carries no deviatoric stress and no tension (its
//! pressure is held at `p >= 0`, compression only). It keeps its mass and stays in the
//! semi-Lagrangian RK approximation, so separation is the kernel's, as Guan et al. (2011)
//! intend, not an erosion.

use serde::{Deserialize, Serialize};

/// The Johnson–Cook fracture strain's five constants.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damage {
    /// `D1` (dimensionless).
    pub d1: f64,
    /// `D2` (dimensionless).
    pub d2: f64,
    /// `D3` (dimensionless).
    pub d3: f64,
    /// `D4` (dimensionless).
    pub d4: f64,
    /// `D5` (dimensionless).
    pub d5: f64,
}

/// The damage at which a node has failed.
pub const FAILED: f64 = 1.0;

impl Damage {
    /// Fracture strain `eps_f` at triaxiality `triaxiality`, normalised plastic strain rate
    /// `normalised_rate` (`>= 1`) and homologous temperature `homologous`. Floored at a
    /// small positive strain, so that constants that give `eps_f <= 0` at some triaxiality
    /// mean immediate failure there rather than a division by zero.
    pub fn fracture_strain(&self, triaxiality: f64, normalised_rate: f64, homologous: f64) -> f64 {
        let eps = (self.d1 + self.d2 * (self.d3 * triaxiality).exp())
            * (1.0 + self.d4 * normalised_rate.ln())
            * (1.0 + self.d5 * homologous);
        eps.max(MIN_FRACTURE_STRAIN)
    }
}

/// Smallest fracture strain [`Damage::fracture_strain`] returns.
pub const MIN_FRACTURE_STRAIN: f64 = 1e-9;
