//! Scenario metrics: the Taylor-bar final height and impact-face radius (docs/validation.md,
//! "The Taylor bar").

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::geometry::Shape;
use crate::particles::{Body, Particles};

/// Height and impact-face radius of a cylindrical body (a Taylor bar), in metres.
///
/// Particle centres sit half a spacing inside the geometry, so the reported extents add half
/// a spacing on each side; the initial values then equal the cylinder's height and radius.
/// The raw particle-centre values are given too.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct CylinderMetrics {
    /// `z_max - z_min + s_z` over all nodes (`s` the lattice steps).
    pub height: f64,
    /// Impact-face radius: a quarter of the x and y extents of the face nodes' centres, each
    /// plus one lattice step, `((x_max - x_min + s_x) + (y_max - y_min + s_y)) / 4`.
    pub radius: f64,
    /// `z_max - z_min` of node centres.
    pub height_centres: f64,
    /// The same from the centres alone, `((x_max - x_min) + (y_max - y_min)) / 4`.
    pub radius_centres: f64,
    /// Largest distance of any node's centre from the initial axis, plus half the in-plane
    /// lattice step: includes rim nodes lifted off the face, and single nodes pushed out.
    pub radius_max: f64,
    /// Radius of the initial bottom layer of nodes wherever it is now, measured like
    /// [`Self::radius`]: `((x_max - x_min + s_x) + (y_max - y_min + s_y)) / 4` over the nodes
    /// whose reference position is in the bottom layer. It equals `radius` while the face
    /// stays flat; against a compliant wall (kernel contact) the face is not flat and the
    /// nodes within half a step of the lowest one are only its middle.
    pub radius_bottom_layer: f64,
    /// Footprint radius averaged around the rim: the mean distance from the initial axis of
    /// the rim nodes of the initial bottom layer (those without all four in-plane lattice
    /// neighbours in it), plus half the in-plane lattice step. Unlike
    /// [`Self::radius_bottom_layer`], whose x and y extents are set by the one or two rim
    /// nodes nearest the lattice axes, and [`Self::radius_max`], set by the farthest one, it
    /// weighs every rim node alike, so the staircase of a lattice cut to a circle (its rim
    /// nodes start at different distances from the axis, up to about a step inside the
    /// cylinder) averages out.
    pub radius_rim: f64,
    /// Roughness of the impact face, a measure of spurious (oscillatory) modes there: over
    /// the nodes of the initial bottom layer that have all four in-plane lattice neighbours
    /// in it, the RMS of `|x_L - mean_J x_J|` (current positions, `J` the four neighbours),
    /// divided by the in-plane lattice step. A smooth deformation gives about
    /// `h |laplacian x| / 4`, small; a node-to-node oscillation gives its amplitude.
    pub face_roughness: f64,
}

/// Metrics of body `body` if its shape is a cylinder (axis along +z). The impact face is
/// the layer of nodes within half a lattice step of the lowest node.
///
/// A cylinder that stood on a plane of symmetry `z = floor` (normal `+z`; its lowest node
/// within a lattice step of the plane in the reference configuration) is the upper half of a
/// symmetric one: its face and height are measured from the plane, as if the lowest node
/// sat half a step above it (nodes that move with their velocity coefficients can cross the
/// plane; their images then cross it the other way). A cylinder away from the plane is
/// measured from its own lowest node.
pub fn cylinder_metrics(
    particles: &Particles,
    body: &Body,
    floor: Option<f64>,
) -> Option<CylinderMetrics> {
    let Shape::Cylinder { base_centre, .. } = body.shape else {
        return None;
    };
    let x = &particles.position[body.nodes.clone()];
    let (z_min, z_max) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.z), hi.max(p.z))
        });
    let s = body.lattice_steps;
    let reference = &particles.reference_position[body.nodes.clone()];
    let z_ref = reference.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let z_min = floor
        .filter(|&f| z_ref - f < s.z)
        .map_or(z_min, |f| f + 0.5 * s.z);
    let (lo, hi) = x
        .iter()
        .filter(|p| p.z <= z_min + 0.5 * s.z)
        .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.truncate()), hi.max(p.truncate()))
        });
    let extent = hi - lo;
    let axis = base_centre.truncate();
    let radius_max = x
        .iter()
        .map(|p| (p.truncate() - axis).length())
        .fold(0.0, f64::max)
        + 0.25 * (s.x + s.y);
    let radius_centres = 0.25 * (extent.x + extent.y);
    let face = bottom_layer(reference, s);
    let face_roughness = face_roughness(x, &face, s);
    let rim: Vec<usize> = face
        .iter()
        .filter(|(_, neighbours)| neighbours.len() < 4)
        .map(|&(l, _)| l)
        .collect();
    let radius_rim = rim
        .iter()
        .map(|&l| (x[l].truncate() - axis).length())
        .sum::<f64>()
        / rim.len() as f64
        + 0.25 * (s.x + s.y);
    let (lo_b, hi_b) = x
        .iter()
        .zip(reference)
        .filter(|(_, r)| r.z <= z_ref + 0.5 * s.z)
        .fold(
            (DVec2::INFINITY, DVec2::NEG_INFINITY),
            |(lo, hi), (p, _)| (lo.min(p.truncate()), hi.max(p.truncate())),
        );
    let bottom = hi_b - lo_b;
    let height_centres = z_max - z_min;
    Some(CylinderMetrics {
        height: height_centres + s.z,
        radius: radius_centres + 0.25 * (s.x + s.y),
        height_centres,
        radius_centres,
        radius_max,
        radius_bottom_layer: 0.25 * (bottom.x + s.x + bottom.y + s.y),
        radius_rim,
        face_roughness,
    })
}

/// The nodes of a body's initial bottom layer (reference positions `reference`, lattice
/// steps `s`), each with its in-plane lattice neighbours in that layer (up to four).
fn bottom_layer(reference: &[DVec3], s: DVec3) -> Vec<(usize, Vec<usize>)> {
    let z_min = reference.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let layer: Vec<usize> = (0..reference.len())
        .filter(|&i| reference[i].z <= z_min + 0.5 * s.z)
        .collect();
    let near = 1.01 * s.x;
    layer
        .iter()
        .map(|&l| {
            let neighbours = layer
                .iter()
                .copied()
                .filter(|&j| {
                    let d = (reference[j] - reference[l]).truncate().length();
                    j != l && d <= near
                })
                .collect();
            (l, neighbours)
        })
        .collect()
}

/// [`CylinderMetrics::face_roughness`] of a body with current positions `x`, bottom layer
/// `face` ([`bottom_layer`]) and lattice steps `s`.
fn face_roughness(x: &[DVec3], face: &[(usize, Vec<usize>)], s: DVec3) -> f64 {
    let mut sum = 0.0;
    let mut count = 0usize;
    for (l, neighbours) in face {
        if neighbours.len() == 4 {
            let mean = neighbours.iter().map(|&j| x[j]).sum::<DVec3>() / 4.0;
            sum += (x[*l] - mean).length_squared();
            count += 1;
        }
    }
    if count == 0 {
        f64::NAN
    } else {
        (sum / count as f64).sqrt() / s.x
    }
}

/// The penetration of a projectile body into a target body (docs/validation.md,
/// "Penetration: a rigid rod into aluminium"), along -z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PenetrationProbe {
    /// Index of the projectile body.
    pub projectile: usize,
    /// Index of the target body.
    pub target: usize,
    /// The target's initial top surface: its highest reference centre plus half its
    /// lattice step along z (m).
    pub surface: f64,
    /// Height of the projectile's lowest node centre above its lowest point at the start
    /// (m): the nose tip of a [`Shape::NosedRod`] (whose lattice need not have a node on
    /// the tip), else half the lattice step along z.
    pub tip_offset: f64,
}

impl PenetrationProbe {
    /// The probe of bodies `projectile` and `target` (indices into `bodies`).
    pub fn new(particles: &Particles, bodies: &[Body], projectile: usize, target: usize) -> Self {
        let t = &bodies[target];
        let top = particles.reference_position[t.nodes.clone()]
            .iter()
            .map(|p| p.z)
            .fold(f64::NEG_INFINITY, f64::max);
        let p = &bodies[projectile];
        let lowest = lowest_z(&particles.reference_position[p.nodes.clone()]);
        let tip_offset = match p.shape {
            Shape::NosedRod { nose_tip, .. } => lowest - nose_tip.z,
            _ => 0.5 * p.lattice_steps.z,
        };
        Self {
            projectile,
            target,
            surface: top + 0.5 * t.lattice_steps.z,
            tip_offset,
        }
    }

    /// Depth of the projectile's lowest point below the surface (m): its lowest node centre
    /// minus [`Self::tip_offset`]; negative before it arrives.
    pub fn depth(&self, particles: &Particles, bodies: &[Body]) -> f64 {
        let p = &bodies[self.projectile];
        self.surface - (lowest_z(&particles.position[p.nodes.clone()]) - self.tip_offset)
    }

    /// The projectile's mean (mass-weighted) velocity along -z at the full step (m/s).
    pub fn velocity(&self, particles: &Particles, bodies: &[Body]) -> f64 {
        let nodes = bodies[self.projectile].nodes.clone();
        let (m, mv) = nodes.fold((0.0, 0.0), |(m, mv), i| {
            let mass = particles.mass[i];
            (m + mass, mv + mass * particles.full_step_velocity(i).z)
        });
        -mv / m
    }
}

/// The lowest z of `points`.
fn lowest_z(points: &[DVec3]) -> f64 {
    points.iter().map(|x| x.z).fold(f64::INFINITY, f64::min)
}

/// A rigid projectile with a hemispherical nose against an elastic–perfectly-plastic target
/// by the cavity-expansion model (Forrestal & Luk 1988 form): the nose meets
/// the resistance `F(v) = pi a^2 (A Y + N B rho_t v^2)` with nose factor `N = 1/2`,
/// `B = 3/2` and the incompressible `A = (2/3)(1 + ln(2E / 3Y))`, and `m v dv/dx = -F(v)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CavityExpansion {
    /// Projectile mass `m` (kg).
    pub mass: f64,
    /// Nose radius `a` (m).
    pub nose_radius: f64,
    /// Target yield stress `Y` (Pa).
    pub yield_stress: f64,
    /// Target Young's modulus `E` (Pa).
    pub youngs_modulus: f64,
    /// Target density `rho_t` (kg/m^3).
    pub density: f64,
}

impl CavityExpansion {
    /// `(A Y / (N B rho_t), 2 pi a^2 N B rho_t / m)`: with `u = v^2`, `du/dx = -k (u + u_0)`
    /// for these `(u_0, k)`, so `u + u_0` decays as `exp(-k x)`.
    fn decay(&self) -> (f64, f64) {
        let (n, b) = (0.5, 1.5);
        let big_a =
            2.0 / 3.0 * (1.0 + (2.0 * self.youngs_modulus / (3.0 * self.yield_stress)).ln());
        let dynamic = n * b * self.density;
        let rate = 2.0 * std::f64::consts::PI * self.nose_radius.powi(2) * dynamic / self.mass;
        (big_a * self.yield_stress / dynamic, rate)
    }

    /// Depth of penetration into a thick target at striking speed `speed`:
    /// `P = m / (2 pi a^2 N B rho_t) ln(1 + N B rho_t V^2 / (A Y))`.
    pub fn depth(&self, speed: f64) -> f64 {
        let (u0, k) = self.decay();
        (1.0 + speed * speed / u0).ln() / k
    }

    /// Residual velocity after a path `thickness` through the thick-target resistance, zero
    /// if the projectile stops first:
    ///
    /// ```text
    /// v_r^2 = (V^2 + A Y / (N B rho_t)) exp(-2 pi a^2 N B rho_t H / m) - A Y / (N B rho_t)
    /// ```
    ///
    /// A plate is not a thick target: its free faces let it bulge and thin ahead of the
    /// nose, and the nose is only partly engaged on entry and exit. So this is a reference
    /// for a perforation, not a prediction.
    pub fn residual_velocity(&self, speed: f64, thickness: f64) -> f64 {
        let (u0, k) = self.decay();
        ((speed * speed + u0) * (-k * thickness).exp() - u0)
            .max(0.0)
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The coarse Taylor bar's simulation at its initial state, and its body.
    fn coarse_bar() -> (crate::solver::Simulation, Body) {
        let scenario =
            crate::scenario::load(std::path::Path::new("scenarios/taylor_bar_coarse.ron"), &[])
                .unwrap();
        let sim = crate::solver::Simulation::new(&scenario);
        let bar = sim.bodies[0].clone();
        (sim, bar)
    }

    /// A plane of symmetry is the floor only of a cylinder that stood on it: the coarse bar
    /// (lowest nodes half a step above `z = 0`) pushed 0.3 mm down measures its height from
    /// `z = 0`, plus half a step; the same bar lifted 5 mm above the plane measures it from
    /// its own lowest node, as without a plane.
    #[test]
    fn symmetry_floor_is_the_floor_of_a_cylinder_on_it() {
        let (mut sim, bar) = coarse_bar();
        let free = cylinder_metrics(&sim.particles, &bar, None).unwrap();
        let on_plane = cylinder_metrics(&sim.particles, &bar, Some(0.0)).unwrap();
        assert!(
            (on_plane.height - free.height).abs() < 1e-12,
            "{on_plane:?}"
        );
        let p = &mut sim.particles;
        for x in &mut p.position {
            x.z -= 3e-4;
        }
        let pressed = cylinder_metrics(p, &bar, Some(0.0)).unwrap();
        assert!((pressed.height - (free.height - 3e-4)).abs() < 1e-12);
        for (x, r) in p.position.iter_mut().zip(&mut p.reference_position) {
            x.z += 5.3e-3;
            r.z += 5e-3;
        }
        let lifted = cylinder_metrics(p, &bar, Some(0.0)).unwrap();
        assert!((lifted.height - free.height).abs() < 1e-12, "{lifted:?}");
    }

    /// The coarse Taylor bar's initial state: the rim radius is the mean over the rim nodes
    /// of the lattice (cut to a circle of radius 3.91 mm) plus half a step, so it lies
    /// within half a step below the cylinder's radius; turning the bar about its axis leaves
    /// it unchanged while the axis-aligned extents of the bottom layer move; a radial
    /// stretch scales its centre part.
    #[test]
    fn rim_radius_is_the_mean_around_the_rim() {
        let (mut sim, bar) = coarse_bar();
        let half_step = 0.25 * (bar.lattice_steps.x + bar.lattice_steps.y);
        let at_rest = cylinder_metrics(&sim.particles, &bar, None).unwrap();
        assert!(
            at_rest.radius_rim < 0.00391 && at_rest.radius_rim > 0.00391 - half_step,
            "{at_rest:?}"
        );
        let turn = glam::DQuat::from_rotation_z(0.5);
        for x in &mut sim.particles.position {
            *x = turn * *x;
        }
        let turned = cylinder_metrics(&sim.particles, &bar, None).unwrap();
        assert!((turned.radius_rim / at_rest.radius_rim - 1.0).abs() < 1e-12);
        assert!((turned.radius_bottom_layer / at_rest.radius_bottom_layer - 1.0).abs() > 1e-3);
        for x in &mut sim.particles.position {
            *x = DVec3::new(2.0 * x.x, 2.0 * x.y, x.z);
        }
        let stretched = cylinder_metrics(&sim.particles, &bar, None).unwrap();
        let centres = |m: CylinderMetrics| m.radius_rim - half_step;
        assert!((centres(stretched) / centres(at_rest) - 2.0).abs() < 1e-12);
    }

    /// The case of `scenarios/penetration.ron` (docs/validation.md, "Penetration: a rigid rod
    /// into aluminium"): a steel rod (7850 kg/m^3) of L/D = 3 with a hemispherical nose into
    /// 6061-T6511-like aluminium.
    fn design_case() -> CavityExpansion {
        let a = 0.005;
        let volume = std::f64::consts::PI * a * a * (6.0 * a - a)
            + 2.0 / 3.0 * std::f64::consts::PI * a.powi(3);
        CavityExpansion {
            mass: 7850.0 * volume,
            nose_radius: a,
            yield_stress: 276e6,
            youngs_modulus: 68.9e9,
            density: 2710.0,
        }
    }

    /// The case's expected depths, P/D ≈ 2.7 at 600 m/s and 4.9 at 900 m/s (the model's 2.741
    /// and 4.933 are the "cavity expansion P/D" column of docs/validation.md, "Penetration: a
    /// rigid rod into aluminium" and "Perforation: a rigid rod through a plate").
    #[test]
    fn cavity_expansion_matches_the_design_values() {
        let d = 0.01;
        let p600 = design_case().depth(600.0) / d;
        let p900 = design_case().depth(900.0) / d;
        assert!((p600 - 2.7).abs() < 0.05, "{p600}");
        assert!((p900 - 4.9).abs() < 0.05, "{p900}");
    }

    /// The residual velocity is the same integral of the resistance as the depth: it is the
    /// striking speed through no thickness, and zero through the whole depth of
    /// penetration; in between, the speed falls with the path.
    #[test]
    fn cavity_expansion_residual_velocity_is_the_depth_integral() {
        let model = design_case();
        let v = 900.0;
        let depth = model.depth(v);
        assert!((model.residual_velocity(v, 0.0) - v).abs() < 1e-9 * v);
        let at_depth = model.residual_velocity(v, depth);
        assert!(at_depth < 1e-4 * v, "{at_depth}");
        assert_eq!(model.residual_velocity(v, 2.0 * depth), 0.0);
        let (thin, thick) = (
            model.residual_velocity(v, 0.01),
            model.residual_velocity(v, 0.02),
        );
        assert!(thick < thin && thin < v, "{thin} {thick}");
    }
}
