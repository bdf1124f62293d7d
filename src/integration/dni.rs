//! Direct nodal integration (DNI): the strain and the internal force are evaluated with the
//! direct shape-function gradient at the node itself (Beissel & Belytschko 1996; seed
//! §"Nodal integration"). Cheap, but it under-integrates: oscillatory zero-energy modes are
//! not controlled.

use glam::DVec3;

use crate::kernel::Kernel;
use crate::shape::{self, Separations, SingularMoment};

/// `grad Psi_I(x_L)` for the nodes `row` of node `L` at `x_node`, written to `gradients`;
/// `separations` and `values` are scratch.
#[inline(always)]
pub fn node_gradients(
    x_node: DVec3,
    row: &[u32],
    positions: &[DVec3],
    kernel: &Kernel,
    separations: &mut Separations,
    values: &mut Vec<f64>,
    gradients: &mut [DVec3],
) -> Result<(), SingularMoment> {
    separations.fill(x_node, row, positions);
    values.resize(separations.padded_len(), 0.0);
    shape::values_and_gradients_at(x_node, separations, kernel, values, gradients)
}
