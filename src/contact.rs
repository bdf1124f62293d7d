//! Kernel contact between bodies with a friction-like plasticity layer (Chen, Hillman & Chi
//! 2017, §"Kernel Contact Algorithms", §"Friction-Like Plasticity Model", eqs. 125–137; Guan
//! et al. 2011, Chi et al. 2015).
//!
//! No contact surface is defined in advance. Each body's RK approximation uses its own nodes
//! only ([`crate::neighbours`] rows are per body), so bodies never glue together; where the
//! kernel supports of nodes of different bodies overlap, this stage adds the interaction
//! that a kernel approximation spanning both bodies would carry, and keeps only its
//! compressive, Coulomb-bounded part:
//!
//! 1. **Contact pairs** `(I, J)`, `I` and `J` in different bodies (not both rigid), closer
//!    than the pair's kernel radius `a_IJ = (a_A + a_B) / 2`, so that the pair kernel
//!    `W_IJ = phi_{a_IJ}(x_I - x_J) / int phi_{a_IJ} dV` (normalised to unit integral, as an
//!    interpolation across the interface needs) is symmetric.
//!    The pairs are filtered by distance, each step, from candidate rows that a cell-list
//!    search ([`crate::neighbours::cells`]) gives with a radius enlarged by a skin, and
//!    that are kept until some node has moved far enough for a pair to cross it (a Verlet
//!    list, as for the neighbour lists, [`crate::neighbours::VerletSearch`]); the rows are
//!    those of a fresh search, in the same order.
//! 2. **Contact normal.** Between deformable bodies, from a level set (Chi et al. 2015): the
//!    RK interpolant of body id, with the constant basis (the Shepard interpolant, whose
//!    values stay in [0, 1]), `phi_A(x) = sum_K W_A(x - x_K) c_K / sum_K W_A(x - x_K)`,
//!    `c_K = 1` for the nodes of `I`'s body `A` and 0 for the others, summed over all nodes
//!    within `a_A` of `x_I`. The interface is `phi_A = 1/2`; the outward normal of `A` at
//!    `I` is `n_I = -grad phi_A / |grad phi_A|`. Where a rigid body takes part its surface is
//!    known, and its shape's normal is used instead ([`geometry::outward_normal`], in the
//!    body's current pose): at a node of the rigid body, the normal at the mean position of
//!    its contact neighbours; at a node whose nearest contact neighbour is on a rigid body,
//!    minus that body's normal at the node. The level set treats void as neither body, so
//!    its normal tilts towards the void at a body's edges (by tens of degrees at a block's
//!    rim); with the normal-only layer of step 4 that tilt becomes a tangential push, which
//!    would speed up a frictionless block sliding on a rigid plate.
//! 3. **Contact strain rate** (Chen et al. 2017, eq. 135): the inter-body part of the kernel
//!    velocity gradient, `L^c_I = sum_J V_J (v_J - v_I) (x) grad_I W_IJ`, `D^c = sym L^c`.
//! 4. **Trial contact stress** in the contact frame of `n_I`, `sigma^c = -p n (x) n + n (x)
//!    tau + tau (x) n`: a normal pressure `p` and a tangential traction `tau` (`tau . n =
//!    0`), the stress of a layer whose traction on the interface is `-p n + tau`. (An
//!    isotropic `-p 1` would not do: its in-plane part pushes the rim of a footprint outward
//!    where `p` falls off, a radial traction that a frictionless wall must not exert, and it
//!    widens the Taylor bar's foot on the kernel-contact wall beyond the kinematic plane's;
//!    docs/decisions.md, "Kept: a normal-only contact layer with the rigid body's shape
//!    normal".) The layer has the moduli `K`, `G` of `I`'s body, and at a node of
//!    a rigid body (which has no moduli of its own that mean anything) those of the
//!    deformable body it touches times [`ContactSettings::rigid_layer_stiffness`]. The pressure
//!    follows the penetration measured by the kernel overlap
//!    `psi_I = sum_{J in other bodies} V_J phi_a(x_I - x_J) / int phi_a dV` (`a` the radius
//!    of `I`'s kernel), the fraction of `I`'s normalised kernel that other bodies fill:
//!    `p = K (psi_I - psi*)^+`, with `psi*` its value at a node of the first lattice layer
//!    of `A` when the other body's lattice fills the half-space beyond, cell face touching
//!    cell face ([`touching_overlap`]). Bodies at rest side by side as generated carry no
//!    contact stress, and a node pressed `delta` deeper sees `p ≈ K delta |d psi / d delta|`,
//!    a layer about one support thick. (The level set's own value `1 - phi_A` is not used
//!    for this: near `A`'s edges and in thin bodies `A`'s own kernel weight is short, which
//!    reads as overlap and throws a thin block off its plate.) The traction is integrated in
//!    rate form from the contact strain rate, `tau <- P_n tau + dt 2G (D^c n - (n . D^c n)
//!    n)`, `P_n` the projection onto the current tangent plane (so the stored traction
//!    follows the rotation of the interface). The normal part is not integrated in rate
//!    form (neither the full elastic update `lambda tr D 1 + 2G D` projected on the normal,
//!    nor a pressure from `tr D^c` alone): a rate form measures the overlap from where
//!    contact began, so a body sliding onto fresh nodes of another meets nodes whose
//!    reference is "no overlap", and a block sliding without friction on a plate is braked.
//! 5. **Friction-like return map** (eqs. 126–134): the normal stress is
//!    `sigma_nn = n . sigma^c n = -p`. The layer carries no tension: `p <= 0` releases it
//!    (`sigma^c = 0`). Otherwise the yield function `f = |tau| + mu sigma_nn` bounds the
//!    shear, `tau <- tau mu p / |tau|` when `f > 0` (elastic–perfectly-plastic slip), and
//!    the stress is rotated back to `-p n (x) n + n (x) tau + tau (x) n`.
//! 6. **Contact force** (eqs. 136–137), summed over the contact neighbours:
//!    `f_IJ = V_I V_J (sigma^c_I + sigma^c_J) grad_I W_IJ`, and only for pairs in
//!    compression, `r_IJ . (sigma^c_I + sigma^c_J) r_IJ < 0` (`r_IJ = x_I - x_J`). Then
//!    `f_JI = -f_IJ` bitwise (momentum is conserved to round-off) and
//!    `f_IJ . r_IJ = V_I V_J phi'_IJ / (a_IJ |r_IJ|) r_IJ . (sigma^c_I + sigma^c_J) r_IJ > 0`
//!    (`phi' < 0`): every pair pushes its nodes apart, none pulls.
//!
//! A node with no contact neighbour has no contact stress, and two rigid bodies do not
//! interact.
//!
//! 7. **Stiffness of the layer** for the stable step ([`KernelContact::frequency_squared`])
//!    and the stability analysis ([`KernelContact::linearised_force`]). About the current
//!    state, with the normals, the compressive pairs of step 6 and each node's stick or slip
//!    frozen, a displacement `u` of the deformable nodes changes their volumes by
//!    `d V_K = V_K theta_K` (`theta_K = tr grad u` at `K`, the body's own gradient; the
//!    volume update of the stress stage), the overlap by
//!    `d psi_I = sum_J [V_J grad phi_a(x_I - x_J) . (u_I - u_J) + phi_a(x_I - x_J) d V_J]
//!    / int phi_a dV`, the pressure by `K d psi_I` where `p > 0`, the traction by
//!    `2G (d^c n)_t` where the node sticks (`d^c = sym sum_J V_J (u_J - u_I) (x) grad_I W_IJ`,
//!    the rate form of step 4 over one step), and the pair force by
//!    `d f_IJ = V_I V_J [(d sigma^c_I + d sigma^c_J) grad W_IJ + (sigma^c_I + sigma^c_J)
//!    grad grad W_IJ (u_I - u_J)] + f_IJ (theta_I + theta_J)`. The volume term matters: at a
//!    rigid node the overlap counts the deformable body's volume, so its pressure follows
//!    that body's dilatation with a modulus of about `K psi`. That is a stiffness `K^c` with
//!    `d f = -K^c u`; by
//!    Gershgorin's theorem every eigenvalue of `M^-1 K^c` lies within
//!    `max_I sum_K |K^c_IK| / m_I`, and the row sums are bounded from the moduli and the sums
//!    of `|grad W|` along the rows (a rigid node's displacement is zero: a rigid body's
//!    motion as a whole, with the body's mass, is far slower).

use glam::{DMat3, DQuat, DVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geometry;
use crate::geometry::Shape;
use crate::kernel::Kernel;
use crate::neighbours::{largest_move, CellList, NeighbourList, SKIN_FRACTION};
use crate::particles::{Body, Particles};

/// Rows of candidates handled by one parallel task.
const ROWS_PER_TASK: usize = 256;

/// The scenario's `contact` section: settings of kernel contact.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSettings {
    /// The moduli of the contact layer at a rigid body's node, as a multiple of the bulk and
    /// shear moduli of the deformable body it touches (> 0). The default, 4, puts the
    /// Taylor bar's foot on the kernel-contact wall within 1 % of the kinematic plane
    /// (docs/decisions.md, "the Taylor bar's wall at four times the bar's moduli"); with 1
    /// the wall's side of the layer is as compliant as the bar and the foot spreads 1.4 %
    /// wider.
    #[serde(default = "default_rigid_layer_stiffness")]
    pub rigid_layer_stiffness: f64,
}

/// [`ContactSettings::rigid_layer_stiffness`]'s default.
fn default_rigid_layer_stiffness() -> f64 {
    4.0
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self {
            rigid_layer_stiffness: default_rigid_layer_stiffness(),
        }
    }
}

/// The tangent of a node's contact layer in the current state (module docs, step 7): the
/// pressure's modulus while the layer is in compression and the traction's `2G` while it
/// sticks, zero otherwise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct LayerTangent {
    /// `K` if `p > 0`, else 0 (Pa).
    bulk: f64,
    /// `2G` if the node sticks (`|tau| < mu p`), else 0 (Pa).
    shear: f64,
}

/// The state of kernel contact: contact rows, normals, contact stresses and forces.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct KernelContact {
    /// Coulomb coefficient of each pair of bodies, `friction[a * bodies + b]`.
    friction: Vec<f64>,
    /// Number of bodies.
    bodies: usize,
    /// Pair kernel of each pair of bodies and the reciprocal of its integral,
    /// `pair[a * bodies + b]`.
    pair: Vec<(Kernel, f64)>,
    /// Contact neighbours of each node (other bodies only; empty rows out of contact).
    pub rows: NeighbourList,
    /// Outward unit normal of a contact node's body from the level set (zero elsewhere).
    pub normal: Vec<DVec3>,
    /// Contact stress `sigma^c_I` (Pa), zero out of contact.
    pub stress: Vec<DMat3>,
    /// Contact force on each node (N).
    pub force: Vec<DVec3>,
    /// Force on the row node from each contact neighbour, aligned with [`Self::rows`] (N).
    pub pair_force: Vec<DVec3>,
    /// The kernel overlap `psi_I` of the other bodies at each contact node (zero elsewhere).
    pub overlap: Vec<f64>,
    /// The body of each contact node's nearest contact neighbour, whose pair with the node's
    /// own body sets the friction coefficient and `psi*` (the node's own body elsewhere).
    pub partner: Vec<u32>,
    /// `psi*` of each pair of bodies, [`touching_overlap`], `touching[a * bodies + b]`.
    touching: Vec<f64>,
    /// [`ContactSettings::rigid_layer_stiffness`].
    rigid_layer_stiffness: f64,
    /// Sum over the deformable nodes of the norms of the coefficients of `d psi_I` (module
    /// docs, step 7; 1/m), zero out of contact.
    overlap_slope: Vec<f64>,
    /// Each contact node's layer tangent.
    tangent: Vec<LayerTangent>,
    /// Sum over the deformable nodes of the norms of the coefficients of `(d^c n)_t` (1/m).
    traction_slope: Vec<f64>,
    /// Gershgorin bound of `omega^2` of the layer at each node (module docs, step 7; 1/s^2).
    frequency_squared: Vec<f64>,
    /// The dilatation slopes of the last [`Self::update`] at the candidates (zero elsewhere).
    dilatation_slope: Vec<f64>,
    /// Candidate nodes and rows of the search, kept with a skin.
    candidates: ContactCandidates,
}

/// The kernel overlap `psi*` at a node of body `A` (kernel `kernel`, whose integral is
/// `1 / inverse_integral`) in the first layer of a flat face, when body `B`'s cubic lattice
/// of step `h_b` fills the half-space beyond, its cells touching `A`'s (step `h_a`): `B`'s
/// nodes at `(i h_b, j h_b, (h_a + h_b) / 2 + k h_b)`, `k >= 0`, each of volume `h_b^3`.
pub fn touching_overlap(kernel: &Kernel, inverse_integral: f64, h_a: f64, h_b: f64) -> f64 {
    let n = (kernel.radius / h_b).ceil() as i64 + 1;
    let z0 = 0.5 * (h_a + h_b);
    let mut sum = 0.0;
    for k in 0..=n {
        for j in -n..=n {
            for i in -n..=n {
                let x = DVec3::new(i as f64 * h_b, j as f64 * h_b, z0 + k as f64 * h_b);
                sum += kernel.value(x);
            }
        }
    }
    sum * h_b.powi(3) * inverse_integral
}

/// The kernel of a pair of bodies, the kind of the first one's with the mean radius, and
/// the reciprocal of its integral ([`Kernel::integral`]).
fn pair_kernel(a: &Kernel, b: &Kernel) -> (Kernel, f64) {
    let kernel = Kernel::new(a.kind, 0.5 * (a.radius + b.radius));
    (kernel, 1.0 / kernel.integral())
}

/// Where a rigid body's shape is now: turned by `rotation` from the scenario's pose and
/// carried with its first node, so that a point `x` of the current configuration is the
/// point `X = X_0 + R^T (x - x_0)` of the shape as given (`x_0`, `X_0` the first node's
/// current and reference positions).
#[derive(Clone, Copy, Debug)]
struct RigidPose {
    rotation: DQuat,
    anchor: DVec3,
    reference_anchor: DVec3,
}

impl RigidPose {
    /// The pose of `body` with the rotation `rotation`, `None` for a deformable body.
    fn of(body: &Body, particles: &Particles, rotation: DQuat) -> Option<Self> {
        let first = body.nodes.start;
        (body.rigid() && !body.nodes.is_empty()).then(|| Self {
            rotation,
            anchor: particles.position[first],
            reference_anchor: particles.reference_position[first],
        })
    }

    /// The outward unit normal of `shape`, in this pose, at its surface point nearest to
    /// `x` ([`geometry::outward_normal`]).
    fn normal(&self, shape: &Shape, x: DVec3) -> DVec3 {
        let reference = self.reference_anchor + self.rotation.inverse() * (x - self.anchor);
        self.rotation * geometry::outward_normal(shape, reference)
    }
}

/// Axis-aligned bounding box of `points`.
fn bounding_box(points: &[DVec3]) -> (DVec3, DVec3) {
    points.par_iter().map(|&p| (p, p)).reduce(
        || (DVec3::INFINITY, DVec3::NEG_INFINITY),
        |a, b| (a.0.min(b.0), a.1.max(b.1)),
    )
}

/// The contact candidates and their candidate rows, kept from step to step with a Verlet
/// skin like the neighbour lists' ([`crate::neighbours::VerletSearch`]).
///
/// At a search the candidates are the nodes within `2 r_max + skin` of the bounding box of
/// another body they interact with (`r_max` the largest kernel radius, the skin
/// [`SKIN_FRACTION`]` r_max`). The row of each holds the candidates closer than
/// `r_max + skin`, by node index. A rigid body's node keeps only the other bodies' nodes:
/// its contact normal is its shape's, so it needs no level-set sums, only the overlap.
///
/// Since the search no pair distance, and no node's offset from a bounding box, has changed
/// by more than twice [`largest_move`] of all nodes (about their common translation: any
/// common translation leaves both unchanged). While that is below the skin, every node
/// within `2 r_max` of another interacting body's box is a candidate, and every pair closer
/// than `r_max` is in the candidate rows (for a rigid node, every such pair with another
/// body). So the contact rows, the overlaps and the level-set sums filtered from them by
/// distance are those of a search in the present configuration, term by term in the same
/// order, and the results are bitwise the same.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct ContactCandidates {
    /// Candidate nodes, ascending.
    nodes: Vec<u32>,
    /// Candidate rows (empty for the other nodes).
    rows: NeighbourList,
    /// Positions at the last search.
    reference: Vec<DVec3>,
    /// Largest kernel radius at the last search (m).
    r_max: f64,
    /// Searches done so far.
    searches: u64,
}

impl ContactCandidates {
    /// Search again (cell list) unless the candidates of the last search still cover the
    /// present configuration.
    fn update(
        &mut self,
        particles: &Particles,
        bodies: &[Body],
        r_max: f64,
        interacts: &(dyn Fn(usize, usize) -> bool + Sync),
    ) {
        let x = &particles.position;
        let covered = self.reference.len() == x.len()
            && self.r_max == r_max
            && 2.0 * largest_move(x, &self.reference) < SKIN_FRACTION * r_max;
        if covered {
            return;
        }
        // A cell-list search over the candidates.
        let n = x.len();
        let skin = SKIN_FRACTION * r_max;
        let margin = 2.0 * r_max + skin;
        let boxes: Vec<(DVec3, DVec3)> = bodies
            .iter()
            .map(|b| {
                let (lo, hi) = bounding_box(&x[b.nodes.clone()]);
                (lo - DVec3::splat(margin), hi + DVec3::splat(margin))
            })
            .collect();
        self.nodes = (0..n)
            .into_par_iter()
            .filter(|&i| {
                let a = particles.body[i] as usize;
                boxes.iter().enumerate().any(|(b, (lo, hi))| {
                    interacts(a, b) && x[i].cmpge(*lo).all() && x[i].cmple(*hi).all()
                })
            })
            .map(|i| i as u32)
            .collect();
        self.reference.clear();
        self.reference.extend_from_slice(x);
        self.r_max = r_max;
        if self.nodes.is_empty() {
            self.rows.assemble(n, &mut []);
            return;
        }
        self.searches += 1;
        let candidates = &self.nodes;
        let cells = CellList::new(x, candidates, r_max + skin);
        let mut rows: Vec<(usize, Vec<u32>, Vec<u32>)> = candidates
            .par_iter()
            .map(|&i| {
                let mut hits = Vec::new();
                cells.within(x[i as usize], r_max + skin, &mut hits);
                let a = particles.body[i as usize] as usize;
                if bodies[a].rigid() {
                    hits.retain(|&j| particles.body[j as usize] as usize != a);
                }
                hits.sort_unstable();
                (i as usize, vec![hits.len() as u32], hits)
            })
            .collect();
        self.rows.assemble(n, &mut rows);
    }
}

impl KernelContact {
    /// Contact candidate searches done so far (cell-list searches; in the other steps the
    /// candidates of the last one are reused, see the module docs).
    pub fn searches(&self) -> u64 {
        self.candidates.searches
    }

    /// Contact between `bodies` with the Coulomb coefficient `friction(a, b)` of each pair
    /// and the `settings` of the scenario.
    pub fn new(
        bodies: &[Body],
        friction: impl Fn(usize, usize) -> f64,
        settings: ContactSettings,
    ) -> Self {
        let n = bodies.len();
        Self {
            friction: (0..n * n).map(|k| friction(k / n, k % n)).collect(),
            bodies: n,
            pair: (0..n * n)
                .map(|k| pair_kernel(&bodies[k / n].kernel, &bodies[k % n].kernel))
                .collect(),
            touching: (0..n * n)
                .map(|k| {
                    let (a, b) = (&bodies[k / n], &bodies[k % n]);
                    let (_, inverse) = pair_kernel(&a.kernel, &a.kernel);
                    touching_overlap(&a.kernel, inverse, a.spacing, b.spacing)
                })
                .collect(),
            rigid_layer_stiffness: settings.rigid_layer_stiffness,
            ..Self::default()
        }
    }

    /// The layer's moduli `(K, G)` at a node of body `a` whose contact partner is body `b`
    /// (module docs, step 4).
    fn layer_moduli(&self, bodies: &[Body], a: usize, b: usize) -> (f64, f64) {
        let (material, scale) = if bodies[a].rigid() {
            (&bodies[b].material, self.rigid_layer_stiffness)
        } else {
            (&bodies[a].material, 1.0)
        };
        (
            scale * material.bulk_modulus(),
            scale * material.shear_modulus(),
        )
    }

    /// The Gershgorin bound of `omega^2` of the contact layer's stiffness at node `i`
    /// against its mass (module docs, step 7; 1/s^2), zero out of contact.
    pub fn frequency_squared(&self, i: usize) -> f64 {
        self.frequency_squared.get(i).copied().unwrap_or(0.0)
    }

    /// Coulomb coefficient of bodies `a` and `b`.
    pub fn friction(&self, a: usize, b: usize) -> f64 {
        self.friction[a * self.bodies + b]
    }

    /// Pair kernel of bodies `a` and `b` and the reciprocal of its integral.
    #[inline]
    fn pair(&self, a: usize, b: usize) -> (Kernel, f64) {
        self.pair[a * self.bodies + b]
    }

    /// Number of contact pairs (each counted from both sides).
    pub fn pairs(&self) -> usize {
        self.rows.pairs()
    }

    /// Contact pairs in node `i`'s row (0 before the first update).
    pub fn row_pairs(&self, i: usize) -> usize {
        self.rows.row_len(i)
    }

    /// Drop the candidates kept with their skin, so that the next update searches afresh:
    /// after the nodes have been renumbered ([`crate::solver::decomposition`]).
    pub fn forget_candidates(&mut self) {
        let searches = self.candidates.searches;
        self.candidates = ContactCandidates {
            searches,
            ..ContactCandidates::default()
        };
    }

    /// One contact stage over a step of `dt`: pairs and normals in the current
    /// configuration (`rotation[b]` the rotation of rigid body `b` from the scenario's
    /// pose), the contact stresses from the velocities `particles.velocity`, and the contact
    /// forces ([`Self::force`]).
    ///
    /// `dilatation_slope(K)` is the sum of the norms of the coefficients of `theta_K` in the
    /// displacements (`sum_L |grad Psi_L(x_K)|` for the body's own gradient, 0 at a rigid
    /// node), for the bound of step 7.
    pub fn update(
        &mut self,
        particles: &Particles,
        bodies: &[Body],
        rotation: &[DQuat],
        dt: f64,
        dilatation_slope: &(dyn Fn(usize) -> f64 + Sync),
    ) {
        let n = particles.len();
        self.search(particles, bodies, rotation, dilatation_slope);
        self.stress.resize(n, DMat3::ZERO);
        self.update_stress(particles, bodies, dt);
        self.forces(particles, bodies);
    }

    /// Contact rows and level-set normals. The candidates ([`ContactCandidates`]) include
    /// every node within twice the largest kernel radius of another interacting body's
    /// bounding box (so that every node within a kernel radius of a contact node is a
    /// candidate too); their candidate rows give, for each, its contact neighbours and the
    /// nodes of the level-set sums.
    fn search(
        &mut self,
        particles: &Particles,
        bodies: &[Body],
        rotation: &[DQuat],
        dilatation_slope: &(dyn Fn(usize) -> f64 + Sync),
    ) {
        let n = particles.len();
        let poses: Vec<Option<RigidPose>> = bodies
            .iter()
            .zip(rotation)
            .map(|(body, &r)| RigidPose::of(body, particles, r))
            .collect();
        let x = &particles.position;
        let r_max = bodies
            .iter()
            .map(|b| b.kernel.radius)
            .fold(0.0f64, f64::max);
        let interacts = |a: usize, b: usize| a != b && !(bodies[a].rigid() && bodies[b].rigid());
        self.candidates.update(particles, bodies, r_max, &interacts);
        let values: Vec<(u32, f64)> = self
            .candidates
            .nodes
            .par_iter()
            .map(|&k| (k, dilatation_slope(k as usize)))
            .collect();
        self.dilatation_slope.clear();
        self.dilatation_slope.resize(n, 0.0);
        for (k, value) in values {
            self.dilatation_slope[k as usize] = value;
        }
        self.normal.clear();
        self.normal.resize(n, DVec3::ZERO);
        self.overlap.clear();
        self.overlap.resize(n, 0.0);
        self.overlap_slope.clear();
        self.overlap_slope.resize(n, 0.0);
        self.partner.clear();
        self.partner.extend_from_slice(&particles.body);
        let this = &*self;
        let candidates = &this.candidates;
        type Chunk = (
            Vec<(usize, Vec<u32>, Vec<u32>)>,
            Vec<(usize, DVec3, f64, f64, u32)>,
        );
        let chunks: Vec<Chunk> = candidates
            .nodes
            .par_chunks(ROWS_PER_TASK)
            .map(|rows| {
                let mut out = Vec::new();
                let mut normals = Vec::new();
                for &i in rows {
                    let i = i as usize;
                    let a = particles.body[i] as usize;
                    // The contact row: the partners closer than the pair radius. A candidate
                    // without one is not in contact.
                    let mut row = Vec::new();
                    let mut nearest = (f64::INFINITY, DVec3::ZERO, a);
                    let mut partners = DVec3::ZERO;
                    for &j in candidates.rows.row(i) {
                        let j = j as usize;
                        let b = particles.body[j] as usize;
                        if !interacts(a, b) {
                            continue;
                        }
                        let r = x[i] - x[j];
                        let d = r.length();
                        if d < this.pair(a, b).0.radius {
                            row.push(j as u32);
                            partners += x[j];
                            if d < nearest.0 {
                                nearest = (d, -r, b);
                            }
                        }
                    }
                    if row.is_empty() {
                        continue;
                    }
                    // The level-set sums give the normal only between two deformable
                    // bodies; against a rigid one its shape does, and only the overlap,
                    // summed over the other bodies' nodes, is needed.
                    let level_set = poses[a].is_none() && poses[nearest.2].is_none();
                    let own = &bodies[a].kernel;
                    let own_norm = this.pair(a, a).1;
                    let mut overlap = 0.0;
                    let (mut overlap_gradient, mut overlap_free) = (DVec3::ZERO, 0.0);
                    let (mut w_sum, mut w_own) = (0.0, 0.0);
                    let (mut g_sum, mut g_own) = (DVec3::ZERO, DVec3::ZERO);
                    for &j in candidates.rows.row(i) {
                        let j = j as usize;
                        let b = particles.body[j] as usize;
                        if b == a && !level_set {
                            continue;
                        }
                        let r = x[i] - x[j];
                        if r.length() < own.radius {
                            let (w, g) = own.value_and_gradient(r);
                            w_sum += w;
                            g_sum += g;
                            if b == a {
                                w_own += w;
                                g_own += g;
                            } else {
                                let vj = particles.volume[j] * own_norm;
                                overlap += vj * w;
                                overlap_gradient += vj * g;
                                if !bodies[b].rigid() {
                                    overlap_free +=
                                        vj * (g.length() + w * this.dilatation_slope[j]);
                                }
                            }
                        }
                    }
                    let normal = if let Some(pose) = poses[a] {
                        let centre = partners / row.len() as f64;
                        pose.normal(&bodies[a].shape, centre)
                    } else if let Some(pose) = poses[nearest.2] {
                        -pose.normal(&bodies[nearest.2].shape, x[i])
                    } else {
                        let phi = w_own / w_sum;
                        let grad = (g_own - phi * g_sum) / w_sum;
                        // Away from a resolved interface (a lone node among the other
                        // body's), the level-set gradient can vanish: the nearest other node
                        // gives the direction then.
                        (-grad)
                            .try_normalize()
                            .unwrap_or_else(|| nearest.1.normalize())
                    };
                    let slope = if bodies[a].rigid() {
                        overlap_free
                    } else {
                        overlap_gradient.length() + overlap_free
                    };
                    normals.push((i, normal, overlap, slope, nearest.2 as u32));
                    out.push((i, vec![row.len() as u32], row));
                }
                (out, normals)
            })
            .collect();
        let mut rows = Vec::new();
        for (out, normals) in chunks {
            for (i, normal, overlap, slope, partner) in normals {
                self.normal[i] = normal;
                self.partner[i] = partner;
                self.overlap[i] = overlap;
                self.overlap_slope[i] = slope;
            }
            rows.extend(out);
        }
        self.rows.assemble(n, &mut rows);
    }

    /// Steps 3–5 of the module docs: the contact strain rate, the trial contact stress and
    /// the friction-like return map, node by node; with each node's layer tangent and
    /// traction slope for step 7.
    fn update_stress(&mut self, particles: &Particles, bodies: &[Body], dt: f64) {
        let (rows, normals) = (&self.rows, &self.normal);
        let x = &particles.position;
        let v = &particles.velocity;
        let this = &*self;
        let states: Vec<(DMat3, LayerTangent, f64)> = (0..particles.len())
            .into_par_iter()
            .map(|i| {
                let row = rows.row(i);
                if row.is_empty() {
                    return (DMat3::ZERO, LayerTangent::default(), 0.0);
                }
                let a = particles.body[i] as usize;
                let mut l = DMat3::ZERO;
                let (mut g_sum, mut g_free) = (DVec3::ZERO, 0.0);
                for &j in row {
                    let j = j as usize;
                    let b = particles.body[j] as usize;
                    let r = x[i] - x[j];
                    let (kernel, norm) = this.pair(a, b);
                    let grad = kernel.gradient(r) * norm;
                    l += outer(particles.volume[j] * (v[j] - v[i]), grad);
                    let g = particles.volume[j] * grad;
                    g_sum += g;
                    if !bodies[b].rigid() {
                        g_free += g.length();
                    }
                }
                let traction_slope = if bodies[a].rigid() {
                    g_free
                } else {
                    g_sum.length() + g_free
                };
                let d = 0.5 * (l + l.transpose());
                let n = normals[i];
                let old = this.stress[i];
                let b = this.partner[i] as usize;
                let (bulk, shear) = this.layer_moduli(bodies, a, b);
                let p = bulk * (this.overlap[i] - this.touching[a * this.bodies + b]);
                let t_old = old * n;
                let dn = d * n;
                let tau = (t_old - t_old.dot(n) * n) + dt * 2.0 * shear * (dn - dn.dot(n) * n);
                let mu = this.friction(a, b);
                let tangent = LayerTangent {
                    bulk: if p > 0.0 { bulk } else { 0.0 },
                    shear: if p > 0.0 && tau.length() < mu * p {
                        2.0 * shear
                    } else {
                        0.0
                    },
                };
                (friction_return(p, tau, n, mu), tangent, traction_slope)
            })
            .collect();
        self.stress.clear();
        self.tangent.clear();
        self.traction_slope.clear();
        for (stress, tangent, slope) in states {
            self.stress.push(stress);
            self.tangent.push(tangent);
            self.traction_slope.push(slope);
        }
    }

    /// Step 6 of the module docs: the pair forces of the compressive pairs, gathered row by
    /// row (each pair is evaluated from both of its rows with the same operands, so the two
    /// forces are exact negatives); with the bound of step 7 on each node's `omega^2`.
    fn forces(&mut self, particles: &Particles, bodies: &[Body]) {
        let (pair, n_bodies) = (&self.pair, self.bodies);
        let rows = &self.rows;
        let x = &particles.position;
        let (stress, normal) = (&self.stress, &self.normal);
        let (tangent, overlap_slope, traction_slope) =
            (&self.tangent, &self.overlap_slope, &self.traction_slope);
        let dilatation = &self.dilatation_slope;
        // The rate at which node `j`'s layer stress changes with the displacements, per unit
        // of `|n_j . grad W|` (normal part) and of `|grad W|` (traction part).
        let slope = |j: usize| {
            (
                tangent[j].bulk * overlap_slope[j],
                tangent[j].shear * traction_slope[j],
            )
        };
        self.pair_force.clear();
        self.pair_force.resize(rows.pairs(), DVec3::ZERO);
        let pair_rows = crate::neighbours::split_rows_mut(&mut self.pair_force, &rows.offsets);
        let (force, frequency): (Vec<DVec3>, Vec<f64>) = pair_rows
            .into_par_iter()
            .enumerate()
            .map(|(i, forces)| {
                let a = particles.body[i] as usize;
                let mut total = DVec3::ZERO;
                // A rigid node has no frequency of its own: its row gives forces only.
                let bound = !bodies[a].rigid();
                let (mut g_sum, mut neighbours_rate) = (DVec3::ZERO, 0.0);
                let (mut geometric, mut volumetric) = (0.0, 0.0);
                let own_stress = layer_stress_bound(stress[i], normal[i]);
                for (&j, f) in rows.row(i).iter().zip(forces.iter_mut()) {
                    let j = j as usize;
                    let b = particles.body[j] as usize;
                    let (kernel, norm) = pair[a * n_bodies + b];
                    let r = x[i] - x[j];
                    let sigma = stress[i] + stress[j];
                    if r.dot(sigma * r) < 0.0 {
                        let vv = particles.volume[i] * particles.volume[j] * norm;
                        if !bound {
                            *f = vv * (sigma * kernel.gradient(r));
                            total += *f;
                            continue;
                        }
                        let (grad, curvature) = kernel.gradient_and_hessian_bound(r);
                        *f = vv * (sigma * grad);
                        total += *f;
                        let g = (particles.volume[j] * norm) * grad;
                        g_sum += g;
                        let (bulk, shear) = slope(j);
                        neighbours_rate += bulk * normal[j].dot(g).abs() + shear * g.length();
                        let theta_j = if bodies[b].rigid() {
                            0.0
                        } else {
                            dilatation[j]
                        };
                        volumetric += f.length() * (dilatation[i] + theta_j);
                        let free = if bodies[b].rigid() { 1.0 } else { 2.0 };
                        geometric += free
                            * (own_stress + layer_stress_bound(stress[j], normal[j]))
                            * particles.volume[j]
                            * norm
                            * curvature;
                    }
                }
                if !bound || rows.row(i).is_empty() {
                    return (total, 0.0);
                }
                let (bulk, shear) = slope(i);
                let own_rate = bulk * normal[i].dot(g_sum).abs() + shear * g_sum.length();
                let row_sum =
                    particles.volume[i] * (own_rate + neighbours_rate + geometric) + volumetric;
                (total, row_sum / particles.mass[i])
            })
            .unzip();
        self.force = force;
        self.frequency_squared = frequency;
    }

    /// The contact force `d f = -K^c u` of a displacement `u` of the nodes (zero at rigid
    /// nodes) about the current state: the linearisation of module docs, step 7, with the
    /// normals, the compressive pairs and each node's stick or slip of the last
    /// [`Self::update`] frozen.
    ///
    /// `theta` is the dilatation `tr grad u` at each node (zero at rigid nodes).
    pub fn linearised_force(
        &self,
        particles: &Particles,
        bodies: &[Body],
        u: &[DVec3],
        theta: &[f64],
    ) -> Vec<DVec3> {
        if self.rows.pairs() == 0 {
            return vec![DVec3::ZERO; particles.len()];
        }
        let x = &particles.position;
        let candidates = &self.candidates;
        let rows = &self.rows;
        // The layer stress's change at each contact node.
        let d_stress: Vec<DMat3> = (0..particles.len())
            .into_par_iter()
            .map(|i| {
                let row = rows.row(i);
                if row.is_empty() {
                    return DMat3::ZERO;
                }
                let a = particles.body[i] as usize;
                let tangent = self.tangent[i];
                let n = self.normal[i];
                let mut d_sigma = DMat3::ZERO;
                if tangent.bulk > 0.0 {
                    let own = &bodies[a].kernel;
                    let own_norm = self.pair(a, a).1;
                    let mut d_psi = 0.0;
                    for &j in candidates.rows.row(i) {
                        let j = j as usize;
                        let r = x[i] - x[j];
                        if particles.body[j] as usize != a && r.length() < own.radius {
                            let (w, g) = own.value_and_gradient(r);
                            d_psi += particles.volume[j]
                                * own_norm
                                * (g.dot(u[i] - u[j]) + w * theta[j]);
                        }
                    }
                    d_sigma -= tangent.bulk * d_psi * outer(n, n);
                }
                if tangent.shear > 0.0 {
                    let mut l = DMat3::ZERO;
                    for &j in row {
                        let j = j as usize;
                        let (kernel, norm) = self.pair(a, particles.body[j] as usize);
                        l += outer(
                            particles.volume[j] * (u[j] - u[i]),
                            kernel.gradient(x[i] - x[j]) * norm,
                        );
                    }
                    let dn = 0.5 * (l + l.transpose()) * n;
                    let d_tau = tangent.shear * (dn - dn.dot(n) * n);
                    d_sigma += outer(n, d_tau) + outer(d_tau, n);
                }
                d_sigma
            })
            .collect();
        (0..particles.len())
            .into_par_iter()
            .map(|i| {
                let a = particles.body[i] as usize;
                let mut total = DVec3::ZERO;
                for &j in rows.row(i) {
                    let j = j as usize;
                    let (kernel, norm) = self.pair(a, particles.body[j] as usize);
                    let r = x[i] - x[j];
                    let sigma = self.stress[i] + self.stress[j];
                    if r.dot(sigma * r) < 0.0 {
                        let vv = particles.volume[i] * particles.volume[j] * norm;
                        let grad = kernel.gradient(r);
                        total += vv
                            * ((d_stress[i] + d_stress[j]) * grad
                                + sigma * (kernel.hessian(r) * (u[i] - u[j]))
                                + (theta[i] + theta[j]) * (sigma * grad));
                    }
                }
                total
            })
            .collect()
    }
}

/// An upper bound of the operator norm of the layer stress `sigma = -p n (x) n + n (x) tau +
/// tau (x) n` of normal `n`: `p + |tau|`.
fn layer_stress_bound(sigma: DMat3, n: DVec3) -> f64 {
    let t = sigma * n;
    let normal = t.dot(n);
    normal.abs() + (t - normal * n).length()
}

/// `a (x) b`, the matrix `a b^T`.
#[inline]
pub fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// The friction-like return map of the contact layer (Chen et al. 2017, eqs. 126–134): a
/// trial state in the contact frame of the unit normal `n`, pressure `p` (so
/// `sigma_nn = -p`) and tangential traction `tau` (`tau . n = 0`), released in tension
/// (`p <= 0`), its traction returned to the Coulomb cone `|tau| <= mu p`, and rotated back
/// to the stress `-p n (x) n + n (x) tau + tau (x) n`.
pub fn friction_return(p: f64, mut tau: DVec3, n: DVec3, mu: f64) -> DMat3 {
    if p <= 0.0 {
        return DMat3::ZERO;
    }
    let limit = mu * p;
    let magnitude = tau.length();
    if magnitude > limit {
        tau *= limit / magnitude;
    }
    outer(n, tau - p * n) + outer(tau, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rigid body's normal follows its pose: a plate whose top face is `+z` as given,
    /// turned a quarter turn about `x` (so `+z` becomes `-y`) and carried with its first
    /// node, has the normal `-y` at a point beyond its turned top face and `+z` beyond the
    /// face that was `+y`.
    #[test]
    fn rigid_normal_follows_the_pose() {
        let shape = Shape::Box {
            min: DVec3::new(-1.0, -1.0, -0.2),
            max: DVec3::new(1.0, 1.0, 0.0),
        };
        let pose = RigidPose {
            rotation: DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
            anchor: DVec3::new(5.0, 5.0, 5.0),
            reference_anchor: DVec3::new(0.0, 0.0, -0.1),
        };
        let n = pose.normal(&shape, DVec3::new(5.3, 4.7, 5.2));
        assert!(n.abs_diff_eq(DVec3::NEG_Y, 1e-15), "{n}");
        let n = pose.normal(&shape, DVec3::new(5.3, 4.95, 6.5));
        assert!(n.abs_diff_eq(DVec3::Z, 1e-15), "{n}");
    }

    /// The candidates kept with a skin give, step after step, the contact rows, normals,
    /// overlaps and partners of a fresh search, bitwise: a deformable block slides at
    /// 40 m/s across a rigid plate and a deformable sphere falls onto it, so that the
    /// rigid normal, the level set between deformable bodies and nodes entering and leaving
    /// contact all take part. The skin is both used (fewer searches than steps) and used up
    /// (more than one search).
    #[test]
    fn skin_keeps_the_rows_of_a_fresh_search() {
        let text = r#"Scenario(
    name: "skin",
    end_time: 1.0,
    cfl: 0.5,
    output_interval: 1.0,
    discretisation: (kernel: QuarticBSpline, support: 2.8, basis: Linear, integration: Snni),
    friction: [(bodies: ("block", "plate"), mu: 0.3)],
    bodies: [
        (
            name: "block",
            shape: Box(min: (0.0, 0.0, 0.0), max: (0.02, 0.02, 0.01)),
            spacing: 0.005,
            material: (density: 1000.0, youngs_modulus: 1e7, poisson_ratio: 0.3,
                       yield_stress: 1e9, hardening: Perfect),
            velocity: (40.0, 0.0, -1.0),
        ),
        (
            name: "ball",
            shape: Sphere(centre: (0.03, 0.01, 0.012), radius: 0.008),
            spacing: 0.004,
            material: (density: 1000.0, youngs_modulus: 1e7, poisson_ratio: 0.3,
                       yield_stress: 1e9, hardening: Perfect),
            velocity: (0.0, 0.0, -10.0),
        ),
        (
            name: "plate",
            shape: Box(min: (-0.02, -0.02, -0.015), max: (0.1, 0.04, 0.0)),
            spacing: 0.005,
            material: (density: 1000.0, youngs_modulus: 1e7, poisson_ratio: 0.3,
                       yield_stress: 1e9, hardening: Perfect),
            motion: Prescribed,
        ),
    ],
)"#;
        let scenario = crate::scenario::parse_str(text, "skin", &[]).unwrap();
        let mut sim = crate::solver::Simulation::new(&scenario);
        let friction = |a, b| scenario.friction_coefficient(a, b);
        let settings = scenario.contact;
        let mut kept = KernelContact::new(&sim.bodies, friction, settings);
        let steps = 200;
        let mut pairs = 0;
        for _ in 0..steps {
            sim.step().unwrap();
            kept.search(&sim.particles, &sim.bodies, &sim.rigid.rotation, &|_| 1.0);
            let mut fresh = KernelContact::new(&sim.bodies, friction, settings);
            fresh.search(&sim.particles, &sim.bodies, &sim.rigid.rotation, &|_| 1.0);
            let step = sim.step;
            assert!(kept.rows == fresh.rows, "step {step}: contact rows differ");
            assert!(kept.normal == fresh.normal, "step {step}: normals differ");
            assert!(
                kept.overlap == fresh.overlap,
                "step {step}: overlaps differ"
            );
            assert!(
                kept.partner == fresh.partner,
                "step {step}: partners differ"
            );
            assert!(
                kept.overlap_slope == fresh.overlap_slope,
                "step {step}: overlap slopes differ"
            );
            pairs += kept.pairs();
        }
        let partners: std::collections::BTreeSet<u32> = kept.partner.iter().copied().collect();
        println!(
            "{} searches in {steps} steps, {pairs} contact pairs in all, partners {partners:?}",
            kept.searches()
        );
        assert!(pairs > 0);
        assert!(1 < kept.searches() && kept.searches() < steps / 2);
    }

    /// The return map keeps a state inside the cone, releases tension, and puts a trial
    /// state outside the cone on it with the trial's slip direction; the normal stress
    /// `n . sigma n` is `-p` and the traction's tangential part is `tau`.
    #[test]
    fn friction_return_map() {
        let n = DVec3::new(0.0, 0.6, 0.8);
        let t1 = DVec3::new(1.0, 0.0, 0.0);
        let stick = friction_return(10.0, 2.0 * t1, n, 0.3);
        assert!((n.dot(stick * n) + 10.0).abs() < 1e-12);
        assert!(
            (stick * n + 10.0 * n).abs_diff_eq(2.0 * t1, 1e-12),
            "{stick}"
        );
        assert_eq!(friction_return(-10.0, t1, n, 0.3), DMat3::ZERO);
        assert_eq!(friction_return(0.0, t1, n, 0.3), DMat3::ZERO);
        let slip = friction_return(10.0, 5.0 * t1, n, 0.3);
        let t = slip * n;
        assert!((n.dot(t) + 10.0).abs() < 1e-12);
        let tau = t - n.dot(t) * n;
        assert!((tau.length() - 3.0).abs() < 1e-12, "{tau}");
        assert!(tau.normalize().abs_diff_eq(t1, 1e-12));
        // Frictionless: no shear at all, and no stress but the normal one.
        let frictionless = friction_return(10.0, 4.0 * t1, n, 0.0);
        assert!((frictionless + 10.0 * outer(n, n)).abs_diff_eq(DMat3::ZERO, 1e-12));
        assert!((frictionless * t1).abs_diff_eq(DVec3::ZERO, 1e-12));
    }
}
