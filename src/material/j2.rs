//! J2 (von Mises) plasticity with isotropic hardening: the radial return of the stress
//! update.
//!
//! The plastic flow is associative, `D^p = dep/dt (3/2) s / q` (`s = dev(sigma)`,
//! `q = sqrt(3/2 s:s)`), and yielding follows the von Mises criterion `q <= K(ep)` with the
//! body's hardening law ([`super::Hardening`]).
//!
//! # Return mapping
//!
//! After rotation, an elastic trial stress is formed with the increment
//! `dt (lambda tr(D) I + 2 G D)` and, if it lies outside the yield surface, it is projected
//! back by the radial return algorithm (Simo & Hughes, *Computational Inelasticity*,
//! Box 3.2 for linear and Box 3.3 / §3.3.2 for nonlinear isotropic hardening): the
//! consistency condition
//!
//! ```text
//! f(dep) = q_trial - 3 G dep - K(ep + dep) = 0
//! ```
//!
//! is solved for the plastic-strain increment `dep` by a bracketed (safeguarded) Newton
//! iteration, and the trial deviator is scaled by `K(ep + dep) / q_trial`.
//!
//! # Rate, temperature, equation of state and damage
//!
//! With the Johnson–Cook factors ([`super::johnson_cook`]) the flow stress is
//! `Y(dep) = K(ep + dep) R(dep / dt) Theta(T(dep))`, with the step's plastic strain rate and
//! the temperature after its adiabatic heating, `T(dep) = T_n + beta (q_trial - 3 G dep) dep
//! / (rho c_p)` (at the root `q_trial - 3 G dep = Y`, so this is the heat of the step's
//! plastic work `Y dep`, and the step's own heating softens it). The consistency condition
//! `q_trial - 3 G dep - Y(dep) = 0` is solved by the same safeguarded Newton iteration, its
//! slope `-3G - (K' R Theta + K R'/dt Theta + K R Theta' T')`; its bracket is
//! `[0, q_trial / (3G)]`, where `T = T_n` again and `f = -Y < 0`. Without those factors
//! `R = Theta = 1` exactly and the iteration is the isotropic-hardening one above.
//!
//! With a Mie–Grüneisen equation of state ([`super::eos`]) the pressure comes from the
//! node's compression and internal energy instead of the elastic trial; with Johnson–Cook
//! damage ([`super::damage`]) the damage grows by `dep / eps_f` and a failed node keeps only
//! a compressive pressure.

use glam::{DMat3, DVec3};

use super::damage::FAILED;
use super::tensor::{deviatoric, double_dot, pressure, trace};
use super::{Material, MaterialError, MaterialState, StrainRate, StressUpdate};

/// Relative tolerance on the consistency residual: `|f| <= CONSISTENCY_TOL * sigma_Y`.
const CONSISTENCY_TOL: f64 = 1e-12;
/// Number of iterations after which the return mapping stops trying Newton steps and only
/// bisects its bracket.
const MAX_NEWTON_ITER: usize = 50;
/// Cap on the total number of return-mapping iterations (Newton plus bisection); 200
/// bisections exhaust the resolution of `f64` on any bracket, so reaching it without
/// either the tolerance or a collapsed bracket is a [`MaterialError::NoConvergence`].
const MAX_ITER: usize = 200;

impl Material {
    /// Advance the Cauchy stress and the material state over `dt` with velocity gradient
    /// `l` (objective rate + radial return).
    ///
    /// 1. `D = sym(l)`, `W = skew(l)`; rotate `sigma <- R sigma R^T` with the Hughes–Winget
    ///    rotation `R = (I - dt/2 W)^-1 (I + dt/2 W)` ([`super::hughes_winget_rotation`]).
    /// 2. Elastic trial: `sigma_tr = sigma + dt (lambda tr(D) I + 2 G D)`.
    /// 3. Radial return (Simo & Hughes, *Computational Inelasticity*, Box 3.2/3.3): if
    ///    `q_tr > Y(0)`, solve `q_tr - 3 G dep - Y(dep) = 0` and set
    ///    `s = s_tr Y(dep) / q_tr`, `ep <- ep + dep`; the pressure is the trial's (linear
    ///    equation of state) or the equation of state's.
    /// 4. Adiabatic heating, damage and the failed node's stress (module docs).
    ///
    /// The returned `plastic_work_density = Y dep` equals `sigma_{n+1} : dEps_p` for the
    /// radial return, since `dEps_p = dep (3/2) s_{n+1} / q_{n+1}` and `q_{n+1} = Y`.
    /// Error: the return map not converging within its iteration cap.
    pub fn update_stress(
        &self,
        stress: &mut DMat3,
        state: &mut MaterialState,
        l: DMat3,
        dt: f64,
    ) -> Result<StressUpdate, MaterialError> {
        let d = 0.5 * (l + l.transpose());
        let w = 0.5 * (l - l.transpose());
        let j_old = state.relative_volume;
        let j_new = if self.tracks_volume() {
            j_old * (dt * trace(&d)).exp()
        } else {
            j_old
        };
        let p_old = if self.equation_of_state.from_state() {
            pressure(stress)
        } else {
            0.0
        };
        let trial = self.elastic_update(stress, w, d, dt);
        state.relative_volume = j_new;

        if state.damage >= FAILED {
            let p = self.new_pressure(&trial, state, j_old, j_new, p_old, 0.0);
            *stress = failed_stress(p);
            state.plastic_strain_rate = 0.0;
            return Ok(StressUpdate::default());
        }

        let s_trial = deviatoric(&trial);
        let q_trial = (1.5 * double_dot(&s_trial, &s_trial)).sqrt();
        let rho = self.density / j_new;
        let y_elastic = self.yield_function(state, 0.0, dt, q_trial, rho);
        let (s_new, dep, y_new) = if q_trial <= y_elastic {
            (s_trial, 0.0, q_trial)
        } else {
            let dep = self.solve_consistency(q_trial, y_elastic, state, dt, rho)?;
            let y_new = self.yield_function(state, dep, dt, q_trial, rho);
            ((y_new / q_trial) * s_trial, dep, y_new)
        };
        let work = y_new * dep;
        if let Some(thermal) = self.thermal {
            state.temperature += thermal.heating(work, rho);
        }
        // The deviatoric work of the step per unit initial volume, with the mid-step
        // deviator (the rotated old one is the trial's less its elastic increment).
        let w_dev = if self.equation_of_state.from_state() {
            let d_dev = deviatoric(&d);
            let s_old = s_trial - (2.0 * self.shear_modulus() * dt) * d_dev;
            0.5 * (j_old + j_new) * 0.5 * double_dot(&(s_old + s_new), &d_dev) * dt
        } else {
            0.0
        };
        let p = self.new_pressure(&trial, state, j_old, j_new, p_old, w_dev);
        state.eps_p += dep;
        state.plastic_strain_rate = if dt > 0.0 { dep / dt } else { 0.0 };
        if let (Some(damage), true) = (self.damage, dep > 0.0) {
            let reference = self.strain_rate.map_or(1.0, |r| r.reference_rate);
            let eps_f = damage.fracture_strain(
                -p / y_new,
                StrainRate::normalised(reference, state.plastic_strain_rate),
                self.thermal
                    .map_or(0.0, |t| t.homologous(state.temperature)),
            );
            state.damage = (state.damage + dep / eps_f).min(FAILED);
        }
        *stress = if state.damage >= FAILED {
            failed_stress(p)
        } else if dep == 0.0 && !self.equation_of_state.from_state() {
            trial
        } else {
            s_new - DMat3::from_diagonal(DVec3::splat(p))
        };
        Ok(StressUpdate {
            plastic_work_density: work,
            delta_eps_p: dep,
        })
    }

    /// Whether the material reads the relative volume `J` (for the current density of its
    /// adiabatic heating, or the compression of its Mie–Grüneisen pressure); the others
    /// leave it at 1.
    fn tracks_volume(&self) -> bool {
        self.thermal.is_some() || self.equation_of_state.from_state()
    }

    /// The pressure after the step: the elastic trial's for the linear equation of state;
    /// otherwise the equation of state's at the new relative volume, with the internal
    /// energy advanced by the deviatoric work `w_dev` (per unit initial volume) and the
    /// pressure work ([`super::EquationOfState::advance`]), written to `state`.
    fn new_pressure(
        &self,
        trial: &DMat3,
        state: &mut MaterialState,
        j_old: f64,
        j_new: f64,
        p_old: f64,
        w_dev: f64,
    ) -> f64 {
        let e_old = self.density * state.internal_energy;
        match self
            .equation_of_state
            .advance(self.density, j_old, j_new, p_old, e_old, w_dev)
        {
            None => pressure(trial),
            Some((p, e)) => {
                state.internal_energy = e / self.density;
                p
            }
        }
    }

    /// The flow stress `Y(dep) = K(ep + dep) R(dep / dt) Theta(T(dep))` after a plastic
    /// increment `dep` over `dt` from `state` (module docs); `R = Theta = 1` without the
    /// Johnson–Cook factors.
    fn yield_function(
        &self,
        state: &MaterialState,
        dep: f64,
        dt: f64,
        q_trial: f64,
        rho: f64,
    ) -> f64 {
        let r = self.rate_factor(dep, dt).0;
        let theta = self.thermal_factor(state, dep, q_trial, rho).0;
        self.flow_stress(state.eps_p + dep) * r * theta
    }

    /// `dY / d dep` of [`Self::yield_function`]: `K' R Theta + K R' Theta + K R Theta'`.
    fn yield_slope(&self, state: &MaterialState, dep: f64, dt: f64, q_trial: f64, rho: f64) -> f64 {
        let ep = state.eps_p + dep;
        let (k, dk) = (self.flow_stress(ep), self.hardening_modulus(ep));
        let (r, dr) = self.rate_factor(dep, dt);
        let (theta, dtheta) = self.thermal_factor(state, dep, q_trial, rho);
        dk * r * theta + k * dr * theta + k * r * dtheta
    }

    /// `(R, dR / d dep)`: the Johnson–Cook rate factor at the step's plastic strain rate
    /// `dep / dt`; `(1, 0)` without a rate term or before any plastic flow.
    fn rate_factor(&self, dep: f64, dt: f64) -> (f64, f64) {
        match self.strain_rate {
            Some(rate) if dep > 0.0 => {
                let epsdot = dep / dt;
                (rate.factor(epsdot), rate.slope(epsdot) / dt)
            }
            _ => (1.0, 0.0),
        }
    }

    /// `(Theta, dTheta / d dep)`: the thermal softening at the temperature after the step's
    /// heating, `T(dep) = T_n + beta (q_trial - 3 G dep) dep / (rho c_p)` (module docs);
    /// `(1, 0)` without a thermal model.
    fn thermal_factor(
        &self,
        state: &MaterialState,
        dep: f64,
        q_trial: f64,
        rho: f64,
    ) -> (f64, f64) {
        let Some(thermal) = self.thermal else {
            return (1.0, 0.0);
        };
        let g3 = 3.0 * self.shear_modulus();
        let t = state.temperature + thermal.heating((q_trial - g3 * dep) * dep, rho);
        let dt_ddep = thermal.heating(q_trial - 2.0 * g3 * dep, rho);
        (thermal.factor(t), thermal.slope(t) * dt_ddep)
    }

    /// Solve the radial-return consistency condition
    /// `f(dep) = q_trial - 3 G dep - Y(dep) = 0` for `dep > 0`, given `f(0) > 0`
    /// (`y_elastic = Y(0)`).
    ///
    /// Newton iteration with the analytic slope, started from the perfectly plastic guess
    /// `dep_0 = (q_trial - Y(0)) / (3G)` and safeguarded by a bracket `[lo, hi]` with
    /// `f(lo) > 0 > f(hi)`: any Newton iterate leaving the bracket is replaced by bisection,
    /// and after [`MAX_NEWTON_ITER`] iterations only bisection is used. For hardening laws
    /// without rate or temperature `f(dep_0) = Y(0) - Y(dep_0) <= 0`, so `[0, dep_0]`
    /// brackets the root; otherwise `[dep_0, q_trial / (3G)]` does, because there
    /// `f = -Y < 0`.
    fn solve_consistency(
        &self,
        q_trial: f64,
        y_elastic: f64,
        state: &MaterialState,
        dt: f64,
        rho: f64,
    ) -> Result<f64, MaterialError> {
        let g3 = 3.0 * self.shear_modulus();
        let residual =
            |dep: f64| q_trial - g3 * dep - self.yield_function(state, dep, dt, q_trial, rho);
        let tol = CONSISTENCY_TOL * self.yield_stress;

        let mut dep = (q_trial - y_elastic) / g3;
        let mut f = residual(dep);
        let (mut lo, mut hi) = if f <= 0.0 {
            (0.0, dep)
        } else {
            (dep, q_trial / g3)
        };
        for iter in 0..MAX_ITER {
            if f.abs() <= tol {
                return Ok(dep);
            }
            if f > 0.0 {
                lo = dep;
            } else {
                hi = dep;
            }
            if hi - lo <= f64::EPSILON * hi {
                return Ok(dep);
            }
            let slope = -g3 - self.yield_slope(state, dep, dt, q_trial, rho);
            let newton = dep - f / slope;
            dep = if iter < MAX_NEWTON_ITER && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            f = residual(dep);
        }
        Err(MaterialError::NoConvergence {
            iterations: MAX_ITER,
            residual: f,
        })
    }
}

/// The stress of a failed node: its pressure in compression only, no deviator.
fn failed_stress(p: f64) -> DMat3 {
    DMat3::from_diagonal(DVec3::splat(-p.max(0.0)))
}
