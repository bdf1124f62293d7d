//! Nodal integration: the gradient operator `B_I(x_L)` at each integration node `L`
//! (Chen, Hillman & Chi 2017, §"Nodal integration").
//!
//! Every scheme produces, for each node `L` and each neighbour `I` in row `L` of the
//! neighbour list, a vector `grad^Psi_I(x_L)` stored aligned with the CSR indices
//! ([`GradientOperator::trial`]). It gives the velocity gradient
//! `L_L = sum_I v_I (x) grad^Psi_I(x_L)` and, unless the test functions are corrected
//! ([`vc`]), also the internal force `f_I = sum_L B_I(x_L)^T sigma_L V_L` (Chen et al. 2017,
//! eq. 55 and the discrete equilibrium equation).
//!
//! - [`dni`]: direct nodal integration, the direct gradient at the node.
//! - [`snni`]: stabilised non-conforming nodal integration, the gradient smoothed over a
//!   cubic nodal cell of the node's current volume.
//! - [`nsni`]: naturally stabilised nodal integration, the SNNI gradient plus an
//!   implicit-gradient strain-gradient term weighted by the second moments of the nodal
//!   cell.
//! - [`msnni`]: modified SNNI, the SNNI gradient plus a penalty on the difference to
//!   half-cell gradients.
//! - [`vc`]: the variationally consistent correction of the test-function gradients, for
//!   any of the above (`VcSnni`, `VcNsni`, `VcMsnni`).
//!
//! The stabilised schemes add a second operator ([`GradientOperator::second`]): per pair a
//! symmetric matrix `S_I(x_L)` whose columns `S_I e_k` give stabilisation strain rates
//! `D^s_Lk = sym sum_I v_I (x) S_I(x_L) e_k` with weights `W_Lk` ([`stabilisation_weights`]),
//! so that the strain energy gains `sum_L sum_k W_Lk eps^s_Lk : C : eps^s_Lk / 2` and the
//! internal force `sum_L sum_k W_Lk sigma^s_Lk S_I(x_L) e_k`.

pub mod dni;
pub mod msnni;
pub mod nsni;
pub mod snni;
pub mod stress_points;
pub mod vc;

use glam::{DMat3, DVec3, DVec4};
use rayon::prelude::*;

use crate::kernel::Kernel;
use crate::neighbours::{split_rows_mut, NeighbourList};
use crate::particles::{Body, Particles};
use crate::scatter::{Scatter, TASKS};
use crate::shape::{Hessian, Separations, SingularMoment};

use serde::{Deserialize, Serialize};
pub use vc::BoundaryFacets;

use crate::shape::UnresolvedBasis;

/// Nodal integration scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum IntegrationKind {
    /// Direct nodal integration.
    Dni,
    /// Stabilised non-conforming (smoothed) nodal integration.
    Snni,
    /// Naturally stabilised nodal integration: the nodal strain plus an implicit-gradient
    /// strain-gradient term weighted by the second moments of the nodal cell.
    Nsni,
    /// Modified SNNI: the nodal smoothed strain plus a penalty, factor
    /// [`Discretisation::beta`](crate::scenario::Discretisation::beta), on its difference to
    /// sub-cell smoothed strains.
    Msnni,
    /// SNNI with variationally consistent test-function gradients.
    VcSnni,
    /// NSNI with variationally consistent test-function gradients.
    VcNsni,
    /// MSNNI with variationally consistent test-function gradients.
    VcMsnni,
}

/// Shape functions could not be built for one node's integration point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeFailure {
    /// Global index of the integration node.
    pub node: usize,
    /// What went wrong at which point.
    pub cause: SingularMoment,
}

impl IntegrationKind {
    /// The scheme without the variationally consistent correction.
    pub fn base(self) -> IntegrationKind {
        match self {
            IntegrationKind::VcSnni => IntegrationKind::Snni,
            IntegrationKind::VcNsni => IntegrationKind::Nsni,
            IntegrationKind::VcMsnni => IntegrationKind::Msnni,
            other => other,
        }
    }

    /// Whether the test-function gradients are corrected ([`vc`]).
    pub fn variationally_consistent(self) -> bool {
        self.base() != self
    }

    /// Whether the scheme has a stabilisation term ([`GradientOperator::second`]).
    pub fn stabilised(self) -> bool {
        matches!(self.base(), IntegrationKind::Nsni | IntegrationKind::Msnni)
    }
}

/// Stabilisation weights `W_Lk` of a node of current volume `volume` (zero for schemes
/// without stabilisation): the cell's second moments for NSNI, `beta V_L / 3` for MSNNI.
pub fn stabilisation_weights(kind: IntegrationKind, volume: f64, beta: f64) -> DVec3 {
    match kind.base() {
        IntegrationKind::Nsni => nsni::weights(volume),
        IntegrationKind::Msnni => msnni::weights(volume, beta),
        _ => DVec3::ZERO,
    }
}

/// How far from the node the stress differs by one unit of a stabilisation stress
/// `sigma^s_k` of a node of current volume `volume`: `sigma_L + reach sigma^s_k` is a stress
/// the cell holds away from its node, where [`stress_points`] puts its stress points. For
/// NSNI `sigma^s_k` is the stress gradient along `k` and the reach the cell's radius of
/// gyration `s_L / sqrt(12)` (so that the weight is `M_Lk = V_L reach^2`); for MSNNI it is
/// already the half-cells' stress deviation, reach 1. Zero for schemes without
/// stabilisation.
pub fn stabilisation_reach(kind: IntegrationKind, volume: f64) -> f64 {
    match kind.base() {
        IntegrationKind::Nsni => nsni::reach(volume),
        IntegrationKind::Msnni => 1.0,
        _ => 0.0,
    }
}

/// Largest stiffening a node's stabilisation may add to the stable step
/// ([`GradientOperator::stiffening`]). A regular lattice node under NSNI sits at 1.36–1.41
/// (coarse Taylor bar, t = 0); where a distorted neighbourhood at the bar's foot makes the
/// quadratic fit, and with it the strain-gradient operator, much stiffer, the node's
/// stabilisation weight is scaled down to this cap. Uncapped, a few such nodes would cut
/// the step of the whole bar several-fold; the cap changes its radius and height by a few
/// tenths of a per cent at most.
pub const MAX_STIFFENING: f64 = 1.5;

/// Neighbour search radius that a scheme needs so that row `L` holds every node whose
/// support (radius `kernel_radius`) covers any of `L`'s evaluation points; `cell` is the
/// nodal-cell edge `V_L^(1/3)` (or the largest one, for a whole body). The cell faces of
/// SNNI, NSNI and MSNNI, and the boundary points of the VC correction, lie half a cell from
/// the node; MSNNI's edge midpoints `s / sqrt(2)` from it.
pub fn search_radius(kind: IntegrationKind, kernel_radius: f64, cell: f64) -> f64 {
    match kind.base() {
        IntegrationKind::Dni => kernel_radius,
        IntegrationKind::Msnni => msnni::search_radius(kernel_radius, cell),
        _ => snni::search_radius(kernel_radius, cell),
    }
}

/// `S e_k` for a symmetric matrix stored in [`Hessian`] order.
#[inline(always)]
pub fn hessian_column(s: &Hessian, k: usize) -> DVec3 {
    match k {
        0 => DVec3::new(s[0], s[3], s[5]),
        1 => DVec3::new(s[3], s[1], s[4]),
        _ => DVec3::new(s[5], s[4], s[2]),
    }
}

/// `sum_I v_I (x) g_I` over one row.
#[inline(always)]
pub fn row_gradient(row: &[u32], gradients: &[DVec3], velocity: &[DVec3]) -> DMat3 {
    let mut l = DMat3::ZERO;
    for (&j, g) in row.iter().zip(gradients) {
        let v = velocity[j as usize];
        l += DMat3::from_cols(v * g.x, v * g.y, v * g.z);
    }
    l
}

/// `sum_I v_I (x) S_I e_k` over one row, for `k = 0, 1, 2`.
#[inline(always)]
pub fn row_stabilisation_gradients(
    row: &[u32],
    second: &[Hessian],
    velocity: &[DVec3],
) -> [DMat3; 3] {
    let mut l = [DMat3::ZERO; 3];
    for (&j, s) in row.iter().zip(second) {
        let v = velocity[j as usize];
        for (k, lk) in l.iter_mut().enumerate() {
            let g = hessian_column(s, k);
            *lk += DMat3::from_cols(v * g.x, v * g.y, v * g.z);
        }
    }
    l
}

/// How the nodes are spread over ranks ([`crate::solver::Domain`]): which local
/// nodes count as this rank's, and for the VC correction the source chunks of its two sums
/// and the ghosts' `xi`. A single process's [`crate::solver::Domain`] owns every node, cuts
/// evenly and has no ghosts.
pub trait Spread: Sync {
    /// Whether this rank owns local node `node` (the nodes that count in its totals).
    fn owns(&self, node: usize) -> bool;
    /// The bounds of the [`TASKS`] source chunks of a sum over `n` local nodes
    /// ([`crate::scatter::Scatter::add`]).
    fn node_chunks(&self, n: usize) -> [usize; TASKS + 1];
    /// The same over the `n` local boundary points.
    fn facet_chunks(&self, n: usize) -> [usize; TASKS + 1];
    /// Give every ghost node its owner's `xi` (collective on ranks).
    fn share(&mut self, xi: &mut [DVec3]);
    /// Whether `failed` holds on any rank (collective on ranks): a build that failed on one
    /// rank stops on every rank before the exchange of `xi`, which the failed rank would
    /// never enter.
    fn any_failed(&self, failed: bool) -> bool;
}

/// The gradient operators of one step, aligned with the neighbour rows, and the scratch
/// that builds them (kept from step to step).
#[derive(Clone, Debug, Default)]
pub struct GradientOperator {
    /// Trial gradients `grad^Psi_I(x_L)`: they give the velocity gradient.
    pub trial: Vec<DVec3>,
    /// Corrected test gradients `grad^Psi_I(x_L) + xi_I phi_I(x_L)` ([`vc`]); empty unless
    /// the scheme is variationally consistent.
    pub test: Vec<DVec3>,
    /// Stabilisation operators `S_I(x_L)`; empty unless the scheme is stabilised.
    pub second: Vec<Hessian>,
    /// Boundary integrals `b_I = sum_B Psi_I(x_B) n_B A_B` per node ([`vc`]); empty unless
    /// the scheme is variationally consistent.
    pub boundary_integral: Vec<DVec3>,
    /// Per node, how much the stabilisation stiffens it: `sqrt(1 + sum_k (s_L W_Lk / V_L)
    /// sum_I |S_I e_k|^2 / sum_I |grad^Psi_I|^2)`, the ratio of the two terms' contributions
    /// to a Rayleigh quotient of a mode concentrated on the row, used to shorten the stable
    /// step ([`crate::solver::Simulation::stable_time_step`]); at most [`MAX_STIFFENING`];
    /// empty unless stabilised.
    pub stiffening: Vec<f64>,
    /// Per node factor `s_L` on the stabilisation weights: 1, or less where the stiffening
    /// would exceed [`MAX_STIFFENING`]; empty unless stabilised.
    pub stabilisation_scale: Vec<f64>,
    /// Nodes of the last build whose cell had a point on the constant basis
    /// ([`UnresolvedBasis::ConstantBasis`]), of those this rank owns ([`Spread::owns`]).
    pub constant_basis_nodes: usize,
    facet_values: Vec<f64>,
    facet_offsets: Vec<usize>,
    boundary_scatter: Scatter<DVec3>,
    moment_scatter: Scatter<DVec4>,
    moments: Vec<DVec4>,
    xi: Vec<DVec3>,
    /// The kernel `phi_I(x_L)` of each pair of the rows, aligned with [`Self::trial`]; the
    /// VC correction reads it twice (moments, test rows). Empty unless corrected.
    kernel_values: Vec<f64>,
}

impl GradientOperator {
    /// The gradients that the internal force uses: [`Self::test`] if corrected, else
    /// [`Self::trial`].
    pub fn test_gradients(&self) -> &[DVec3] {
        if self.test.is_empty() {
            &self.trial
        } else {
            &self.test
        }
    }

    /// Build the operators of scheme `kind` (MSNNI factor `beta`) for every node, aligned
    /// with `neighbours.indices`, with `unresolved` where the neighbours do not resolve the
    /// linear basis; `facets` are the boundary points of the VC correction, its nodes spread
    /// as `spread` says. `positions` are
    /// those of every node the rows index: the particles' own, followed by any ghosts'
    /// ([`crate::solver::Halo`]).
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        kind: IntegrationKind,
        beta: f64,
        unresolved: UnresolvedBasis,
        particles: &Particles,
        positions: &[DVec3],
        bodies: &[Body],
        neighbours: &NeighbourList,
        facets: &BoundaryFacets,
        spread: &mut dyn Spread,
    ) -> Result<(), ShapeFailure> {
        let built = node_operators(
            kind,
            beta,
            unresolved,
            particles,
            positions,
            bodies,
            neighbours,
            &mut self.trial,
            &mut self.second,
            &mut self.stiffening,
            &*spread,
        );
        if kind.variationally_consistent() && spread.any_failed(built.is_err()) {
            return built.map(|_| ());
        }
        self.constant_basis_nodes = built?;
        if kind.stabilised() {
            self.stabilisation_scale.clear();
            self.stabilisation_scale
                .extend(self.stiffening.iter_mut().map(|f| {
                    if *f > MAX_STIFFENING {
                        let scale = (MAX_STIFFENING.powi(2) - 1.0) / (*f * *f - 1.0);
                        *f = MAX_STIFFENING;
                        scale
                    } else {
                        1.0
                    }
                }));
        } else {
            self.stiffening.clear();
        }
        if kind.variationally_consistent() {
            vc::correct(
                self, unresolved, particles, bodies, neighbours, facets, spread,
            )?;
        } else {
            self.test.clear();
            self.boundary_integral.clear();
        }
        Ok(())
    }
}

/// How much a node's stabilisation stiffens it, `sqrt(1 + sum_k w_k sum_I |S_I e_k|^2 /
/// sum_I |grad^Psi_I|^2)` ([`GradientOperator::stiffening`], before the cap) from its row of
/// trial gradients and stabilisation operators and the weights `w_k = W_Lk / V_L`.
fn node_stiffening(gradients: &[DVec3], second: &[Hessian], w: DVec3) -> f64 {
    let main: f64 = gradients.iter().map(|g| g.length_squared()).sum();
    let stab: f64 = second
        .iter()
        .map(|h| {
            (0..3)
                .map(|k| w[k] * hessian_column(h, k).length_squared())
                .sum::<f64>()
        })
        .sum();
    if main > 0.0 {
        (1.0 + stab / main).sqrt()
    } else {
        1.0
    }
}

/// What one node's operator is built from: the node's position and current volume, its row
/// of neighbours, all positions, and its body's kernel.
#[derive(Clone, Copy, Debug)]
pub struct NodeOperands<'a> {
    /// Position of the integration node `x_L` (m).
    pub x: DVec3,
    /// Its current volume `V_L` (m³).
    pub volume: f64,
    /// Its row of neighbours (global indices into `positions`).
    pub row: &'a [u32],
    /// All node positions (m).
    pub positions: &'a [DVec3],
    /// Its body's kernel.
    pub kernel: &'a Kernel,
}

/// The signature of [`node_operator`] and of its builds for wider vectors.
type NodeOperator = unsafe fn(
    IntegrationKind,
    UnresolvedBasis,
    &NodeOperands,
    &mut Separations,
    &mut Vec<f64>,
    &mut [DVec3],
    Option<&mut [Hessian]>,
) -> Result<bool, SingularMoment>;

/// One node's trial gradients (to `gradients`) and, for the stabilised schemes, its
/// stabilisation operator (to `second`), by the scheme's base; `separations` and `scratch`
/// are scratch. Returns whether a point of the node fell back to the constant basis.
#[inline(always)]
fn node_operator(
    kind: IntegrationKind,
    unresolved: UnresolvedBasis,
    node: &NodeOperands,
    separations: &mut Separations,
    scratch: &mut Vec<f64>,
    gradients: &mut [DVec3],
    second: Option<&mut [Hessian]>,
) -> Result<bool, SingularMoment> {
    match (kind.base(), second) {
        (IntegrationKind::Dni, _) => {
            dni::node_gradients(node, separations, scratch, gradients).map(|()| false)
        }
        (IntegrationKind::Nsni, Some(second)) => {
            nsni::node_gradients(node, unresolved, separations, scratch, gradients, second)
        }
        (_, second) => {
            snni::node_gradients(node, unresolved, separations, scratch, gradients, second)
        }
    }
}

/// [`node_operator`] compiled for AVX2 and FMA: the shape-function loops, written in
/// lanes of [`crate::shape::LANES`], then run four doubles to an instruction instead of two.
/// The results are bitwise the same: rustc never fuses a multiply and an add, nor reorders
/// a sum, so only the width of the instructions changes (checked by
/// `wider_builds_match_the_baseline_bitwise`).
///
/// # Safety
///
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn node_operator_avx2(
    kind: IntegrationKind,
    unresolved: UnresolvedBasis,
    node: &NodeOperands,
    separations: &mut Separations,
    scratch: &mut Vec<f64>,
    gradients: &mut [DVec3],
    second: Option<&mut [Hessian]>,
) -> Result<bool, SingularMoment> {
    node_operator(
        kind,
        unresolved,
        node,
        separations,
        scratch,
        gradients,
        second,
    )
}

/// [`node_operator`] compiled for AVX-512 (F and VL) as well: a lane chunk of eight doubles
/// is one register, and the 32 vector registers hold the moment matrix's ten partial sums
/// with the chunk's separations and kernel values, where the AVX2 build's 16 spill them to
/// the stack. Bitwise the same results, as for [`node_operator_avx2`].
///
/// # Safety
///
/// The CPU must have AVX-512 F and VL, AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn node_operator_avx512(
    kind: IntegrationKind,
    unresolved: UnresolvedBasis,
    node: &NodeOperands,
    separations: &mut Separations,
    scratch: &mut Vec<f64>,
    gradients: &mut [DVec3],
    second: Option<&mut [Hessian]>,
) -> Result<bool, SingularMoment> {
    node_operator(
        kind,
        unresolved,
        node,
        separations,
        scratch,
        gradients,
        second,
    )
}

/// The wider builds of [`node_operator`] this CPU can run, widest first.
#[cfg(target_arch = "x86_64")]
fn wider_node_operators() -> Vec<NodeOperator> {
    use std::arch::is_x86_feature_detected as has;
    let mut builds = Vec::new();
    if has!("avx2") && has!("fma") {
        if has!("avx512f") && has!("avx512vl") {
            builds.push(node_operator_avx512 as NodeOperator);
        }
        builds.push(node_operator_avx2 as NodeOperator);
    }
    builds
}

/// The build of [`node_operator`] for the CPU this runs on (chosen once).
fn node_operator_for_this_cpu() -> NodeOperator {
    static BUILD: std::sync::OnceLock<NodeOperator> = std::sync::OnceLock::new();
    *BUILD.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        if let Some(&widest) = wider_node_operators().first() {
            return widest;
        }
        node_operator
    })
}

/// The uncorrected trial gradients (and, for the stabilised schemes, the stabilisation
/// operators and each node's [`node_stiffening`], formed while its row is in cache) of every
/// node (MSNNI factor `beta`); returns the number of nodes with a point on the constant
/// basis that `spread` owns.
#[allow(clippy::too_many_arguments)]
fn node_operators(
    kind: IntegrationKind,
    beta: f64,
    unresolved: UnresolvedBasis,
    particles: &Particles,
    positions: &[DVec3],
    bodies: &[Body],
    neighbours: &NeighbourList,
    gradients: &mut Vec<DVec3>,
    second: &mut Vec<Hessian>,
    stiffening: &mut Vec<f64>,
    spread: &dyn Spread,
) -> Result<usize, ShapeFailure> {
    // Every node operator writes the whole of its rows, so the arrays are resized, not
    // cleared (zeroing them every step would be wasted work).
    gradients.resize(neighbours.pairs(), DVec3::ZERO);
    if kind.stabilised() {
        second.resize(neighbours.pairs(), [0.0; 6]);
    } else {
        second.clear();
    }
    // One slot per node; the uncapped stiffening of a stabilised scheme's node, else 1.
    stiffening.clear();
    stiffening.resize(particles.len(), 1.0);
    let node_operator = node_operator_for_this_cpu();
    let build = |(scratch, separations): &mut (Vec<f64>, Separations),
                 node: usize,
                 row_gradients: &mut [DVec3],
                 row_second: Option<&mut [Hessian]>,
                 stiffening: &mut f64| {
        let body = &bodies[particles.body[node] as usize];
        let row = neighbours.row(node);
        if row.is_empty() {
            // A rigid body's node: no approximation of its own.
            return Ok(0);
        }
        let operands = NodeOperands {
            x: particles.position[node],
            volume: particles.volume[node],
            row,
            positions,
            kernel: &body.kernel,
        };
        let mut row_second = row_second;
        // SAFETY: `node_operator_for_this_cpu` returns a wider build only where the CPU has
        // its features; the baseline build is safe to call anywhere.
        let result = unsafe {
            node_operator(
                kind,
                unresolved,
                &operands,
                separations,
                scratch,
                row_gradients,
                row_second.as_deref_mut(),
            )
        };
        if let Some(row_second) = row_second {
            let weights = stabilisation_weights(kind, operands.volume, beta);
            *stiffening = node_stiffening(row_gradients, row_second, weights / operands.volume);
        }
        result
            .map(|constant| usize::from(constant && spread.owns(node)))
            .map_err(|cause| ShapeFailure { node, cause })
    };
    let scratch = || (Vec::new(), Separations::default());
    let rows = split_rows_mut(gradients, &neighbours.offsets);
    if kind.stabilised() {
        rows.into_par_iter()
            .zip(split_rows_mut(second, &neighbours.offsets))
            .zip(stiffening.par_iter_mut())
            .enumerate()
            .map_init(scratch, |buffers, (node, ((g, h), f))| {
                build(buffers, node, g, Some(h), f)
            })
            .try_reduce(|| 0, |a, b| Ok(a + b))
    } else {
        rows.into_par_iter()
            .zip(stiffening.par_iter_mut())
            .enumerate()
            .map_init(scratch, |buffers, (node, (g, f))| {
                build(buffers, node, g, None, f)
            })
            .try_reduce(|| 0, |a, b| Ok(a + b))
    }
}

/// The discrete strain energy `a(u, u) / 2` of a displacement field `u` under the linear
/// elastic moduli of each body, node by node (Chen et al. 2017, eq. 55 and §"Nodal
/// integration"; for the stabilised schemes including the stabilisation term): node `L`
/// contributes `V_L eps_L : C : eps_L / 2 + sum_k W_Lk eps^s_Lk : C : eps^s_Lk / 2`, with
/// `eps_L = sym sum_I u_I (x) grad^Psi_I(x_L)` and `eps^s_Lk = sym sum_I u_I (x) S_I e_k`.
/// This is the quadratic form the internal force derives from, for checking which
/// displacement patterns a scheme sees.
pub fn nodal_strain_energies(
    kind: IntegrationKind,
    beta: f64,
    operator: &GradientOperator,
    particles: &Particles,
    bodies: &[Body],
    neighbours: &NeighbourList,
    displacement: &[DVec3],
) -> Vec<f64> {
    let density = |material: &crate::material::Material, l: DMat3| {
        let eps = 0.5 * (l + l.transpose());
        let tr = eps.x_axis.x + eps.y_axis.y + eps.z_axis.z;
        let sq: f64 = eps.to_cols_array().iter().map(|e| e * e).sum();
        0.5 * material.lame_lambda() * tr * tr + material.shear_modulus() * sq
    };
    (0..particles.len())
        .into_par_iter()
        .map(|node| {
            let material = &bodies[particles.body[node] as usize].material;
            let row = neighbours.row(node);
            let range = neighbours.row_range(node);
            let volume = particles.volume[node];
            let l = row_gradient(row, &operator.trial[range.clone()], displacement);
            let mut energy = volume * density(material, l);
            if kind.stabilised() {
                let w =
                    stabilisation_weights(kind, volume, beta) * operator.stabilisation_scale[node];
                let ls = row_stabilisation_gradients(row, &operator.second[range], displacement);
                for k in 0..3 {
                    energy += w[k] * density(material, ls[k]);
                }
            }
            energy
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::parse_str;
    use crate::solver::Simulation;

    /// The AVX2 and AVX-512 builds of [`node_operator`] give bitwise the baseline build's
    /// gradients and stabilisation operators, for every base scheme, at every node of a
    /// jittered block (boundary nodes included). It fails if a wider build reorders or fuses
    /// arithmetic, or if any build leaves an entry of the row unwritten. On a CPU without
    /// AVX2 and FMA there is nothing to compare.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wider_builds_match_the_baseline_bitwise() {
        let wider = wider_node_operators();
        if wider.is_empty() {
            println!("no AVX2 and FMA on this CPU: only the baseline build runs");
            return;
        }
        let text = r#"Scenario(
            name: "cloud", end_time: 1e-6, cfl: 0.5, output_interval: 1e-6,
            discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: Nsni),
            bodies: [(name: "block", shape: Box(min: (0.0, 0.0, 0.0), max: (0.008, 0.007, 0.006)),
                      spacing: 0.001,
                      material: (density: 2700.0, youngs_modulus: 70e9, poisson_ratio: 0.3,
                                 yield_stress: 3e8, hardening: Perfect))],
        )"#;
        let mut sim = Simulation::new(&parse_str(text, "cloud", &[]).expect("valid"));
        let mut seed = 7u64;
        let mut jitter = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4e-3
        };
        for x in &mut sim.particles.position {
            *x += DVec3::new(jitter(), jitter(), jitter());
        }
        sim.rebuild_neighbours();
        let (p, list, kernel) = (&sim.particles, sim.neighbours(), &sim.bodies[0].kernel);
        let bits = |g: &[DVec3], s: &[Hessian]| -> Vec<u64> {
            g.iter()
                .flat_map(|g| g.to_array())
                .chain(s.iter().flatten().copied())
                .map(f64::to_bits)
                .collect()
        };
        for kind in [
            IntegrationKind::Dni,
            IntegrationKind::Snni,
            IntegrationKind::Nsni,
            IntegrationKind::Msnni,
        ] {
            for node in 0..p.len() {
                let operands = NodeOperands {
                    x: p.position[node],
                    volume: p.volume[node],
                    row: list.row(node),
                    positions: &p.position,
                    kernel,
                };
                let build = |operator: NodeOperator| {
                    let n = operands.row.len();
                    // NaN first: every build must write its whole row, as `node_operators`
                    // relies on (it does not clear the arrays from step to step).
                    let (mut g, mut s) = (vec![DVec3::NAN; n], vec![[f64::NAN; 6]; n]);
                    let second = kind.stabilised().then_some(&mut s[..]);
                    // SAFETY: `wider_node_operators` lists only builds this CPU runs.
                    let result = unsafe {
                        operator(
                            kind,
                            UnresolvedBasis::Refuse,
                            &operands,
                            &mut Separations::default(),
                            &mut Vec::new(),
                            &mut g,
                            second,
                        )
                    };
                    let result = result.expect("the cloud resolves the basis");
                    assert!(
                        g.iter().all(|g| g.is_finite())
                            && !(kind.stabilised() && s.iter().flatten().any(|x| x.is_nan())),
                        "{kind:?}, node {node}: an entry of the row was left unwritten"
                    );
                    (result, bits(&g, &s))
                };
                let baseline = build(node_operator);
                for (i, &wider) in wider.iter().enumerate() {
                    assert_eq!(baseline, build(wider), "{kind:?}, node {node}, build {i}");
                }
            }
        }
    }
}
