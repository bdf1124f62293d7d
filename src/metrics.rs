//! Scenario metrics: the Taylor-bar final height and impact-face radius (DESIGN.md §3).

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::particles::{Body, Particles};
use crate::scenario::Shape;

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
    /// Roughness of the impact face, a measure of spurious (oscillatory) modes there: over
    /// the nodes of the initial bottom layer that have all four in-plane lattice neighbours
    /// in it, the RMS of `|x_L - mean_J x_J|` (current positions, `J` the four neighbours),
    /// divided by the in-plane lattice step. A smooth deformation gives about
    /// `h |laplacian x| / 4`, small; a node-to-node oscillation gives its amplitude.
    pub face_roughness: f64,
}

/// Metrics of body `body` if its shape is a cylinder (axis along +z). The impact face is
/// the layer of nodes within half a lattice step of the lowest node.
pub fn cylinder_metrics(particles: &Particles, body: &Body) -> Option<CylinderMetrics> {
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
    let face_roughness = face_roughness(
        &particles.position[body.nodes.clone()],
        &particles.reference_position[body.nodes.clone()],
        s,
    );
    let height_centres = z_max - z_min;
    Some(CylinderMetrics {
        height: height_centres + s.z,
        radius: radius_centres + 0.25 * (s.x + s.y),
        height_centres,
        radius_centres,
        radius_max,
        face_roughness,
    })
}

/// [`CylinderMetrics::face_roughness`] of a body with current positions `x`, reference
/// positions `reference` and lattice steps `s`.
fn face_roughness(x: &[DVec3], reference: &[DVec3], s: DVec3) -> f64 {
    let z_min = reference.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let face: Vec<usize> = (0..reference.len())
        .filter(|&i| reference[i].z <= z_min + 0.5 * s.z)
        .collect();
    let near = 1.01 * s.x;
    let mut sum = 0.0;
    let mut count = 0usize;
    for &l in &face {
        let neighbours: Vec<usize> = face
            .iter()
            .copied()
            .filter(|&j| {
                let d = (reference[j] - reference[l]).truncate().length();
                j != l && d <= near
            })
            .collect();
        if neighbours.len() == 4 {
            let mean = neighbours.iter().map(|&j| x[j]).sum::<DVec3>() / 4.0;
            sum += (x[l] - mean).length_squared();
            count += 1;
        }
    }
    if count == 0 {
        f64::NAN
    } else {
        (sum / count as f64).sqrt() / s.x
    }
}
