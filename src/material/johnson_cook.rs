//! The rate and temperature factors of the Johnson–Cook flow stress (Johnson & Cook 1983,
//! "A constitutive model and data for metals subjected to large strains, high strain rates
//! and high temperatures", 7th Int. Symp. Ballistics, The Hague, 541–547):
//!
//! ```text
//! sigma_y = K(ep) (1 + C ln epsdot*) (1 - T*^m),
//! epsdot* = max(epsdot_p / epsdot_0, 1),        T* = (T - T_room) / (T_melt - T_room),
//! ```
//!
//! with `K(ep) = A + B ep^n` the strain-hardening term ([`super::Hardening::JohnsonCook`]).
//!
//! # Rate convention
//!
//! `epsdot_p` is the equivalent plastic strain rate of the step, `dep / dt`, so the rate
//! enters the return map's consistency condition (the viscoplastic form, LS-DYNA
//! `*MAT_015` with `VP = 1`). Below the reference rate the factor is one: the logarithm is
//! taken of `max(epsdot_p / epsdot_0, 1)`, the convention of LS-DYNA's `*MAT_015`, so the
//! flow stress never falls below its quasi-static value and stays finite at `epsdot_p = 0`.
//! The same `epsdot*` enters the Johnson–Cook fracture strain ([`super::damage`]). This
//! module is the one place that convention lives ([`StrainRate::normalised`]).
//!
//! # Adiabatic heating
//!
//! A fraction `beta` of the plastic work becomes heat with no time to conduct away
//! (Taylor & Quinney 1934): `dT = beta sigma : deps_p / (rho c_p)`, with `sigma : deps_p =
//! sigma_y dep` for the radial return. Below room temperature `T* = 0`. Heating alone never
//! reaches the melting temperature: as `T*` approaches 1 the flow stress vanishes, and with
//! it the plastic work that heats (the step's own heating is in its consistency condition,
//! [`super::j2`]); a node near melt flows like a fluid under its pressure.

use serde::{Deserialize, Serialize};

/// The strain-rate factor `1 + C ln epsdot*` of Johnson & Cook (1983).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrainRate {
    /// Strain-rate coefficient `C` (dimensionless, `>= 0`).
    pub c: f64,
    /// Reference plastic strain rate `epsdot_0` (1/s, `> 0`).
    pub reference_rate: f64,
}

impl StrainRate {
    /// `epsdot* = max(epsdot_p / epsdot_0, 1)`: the module's rate convention.
    pub fn normalised(reference_rate: f64, rate: f64) -> f64 {
        (rate / reference_rate).max(1.0)
    }

    /// `1 + C ln epsdot*` at plastic strain rate `rate`.
    pub fn factor(&self, rate: f64) -> f64 {
        1.0 + self.c * Self::normalised(self.reference_rate, rate).ln()
    }

    /// `d factor / d rate`: `C / rate` above the reference rate, zero below it.
    pub fn slope(&self, rate: f64) -> f64 {
        if rate > self.reference_rate {
            self.c / rate
        } else {
            0.0
        }
    }
}

/// Temperature: adiabatic heating by plastic work and the thermal softening
/// `1 - T*^m` of Johnson & Cook (1983).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thermal {
    /// Specific heat `c_p` (J/(kg K), `> 0`).
    pub specific_heat: f64,
    /// Taylor–Quinney coefficient `beta`, the fraction of plastic work turned into heat
    /// (`0 <= beta <= 1`; 0.9 unless given).
    #[serde(default = "Thermal::default_taylor_quinney")]
    pub taylor_quinney: f64,
    /// Room temperature `T_room` (K): the initial temperature and the reference of `T*`.
    pub room_temperature: f64,
    /// Melting temperature `T_melt` (K, `> T_room`).
    pub melt_temperature: f64,
    /// Thermal-softening exponent `m` (dimensionless, `> 0`).
    pub softening_exponent: f64,
}

impl Thermal {
    /// The Taylor–Quinney coefficient's default, 0.9 (Taylor & Quinney 1934).
    pub fn default_taylor_quinney() -> f64 {
        0.9
    }

    /// Homologous temperature `T* = (T - T_room) / (T_melt - T_room)`, zero below room
    /// temperature.
    pub fn homologous(&self, temperature: f64) -> f64 {
        ((temperature - self.room_temperature) / (self.melt_temperature - self.room_temperature))
            .max(0.0)
    }

    /// `1 - T*^m`.
    pub fn factor(&self, temperature: f64) -> f64 {
        1.0 - self.homologous(temperature).powf(self.softening_exponent)
    }

    /// `d factor / dT = -m T*^(m-1) / (T_melt - T_room)` above room temperature, zero below.
    pub fn slope(&self, temperature: f64) -> f64 {
        let t = self.homologous(temperature);
        if t <= 0.0 {
            return 0.0;
        }
        let m = self.softening_exponent;
        -m * t.powf(m - 1.0) / (self.melt_temperature - self.room_temperature)
    }

    /// Temperature rise `beta w / (rho c_p)` from plastic work `w` per unit current volume
    /// at current density `rho`.
    pub fn heating(&self, plastic_work_density: f64, density: f64) -> f64 {
        self.taylor_quinney * plastic_work_density / (density * self.specific_heat)
    }
}
