//! Scenario files (RON): schema, loading, `--set` overrides and validation.
//!
//! [`load`] reads a `.ron` file, [`parse_str`] parses text; both apply `--set PATH=VALUE`
//! overrides (see [`parse_str`] for the path syntax) and then [`Scenario::validate`]. Every
//! [`ScenarioError`] names the file, the field path (e.g.
//! `bodies[0].material.poisson_ratio`) and the reason.

use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::geometry;
use crate::material::Material;

pub use crate::boundary::Boundary;
pub use crate::contact::ContactSettings;
pub use crate::geometry::Shape;
pub use crate::integration::IntegrationKind;
pub use crate::kernel::KernelKind;
pub use crate::particles::Motion;
pub use crate::shape::{Basis, UnresolvedBasis};
pub use crate::viscosity::BulkViscosity;

/// A whole scenario as written in a `.ron` file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name used in the summary.
    pub name: String,
    /// Simulated end time (s).
    pub end_time: f64,
    /// Courant number: `dt = cfl * min_L V_L^(1/3) / c_L` over the deformable nodes, with the
    /// contact layer's frequency where it acts
    /// ([`Simulation::stable_time_step`](crate::solver::Simulation::stable_time_step)).
    pub cfl: f64,
    /// Simulated time between recorded frames / history rows (s).
    pub output_interval: f64,
    /// Kernel, support, basis and nodal integration.
    pub discretisation: Discretisation,
    /// Kinematic boundaries (rigid walls).
    #[serde(default)]
    pub boundaries: Vec<Boundary>,
    /// Uniform gravitational acceleration `g` (m/s^2): the body force `m_I g` on every node.
    #[serde(default)]
    pub gravity: DVec3,
    /// Coulomb friction coefficients of body pairs in kernel contact ([`crate::contact`]);
    /// pairs not listed are frictionless.
    #[serde(default)]
    pub friction: Vec<FrictionPair>,
    /// Kernel-contact settings ([`crate::contact`]); the defaults unless given.
    #[serde(default)]
    pub contact: ContactSettings,
    /// Penetration metrics to report (depth, residual velocity, velocity history), if any.
    #[serde(default)]
    pub penetration: Option<PenetrationSpec>,
    /// Artificial bulk viscosity of the deformable bodies; off unless given.
    #[serde(default)]
    pub bulk_viscosity: BulkViscosity,
    /// The bodies.
    pub bodies: Vec<BodySpec>,
}

/// The friction coefficient of one pair of bodies in kernel contact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionPair {
    /// Names of the two bodies.
    pub bodies: (String, String),
    /// Coulomb coefficient `mu >= 0`: the contact shear is bounded by `mu |sigma_nn|`.
    pub mu: f64,
}

/// Which bodies a penetration run measures: the projectile's depth below the target's
/// initial top surface (the target's highest particle centre plus half its lattice step),
/// counted at the projectile's lowest point (its lowest centre minus half its step), and the
/// projectile's mean velocity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PenetrationSpec {
    /// Name of the projectile body (it moves along -z).
    pub projectile: String,
    /// Name of the target body.
    pub target: String,
}

/// Discretisation settings shared by all bodies.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Discretisation {
    /// Kernel.
    pub kernel: KernelKind,
    /// Normalised support: kernel radius `a = support * spacing`.
    pub support: f64,
    /// RK basis.
    pub basis: Basis,
    /// Nodal integration.
    pub integration: IntegrationKind,
    /// MSNNI stabilisation factor `beta` in [0, 1] (used by `Msnni` and `VcMsnni`): 1 makes
    /// the strain energy that of the sub-cells integrated one by one, 0 is plain SNNI.
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// What the shape functions do where the neighbours of a point stop resolving the linear
    /// basis during the run (material torn apart, a fragment flying off).
    #[serde(default)]
    pub unresolved_basis: UnresolvedBasis,
}

/// `beta = 1`: the nodal strain energy equals the sum of the sub-cell energies (Puso et al.
/// 2008).
fn default_beta() -> f64 {
    1.0
}

/// One body: shape, particle spacing, material and initial velocity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Name used in messages and outputs.
    pub name: String,
    /// Geometry.
    pub shape: Shape,
    /// Particle spacing (m).
    pub spacing: f64,
    /// Material.
    pub material: Material,
    /// Initial velocity (m/s).
    #[serde(default)]
    pub velocity: DVec3,
    /// Deformable (default) or rigid.
    #[serde(default)]
    pub motion: Motion,
}

/// Largest number of particles one body may generate; finer spacings are refused by
/// [`Scenario::validate`] before any particle is allocated.
pub const MAX_PARTICLES_PER_BODY: f64 = 5.0e7;

/// Largest ratio of the spacings of two bodies. Every pair of bodies is in kernel contact,
/// and the contact layer of the coarser body sums its kernel over the finer body's nodes:
/// about `(support * ratio)^3` of them per node, so that at a ratio of 3,000 (a 1 m spacing
/// against 0.33 mm) setting the contact up alone would take hours, and the contact rows
/// would not fit in memory long before. Refused by [`Scenario::validate`].
pub const MAX_SPACING_RATIO: f64 = 10.0;

/// Smallest accepted normalised support [`Discretisation::support`].
pub const MIN_SUPPORT: f64 = 1.5;

/// Everything that can go wrong while loading a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read scenario file: {error}")]
    Io {
        /// File (label) concerned.
        file: String,
        /// Underlying I/O error.
        error: std::io::Error,
    },
    /// RON syntax or schema error (unknown / missing field, wrong type, unknown variant...).
    /// The message is ron's own text.
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        /// File (label) concerned.
        file: String,
        /// 1-based line of the start of the offending span.
        line: usize,
        /// 1-based column of the start of the offending span.
        column: usize,
        /// ron's message.
        message: String,
    },
    /// A `--set PATH=VALUE` override could not be applied.
    #[error("{file}: --set {spec}: {path}: {reason}")]
    Override {
        /// File (label) concerned.
        file: String,
        /// The override as given.
        spec: String,
        /// Field path (as far as it could be resolved).
        path: String,
        /// Why it failed.
        reason: String,
    },
    /// A value is physically or numerically invalid.
    #[error("{file}: {field}: {reason}")]
    Invalid {
        /// File (label) concerned.
        file: String,
        /// Field path, e.g. `bodies[0].material.poisson_ratio`.
        field: String,
        /// Why it is rejected.
        reason: String,
    },
}

/// Load a scenario: read `path`, parse RON, apply the `--set PATH=VALUE` `overrides` in order,
/// validate, and normalise the normals of the rigid planes. See [`parse_str`].
pub fn load(path: &Path, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    parse_str(&read_text(path)?, &path.display().to_string(), overrides)
}

/// The text of the scenario file at `path`.
pub fn read_text(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
        file: path.display().to_string(),
        error,
    })
}

/// Parse scenario `text` (RON), apply `overrides`, validate and normalise plane normals;
/// `file_label` is used in messages.
///
/// # Overrides
///
/// Each override is `PATH=VALUE`. `PATH` is a dot-separated list of field names, each
/// optionally followed by `[i]` (list index) or `[name]` (the element of a list whose `name`
/// field equals `name`, e.g. `bodies[bar]`). The components of vectors are `.x`, `.y`, `.z`
/// or `[0]`, `[1]`, `[2]`. The variant name of an enum with data may be skipped:
/// `bodies[0].shape.radius` is `bodies[0].shape.Cylinder.radius`.
///
/// `VALUE` becomes a number if it parses as `f64` (it must be finite), `true`/`false`, or else
/// a string; a string-valued field (e.g. `name`) takes `VALUE` verbatim. A bare word on an
/// enum field selects a unit variant (`discretisation.integration=Dni`). Only scalars (numbers,
/// strings, unit variants) may be overridden.
pub fn parse_str(
    text: &str,
    file_label: &str,
    overrides: &[String],
) -> Result<Scenario, ScenarioError> {
    // Optional fields (`penetration`) are written without `Some(...)`.
    let options =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let mut scenario: Scenario = options.from_str(text).map_err(|e| ScenarioError::Syntax {
        file: file_label.to_string(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })?;
    // Non-finite numbers do not survive the JSON round trip of the overrides: report them
    // first, with their field path.
    if !overrides.is_empty() {
        check_finite(&scenario).map_err(|p| p.into_error(file_label))?;
    }
    for spec in overrides {
        scenario =
            apply_override(scenario, spec).map_err(|(path, reason)| ScenarioError::Override {
                file: file_label.to_string(),
                spec: spec.clone(),
                path,
                reason,
            })?;
    }
    scenario.check().map_err(|p| p.into_error(file_label))?;
    for b in &mut scenario.boundaries {
        *b = b.normalised();
    }
    Ok(scenario)
}

/// A rejected value: field path and reason.
struct Problem {
    field: String,
    reason: String,
}

impl Problem {
    fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }

    fn into_error(self, file: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: file.to_string(),
            field: self.field,
            reason: self.reason,
        }
    }
}

/// The point of `positions` with the least signed distance from the plane through `point`
/// with unit normal `n`, and that distance.
fn nearest_to_plane(positions: &[DVec3], point: DVec3, n: DVec3) -> Option<(DVec3, f64)> {
    positions
        .iter()
        .map(|&p| (p, (p - point).dot(n)))
        .min_by(|a, c| a.1.total_cmp(&c.1))
}

fn fmt_vec(v: DVec3) -> String {
    format!("({}, {}, {})", v.x, v.y, v.z)
}

fn check_finite(s: &Scenario) -> Result<(), Problem> {
    match crate::fields::floats(s)
        .into_iter()
        .find(|(_, x)| !x.is_finite())
    {
        Some((field, x)) => Err(Problem::new(
            field,
            format!("must be a finite number, got {x}"),
        )),
        None => Ok(()),
    }
}

/// Require `x > 0`.
fn positive(field: String, x: f64, what: &str) -> Result<(), Problem> {
    if x > 0.0 {
        Ok(())
    } else {
        Err(Problem::new(field, format!("{what} must be > 0, got {x}")))
    }
}

impl Scenario {
    /// Check every value for physical and numerical validity (called by [`load`] and
    /// [`parse_str`]). The error names the field path; the file is reported as `<scenario>`.
    ///
    /// Rejected: non-finite numbers; `end_time`, `output_interval`, `spacing`, `density`,
    /// `youngs_modulus`, `yield_stress` or shape dimensions `<= 0`; `cfl` outside `(0, 1]`;
    /// `poisson_ratio` outside `(-1, 0.5)`; negative hardening parameters; `support <`
    /// [`MIN_SUPPORT`]; a zero plane normal; no bodies; duplicate body names; spacings more
    /// than [`MAX_SPACING_RATIO`] apart; a body that
    /// generates no particle, or more than [`MAX_PARTICLES_PER_BODY`]; bodies whose particles lie
    /// strictly inside another body's shape; and bodies on the wrong side of a rigid plane. The
    /// plane acts on node centres with a stand-off of half a lattice step, so each particle's
    /// cell (the box of [`geometry::lattice_steps`] centred on it) must lie on the allowed side:
    /// the signed distance `d` of every centre must satisfy `d >= (|n_x| s_x + |n_y| s_y + |n_z|
    /// s_z) / 2 - 1e-9 h` (for an axis-aligned plane: half the lattice step along the normal,
    /// which is `h/2` when the body length is a multiple of `h`).
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.check().map_err(|p| p.into_error("<scenario>"))
    }

    fn check(&self) -> Result<(), Problem> {
        check_finite(self)?;
        positive("end_time".into(), self.end_time, "end time")?;
        if !(self.cfl > 0.0 && self.cfl <= 1.0) {
            return Err(Problem::new(
                "cfl",
                format!("Courant number must lie in (0, 1], got {}", self.cfl),
            ));
        }
        positive(
            "output_interval".into(),
            self.output_interval,
            "output interval",
        )?;
        let support = self.discretisation.support;
        if support < MIN_SUPPORT {
            return Err(Problem::new(
                "discretisation.support",
                format!(
                    "{support} is too small to give a linear basis enough neighbours: every \
                     node, corners included, needs >= 4 non-coplanar neighbours strictly inside \
                     the support; use >= {MIN_SUPPORT}"
                ),
            ));
        }
        for (field, value) in [
            ("bulk_viscosity.quadratic", self.bulk_viscosity.quadratic),
            ("bulk_viscosity.linear", self.bulk_viscosity.linear),
        ] {
            if value < 0.0 {
                return Err(Problem::new(
                    field,
                    format!("a bulk-viscosity coefficient must be >= 0, got {value}"),
                ));
            }
        }
        let beta = self.discretisation.beta;
        if !(0.0..=1.0).contains(&beta) {
            return Err(Problem::new(
                "discretisation.beta",
                format!("MSNNI stabilisation factor must lie in [0, 1], got {beta}"),
            ));
        }
        if let UnresolvedBasis::ConstantBasis { max_condition } =
            self.discretisation.unresolved_basis
        {
            let field = "discretisation.unresolved_basis";
            if !(max_condition > 1.0 && max_condition <= crate::shape::MAX_CONDITION) {
                return Err(Problem::new(
                    format!("{field}.max_condition"),
                    format!(
                        "condition limit must lie in (1, {:e}], got {max_condition}",
                        crate::shape::MAX_CONDITION
                    ),
                ));
            }
            if self.discretisation.integration == IntegrationKind::Dni {
                return Err(Problem::new(
                    field,
                    "the constant-basis fallback needs a smoothed scheme (Snni, Nsni, Msnni \
                     or their Vc forms); Dni's direct gradients have none",
                ));
            }
        }
        let mut normals = Vec::with_capacity(self.boundaries.len());
        let mut symmetry_axes: Vec<(usize, usize, f64, f64)> = Vec::new();
        let mut mirrors = Vec::new();
        for (j, b) in self.boundaries.iter().enumerate() {
            match *b {
                Boundary::RigidPlane { point, normal } => {
                    let len = normal.length();
                    let unit = normal / len;
                    if !(len > 0.0 && unit.is_finite()) {
                        return Err(Problem::new(
                            format!("boundaries[{j}].normal"),
                            format!(
                                "rigid plane normal must be non-zero, got {}",
                                fmt_vec(normal)
                            ),
                        ));
                    }
                    normals.push((point, unit));
                }
                Boundary::SymmetryPlane { point, normal } => {
                    let field = format!("boundaries[{j}].normal");
                    let axes = (0..3).filter(|&k| normal[k] != 0.0).count();
                    if axes != 1 || !normal.is_finite() {
                        return Err(Problem::new(
                            field,
                            format!(
                                "a symmetry plane's normal must lie along a coordinate axis \
                                 (the nodal cells are axis-aligned cubes, and only then is a \
                                 cell's image the cell of the image), got {}",
                                fmt_vec(normal)
                            ),
                        ));
                    }
                    let axis = (0..3).position(|k| normal[k] != 0.0).expect("one axis");
                    let side = normal[axis].signum();
                    let same_axis: Vec<&(usize, usize, f64, f64)> =
                        symmetry_axes.iter().filter(|m| m.0 == axis).collect();
                    match same_axis.as_slice() {
                        [] => {}
                        [&(_, other, other_offset, other_side)] => {
                            // The body lies between the two planes: each normal points at
                            // the other.
                            let gap = side * (other_offset - point[axis]);
                            let widest = self.bodies.iter().map(|b| b.spacing).fold(0.0, f64::max);
                            let layer = 2.0 * (self.discretisation.support + 0.5) * widest;
                            if other_side == side || gap < layer {
                                return Err(Problem::new(
                                    field,
                                    format!(
                                        "two symmetry planes normal to one axis (also \
                                         boundaries[{other}]) must face each other at least \
                                         2 (support + 0.5) spacings apart ({layer} m; the \
                                         images of images across both are left out, so the \
                                         body between them must be wider than its ghost \
                                         layer), got {gap} m apart"
                                    ),
                                ));
                            }
                        }
                        _ => {
                            return Err(Problem::new(
                                field,
                                "a third symmetry plane normal to the same axis: at most two, \
                                 facing each other"
                                    .to_string(),
                            ))
                        }
                    }
                    symmetry_axes.push((axis, j, point[axis], side));
                    mirrors.push((j, point, normal.normalize()));
                }
            }
        }
        if !mirrors.is_empty() && self.discretisation.integration.variationally_consistent() {
            return Err(Problem::new(
                "discretisation.integration",
                format!(
                    "the VC correction's boundary points do not see the images across a \
                     symmetry plane (boundaries[{}]): use Snni, Nsni, Msnni or Dni with \
                     symmetry planes",
                    mirrors[0].0
                ),
            ));
        }
        if self.bodies.is_empty() {
            return Err(Problem::new("bodies", "the scenario has no bodies"));
        }
        for (i, b) in self.bodies.iter().enumerate() {
            if let Some(k) = self.bodies[..i].iter().position(|o| o.name == b.name) {
                return Err(Problem::new(
                    format!("bodies[{i}].name"),
                    format!("duplicate body name `{}` (also bodies[{k}])", b.name),
                ));
            }
            check_body(i, b)?;
        }
        self.check_contact_settings()?;
        self.check_spacing_ratio()?;
        let particles: Vec<_> = self
            .bodies
            .iter()
            .map(|b| geometry::generate(&b.shape, b.spacing))
            .collect();
        for (i, (b, ps)) in self.bodies.iter().zip(&particles).enumerate() {
            if ps.positions.is_empty() {
                return Err(Problem::new(
                    format!("bodies[{i}].spacing"),
                    format!(
                        "body `{}` is empty: its shape generates no particle at spacing {}",
                        b.name, b.spacing
                    ),
                ));
            }
        }
        for (i, (b, ps)) in self.bodies.iter().zip(&particles).enumerate() {
            for (k, other) in self.bodies.iter().enumerate() {
                if k == i {
                    continue;
                }
                if let Some(p) = ps
                    .positions
                    .iter()
                    .find(|&&p| geometry::contains(&other.shape, p))
                {
                    return Err(Problem::new(
                        format!("bodies[{i}].shape"),
                        format!(
                            "body `{}` overlaps body `{}` (bodies[{k}]) at the start: its \
                             particle at {} lies inside that body's shape",
                            b.name,
                            other.name,
                            fmt_vec(*p)
                        ),
                    ));
                }
            }
        }
        for (i, (b, ps)) in self.bodies.iter().zip(&particles).enumerate() {
            let steps = geometry::lattice_steps(&b.shape, b.spacing);
            for (j, &(point, n)) in normals.iter().enumerate() {
                let stand_off = 0.5 * n.abs().dot(steps);
                let tol = 1e-9 * b.spacing;
                if let Some((p, d)) = nearest_to_plane(&ps.positions, point, n) {
                    if d < stand_off - tol {
                        return Err(Problem::new(
                            format!("bodies[{i}].shape"),
                            format!(
                                "body `{}` is on the wrong side of rigid plane boundaries[{j}]: \
                                 its particle at {} is at signed distance {d} from the plane, \
                                 less than the stand-off of half a lattice step ({stand_off}); \
                                 the normal points into the allowed side",
                                b.name,
                                fmt_vec(p)
                            ),
                        ));
                    }
                }
            }
        }
        for (i, ps) in particles.iter().enumerate() {
            for &(j, point, n) in &mirrors {
                let spacing = self.bodies[i].spacing;
                if let Some((p, d)) = nearest_to_plane(&ps.positions, point, n) {
                    if d < 0.25 * spacing {
                        return Err(Problem::new(
                            format!("bodies[{i}].shape"),
                            format!(
                                "body `{}` reaches symmetry plane boundaries[{j}]: its \
                                 particle at {} is at signed distance {d} from the plane, \
                                 less than a quarter of the spacing, so it would all but \
                                 coincide with its own image; the normal points into the \
                                 modelled half, and a body cut by the plane should have its \
                                 lattice half a step from it",
                                self.bodies[i].name,
                                fmt_vec(p)
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

impl Scenario {
    /// The coarsest body's spacing is at most [`MAX_SPACING_RATIO`] times the finest one's.
    fn check_spacing_ratio(&self) -> Result<(), Problem> {
        let by_spacing =
            |a: &(usize, &BodySpec), b: &(usize, &BodySpec)| a.1.spacing.total_cmp(&b.1.spacing);
        let bodies = || self.bodies.iter().enumerate();
        let (Some((i, coarse)), Some((j, fine))) =
            (bodies().max_by(by_spacing), bodies().min_by(by_spacing))
        else {
            return Ok(());
        };
        let ratio = coarse.spacing / fine.spacing;
        if ratio > MAX_SPACING_RATIO {
            return Err(Problem::new(
                format!("bodies[{i}].spacing"),
                format!(
                    "spacing {} of body `{}` is {ratio:.3e} times the spacing {} of body `{}` \
                     (bodies[{j}]), more than {MAX_SPACING_RATIO}: the bodies are in kernel \
                     contact, which needs comparable spacings",
                    coarse.spacing, coarse.name, fine.spacing, fine.name
                ),
            ));
        }
        Ok(())
    }

    /// Friction pairs name two different existing bodies, once each, with a finite
    /// `mu >= 0`; the penetration spec names existing bodies.
    fn check_contact_settings(&self) -> Result<(), Problem> {
        let index = |name: &str| self.bodies.iter().position(|b| b.name == name);
        let mut seen = Vec::new();
        for (k, f) in self.friction.iter().enumerate() {
            let (a, b) = (&f.bodies.0, &f.bodies.1);
            for (c, name) in [(0, a), (1, b)] {
                if index(name).is_none() {
                    return Err(Problem::new(
                        format!("friction[{k}].bodies.{c}"),
                        format!("no body is named `{name}`"),
                    ));
                }
            }
            if a == b {
                return Err(Problem::new(
                    format!("friction[{k}].bodies"),
                    format!("a friction pair needs two different bodies, got `{a}` twice"),
                ));
            }
            let key = if a < b { (a, b) } else { (b, a) };
            if let Some(j) = seen.iter().position(|s| *s == key) {
                return Err(Problem::new(
                    format!("friction[{k}].bodies"),
                    format!("the pair (`{a}`, `{b}`) is already given in friction[{j}]"),
                ));
            }
            seen.push(key);
            if f.mu < 0.0 {
                return Err(Problem::new(
                    format!("friction[{k}].mu"),
                    format!("friction coefficient must be >= 0, got {}", f.mu),
                ));
            }
        }
        positive(
            "contact.rigid_layer_stiffness".to_string(),
            self.contact.rigid_layer_stiffness,
            "contact layer stiffness (a multiple of the deformable body's moduli)",
        )?;
        if let Some(pen) = &self.penetration {
            for (field, name) in [("projectile", &pen.projectile), ("target", &pen.target)] {
                if index(name).is_none() {
                    return Err(Problem::new(
                        format!("penetration.{field}"),
                        format!("no body is named `{name}`"),
                    ));
                }
            }
            if pen.projectile == pen.target {
                return Err(Problem::new(
                    "penetration.target",
                    "the target must be another body than the projectile",
                ));
            }
        }
        Ok(())
    }

    /// Coulomb coefficient of bodies `a` and `b` (indices): the listed value, else 0.
    pub fn friction_coefficient(&self, a: usize, b: usize) -> f64 {
        let (na, nb) = (&self.bodies[a].name, &self.bodies[b].name);
        self.friction
            .iter()
            .find(|f| {
                (&f.bodies.0 == na && &f.bodies.1 == nb) || (&f.bodies.0 == nb && &f.bodies.1 == na)
            })
            .map_or(0.0, |f| f.mu)
    }
}

/// Per-body checks that need no particles (except the count estimate).
fn check_body(i: usize, b: &BodySpec) -> Result<(), Problem> {
    let p = format!("bodies[{i}]");
    positive(format!("{p}.spacing"), b.spacing, "particle spacing")?;
    if let Err(problem) = b.material.check() {
        return Err(Problem::new(
            format!("{p}.material.{}", problem.field),
            problem.message,
        ));
    }
    match b.shape {
        Shape::Cylinder { radius, height, .. } => {
            positive(format!("{p}.shape.radius"), radius, "cylinder radius")?;
            positive(format!("{p}.shape.height"), height, "cylinder height")?;
        }
        Shape::Box { min, max } => {
            for (c, (lo, hi)) in ["x", "y", "z"]
                .into_iter()
                .zip(min.to_array().into_iter().zip(max.to_array()))
            {
                if hi <= lo {
                    return Err(Problem::new(
                        format!("{p}.shape.max.{c}"),
                        format!("box max.{c} ({hi}) must be greater than min.{c} ({lo})"),
                    ));
                }
            }
        }
        Shape::Sphere { radius, .. } => {
            positive(format!("{p}.shape.radius"), radius, "sphere radius")?;
        }
        Shape::NosedRod {
            diameter, length, ..
        } => {
            positive(format!("{p}.shape.diameter"), diameter, "rod diameter")?;
            if length < 0.5 * diameter {
                return Err(Problem::new(
                    format!("{p}.shape.length"),
                    format!(
                        "rod length ({length}) must be at least the nose radius ({})",
                        0.5 * diameter
                    ),
                ));
            }
        }
    }
    let est = geometry::estimated_count(&b.shape, b.spacing);
    if est > MAX_PARTICLES_PER_BODY {
        return Err(Problem::new(
            format!("{p}.spacing"),
            format!(
                "spacing {} would generate about {est:.3e} particles in body `{}`, more than \
                 the limit of {MAX_PARTICLES_PER_BODY:.0e}",
                b.spacing, b.name
            ),
        ));
    }
    Ok(())
}

/// One segment of an override path.
#[derive(Debug)]
enum Seg {
    /// `.name`
    Field(String),
    /// `[i]` or `[name]`
    Index(String),
}

fn render(segs: &[Seg]) -> String {
    let mut s = String::new();
    for seg in segs {
        match seg {
            Seg::Field(f) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(f);
            }
            Seg::Index(i) => {
                let _ = write!(s, "[{i}]");
            }
        }
    }
    s
}

fn parse_path(path: &str) -> Result<Vec<Seg>, String> {
    let mut segs = Vec::new();
    for part in path.split('.') {
        let (head, mut rest) = match part.find('[') {
            Some(k) => part.split_at(k),
            None => (part, ""),
        };
        if head.is_empty() && (segs.is_empty() || rest.is_empty()) {
            return Err(format!("empty field name in path `{path}`"));
        }
        if !head.is_empty() {
            segs.push(Seg::Field(head.trim().to_string()));
        }
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .ok_or_else(|| format!("unclosed `[` in path `{path}`"))?;
            let idx = rest[1..close].trim();
            if idx.is_empty() {
                return Err(format!("empty `[]` in path `{path}`"));
            }
            segs.push(Seg::Index(idx.to_string()));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(format!(
                    "unexpected `{rest}` after `]` in path `{path}` (use `.` before a field)"
                ));
            }
        }
    }
    Ok(segs)
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "a struct",
    }
}

fn keys(map: &serde_json::Map<String, Value>) -> String {
    map.keys()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The single `{Variant: {fields}}` of an enum with data, if `map` is one.
fn variant_fields(map: &serde_json::Map<String, Value>) -> Option<(&String, &Value)> {
    let mut it = map.iter();
    match (it.next(), it.next()) {
        (Some((k, v @ Value::Object(_))), None) if k.starts_with(|c: char| c.is_uppercase()) => {
            Some((k, v))
        }
        _ => None,
    }
}

/// Walk `segs` from `v` to the value they address; errors are `(path so far, reason)`.
fn walk<'a>(mut v: &'a mut Value, segs: &[Seg]) -> Result<&'a mut Value, (String, String)> {
    for (k, seg) in segs.iter().enumerate() {
        let here = || {
            if k == 0 {
                "the scenario".to_string()
            } else {
                format!("`{}`", render(&segs[..k]))
            }
        };
        let upto = render(&segs[..=k]);
        v = match (v, seg) {
            (Value::Object(map), Seg::Field(f)) => {
                if map.contains_key(f) {
                    map.get_mut(f)
                        .ok_or_else(|| (upto.clone(), "vanished".into()))?
                } else if let Some((variant, Value::Object(inner))) = variant_fields(map) {
                    if inner.contains_key(f) {
                        let variant = variant.clone();
                        match map.get_mut(&variant) {
                            Some(Value::Object(inner)) => inner
                                .get_mut(f)
                                .ok_or_else(|| (upto.clone(), "vanished".into()))?,
                            _ => return Err((upto, "vanished".into())),
                        }
                    } else {
                        return Err((
                            upto,
                            format!(
                                "unknown field `{f}`; {} is `{variant}` with fields {}",
                                here(),
                                keys(inner)
                            ),
                        ));
                    }
                } else {
                    return Err((
                        upto,
                        format!(
                            "unknown field `{f}`; available in {}: {}",
                            here(),
                            keys(map)
                        ),
                    ));
                }
            }
            (Value::Object(map), Seg::Index(i)) => {
                return Err((
                    upto,
                    format!(
                        "{} is a struct, not a list: cannot index `[{i}]`; fields: {}",
                        here(),
                        keys(map)
                    ),
                ));
            }
            (Value::Array(items), seg) => {
                let len = items.len();
                let is_vec3 = len == 3 && items.iter().all(Value::is_number);
                let idx = match seg {
                    Seg::Field(f) if is_vec3 && matches!(f.as_str(), "x" | "y" | "z") => {
                        match f.as_str() {
                            "x" => 0,
                            "y" => 1,
                            _ => 2,
                        }
                    }
                    Seg::Field(f) => {
                        let hint = if is_vec3 {
                            "a vector: use `.x`, `.y`, `.z` or `[0]`..`[2]`"
                        } else {
                            "a list: use `[index]` or `[name]`"
                        };
                        return Err((upto, format!("no field `{f}`: {} is {hint}", here())));
                    }
                    Seg::Index(i) => match i.parse::<usize>() {
                        Ok(n) if n < len => n,
                        Ok(n) => {
                            return Err((
                                upto,
                                format!("index {n} out of range: {} has {len} elements", here()),
                            ))
                        }
                        Err(_) => {
                            let names: Vec<String> = items
                                .iter()
                                .filter_map(|it| it.get("name").and_then(Value::as_str))
                                .map(|n| format!("`{n}`"))
                                .collect();
                            let found = items.iter().position(|it| {
                                it.get("name").and_then(Value::as_str) == Some(i.as_str())
                            });
                            match found {
                                Some(n) => n,
                                None if names.is_empty() => {
                                    return Err((
                                        upto,
                                        format!(
                                            "`{i}` is not an index and the elements of {} have \
                                             no names",
                                            here()
                                        ),
                                    ))
                                }
                                None => {
                                    return Err((
                                        upto,
                                        format!(
                                            "no element named `{i}` in {}; names: {}",
                                            here(),
                                            names.join(", ")
                                        ),
                                    ))
                                }
                            }
                        }
                    },
                };
                items
                    .get_mut(idx)
                    .ok_or_else(|| (upto.clone(), "vanished".to_string()))?
            }
            (scalar, seg) => {
                let what = match seg {
                    Seg::Field(f) => format!("field `{f}`"),
                    Seg::Index(i) => format!("element `[{i}]`"),
                };
                return Err((
                    upto,
                    format!(
                        "{} is {} ({scalar}) and has no {what}",
                        here(),
                        kind(scalar)
                    ),
                ));
            }
        };
    }
    Ok(v)
}

/// Apply one `PATH=VALUE` override; errors are `(path, reason)`.
fn apply_override(scenario: Scenario, spec: &str) -> Result<Scenario, (String, String)> {
    let (path, raw) = spec.split_once('=').ok_or_else(|| {
        (
            spec.to_string(),
            "expected PATH=VALUE (e.g. bodies[0].spacing=0.0003)".to_string(),
        )
    })?;
    let (path, raw) = (path.trim(), raw.trim());
    let segs = parse_path(path).map_err(|r| (path.to_string(), r))?;
    let mut value =
        serde_json::to_value(&scenario).map_err(|e| (path.to_string(), e.to_string()))?;
    let target = walk(&mut value, &segs)?;
    let shown = render(&segs);
    let new = match target {
        Value::Array(_) | Value::Object(_) => {
            let detail = match target {
                Value::Object(map) => match variant_fields(map) {
                    Some((variant, Value::Object(inner))) => {
                        format!("`{variant}` with fields {}", keys(inner))
                    }
                    _ => format!("fields {}", keys(map)),
                },
                _ => "elements".to_string(),
            };
            return Err((
                shown,
                format!(
                    "only scalars may be overridden; this is {} ({detail}): set one of its \
                     components instead",
                    kind(target)
                ),
            ));
        }
        Value::String(_) => Value::String(raw.to_string()),
        _ => {
            if let Ok(x) = raw.parse::<f64>() {
                match serde_json::Number::from_f64(x) {
                    Some(n) => Value::Number(n),
                    None => return Err((shown, format!("`{raw}` is not a finite number"))),
                }
            } else if raw == "true" {
                Value::Bool(true)
            } else if raw == "false" {
                Value::Bool(false)
            } else {
                Value::String(raw.to_string())
            }
        }
    };
    if target.is_number() && !new.is_number() {
        return Err((shown, format!("expects a number, got `{raw}`")));
    }
    *target = new;
    serde_json::from_value(value).map_err(|e| (shown, format!("invalid value `{raw}`: {e}")))
}
