//! Equations of state: the pressure of a node from its compression and its internal energy.
//!
//! [`EquationOfState::Linear`] is the hypoelastic pressure of [`super::elastic`], advanced in
//! rate form with the bulk modulus. [`EquationOfState::MieGruneisen`] is the shock equation
//! of state with a linear `Us = c0 + s up` Hugoniot as its reference curve, in the form of
//! the LS-DYNA Theory Manual (Hallquist 2006, §19.11, `*EOS_GRUNEISEN` with `S2 = S3 = 0`):
//!
//! ```text
//! mu > 0:  p = rho0 c0^2 mu [1 + (1 - Gamma0/2) mu - (a/2) mu^2] / [1 - (s - 1) mu]^2
//!              + (Gamma0 + a mu) E
//! mu <= 0: p = rho0 c0^2 mu + (Gamma0 + a mu) E
//! ```
//!
//! with `mu = rho / rho0 - 1 = 1/J - 1` (`J = V / V0`) and `E = rho0 e` the internal energy
//! per unit initial volume. The internal energy is advanced with the work of the stress,
//! `dE = J s : D dt - p dJ` (the deviatoric power of the mid-step deviator and the pressure
//! work of the mid-step pressure, the latter solved with the new pressure implicitly,
//! Wilkins 1964), so an impact's plastic and shock heating raise the pressure through
//! `Gamma`. The work of the artificial bulk viscosity is booked on its own
//! ([`crate::viscosity`]) and not added to `E`: across a weak shock it is of third order in
//! the compression.

use serde::{Deserialize, Serialize};

/// How a material's pressure follows from its deformation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum EquationOfState {
    /// The hypoelastic pressure rate `dp = -K tr(D) dt` of the elastic moduli.
    #[default]
    Linear,
    /// Mie–Grüneisen with a linear shock Hugoniot `Us = c0 + s up`.
    MieGruneisen {
        /// Bulk sound speed `c0` (m/s, `> 0`), the intercept of `Us(up)`.
        c0: f64,
        /// Slope `s` of `Us(up)` (dimensionless, `>= 0`).
        s: f64,
        /// Grüneisen coefficient `Gamma0` (dimensionless).
        gamma0: f64,
        /// First-order volume correction `a` of `Gamma` (dimensionless; zero unless given).
        #[serde(default)]
        a: f64,
    },
}

impl EquationOfState {
    /// Whether the pressure comes from the state (compression and internal energy) rather
    /// than the rate form.
    pub fn from_state(&self) -> bool {
        matches!(self, EquationOfState::MieGruneisen { .. })
    }

    /// The Mie–Grüneisen pressure as `(p_cold, Gamma)` at relative volume `J`, so that
    /// `p = p_cold + Gamma E`; `None` for [`EquationOfState::Linear`].
    pub fn pressure_parts(&self, density: f64, relative_volume: f64) -> Option<(f64, f64)> {
        let EquationOfState::MieGruneisen { c0, s, gamma0, a } = *self else {
            return None;
        };
        let mu = 1.0 / relative_volume - 1.0;
        let stiffness = density * c0 * c0 * mu;
        let cold = if mu > 0.0 {
            let denominator = 1.0 - (s - 1.0) * mu;
            stiffness * (1.0 + (1.0 - 0.5 * gamma0) * mu - 0.5 * a * mu * mu)
                / (denominator * denominator)
        } else {
            stiffness
        };
        Some((cold, gamma0 + a * mu))
    }

    /// The new pressure and internal energy per unit initial volume after a step that takes
    /// the relative volume from `j_old` to `j_new`, from pressure `p_old` and energy
    /// `e_old` with the deviatoric work `w_dev` (per unit initial volume) of the step:
    /// `E_new = E_old + w_dev - (p_old + p_new)/2 (j_new - j_old)` and
    /// `p_new = p_cold + Gamma E_new`, solved together. `None` for
    /// [`EquationOfState::Linear`].
    pub fn advance(
        &self,
        density: f64,
        j_old: f64,
        j_new: f64,
        p_old: f64,
        e_old: f64,
        w_dev: f64,
    ) -> Option<(f64, f64)> {
        let (cold, gamma) = self.pressure_parts(density, j_new)?;
        let dj = j_new - j_old;
        let e_explicit = e_old + w_dev - 0.5 * p_old * dj;
        let p_new = (cold + gamma * e_explicit) / (1.0 + 0.5 * gamma * dj);
        Some((p_new, e_explicit - 0.5 * p_new * dj))
    }

    /// The tangent bulk modulus `K_t = (1 + mu) d p_cold / d mu` of the Mie–Grüneisen cold
    /// curve at relative volume `J` (Pa): `rho0 c0^2` at zero compression, growing with it;
    /// `None` for [`EquationOfState::Linear`]. It sets the wave speed of the stable step.
    pub fn tangent_bulk_modulus(&self, density: f64, relative_volume: f64) -> Option<f64> {
        let EquationOfState::MieGruneisen { c0, s, gamma0, a } = *self else {
            return None;
        };
        let mu = 1.0 / relative_volume - 1.0;
        let slope = if mu > 0.0 {
            let b = 1.0 - 0.5 * gamma0;
            let denominator = 1.0 - (s - 1.0) * mu;
            let numerator = mu * (1.0 + b * mu - 0.5 * a * mu * mu);
            let numerator_slope = 1.0 + 2.0 * b * mu - 1.5 * a * mu * mu;
            (numerator_slope * denominator + 2.0 * (s - 1.0) * numerator)
                / (denominator * denominator * denominator)
        } else {
            1.0
        };
        Some((1.0 + mu) * density * c0 * c0 * slope)
    }
}
