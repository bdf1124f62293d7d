//! The materials of the deformable bodies (docs/method.md, "Material: hypoelastic J2
//! plasticity, Johnson–Cook, Mie–Grüneisen"): one [`Material`] per body, one
//! [`MaterialState`] per node, and the stress update that the stress stage, the stress
//! points of the stabilisation ([`crate::integration::stress_points`]) and the material-point
//! tests all call.
//!
//! A material is isotropic hypoelasticity ([`elastic`]: the moduli, the Hughes–Winget
//! objective update, the stored energy) with J2 plasticity ([`j2`]: the radial return), an
//! isotropic hardening law ([`hardening`], Johnson–Cook's `A + B ep^n` among them), and,
//! optionally, Johnson–Cook's strain-rate and thermal factors with adiabatic heating
//! ([`johnson_cook`]), a Mie–Grüneisen equation of state ([`eos`]) and Johnson–Cook damage
//! ([`damage`]). The rest of the program asks the material, not its fields, for what it
//! needs: the stress update, the wave speed of the stable step, the stored energy, the
//! moduli of the contact layer and the elastic bilinear form.

pub mod damage;
pub mod elastic;
pub mod eos;
pub mod hardening;
pub mod j2;
pub mod johnson_cook;
pub mod tensor;

use glam::DMat3;
use serde::{Deserialize, Serialize};

pub use damage::Damage;
pub use elastic::{hughes_winget_rotation, Elasticity};
pub use eos::EquationOfState;
pub use hardening::Hardening;
pub use johnson_cook::{StrainRate, Thermal};
pub use tensor::{deviatoric, pressure, von_mises};

/// A body's material as a scenario gives it: hypoelastic J2 plasticity with isotropic
/// hardening, with optional Johnson–Cook rate and temperature factors, equation of state
/// and damage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Initial mass density (kg/m^3).
    pub density: f64,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio nu (-).
    pub poisson_ratio: f64,
    /// Initial yield stress sigma_Y (Pa).
    pub yield_stress: f64,
    /// Hardening law.
    pub hardening: Hardening,
    /// Johnson–Cook strain-rate factor `1 + C ln epsdot*`; none unless given.
    #[serde(default)]
    pub strain_rate: Option<StrainRate>,
    /// Adiabatic heating and Johnson–Cook thermal softening; none unless given (the
    /// material then has no temperature).
    #[serde(default)]
    pub thermal: Option<Thermal>,
    /// Equation of state; [`EquationOfState::Linear`] unless given.
    #[serde(default)]
    pub equation_of_state: EquationOfState,
    /// Johnson–Cook damage; none unless given.
    #[serde(default)]
    pub damage: Option<Damage>,
}

/// The state a material carries at one node (or stress point) beyond its stress.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialState {
    /// Equivalent plastic strain (-).
    pub eps_p: f64,
    /// Equivalent plastic strain rate of the last step, `dep / dt` (1/s).
    pub plastic_strain_rate: f64,
    /// Temperature (K); zero for a material without a thermal model.
    pub temperature: f64,
    /// Johnson–Cook damage `D` (-), `0 <= D <= 1`; zero without a damage model.
    pub damage: f64,
    /// Specific internal energy `e` (J/kg) of the Mie–Grüneisen equation of state; zero for
    /// the linear one.
    pub internal_energy: f64,
    /// Relative volume `J = V / V0` (-), tracked by the materials that read it (adiabatic
    /// heating, Mie–Grüneisen); 1 for the others.
    pub relative_volume: f64,
}

impl Default for MaterialState {
    /// Undeformed, unstrained, at zero temperature.
    fn default() -> Self {
        Self {
            eps_p: 0.0,
            plastic_strain_rate: 0.0,
            temperature: 0.0,
            damage: 0.0,
            internal_energy: 0.0,
            relative_volume: 1.0,
        }
    }
}

impl MaterialState {
    /// Its fields in declaration order, for a node's record
    /// ([`crate::particles::Particles::pack_node`]).
    pub fn to_array(&self) -> [f64; 6] {
        let Self {
            eps_p,
            plastic_strain_rate,
            temperature,
            damage,
            internal_energy,
            relative_volume,
        } = *self;
        [
            eps_p,
            plastic_strain_rate,
            temperature,
            damage,
            internal_energy,
            relative_volume,
        ]
    }

    /// The state of [`Self::to_array`]'s first six numbers of `a`.
    pub fn from_array(a: &[f64]) -> Self {
        Self {
            eps_p: a[0],
            plastic_strain_rate: a[1],
            temperature: a[2],
            damage: a[3],
            internal_energy: a[4],
            relative_volume: a[5],
        }
    }
}

/// Why a material could not complete a stress update.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum MaterialError {
    /// The return map's consistency condition was not solved within its iteration cap.
    #[error(
        "the return map did not converge in {iterations} iterations (residual {residual:.3e} Pa)"
    )]
    NoConvergence {
        /// Iterations done.
        iterations: usize,
        /// Consistency residual left (Pa).
        residual: f64,
    },
}

/// A material constant out of range: the field (relative to the material) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialProblem {
    /// Field path below the material, e.g. `thermal.specific_heat`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

/// What one stress update did, per unit current volume.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StressUpdate {
    /// Plastic work done in this increment per unit current volume (J/m^3):
    /// `K(ep_{n+1}) * delta_ep` for the radial return.
    pub plastic_work_density: f64,
    /// Increment of equivalent plastic strain.
    pub delta_eps_p: f64,
}

impl Material {
    /// The elastic constants.
    pub fn elasticity(&self) -> Elasticity {
        Elasticity {
            youngs_modulus: self.youngs_modulus,
            poisson_ratio: self.poisson_ratio,
        }
    }

    /// Bulk modulus `K` ([`Elasticity::bulk_modulus`]).
    pub fn bulk_modulus(&self) -> f64 {
        self.elasticity().bulk_modulus()
    }

    /// Shear modulus `G` ([`Elasticity::shear_modulus`]).
    pub fn shear_modulus(&self) -> f64 {
        self.elasticity().shear_modulus()
    }

    /// First Lamé parameter `lambda` ([`Elasticity::lame_lambda`]).
    pub fn lame_lambda(&self) -> f64 {
        self.elasticity().lame_lambda()
    }

    /// Longitudinal wave speed at density `rho`: [`Elasticity::wave_speed`] for the linear
    /// equation of state; for Mie–Grüneisen `sqrt((K_t + 4G/3) / rho)` with the tangent
    /// bulk modulus of the cold curve at the compression `rho / rho0`
    /// ([`EquationOfState::tangent_bulk_modulus`]), which stiffens under compression.
    pub fn wave_speed(&self, rho: f64) -> f64 {
        match self
            .equation_of_state
            .tangent_bulk_modulus(self.density, self.density / rho)
        {
            None => self.elasticity().wave_speed(rho),
            Some(k) => ((k.max(0.0) + 4.0 / 3.0 * self.shear_modulus()) / rho).sqrt(),
        }
    }

    /// The initial state of a node: undeformed, at room temperature if the material has a
    /// thermal model.
    pub fn initial_state(&self) -> MaterialState {
        MaterialState {
            temperature: self.thermal.map_or(0.0, |t| t.room_temperature),
            ..MaterialState::default()
        }
    }

    /// Energy stored in a node of volume `volume` with `stress` and `state` that the stress
    /// update has not booked as plastic work (`plastic_work`, J): the elastic strain energy
    /// ([`Elasticity::energy_density`]) for the linear equation of state; for
    /// Mie–Grüneisen the internal energy `rho0 e V0` less the plastic work.
    pub fn stored_energy(
        &self,
        stress: &DMat3,
        state: &MaterialState,
        volume: f64,
        plastic_work: f64,
    ) -> f64 {
        if self.equation_of_state.from_state() {
            self.density * state.internal_energy * volume / state.relative_volume - plastic_work
        } else {
            self.elasticity().energy_density(stress) * volume
        }
    }

    /// `C : eps` ([`Elasticity::stress`]): the bilinear form of the elastic moduli.
    pub fn elastic_stress(&self, eps: DMat3) -> DMat3 {
        self.elasticity().stress(eps)
    }

    /// Objective elastic update over `dt` ([`Elasticity::update`]).
    pub fn elastic_update(&self, stress: &DMat3, w: DMat3, d: DMat3, dt: f64) -> DMat3 {
        self.elasticity().update(stress, w, d, dt)
    }

    /// Flow stress `K(ep)` of the hardening law ([`Hardening::flow_stress`]).
    pub fn flow_stress(&self, eps_p: f64) -> f64 {
        self.hardening.flow_stress(self.yield_stress, eps_p)
    }

    /// Hardening modulus `K'(ep)` ([`Hardening::modulus`]).
    pub fn hardening_modulus(&self, eps_p: f64) -> f64 {
        self.hardening.modulus(self.yield_stress, eps_p)
    }
}

impl Material {
    /// Check every constant's range (its finiteness is the scenario's check, over every
    /// number [`crate::fields::floats`] finds): density, Young's modulus and yield stress (`A`) `> 0`, Poisson's
    /// ratio in `(-1, 0.5)`, hardening parameters `>= 0` (Johnson–Cook `n <= 1`), `C >= 0`,
    /// `epsdot_0 > 0`, `c_p > 0`, `0 <= beta <= 1`, `m > 0`, `T_room < T_melt`, `c0 > 0`,
    /// `s >= 0`.
    pub fn check(&self) -> Result<(), MaterialProblem> {
        let problem = |field: &str, message: String| {
            Err(MaterialProblem {
                field: field.to_string(),
                message,
            })
        };
        let positive = |field: &str, x: f64, what: &str| {
            if x > 0.0 {
                Ok(())
            } else {
                problem(field, format!("{what} must be > 0, got {x}"))
            }
        };
        let non_negative = |field: &str, x: f64, what: &str| {
            if x >= 0.0 {
                Ok(())
            } else {
                problem(field, format!("{what} must be >= 0, got {x}"))
            }
        };
        positive("density", self.density, "density")?;
        positive("youngs_modulus", self.youngs_modulus, "Young's modulus")?;
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return problem(
                "poisson_ratio",
                format!(
                    "Poisson's ratio must lie in the open interval (-1, 0.5), got {}",
                    self.poisson_ratio
                ),
            );
        }
        positive("yield_stress", self.yield_stress, "yield stress")?;
        match self.hardening {
            Hardening::Perfect => {}
            Hardening::Linear { modulus } => {
                non_negative("hardening.modulus", modulus, "hardening modulus")?
            }
            Hardening::Power { a, n } => {
                non_negative("hardening.a", a, "power-law coefficient a")?;
                non_negative("hardening.n", n, "power-law exponent n")?;
            }
            Hardening::JohnsonCook { b, n } => {
                non_negative("hardening.b", b, "Johnson-Cook hardening coefficient B")?;
                if !(0.0..=1.0).contains(&n) {
                    return problem(
                        "hardening.n",
                        format!("Johnson-Cook hardening exponent n must lie in [0, 1], got {n}"),
                    );
                }
            }
        }
        if let Some(r) = self.strain_rate {
            non_negative("strain_rate.c", r.c, "strain-rate coefficient C")?;
            positive(
                "strain_rate.reference_rate",
                r.reference_rate,
                "reference strain rate",
            )?;
        }
        if let Some(t) = self.thermal {
            positive("thermal.specific_heat", t.specific_heat, "specific heat")?;
            if !(0.0..=1.0).contains(&t.taylor_quinney) {
                return problem(
                    "thermal.taylor_quinney",
                    format!(
                        "the Taylor-Quinney coefficient must lie in [0, 1], got {}",
                        t.taylor_quinney
                    ),
                );
            }
            positive(
                "thermal.room_temperature",
                t.room_temperature,
                "room temperature",
            )?;
            if t.melt_temperature <= t.room_temperature {
                return problem(
                    "thermal.melt_temperature",
                    format!(
                        "the melting temperature ({}) must be above the room temperature ({})",
                        t.melt_temperature, t.room_temperature
                    ),
                );
            }
            positive(
                "thermal.softening_exponent",
                t.softening_exponent,
                "thermal-softening exponent m",
            )?;
        }
        if let EquationOfState::MieGruneisen { c0, s, .. } = self.equation_of_state {
            positive("equation_of_state.c0", c0, "bulk sound speed c0")?;
            non_negative("equation_of_state.s", s, "Hugoniot slope s")?;
        }
        Ok(())
    }
}
