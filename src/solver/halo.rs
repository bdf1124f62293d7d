//! Ghost nodes: the mirror images of the deformable bodies' nodes across the scenario's
//! planes of symmetry ([`Boundary::SymmetryPlane`]), the ghost particles of Libersky et al.
//! (1993) at a rigid wall and of LS-DYNA's `*BOUNDARY_SPH_SYMMETRY_PLANE`.
//!
//! A body on a plane of symmetry is the half of a symmetric body: its image across the
//! plane moves as its mirror, `x' = R x`, `v' = R v` with `R` the reflection. The ghosts are
//! the images of the nodes within reach of the plane, laid out after the owned nodes as a
//! distributed-memory run lays out its ghosts from other ranks: positions and velocities are
//! refreshed from their owners every step ([`Halo::refresh`]), the neighbour rows of the
//! owned nodes hold them, and they have no row, stress or integration point of their own.
//!
//! The images' integration points are not computed: by the symmetry of the RK functions
//! built on the mirrored node set, `grad~Psi_I(x_L') = R grad~Psi_I'(x_L)` for the image
//! `L'` of node `L` and `I'` of `I`, and `sigma_L' = R sigma_L R`, so the force of the image
//! points on an owned node `I` is `R` times the force of the owned points on its ghost `I'`
//! ([`Halo::fold`]). That holds for the smoothed schemes' cells and stabilisation only when
//! the cell's image is the cell of the image: the cells are axis-aligned cubes, so the
//! planes must be normal to a coordinate axis (checked on load). A node near planes of two
//! or three axes has ghosts across each and across their intersections. Two planes facing
//! each other on one axis (a plate between them, infinite in that direction) must be
//! farther apart than the ghost layer: the images across both, which would repeat without
//! end, are then out of every node's reach and left out ([`Halo::select`]).

use std::ops::Range;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::Comm;
use crate::boundary::Boundary;
use crate::particles::Particles;

/// A plane of symmetry normal to a coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mirror {
    /// The axis of its normal (0, 1, 2 for x, y, z).
    pub axis: usize,
    /// The plane's coordinate along that axis (m).
    pub offset: f64,
    /// +1 or -1: the sign of the normal into the modelled half.
    pub side: f64,
}

impl Mirror {
    /// Signed distance of `x` from the plane, positive in the modelled half (m).
    pub fn signed_distance(&self, x: DVec3) -> f64 {
        self.side * (x[self.axis] - self.offset)
    }

    /// The image of point `x`.
    pub fn reflect_point(&self, mut x: DVec3) -> DVec3 {
        x[self.axis] = 2.0 * self.offset - x[self.axis];
        x
    }

    /// The image of vector `v` (velocity, force): its normal component reversed.
    pub fn reflect_vector(&self, mut v: DVec3) -> DVec3 {
        v[self.axis] = -v[self.axis];
        v
    }
}

/// The ghost nodes of the planes of symmetry, and the positions and velocities of the owned
/// nodes followed by the ghosts'.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Halo {
    /// The planes of symmetry.
    mirrors: Vec<Mirror>,
    /// Per ghost, its owner (node index; local to the rank on ranks).
    owner: Vec<u32>,
    /// Per ghost, the planes it is the image across: bit `k` for `mirrors[k]`.
    across: Vec<u8>,
    /// Per search group, the range of its ghosts (node indices, after the owned nodes).
    group_ghosts: Vec<Range<usize>>,
    /// Number of owned nodes at the last selection.
    owned: usize,
    /// Owned then ghost positions (m); empty without planes of symmetry.
    #[serde(skip)]
    position: Vec<DVec3>,
    /// Owned then ghost velocities (m/s); empty without planes of symmetry.
    #[serde(skip)]
    velocity: Vec<DVec3>,
}

impl Halo {
    /// The halo of the scenario's planes of symmetry (none: an empty halo that costs
    /// nothing). The planes' normals are along coordinate axes (the scenario's check).
    pub fn new(boundaries: &[Boundary]) -> Self {
        let mirrors = boundaries
            .iter()
            .filter_map(|b| match *b {
                Boundary::SymmetryPlane { point, normal } => {
                    let axis = (0..3).position(|k| normal[k] != 0.0)?;
                    Some(Mirror {
                        axis,
                        offset: point[axis],
                        side: normal[axis].signum(),
                    })
                }
                Boundary::RigidPlane { .. } => None,
            })
            .collect();
        Halo {
            mirrors,
            ..Halo::default()
        }
    }

    /// Whether there are planes of symmetry (and so ghosts to keep).
    pub fn active(&self) -> bool {
        !self.mirrors.is_empty()
    }

    /// The axes the ghosts are mirrored across.
    pub fn mirrored_axes(&self) -> [bool; 3] {
        let mut axes = [false; 3];
        for m in &self.mirrors {
            axes[m.axis] = true;
        }
        axes
    }

    /// Number of ghost nodes.
    pub fn ghosts(&self) -> usize {
        self.owner.len()
    }

    /// Global indices of the ghosts of search group `group`.
    pub fn group_ghosts(&self, group: usize) -> Range<usize> {
        self.group_ghosts.get(group).cloned().unwrap_or(0..0)
    }

    /// Choose the ghosts for a search with candidate radius `reach[g]` in group `g` of
    /// `groups` (ranges of owned nodes): the image across a set of planes of every node
    /// closer to each of them than the reach plus the depth the group's nodes have crossed
    /// the plane by (a node past the plane brings the images nearer to it). Any node and
    /// image closer than the reach is then a stored pair, and no pair of a node and an
    /// unstored image can come closer than the search radius before the candidates are
    /// stale ([`crate::neighbours::largest_move_about`]). Then [`Self::refresh`].
    ///
    /// On ranks `p` holds this rank's nodes, owned and ghosts ([`super::Domain`]), and the
    /// depths are the largest over the ranks (collective): each rank keeps the images that
    /// one process keeps of its nodes, in the same order.
    pub fn select(
        &mut self,
        p: &Particles,
        groups: &[Range<usize>],
        reach: &[f64],
        comm: &dyn Comm,
    ) {
        self.owner.clear();
        self.across.clear();
        self.group_ghosts.clear();
        self.owned = p.len();
        let sets: Vec<u8> = (1..1u8 << self.mirrors.len())
            .filter(|&set| self.one_per_axis(set))
            .collect();
        for (nodes, &reach) in groups.iter().zip(reach) {
            let start = p.len() + self.owner.len();
            let mut depth: Vec<f64> = self
                .mirrors
                .iter()
                .map(|m| {
                    p.position[nodes.clone()]
                        .iter()
                        .map(|&x| -m.signed_distance(x))
                        .fold(0.0, f64::max)
                })
                .collect();
            comm.max_all(&mut depth);
            for &set in &sets {
                for i in nodes.clone() {
                    let near = self.mirrors.iter().enumerate().all(|(k, m)| {
                        set & (1 << k) == 0 || m.signed_distance(p.position[i]) < reach + depth[k]
                    });
                    if near {
                        self.owner.push(i as u32);
                        self.across.push(set);
                    }
                }
            }
            self.group_ghosts.push(start..p.len() + self.owner.len());
        }
        self.refresh(p);
    }

    /// Whether the planes of `set` are normal to distinct axes. Two planes facing each other
    /// across a body would make images of images without end; the body between them is
    /// wider than the ghost layer (the scenario's check), so the images across both are
    /// beyond the reach of every node and are left out.
    fn one_per_axis(&self, set: u8) -> bool {
        let mut seen = [false; 3];
        self.mirrors
            .iter()
            .enumerate()
            .filter(|(k, _)| set & (1 << k) != 0)
            .all(|(_, m)| !std::mem::replace(&mut seen[m.axis], true))
    }

    /// `x` reflected across the planes of `set`, as a point (`point`) or a vector.
    fn image(&self, set: u8, x: DVec3, point: bool) -> DVec3 {
        self.mirrors
            .iter()
            .enumerate()
            .filter(|(k, _)| set & (1 << k) != 0)
            .fold(x, |y, (_, m)| {
                if point {
                    m.reflect_point(y)
                } else {
                    m.reflect_vector(y)
                }
            })
    }

    /// Bring the ghosts' positions and velocities up to date from their owners.
    pub fn refresh(&mut self, p: &Particles) {
        if !self.active() {
            return;
        }
        let (mut position, mut velocity) = (
            std::mem::take(&mut self.position),
            std::mem::take(&mut self.velocity),
        );
        self.extend_into(&p.position, &mut position, true);
        self.extend_into(&p.velocity, &mut velocity, false);
        (self.position, self.velocity) = (position, velocity);
    }

    /// `out` = the field `owned` of the owned nodes followed by its images at the ghosts, as
    /// points (`point`) or vectors.
    fn extend_into(&self, owned: &[DVec3], out: &mut Vec<DVec3>, point: bool) {
        out.clear();
        out.extend_from_slice(owned);
        out.extend(
            self.owner
                .iter()
                .zip(&self.across)
                .map(|(&i, &set)| self.image(set, owned[i as usize], point)),
        );
    }

    /// The owned nodes' positions `owned` followed by the ghosts' (the owned alone without
    /// planes of symmetry).
    pub fn positions<'a>(&'a self, owned: &'a [DVec3]) -> &'a [DVec3] {
        if self.active() {
            &self.position
        } else {
            owned
        }
    }

    /// The owned nodes' velocities `owned` followed by the ghosts'.
    pub fn velocities<'a>(&'a self, owned: &'a [DVec3]) -> &'a [DVec3] {
        if self.active() {
            &self.velocity
        } else {
            owned
        }
    }

    /// A vector field of the owned nodes followed by its images at the ghosts.
    pub fn extend(&self, owned: &[DVec3]) -> Vec<DVec3> {
        let mut out = Vec::with_capacity(owned.len() + self.ghosts());
        self.extend_into(owned, &mut out, false);
        out
    }

    /// Add the force on each ghost, reflected, to its owner, in ghost order (so the sum is
    /// the same whatever the number of threads), and drop the ghosts' entries: `force` holds
    /// the owned nodes then the ghosts.
    pub fn fold(&self, force: &mut Vec<DVec3>) {
        if !self.active() {
            return;
        }
        let owned = self.owned;
        for (k, (&i, &set)) in self.owner.iter().zip(&self.across).enumerate() {
            let f = self.image(set, force[owned + k], false);
            force[i as usize] += f;
        }
        force.truncate(owned);
    }
}
