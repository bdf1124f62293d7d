//! Fixed-radius neighbour search in the current configuration, stored as CSR lists
//! (docs/method.md, "One time step", stage 2).
//!
//! Row `i` of a [`NeighbourList`] holds every node `j` of the same group (body) with
//! `|x_j - x_i| < radius` of that group, `i` itself included, by ascending node index (nodes
//! generated on a lattice are stored in lattice order, so sorted rows read positions in
//! runs, and sums over rows are reproducible whatever the number of threads). The cell-list
//! search ([`NeighbourList::build`], [`cells`]) is what the solver uses;
//! [`NeighbourList::build_brute_force`] is its slow, obvious twin for tests.
//!
//! The solver keeps the exact lists of the current configuration every step through a
//! [`VerletSearch`]: the cell list is searched with a radius enlarged by a skin, and each
//! step the exact rows are filtered out of those candidate rows by distance. The candidates
//! are searched again only when some node has moved far enough for a pair to cross the skin
//! (the Verlet list of Verlet 1967; Allen & Tildesley, *Computer Simulation of Liquids*,
//! §5.3), so the lists are the same as a fresh search would give, at a fraction of its cost.

use std::ops::Range;

pub mod cells;

use glam::DVec3;
use rayon::prelude::*;

use crate::solver::{Comm, SingleProcess};

pub use cells::CellList;

/// Compressed sparse row neighbour lists: the neighbours of node `i` are
/// `indices[offsets[i]..offsets[i + 1]]`. Per-pair data (shape-function gradients) is
/// stored in arrays aligned with `indices`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NeighbourList {
    /// Row starts; `offsets.len() == nodes + 1`.
    pub offsets: Vec<usize>,
    /// Neighbour node indices (global), row after row.
    pub indices: Vec<u32>,
}

/// One group of nodes searched among themselves: a body's index range, the range of its
/// ghost nodes (images with no row of their own, found in the rows of the group's nodes;
/// [`crate::solver::halo`]) and its search radius.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SearchGroup {
    /// Global node indices of the group (each gets a row).
    pub nodes: Range<usize>,
    /// Global indices of the group's ghost nodes (in rows, without rows of their own).
    pub ghosts: Range<usize>,
    /// The axes the ghosts are mirrored across: a common translation of the group along
    /// one of them is not a rigid motion of the group with its images ([`largest_move_about`]).
    pub mirrored: [bool; 3],
    /// Search radius (m): pairs closer than this are neighbours.
    pub radius: f64,
}

/// Rows handled by one parallel task when building lists.
const ROWS_PER_TASK: usize = 512;

impl NeighbourList {
    /// Number of rows (nodes).
    pub fn nodes(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Total number of stored pairs.
    pub fn pairs(&self) -> usize {
        self.indices.len()
    }

    /// Neighbours of node `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// The length of node `i`'s row, 0 for a node past the last row (the rows of a list
    /// not yet built for the present nodes).
    pub fn row_len(&self, i: usize) -> usize {
        if i + 1 < self.offsets.len() {
            self.offsets[i + 1] - self.offsets[i]
        } else {
            0
        }
    }

    /// Range of node `i`'s row in `indices` (and in every array aligned with it).
    #[inline]
    pub fn row_range(&self, i: usize) -> Range<usize> {
        self.offsets[i]..self.offsets[i + 1]
    }

    /// Rebuild the lists with a cell list per group ([`cells`]), in parallel over rows;
    /// rows are sorted by node index. `points` holds all nodes; nodes outside every group
    /// get empty rows.
    pub fn build(&mut self, points: &[DVec3], groups: &[SearchGroup]) {
        self.build_with(points, points.len(), groups, &mut RowBuffers::default());
    }

    /// [`Self::build`] for the first `rows` of `points` (the ghosts after them get no row),
    /// with buffers kept by the caller from one search to the next.
    fn build_with(
        &mut self,
        points: &[DVec3],
        rows: usize,
        groups: &[SearchGroup],
        buffers: &mut RowBuffers,
    ) {
        let cells: Vec<CellList> = groups
            .iter()
            .map(|g| {
                let ids: Vec<u32> = g
                    .nodes
                    .clone()
                    .chain(g.ghosts.clone())
                    .map(|i| i as u32)
                    .collect();
                CellList::new(points, &ids, g.radius)
            })
            .collect();
        buffers.fill(groups, |group, i, found| {
            let before = found.len();
            cells[group].within(points[i], groups[group].radius, found);
            found[before..].sort_unstable();
        });
        self.assemble(rows, &mut buffers.tasks);
    }

    /// The brute-force twin of [`NeighbourList::build`]: every pair of each group is tested.
    /// Rows are sorted by index.
    pub fn build_brute_force(&mut self, points: &[DVec3], groups: &[SearchGroup]) {
        let mut chunks = Vec::new();
        for group in groups {
            let r2 = group.radius * group.radius;
            let mut counts = Vec::new();
            let mut found = Vec::new();
            for i in group.nodes.clone() {
                let before = found.len();
                for j in group.nodes.clone() {
                    if points[i].distance_squared(points[j]) < r2 {
                        found.push(j as u32);
                    }
                }
                counts.push((found.len() - before) as u32);
            }
            chunks.push((group.nodes.start, counts, found));
        }
        self.assemble(points.len(), &mut chunks);
    }

    /// Lay out per-chunk results `(first row, row counts, indices)` as CSR.
    pub(crate) fn assemble(&mut self, nodes: usize, chunks: &mut [RowChunk]) {
        chunks.sort_by_key(|c| c.0);
        let mut counts = vec![0u32; nodes];
        for (first, c, _) in chunks.iter() {
            counts[*first..*first + c.len()].copy_from_slice(c);
        }
        self.offsets.clear();
        self.offsets.reserve(nodes + 1);
        self.offsets.push(0);
        let mut total = 0usize;
        for c in &counts {
            total += *c as usize;
            self.offsets.push(total);
        }
        // Chunks are sorted by first row and cover disjoint, increasing row ranges, so
        // laying them end to end puts rows in node order; rows of nodes in no group are
        // empty and contribute nothing. (Resized, not cleared: only growth is zeroed.)
        self.indices.resize(total, 0);
        let mut rest = self.indices.as_mut_slice();
        let mut destinations = Vec::with_capacity(chunks.len());
        for (_, _, found) in chunks.iter() {
            let (head, tail) = rest.split_at_mut(found.len());
            destinations.push(head);
            rest = tail;
        }
        destinations
            .into_par_iter()
            .zip(&*chunks)
            .for_each(|(to, (_, _, found))| to.copy_from_slice(found));
    }
}

/// Rows of one task, as [`NeighbourList::assemble`] lays them out: first row, row lengths,
/// the rows end to end.
pub(crate) type RowChunk = (usize, Vec<u32>, Vec<u32>);

/// Rows built in parallel tasks of [`ROWS_PER_TASK`] rows, into buffers kept from one
/// build to the next: fresh buffers of this size come as fresh pages from the system,
/// whose faults cost as much as the filter's distance tests (docs/decisions.md).
#[derive(Clone, Debug, Default)]
struct RowBuffers {
    tasks: Vec<RowChunk>,
}

impl RowBuffers {
    /// For every row `i` of every group `g`, `row(g, i, found)` appends row `i` to `found`.
    fn fill(&mut self, groups: &[SearchGroup], row: impl Fn(usize, usize, &mut Vec<u32>) + Sync) {
        let tasks: Vec<(usize, Range<usize>)> = groups
            .iter()
            .enumerate()
            .flat_map(|(g, group)| {
                let nodes = group.nodes.clone();
                nodes
                    .clone()
                    .step_by(ROWS_PER_TASK)
                    .map(move |start| (g, start..(start + ROWS_PER_TASK).min(nodes.end)))
            })
            .collect();
        self.tasks.resize_with(tasks.len(), Default::default);
        self.tasks
            .par_iter_mut()
            .zip(&tasks)
            .for_each(|((first, counts, found), (g, rows))| {
                *first = rows.start;
                counts.clear();
                found.clear();
                for i in rows.clone() {
                    let before = found.len();
                    row(*g, i, found);
                    counts.push((found.len() - before) as u32);
                }
            });
    }
}

/// Append to `found` the nodes of `candidates` closer to `x` than `sqrt(r2)`, in their
/// order. Without a branch per candidate: every candidate is written and the count
/// advances by the test's outcome.
#[inline]
fn push_within(found: &mut Vec<u32>, candidates: &[u32], points: &[DVec3], x: DVec3, r2: f64) {
    let start = found.len();
    found.resize(start + candidates.len(), 0);
    let slots = &mut found[start..];
    let mut count = 0;
    for &j in candidates {
        slots[count] = j;
        count += usize::from(x.distance_squared(points[j as usize]) < r2);
    }
    found.truncate(start + count);
}

/// Split a CSR-aligned array into one mutable slice per row.
pub fn split_rows_mut<'a, T>(data: &'a mut [T], offsets: &[usize]) -> Vec<&'a mut [T]> {
    let mut rows = Vec::with_capacity(offsets.len().saturating_sub(1));
    let mut rest = data;
    for w in offsets.windows(2) {
        let (row, tail) = rest.split_at_mut(w[1] - w[0]);
        rows.push(row);
        rest = tail;
    }
    rows
}

/// The largest displacement from `then` to `now` about a common translation `T`,
/// `max_k |u_k - T|` with `u_k = now_k - then_k` and `T` the midpoint of the displacements'
/// bounding box (so that points in free flight together do not count as moving). The
/// distance between any two of the points has changed by at most twice this,
/// `|u_i - u_j| <= |u_i - T| + |u_j - T|`: the test of a Verlet skin.
pub fn largest_move(now: &[DVec3], then: &[DVec3]) -> f64 {
    largest_move_about(now, then, [false; 3])
}

/// [`largest_move`] with the components of `T` along the `mirrored` axes set to zero. The
/// points' mirror images across planes normal to those axes move by `R u_k` with `R` the
/// reflection, and `R T = T`, so `|R u_k - T| = |u_k - T|`: the bound then holds for the
/// pairs of a point and an image too, whether or not the image is stored.
pub fn largest_move_about(now: &[DVec3], then: &[DVec3], mirrored: [bool; 3]) -> f64 {
    largest_move_over(now, then, mirrored, &SingleProcess)
}

/// [`largest_move_about`] of the points of all ranks of `comm`, each holding `now` and `then`
/// of its own (collective; duplicates, a rank's ghosts, change nothing).
pub fn largest_move_over(
    now: &[DVec3],
    then: &[DVec3],
    mirrored: [bool; 3],
    comm: &dyn Comm,
) -> f64 {
    let (lo, hi) = now
        .par_iter()
        .zip(then)
        .map(|(x, x0)| (*x - *x0, *x - *x0))
        .reduce(
            || (DVec3::INFINITY, DVec3::NEG_INFINITY),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        );
    let (mut lo, mut hi) = (lo.to_array(), hi.to_array());
    comm.min_all(&mut lo);
    comm.max_all(&mut hi);
    let mut translation = 0.5 * (DVec3::from_array(lo) + DVec3::from_array(hi));
    for (k, &m) in mirrored.iter().enumerate() {
        if m {
            translation[k] = 0.0;
        }
    }
    let largest = now
        .par_iter()
        .zip(then)
        .map(|(x, x0)| (*x - *x0 - translation).length_squared())
        .reduce(|| 0.0, f64::max);
    comm.max(largest).sqrt()
}

/// Exact fixed-radius lists each step, filtered from cell-list candidate lists with a skin.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct VerletSearch {
    /// Candidate rows at radius `radius + skin` about the reference positions.
    candidates: NeighbourList,
    /// Positions at the last candidate search.
    reference: Vec<DVec3>,
    /// Candidate radius of each group at the last search.
    candidate_radii: Vec<f64>,
    /// Candidate searches done so far.
    pub searches: u64,
    /// The search's and the filter's buffers.
    #[serde(skip)]
    buffers: RowBuffers,
}

/// Skin of the candidate lists as a fraction of the search radius.
pub const SKIN_FRACTION: f64 = 0.25;

/// The radius the candidates of a group with search radius `radius` are searched with.
pub fn candidate_radius(radius: f64) -> f64 {
    radius * (1.0 + SKIN_FRACTION)
}

impl VerletSearch {
    /// Write into `out` the exact lists of the first `rows` of `points` for `groups` (the
    /// ghosts after them are found in rows but get none), searching candidates again with
    /// the cell list only when `stale` (the caller's [`Self::stale`] of these points, asked
    /// once: the caller may need it first to choose its ghosts). Row `i` holds the nodes
    /// closer than `row_radius(i)`, capped at its group's radius (with `row_radius` equal to
    /// the group radius these are the rows of [`NeighbourList::build`], up to order). The
    /// ghosts must be the same as at the last search unless the candidates are stale.
    pub fn update(
        &mut self,
        points: &[DVec3],
        rows: usize,
        groups: &[SearchGroup],
        row_radius: &(dyn Fn(usize) -> f64 + Sync),
        out: &mut NeighbourList,
        stale: bool,
    ) {
        if stale {
            let enlarged: Vec<SearchGroup> = groups
                .iter()
                .map(|g| SearchGroup {
                    radius: candidate_radius(g.radius),
                    ..g.clone()
                })
                .collect();
            self.candidates
                .build_with(points, rows, &enlarged, &mut self.buffers);
            self.reference.clear();
            self.reference.extend_from_slice(&points[..rows]);
            self.candidate_radii = enlarged.iter().map(|g| g.radius).collect();
            self.searches += 1;
        }
        self.filter(points, rows, groups, row_radius, out);
    }

    /// Whether the candidates must be searched again for the nodes at `points` (the nodes
    /// with rows, ghosts left out): unless every pair closer than a group's radius now is
    /// among the candidates. No pair of the group, nor of a node and an image of one, can
    /// have closed by more than twice the largest move since the last search
    /// ([`largest_move_about`], about the group's common translation, so that a body in free
    /// flight does not use up the skin).
    /// Over the ranks of `comm`, each with its own nodes (collective): stale on every rank if
    /// on any.
    pub fn stale(&self, points: &[DVec3], groups: &[SearchGroup], comm: &dyn Comm) -> bool {
        let unsearched =
            self.reference.len() != points.len() || self.candidate_radii.len() != groups.len();
        if comm.any(unsearched) {
            return true;
        }
        // Every group's move is reduced, so that every rank makes the same calls.
        let moved: Vec<f64> = groups
            .iter()
            .map(|g| {
                largest_move_over(
                    &points[g.nodes.clone()],
                    &self.reference[g.nodes.clone()],
                    g.mirrored,
                    comm,
                )
            })
            .collect();
        !groups
            .iter()
            .zip(&self.candidate_radii)
            .zip(moved)
            .all(|((g, &rc), moved)| g.radius + 2.0 * moved < rc)
    }

    /// Exact rows from the candidate rows.
    fn filter(
        &mut self,
        points: &[DVec3],
        rows: usize,
        groups: &[SearchGroup],
        row_radius: &(dyn Fn(usize) -> f64 + Sync),
        out: &mut NeighbourList,
    ) {
        let candidates = &self.candidates;
        self.buffers.fill(groups, |group, i, found| {
            let r2 = row_radius(i).min(groups[group].radius).powi(2);
            push_within(found, candidates.row(i), points, points[i], r2);
        });
        out.assemble(rows, &mut self.buffers.tasks);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear congruential generator's next number in `[0, 1)`: random clouds for the
    /// search tests, the same on every machine.
    pub(super) fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    fn sorted_rows(list: &NeighbourList) -> Vec<Vec<u32>> {
        (0..list.nodes())
            .map(|i| {
                let mut r = list.row(i).to_vec();
                r.sort_unstable();
                r
            })
            .collect()
    }

    /// The cell-list lists equal the brute-force lists on random clouds in two groups,
    /// including pairs placed at 0.999 and 1.001 of the radius (just inside / just outside).
    #[test]
    fn cell_list_agrees_with_brute_force() {
        let mut seed = 7;
        let mut points: Vec<DVec3> = (0..1500)
            .map(|_| DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)))
            .collect();
        let radius = 0.12;
        for k in 0..50 {
            let p = points[k];
            let dir = DVec3::new(
                lcg(&mut seed) - 0.5,
                lcg(&mut seed) - 0.5,
                lcg(&mut seed) - 0.5,
            )
            .normalize();
            points.push(p + dir * (0.999 * radius));
            points.push(p + dir * (1.001 * radius));
        }
        let groups = [
            SearchGroup {
                nodes: 0..1000,
                radius,
                ..Default::default()
            },
            SearchGroup {
                nodes: 1000..points.len(),
                radius: 0.8 * radius,
                ..Default::default()
            },
        ];
        let (mut fast, mut slow) = (NeighbourList::default(), NeighbourList::default());
        fast.build(&points, &groups);
        slow.build_brute_force(&points, &groups);
        // Both sort their rows by index: the lists are equal entry for entry.
        assert_eq!(fast.offsets, slow.offsets);
        assert_eq!(fast.indices, slow.indices);
        assert!(fast.row(0).contains(&0));
    }

    /// Over a sequence of random moves, the Verlet lists equal fresh brute-force lists at
    /// every step, and the candidates are searched again only now and then.
    #[test]
    fn verlet_lists_equal_fresh_lists_every_step() {
        let mut seed = 11;
        let mut points: Vec<DVec3> = (0..800)
            .map(|_| DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)))
            .collect();
        let mut search = VerletSearch::default();
        let (mut fast, mut slow) = (NeighbourList::default(), NeighbourList::default());
        for step in 0..60 {
            let radius = 0.15 + 0.002 * (step % 7) as f64;
            let groups = [
                SearchGroup {
                    nodes: 0..500,
                    radius,
                    ..Default::default()
                },
                SearchGroup {
                    nodes: 500..800,
                    radius: 0.1,
                    ..Default::default()
                },
            ];
            let row_radius = |i: usize| if i < 500 { radius } else { 0.1 };
            let stale = search.stale(&points, &groups, &SingleProcess);
            search.update(
                &points,
                points.len(),
                &groups,
                &row_radius,
                &mut fast,
                stale,
            );
            slow.build_brute_force(&points, &groups);
            assert_eq!(fast.offsets, slow.offsets, "step {step}");
            assert_eq!(sorted_rows(&fast), sorted_rows(&slow), "step {step}");
            // A common drift (which alone must not trigger a search) plus random moves.
            let drift = DVec3::new(0.05, -0.02, 0.01);
            for p in &mut points {
                *p += drift
                    + (DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) - 0.5) * 0.004;
            }
        }
        assert!(
            search.searches > 1 && search.searches < 30,
            "{}",
            search.searches
        );
        // A rigid translation alone, however large, needs no new search.
        let groups = [SearchGroup {
            nodes: 0..800,
            radius: 0.15,
            ..Default::default()
        }];
        let full = |_: usize| 0.15;
        let stale = search.stale(&points, &groups, &SingleProcess);
        search.update(&points, points.len(), &groups, &full, &mut fast, stale);
        let searches = search.searches;
        for _ in 0..20 {
            points
                .iter_mut()
                .for_each(|p| *p += DVec3::new(0.3, 0.1, -0.2));
            let stale = search.stale(&points, &groups, &SingleProcess);
            search.update(&points, points.len(), &groups, &full, &mut fast, stale);
            slow.build_brute_force(&points, &groups);
            assert_eq!(sorted_rows(&fast), sorted_rows(&slow));
        }
        assert_eq!(search.searches, searches);
        // Per-row radii below the group's: each row is the brute-force row cut at its own
        // radius.
        let own = |i: usize| 0.08 + 0.07 * (i % 5) as f64 / 4.0;
        let stale = search.stale(&points, &groups, &SingleProcess);
        search.update(&points, points.len(), &groups, &own, &mut fast, stale);
        for (i, row) in sorted_rows(&slow).into_iter().enumerate() {
            let cut: Vec<u32> = row
                .into_iter()
                .filter(|&j| points[i].distance_squared(points[j as usize]) < own(i) * own(i))
                .collect();
            let mut got = fast.row(i).to_vec();
            got.sort_unstable();
            assert_eq!(got, cut, "row {i}");
        }
    }

    /// Points exactly at 0.999 and 1.001 of the radius from one centre: only the inner one
    /// is a neighbour, by both searches.
    #[test]
    fn radius_edge_is_exclusive() {
        let r = 0.5;
        let mut points = vec![DVec3::ZERO];
        for d in [DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 1.0).normalize()] {
            points.push(d * 0.999 * r);
            points.push(-d * 1.001 * r);
        }
        let groups = [SearchGroup {
            nodes: 0..points.len(),
            radius: r,
            ..Default::default()
        }];
        for brute in [false, true] {
            let mut list = NeighbourList::default();
            if brute {
                list.build_brute_force(&points, &groups);
            } else {
                list.build(&points, &groups);
            }
            let mut row = list.row(0).to_vec();
            row.sort_unstable();
            assert_eq!(row, vec![0, 1, 3, 5], "brute force: {brute}");
        }
    }
}
