//! Isotropic hardening laws of J2 plasticity: the flow stress `K(ep)` and its slope.

use serde::{Deserialize, Serialize};

/// Isotropic hardening law: the flow stress `K(ep)` as a function of the equivalent plastic
/// strain `ep`, from the initial yield stress `sigma_Y`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Hardening {
    /// Elastic–perfectly plastic: `K(ep) = sigma_Y`.
    Perfect,
    /// Linear: `K(ep) = sigma_Y + modulus * ep`.
    Linear {
        /// Plastic hardening modulus (Pa).
        modulus: f64,
    },
    /// Power law `K(ep) = sigma_Y (1 + a ep)^n` (Chen, Hillman & Chi 2017, eq. 138).
    Power {
        /// Coefficient `a` (dimensionless).
        a: f64,
        /// Exponent `n` (dimensionless).
        n: f64,
    },
    /// The strain-hardening term of Johnson & Cook (1983): `K(ep) = A + B ep^n` with
    /// `A = sigma_Y`. The rate and temperature factors of their flow stress are the
    /// material's [`super::StrainRate`] and [`super::Thermal`].
    JohnsonCook {
        /// Hardening coefficient `B` (Pa).
        b: f64,
        /// Hardening exponent `n` (dimensionless, `0 <= n <= 1`).
        n: f64,
    },
}

impl Hardening {
    /// Flow stress `K(ep)` from the initial yield stress `yield_stress`.
    pub fn flow_stress(&self, yield_stress: f64, eps_p: f64) -> f64 {
        let sy = yield_stress;
        match *self {
            Hardening::Perfect => sy,
            Hardening::Linear { modulus } => sy + modulus * eps_p,
            Hardening::Power { a, n } => sy * (1.0 + a * eps_p).powf(n),
            Hardening::JohnsonCook { b, n } => sy + b * eps_p.powf(n),
        }
    }

    /// Hardening modulus `K'(ep) = dK/dep`, the analytic derivative of
    /// [`Self::flow_stress`]: `0` (perfect), `modulus` (linear),
    /// `sigma_Y a n (1 + a ep)^(n-1)` (power law), `B n ep^(n-1)` (Johnson–Cook; infinite at
    /// `ep = 0` for `n < 1`, which the bracketed return map tolerates).
    pub fn modulus(&self, yield_stress: f64, eps_p: f64) -> f64 {
        match *self {
            Hardening::Perfect => 0.0,
            Hardening::Linear { modulus } => modulus,
            Hardening::Power { a, n } => yield_stress * a * n * (1.0 + a * eps_p).powf(n - 1.0),
            Hardening::JohnsonCook { b, n } if b == 0.0 || n == 0.0 => 0.0,
            Hardening::JohnsonCook { b, n } => b * n * eps_p.powf(n - 1.0),
        }
    }
}
