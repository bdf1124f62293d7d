//! Stabilisation stresses of NSNI and MSNNI from stress points: the material evaluated at
//! two points of the expanded strain field per stabilisation direction.
//!
//! The stabilised schemes add to the strain energy of node `L` the term
//! `sum_k W_Lk eps^s_Lk : C : eps^s_Lk / 2` ([`super::GradientOperator::second`]): for NSNI
//! `eps^s_k` is the strain gradient along `k` and `W_k = M_k`, the cell's second moment
//! (Hillman & Chen 2016, eqs. 60–64 of Chen, Hillman & Chi 2017); for MSNNI it is the
//! half-cells' strain deviation and `W_k = beta V / 3` (Puso, Chen, Zywicz & Elmer 2008).
//! In linear elasticity the conjugate stabilisation stress is `sigma^s_k = C : eps^s_k`.
//!
//! For an elastic–plastic material the stabilisation stress is the variation of the stress
//! field over the cell, and the material itself gives it: two stress points per direction
//! `k`, one on each side of the node at the reach `r` of [`super::stabilisation_reach`],
//! carry their own stress and plastic state and are driven by the expanded rate of
//! deformation `L_L ± r L^s_k` (the node's velocity gradient plus or minus `r` times the
//! stabilisation gradient, spin included); then
//!
//! ```text
//! sigma^s_k = (sigma_{+k} - sigma_{-k}) / (2 r).
//! ```
//!
//! For NSNI `r` is the cell's radius of gyration `s / sqrt(12)`, so that the pair is the
//! two-point rule with the cell's second moment `M_k = V r^2`; for MSNNI `r = 1` and the
//! pair is the two half-cells (their deviations are `± eps^s_k`). Below yield each point
//! follows `C` and `sigma^s_k` is exactly the linear form's `C : eps^s_k`. In plastic flow
//! each point returns to its own yield surface, so the stabilisation stress is the stress
//! variation a finer quadrature of the same cell would see: in a smooth flow it stays of
//! the order of the flow stress's variation over the cell, and the work done on it is of
//! second order in `r / (length of the flow's gradients)` (`tests/material_point.rs`),
//! where a linearised stabilisation stress (the node's tangent applied to `eps^s_k` and
//! held to the flow stress) dissipates at first order and stiffens the plastic foot of a
//! Taylor bar (docs/decisions.md).

use glam::DMat3;

use crate::material::{Material, MaterialError, MaterialState};

/// The state of one stress point: Cauchy stress (Pa) and material state.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StressPoint {
    /// Cauchy stress (Pa), symmetric.
    pub stress: DMat3,
    /// Its material state.
    pub state: MaterialState,
}

/// The six stress points of one node: `[k][0]` at `+r e_k`, `[k][1]` at `-r e_k`.
pub type NodeStressPoints = [[StressPoint; 2]; 3];

/// The stabilisation stresses `sigma^s_k = (sigma_{+k} - sigma_{-k}) / (2 r)` of a node's
/// stress points at reach `reach`.
pub fn stabilisation_stresses(points: &NodeStressPoints, reach: f64) -> [DMat3; 3] {
    let half = 0.5 / reach;
    points.map(|[plus, minus]| (plus.stress - minus.stress) * half)
}

/// Advance a node's stress points over `dt` with the node's velocity gradient `l` and its
/// stabilisation gradients `ls` (`L^s_k = sum_I v_I (x) S_I e_k`) at reach `reach`, each
/// point by the material's own update ([`Material::update_stress`]) with `l ± reach ls_k`;
/// returns the new stabilisation stresses ([`stabilisation_stresses`]), or the first
/// stress point's material failure.
#[inline]
pub fn advance(
    material: &Material,
    points: &mut NodeStressPoints,
    l: DMat3,
    ls: [DMat3; 3],
    reach: f64,
    dt: f64,
) -> Result<[DMat3; 3], MaterialError> {
    for (pair, lk) in points.iter_mut().zip(ls) {
        let [plus, minus] = pair;
        material.update_stress(&mut plus.stress, &mut plus.state, l + reach * lk, dt)?;
        material.update_stress(&mut minus.stress, &mut minus.state, l - reach * lk, dt)?;
    }
    Ok(stabilisation_stresses(points, reach))
}
