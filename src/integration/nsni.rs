//! Naturally stabilised nodal integration (NSNI; Hillman & Chen 2015; seed eqs. 60–64): the
//! strain about node `L` is expanded to first order, `eps(x) ≈ eps(x_L) + (x - x_L)_k
//! eps_,k(x_L)`, and integrated over the nodal cell. For a cell centred on the node the
//! first moments vanish, leaving
//!
//! ```text
//! a(v, u) = sum_L [ eps_L(v) : C : eps_L(u) V_L + sum_k eps_,k(v) : C : eps_,k(u) M_Lk ],
//! M_Lk = int_{Omega_L} (x_k - x_Lk)^2 dOmega = V_L s_L^2 / 12
//! ```
//!
//! for the cubic cell of edge `s_L = V_L^(1/3)` used by SNNI.
//!
//! **Gradients.** The nodal strain uses the direct gradient at the node, as DNI does
//! (Hillman & Chen's NSNI is built on DNI; the VC correction then applies to it). The strain
//! gradient uses implicit-gradient RK functions with a quadratic basis evaluated at the node
//! ([`shape::implicit_gradients_at`], seed eq. 35): `eps_,k = sym sum_I u_I (x)
//! Psi_I^{∇∇}(x_L) e_k`, so no second derivative of the moment matrix or the kernel is
//! formed. The second-derivative functions give zero for every linear field, so the
//! stabilisation does not disturb the patch test.
//!
//! The implicit first derivatives of the same quadratic fit would spare the direct gradient,
//! but used for the nodal strain they make the explicit step unstable at the foot of the
//! Taylor bar at CFL 0.5 (measured: the coarse bar fails at step 211 with the
//! stabilisation switched off, while the direct gradient runs), so the direct gradient is
//! kept.

use glam::DVec3;

use crate::kernel::Kernel;
use crate::shape::{self, Hessian, Separations, SingularMoment};

/// Direct gradients `grad Psi_I(x_L)` (to `gradients`) and implicit second derivatives
/// `Psi_I^{∇∇}(x_L)` (to `second`) for the nodes `row` of node `L` at `x_node`; `values` is
/// scratch.
#[allow(clippy::too_many_arguments)]
pub fn node_gradients(
    x_node: DVec3,
    row: &[u32],
    positions: &[DVec3],
    kernel: &Kernel,
    separations: &mut Separations,
    values: &mut Vec<f64>,
    gradients: &mut [DVec3],
    second: &mut [Hessian],
) -> Result<(), SingularMoment> {
    separations.fill(x_node, row, positions);
    values.resize(separations.padded_len(), 0.0);
    // The implicit first derivatives are written to `gradients` and then replaced by the
    // direct ones.
    shape::implicit_gradients_at(x_node, separations, kernel, gradients, second)?;
    shape::values_and_gradients_at(x_node, separations, kernel, values, gradients)
}

/// Second moments `M_Lk = V_L s_L^2 / 12` of the cubic nodal cell of volume `volume`.
pub fn weights(volume: f64) -> DVec3 {
    DVec3::splat(volume * volume.cbrt().powi(2) / 12.0)
}
