//! Fixed-radius search over a cell list: a uniform grid of cubic cells, each holding the
//! points inside it (Hockney & Eastwood, *Computer Simulation Using Particles*, 1981, §8-4;
//! Allen & Tildesley, *Computer Simulation of Liquids*, 2nd ed., 2017, §5.3.2).
//!
//! The cells are half the search radius wide, so a query scans the cells that meet the
//! sphere's bounding box, column by column along `x`: a column whose nearest point lies
//! beyond the radius is skipped, and each column's `x` range is cut to the sphere's chord
//! there. The scanned volume is then close to the sphere's, where a grid of cells one radius
//! wide scans 27 cells (6.4 times the sphere). Points are stored in cell order, each cell's
//! by ascending id, with their coordinates alongside, so a column is one contiguous run.

use glam::DVec3;
use rayon::prelude::*;

/// Cells of the grid per point at most: a scattered cloud (a fragment far from its body)
/// gets wider cells rather than a grid mostly empty.
const MAX_CELLS_PER_POINT: usize = 8;

/// Cell edge as a fraction of the radius the grid is built for.
const CELL_FRACTION: f64 = 0.5;

/// Relative widening of a query's cell ranges (of the cell edge), so that rounding in the
/// cell arithmetic never leaves out a cell holding a point closer than the radius; the
/// distance test itself is exact.
const RANGE_PAD: f64 = 1e-9;

/// A cell list of a set of points, each with the id it is reported by.
#[derive(Clone, Debug, Default)]
pub struct CellList {
    /// Lower corner of the grid (m).
    origin: DVec3,
    /// Cell edge (m).
    cell: f64,
    /// Cells along x, y, z.
    dims: [usize; 3],
    /// Start of each cell's points in [`Self::ids`], one more entry than cells; cell
    /// `(i, j, k)` is number `i + dims[0] (j + dims[1] k)`.
    starts: Vec<u32>,
    /// The points' ids in cell order.
    ids: Vec<u32>,
    /// Their coordinates, in the same order (m).
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
}

impl CellList {
    /// The cell list of the points `positions[id]` for `id` in `ids` (ascending ids keep
    /// each cell ascending), with cells for queries of radius about `radius`.
    pub fn new(positions: &[DVec3], ids: &[u32], radius: f64) -> Self {
        let (lo, hi) = ids
            .par_iter()
            .map(|&i| (positions[i as usize], positions[i as usize]))
            .reduce(
                || (DVec3::INFINITY, DVec3::NEG_INFINITY),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            );
        let extent = hi - lo;
        let limit = MAX_CELLS_PER_POINT * ids.len() + 64;
        let mut cell = CELL_FRACTION * radius;
        let cells_along = |cell: f64| extent.to_array().map(|e| (e / cell).floor() + 1.0);
        let finite = extent.is_finite() && cell.is_finite() && cell > 0.0;
        if !finite {
            // Nothing to grid (no points, or a non-finite one): one cell holds them all.
            cell = f64::INFINITY;
        } else {
            while cells_along(cell).iter().product::<f64>() > limit as f64 {
                cell *= 2.0;
            }
        }
        let dims = if finite {
            cells_along(cell).map(|n| n as usize)
        } else {
            [1, 1, 1]
        };
        let origin = if lo.is_finite() { lo } else { DVec3::ZERO };
        let mut list = CellList {
            origin,
            cell,
            dims,
            ..CellList::default()
        };
        let cells = dims.iter().product::<usize>();
        let of: Vec<u32> = ids
            .par_iter()
            .map(|&i| list.cell_of(positions[i as usize]) as u32)
            .collect();
        let mut starts = vec![0u32; cells + 1];
        for &c in &of {
            starts[c as usize + 1] += 1;
        }
        for c in 0..cells {
            starts[c + 1] += starts[c];
        }
        let mut next = starts.clone();
        let n = ids.len();
        list.ids = vec![0; n];
        list.x = vec![0.0; n];
        list.y = vec![0.0; n];
        list.z = vec![0.0; n];
        for (&id, &c) in ids.iter().zip(&of) {
            let slot = next[c as usize] as usize;
            next[c as usize] += 1;
            let p = positions[id as usize];
            list.ids[slot] = id;
            list.x[slot] = p.x;
            list.y[slot] = p.y;
            list.z[slot] = p.z;
        }
        list.starts = starts;
        list
    }

    /// Cell coordinate along axis `a` of coordinate `t` (clamped to the grid).
    #[inline]
    fn coordinate(&self, a: usize, t: f64) -> usize {
        let c = (t - self.origin[a]) / self.cell;
        // `as usize` saturates: below the grid (or NaN) gives 0.
        (c as usize).min(self.dims[a] - 1)
    }

    /// Number of the cell holding `p`.
    fn cell_of(&self, p: DVec3) -> usize {
        let [i, j, k] = [0, 1, 2].map(|a| self.coordinate(a, p[a]));
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Append to `hits` the id of every point closer to `p` than `radius` (strictly), in
    /// cell order (sort them for id order).
    pub fn within(&self, p: DVec3, radius: f64, hits: &mut Vec<u32>) {
        if self.ids.is_empty() {
            return;
        }
        let r2 = radius * radius;
        let pad = RANGE_PAD * self.cell.min(radius);
        let reach = radius + pad;
        let range = |a: usize| {
            (
                self.coordinate(a, p[a] - reach),
                self.coordinate(a, p[a] + reach),
            )
        };
        // The distance along axis `a` from `p` to the slab of cells numbered `i`.
        let gap = |a: usize, i: usize| {
            let lo = self.origin[a] + i as f64 * self.cell;
            let hi = lo + self.cell;
            ((lo - p[a]).max(p[a] - hi) - pad).max(0.0)
        };
        let (y0, y1) = range(1);
        let (z0, z1) = range(2);
        let unbounded = self.cell.is_infinite();
        for k in z0..=z1 {
            let gz = if unbounded { 0.0 } else { gap(2, k) };
            for j in y0..=y1 {
                let gy = if unbounded { 0.0 } else { gap(1, j) };
                let left = r2 - gy * gy - gz * gz;
                if left <= 0.0 {
                    continue;
                }
                let half = left.sqrt() + pad;
                let i0 = self.coordinate(0, p.x - half);
                let i1 = self.coordinate(0, p.x + half);
                let row = self.dims[0] * (j + self.dims[1] * k);
                let start = self.starts[row + i0] as usize;
                let end = self.starts[row + i1 + 1] as usize;
                // Branch-free: every point of the run is written and the count advances by
                // the test's outcome.
                let (xs, ys, zs) = (
                    &self.x[start..end],
                    &self.y[start..end],
                    &self.z[start..end],
                );
                let ids = &self.ids[start..end];
                let first = hits.len();
                hits.resize(first + ids.len(), 0);
                let slots = &mut hits[first..];
                let mut count = 0;
                for (((&x, &y), &z), &id) in xs.iter().zip(ys).zip(zs).zip(ids) {
                    slots[count] = id;
                    let (dx, dy, dz) = (x - p.x, y - p.y, z - p.z);
                    count += usize::from(dx * dx + dy * dy + dz * dz < r2);
                }
                hits.truncate(first + count);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::tests::lcg;

    fn brute(points: &[DVec3], ids: &[u32], p: DVec3, r: f64) -> Vec<u32> {
        ids.iter()
            .copied()
            .filter(|&i| points[i as usize].distance_squared(p) < r * r)
            .collect()
    }

    /// Random clouds, points at 0.999 and 1.001 of the radius, queries from inside and
    /// outside the grid and radii above and below the grid's: every query equals the brute
    /// force.
    #[test]
    fn queries_equal_brute_force() {
        let mut seed = 3;
        let mut points: Vec<DVec3> = (0..2000)
            .map(|_| DVec3::new(lcg(&mut seed), 0.3 * lcg(&mut seed), 2.0 * lcg(&mut seed)))
            .collect();
        let r = 0.11;
        for k in 0..40 {
            let dir = DVec3::new(lcg(&mut seed) - 0.5, lcg(&mut seed) - 0.5, 0.2).normalize();
            points.push(points[k] + 0.999 * r * dir);
            points.push(points[k] + 1.001 * r * dir);
        }
        let ids: Vec<u32> = (0..points.len() as u32).filter(|i| i % 7 != 3).collect();
        let list = CellList::new(&points, &ids, r);
        let mut queries: Vec<DVec3> = points[..200].to_vec();
        queries.extend([
            DVec3::splat(-0.05),
            DVec3::new(1.05, 0.35, 2.05),
            DVec3::ZERO,
        ]);
        for (q, &p) in queries.iter().enumerate() {
            for radius in [0.3 * r, r, 2.5 * r] {
                let mut hits = Vec::new();
                list.within(p, radius, &mut hits);
                hits.sort_unstable();
                assert_eq!(
                    hits,
                    brute(&points, &ids, p, radius),
                    "query {q}, radius {radius}"
                );
            }
        }
    }

    /// A point far from the rest widens the cells instead of allocating a grid for the
    /// empty space between; queries stay exact.
    #[test]
    fn a_far_point_widens_the_cells() {
        let mut points: Vec<DVec3> = (0..1000)
            .map(|i| DVec3::new((i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64))
            .collect();
        points.push(DVec3::splat(1e6));
        let ids: Vec<u32> = (0..points.len() as u32).collect();
        let list = CellList::new(&points, &ids, 1.5);
        assert!(list.starts.len() <= MAX_CELLS_PER_POINT * ids.len() + 65);
        for &p in &[points[0], points[555], points[1000]] {
            let mut hits = Vec::new();
            list.within(p, 1.5, &mut hits);
            hits.sort_unstable();
            assert_eq!(hits, brute(&points, &ids, p, 1.5));
        }
    }

    /// An empty set and a non-finite point give no panic; the non-finite point is found by
    /// no finite query.
    #[test]
    fn degenerate_sets() {
        let empty = CellList::new(&[], &[], 1.0);
        let mut hits = Vec::new();
        empty.within(DVec3::ZERO, 1.0, &mut hits);
        assert!(hits.is_empty());
        let points = [DVec3::ZERO, DVec3::new(f64::NAN, 0.0, 0.0), DVec3::X * 0.5];
        let list = CellList::new(&points, &[0, 1, 2], 1.0);
        list.within(DVec3::ZERO, 1.0, &mut hits);
        hits.sort_unstable();
        assert_eq!(hits, vec![0, 2]);
    }
}
