//! Modified stabilised nodal integration (MSNNI; Puso, Chen, Zywicz & Elmer 2008; seed eqs.
//! 57–59): the nodal smoothed strain `eps~_L` of SNNI plus a penalty on its difference to
//! smoothed strains of sub-cells `Omega_L^k` of the nodal cell,
//!
//! ```text
//! a(v, u) = sum_L [ eps~_L(v) : C : eps~_L(u) V_L
//!                 + beta sum_k (eps~_L^k - eps~_L)(v) : C : (eps~_L^k - eps~_L)(u) V_L^k ] .
//! ```
//!
//! With `beta = 1` and `eps~_L` the volume average of the sub-cell strains, this is exactly
//! the strain energy integrated sub-cell by sub-cell; `beta = 0` is SNNI.
//!
//! **Sub-cells.** The cubic nodal cell of edge `s` (see [`super::snni`]) is halved along each
//! axis `k`, giving the two half-cells `Omega_L^{k±}` (volume `V_L / 2`); the three halvings
//! are averaged, so each of the six half-cells weighs `V_L / 6`. A half-cell's smoothed
//! gradient uses the same one-point-per-face rule as the cell, with the node itself as the
//! quadrature point of the cut face and the full faces' centres for the lateral half-faces,
//! so it differs from the cell's gradient only along `k`:
//! `grad~^{k±} Psi_I - grad~ Psi_I = ± c_Ik e_k`, with the second difference
//! `c_Ik = [Psi_I(x_L + s/2 e_k) + Psi_I(x_L - s/2 e_k) - 2 Psi_I(x_L)] / s`.
//! Both halves give the same energy, so the penalty is
//! `beta sum_k (V_L / 3) dEps_k : C : dEps_k` with `dEps_k = sym(sum_I u_I (x) c_Ik e_k)`.
//! It needs one shape-function evaluation more than SNNI (the node itself), it vanishes for
//! every linear field (so the patch test is unaffected), and it penalises the
//! two-spacing (checkerboard) modes whose central differences across the cell vanish.

use glam::DVec3;

/// Stabilisation weights `beta V_L / 3` per axis for a node of volume `volume`.
pub fn weights(volume: f64, beta: f64) -> DVec3 {
    DVec3::splat(beta * volume / 3.0)
}
