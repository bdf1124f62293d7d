//! Domain decomposition (docs/parallel.md): the nodes of a run spread over ranks, each rank
//! owning the nodes in one part of space and holding copies (ghosts) of the other ranks'
//! nodes near it.
//!
//! The parts are a recursive coordinate bisection (Berger & Bokhari 1987) of the deformable
//! nodes weighted by their cost ([`Partition`]), recomputed when the heaviest part is more
//! than [`REBALANCE_THRESHOLD`] over the mean. Ownership, the ghosts and the partition change
//! only at a new candidate search of the neighbour lists ([`crate::neighbours::VerletSearch`]),
//! so between two searches every rank holds the same nodes.
//!
//! The ghosts are two layers: the first, within the candidate radius `r_c` of the rank's
//! part (its owned nodes' box), holds every node whose row can contain an owned node before
//! the next search; the second, out to `2 r_c`, every node the first layer's rows can
//! contain. The first layer gets rows, shape functions, stress updates and force
//! contributions of its own, computed again from its owners' inputs, as LAMMPS does with
//! `newton off` (Plimpton 1995): so only the ghosts' velocities cross ranks each step
//! ([`Domain::exchange_velocities`]), no position, stress or force does, and every owned
//! node's force is summed from the same terms in the same order as in one process
//! ([`Domain::source_bounds`]).
//!
//! The local nodes are kept in ascending global index, owned and ghosts together, so each
//! body is still a range of nodes and each row is still sorted as in one process.

use std::borrow::Cow;
use std::sync::Arc;

use glam::{DMat3, DVec3};

use super::{Comm, EnergyLedger, Simulation, SingleProcess, Stabilisation};
use crate::integration::{BoundaryFacets, Spread};
use crate::neighbours::{candidate_radius, largest_move_over, NeighbourList, SKIN_FRACTION};
use crate::particles::Motion;
use crate::particles::Particles;
use crate::scatter::{even_bounds, TASKS};

/// The partition is recomputed at a candidate search when the heaviest rank's owned cost
/// exceeds the mean by this factor.
pub const REBALANCE_THRESHOLD: f64 = 1.05;

/// Bisection steps per cut: the cut is found to `2^-60` of its part's extent.
const BISECTION_STEPS: usize = 60;

/// One cut of a recursive coordinate bisection: the `low` ranks of the part below `at`
/// along `axis`, the rest at or above it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cut {
    axis: usize,
    at: f64,
    low: usize,
}

/// A recursive coordinate bisection of space into `parts` parts, one per rank: each part is
/// cut across its longest extent where the cost below is the share of its lower ranks.
#[derive(Clone, Debug, PartialEq)]
pub struct Partition {
    parts: usize,
    /// The cuts in depth-first order, lower side first.
    cuts: Vec<Cut>,
}

impl Partition {
    /// All of space in one part.
    pub fn whole() -> Self {
        Partition {
            parts: 1,
            cuts: Vec::new(),
        }
    }

    /// The bisection of the points `x` with costs `w` (each rank its own, `comm` reducing
    /// over them) into `parts` parts. Every rank computes the same cuts: the reductions are
    /// sums of the costs, exact when the costs are whole numbers.
    pub fn bisect(x: &[DVec3], w: &[f64], parts: usize, comm: &dyn Comm) -> Self {
        let mut partition = Partition {
            parts,
            cuts: Vec::new(),
        };
        let members: Vec<usize> = (0..x.len()).collect();
        partition.cut(x, w, members, parts, comm);
        partition
    }

    fn cut(&mut self, x: &[DVec3], w: &[f64], members: Vec<usize>, parts: usize, comm: &dyn Comm) {
        if parts < 2 {
            return;
        }
        // The part's extent is its costly nodes' (a rigid wall costs nothing).
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &i in members.iter().filter(|&&i| w[i] > 0.0) {
            for k in 0..3 {
                lo[k] = lo[k].min(x[i][k]);
                hi[k] = hi[k].max(x[i][k]);
            }
        }
        comm.min_all(&mut lo);
        comm.max_all(&mut hi);
        let axis = (0..3)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
            .unwrap_or(0);
        let low = parts / 2;
        let below = |at: f64| {
            comm.sum(
                members
                    .iter()
                    .filter(|&&i| x[i][axis] < at)
                    .map(|&i| w[i])
                    .sum(),
            )
        };
        let total = comm.sum(members.iter().map(|&i| w[i]).sum());
        let target = total * low as f64 / parts as f64;
        let (mut a, mut b) = (lo[axis], hi[axis]);
        if a.is_finite() && b.is_finite() {
            for _ in 0..BISECTION_STEPS {
                let mid = 0.5 * (a + b);
                if mid <= a || mid >= b {
                    break;
                }
                if below(mid) < target {
                    a = mid;
                } else {
                    b = mid;
                }
            }
        } else {
            b = 0.0;
        }
        self.cuts.push(Cut { axis, at: b, low });
        let (lower, upper): (Vec<usize>, Vec<usize>) =
            members.into_iter().partition(|&i| x[i][axis] < b);
        self.cut(x, w, lower, low, comm);
        self.cut(x, w, upper, parts - low, comm);
    }

    /// The rank whose part holds `x`.
    pub fn owner(&self, x: DVec3) -> usize {
        let (mut first, mut parts, mut k) = (0, self.parts, 0);
        while parts > 1 {
            let cut = self.cuts[k];
            if x[cut.axis] < cut.at {
                parts = cut.low;
                k += 1;
            } else {
                // Skip the lower side's cuts: a part of `n` ranks has `n - 1`.
                k += cut.low;
                first += cut.low;
                parts -= cut.low;
            }
        }
        first
    }
}

/// What the run's ranks did, for `summary.json`: from the last candidate search (the ghost
/// layers) and summed over the steps (the messages).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParallelCounters {
    /// Number of ranks.
    pub ranks: usize,
    /// Owned nodes of this rank at the last search.
    pub owned: usize,
    /// Ghost nodes of this rank at the last search (both layers).
    pub ghosts: usize,
    /// Bytes this rank sent in the per-step exchange of the ghosts' velocities.
    pub velocity_bytes: f64,
    /// Bytes this rank sent in the per-step exchange of the ghosts' VC corrections `xi`
    /// (none for the other schemes).
    #[serde(default)]
    pub correction_bytes: f64,
    /// Bytes this rank sent at the candidate searches (migrating nodes and new ghosts).
    pub redistribution_bytes: f64,
    /// Per-step exchanges made.
    pub exchanges: u64,
    /// Candidate searches at which the nodes were redistributed.
    pub redistributions: u64,
    /// Redistributions at which the partition was recomputed.
    pub rebalances: u64,
    /// Nodes that moved to another rank, summed over the redistributions.
    pub migrated: u64,
    /// The heaviest rank's owned cost over the mean at the last search.
    pub imbalance: f64,
}

/// The totals over all ranks that an assembled simulation reports in place of its own
/// (it has no neighbour rows of its own).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RankTotals {
    /// Neighbour pairs in the owned nodes' rows.
    pub neighbour_pairs: usize,
    /// Contact pairs in the owned nodes' contact rows.
    pub contact_pairs: usize,
    /// Rank 0's contact candidate searches (each rank searches its own nodes).
    pub contact_searches: u64,
    /// Per-rank counters summed over the ranks (the maxima for `owned`, `imbalance`).
    pub counters: ParallelCounters,
}

/// This rank's share of the nodes: which local nodes it owns, which are ghosts of which
/// layer, and whom it exchanges with. A single process has an inactive domain: every node
/// owned, nothing exchanged.
#[derive(Clone, Debug)]
pub struct Domain {
    comm: Arc<dyn Comm>,
    partition: Partition,
    /// Per local node, its global index, ascending; empty in a single process.
    global: Vec<u32>,
    /// Per local node, whether this rank owns it.
    owned: Vec<bool>,
    /// Per local node, whether it gets a row (owned or in the first ghost layer).
    rows: Vec<bool>,
    /// Per rank, the local owned nodes whose velocities it holds as ghosts, in its order.
    send: Vec<Vec<u32>>,
    /// Per rank, the local ghosts it owns, in the order it sends them.
    receive: Vec<Vec<u32>>,
    /// The number of nodes over all ranks.
    global_nodes: usize,
    /// Per local VC boundary point, its global index, ascending; empty in a single process.
    facet_global: Vec<u32>,
    /// The number of VC boundary points over all ranks.
    global_facets: usize,
    /// Per body, the global index of its first node.
    body_start: Vec<usize>,
    /// The local nodes' positions at the last redistribution.
    reference: Vec<DVec3>,
    /// With kernel contact, how far any two nodes may have come closer since the last
    /// redistribution before the ghosts must be chosen again (m); 0 without contact, where
    /// the neighbour search's own skin bounds every pair that matters.
    margin: f64,
    /// Rank 0's copy of the whole simulation as set up, which [`Simulation::assembled`]
    /// fills with the gathered state for the outputs.
    template: Option<Box<Simulation>>,
    /// In an assembled simulation, the totals over the ranks.
    pub totals: Option<RankTotals>,
    /// This rank's counters.
    pub counters: ParallelCounters,
}

impl Default for Domain {
    fn default() -> Self {
        Domain {
            comm: Arc::new(SingleProcess),
            partition: Partition::whole(),
            global: Vec::new(),
            owned: Vec::new(),
            rows: Vec::new(),
            send: Vec::new(),
            receive: Vec::new(),
            global_nodes: 0,
            facet_global: Vec::new(),
            global_facets: 0,
            body_start: Vec::new(),
            reference: Vec::new(),
            margin: 0.0,
            template: None,
            totals: None,
            counters: ParallelCounters::default(),
        }
    }
}

/// A node's record as it crosses ranks: its global index, [`Particles::pack_node`],
/// [`Stabilisation::pack_node`], its contact stress (the friction layer's state, which
/// the next contact update starts from) and, under a VC scheme, its boundary points
/// ([`FACET_RECORD`]).
fn pack(sim: &Simulation, global: u32, i: usize, out: &mut Vec<f64>) {
    out.push(f64::from(global));
    sim.particles.pack_node(i, out);
    sim.stabilisation.pack_node(i, out);
    let contact = sim.contact.stress.get(i).copied().unwrap_or(DMat3::ZERO);
    out.extend_from_slice(&contact.to_cols_array());
    if sim.discretisation.integration.variationally_consistent() {
        let facets = sim.facets.of_node(i);
        let start = out.len();
        out.push(facets.len() as f64);
        for f in facets {
            let g = sim.domain.facet_global.get(f).map_or(f, |&g| g as usize);
            out.push(g as f64);
            out.extend_from_slice(&sim.facets.area[f].to_array());
        }
        out.resize(start + FACET_RECORD, 0.0);
    }
}

/// Numbers per node in a [`Simulation`]'s contact record.
const CONTACT_RECORD: usize = 9;

/// The most VC boundary points of one node: the six faces of its lattice cell.
const NODE_FACETS: usize = 6;

/// Numbers per node in a record's VC boundary points: their count, then per point its global
/// index and area vector, padded to [`NODE_FACETS`] points.
const FACET_RECORD: usize = 1 + 4 * NODE_FACETS;

/// The local nodes of a set of records ([`unpack`]).
struct Unpacked {
    particles: Particles,
    stabilisation: Stabilisation,
    contact: Vec<DMat3>,
    /// The nodes' VC boundary points, by local node.
    facets: BoundaryFacets,
    /// Their global indices.
    facet_global: Vec<u32>,
}

/// The nodes of `records` (each of [`pack`], in ascending global index, `facet_record`
/// numbers of boundary points at the end) as particles, stabilisation states, contact
/// stresses and boundary points.
fn unpack<'a>(records: impl Iterator<Item = &'a [f64]>, facet_record: usize) -> Unpacked {
    let mut out = Unpacked {
        particles: Particles::default(),
        stabilisation: Stabilisation::default(),
        contact: Vec::new(),
        facets: BoundaryFacets::default(),
        facet_global: Vec::new(),
    };
    for (k, r) in records.enumerate() {
        let (r, points) = r.split_at(r.len() - facet_record);
        let (node, rest) = r[1..].split_at(Particles::RECORD);
        let (stress_points, layer) = rest.split_at(rest.len() - CONTACT_RECORD);
        out.particles.push_packed(node);
        out.stabilisation.push_packed(stress_points);
        out.contact.push(DMat3::from_cols_slice(layer));
        if let Some((&count, points)) = points.split_first() {
            for p in points.chunks_exact(4).take(count as usize) {
                out.facets.node.push(k as u32);
                out.facets.area.push(DVec3::from_slice(&p[1..]));
                out.facet_global.push(p[0] as u32);
            }
        }
    }
    out
}

/// The distance from `x` to the box `[lo, hi]` (infinite for an empty box).
fn box_distance(x: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    if lo.x > hi.x {
        return f64::INFINITY;
    }
    (lo - x).max(x - hi).max(DVec3::ZERO).length()
}

impl Domain {
    /// Whether the nodes are spread over more than one rank.
    pub fn distributed(&self) -> bool {
        !self.global.is_empty() || self.comm.size() > 1
    }

    /// The exchanges and reductions of this run.
    pub fn comm(&self) -> &dyn Comm {
        &*self.comm
    }

    /// [`Self::comm`], shared.
    pub fn shared_comm(&self) -> Arc<dyn Comm> {
        self.comm.clone()
    }

    /// Whether this rank owns local node `i` (every node in a single process): the nodes
    /// that count in sums, minima and checks.
    pub fn owns(&self, i: usize) -> bool {
        self.owned.get(i).copied().unwrap_or(true)
    }

    /// Whether local node `i` gets a neighbour row (the owned nodes and the first ghost
    /// layer).
    pub fn has_row(&self, i: usize) -> bool {
        self.rows.get(i).copied().unwrap_or(true)
    }

    /// The global index of local node `i`.
    pub fn global_node(&self, i: usize) -> usize {
        self.global.get(i).map_or(i, |&g| g as usize)
    }

    /// The index within body `body` of local node `i`.
    pub fn particle(&self, body: usize, i: usize) -> Option<usize> {
        Some(self.global_node(i) - self.body_start.get(body)?)
    }

    /// The bounds of the [`TASKS`] source chunks of a scatter over `n` local nodes: in a
    /// single process `n` cut evenly ([`crate::scatter::even_bounds`]); spread over ranks,
    /// the local nodes of the chunks that cut all nodes evenly by global index, so that every
    /// owned node's sum has the terms and order it has in one process.
    pub fn source_bounds(&self, n: usize) -> [usize; TASKS + 1] {
        self.chunks_by_global(&self.global, self.global_nodes, n)
    }

    /// The [`TASKS`] chunks of `n` local items whose global indices are `global`
    /// (ascending, of `total` over all ranks): `n` cut evenly in a single process; spread
    /// over ranks, the local items of the chunks that cut all `total` evenly by global index.
    fn chunks_by_global(&self, global: &[u32], total: usize, n: usize) -> [usize; TASKS + 1] {
        if self.global.is_empty() {
            return even_bounds(n);
        }
        let chunk = total.div_ceil(TASKS).max(1);
        std::array::from_fn(|t| {
            let first = (t * chunk).min(total);
            global.partition_point(|&g| (g as usize) < first)
        })
    }

    /// `sum_i term(i)` for `K` sums at once over the local nodes this rank owns, bitwise
    /// the same whatever the number of threads ([`crate::scatter::sums`]).
    pub fn owned_sums<const K: usize>(
        &self,
        n: usize,
        term: impl Fn(usize) -> [f64; K] + Sync,
    ) -> [f64; K] {
        crate::scatter::sums(n, |i| if self.owns(i) { term(i) } else { [0.0; K] })
    }

    /// Bring the ghosts' velocities `v^{n+1/2}` up to date from their owners, before the
    /// move; nothing in a single process. That is all that crosses ranks each step: the move
    /// then gives the ghosts their owners' positions bit for bit (the same `x + dt v`), and
    /// the velocity update keeps their velocity before it, as their owners do.
    pub fn exchange_velocities(&mut self, p: &mut Particles) {
        if let Some(bytes) = self.exchange_ghosts(&mut p.velocity) {
            self.counters.velocity_bytes += bytes;
            self.counters.exchanges += 1;
        }
    }

    /// Every ghost's entry of the per-node `values` set to its owner's; the bytes this rank
    /// sent, or `None` in a single process. Collective.
    fn exchange_ghosts(&self, values: &mut [DVec3]) -> Option<f64> {
        // A rank left with no nodes still takes part.
        if !self.distributed() {
            return None;
        }
        let outgoing: Vec<Vec<f64>> = self
            .send
            .iter()
            .map(|nodes| {
                nodes
                    .iter()
                    .flat_map(|&i| values[i as usize].to_array())
                    .collect()
            })
            .collect();
        let bytes = 8.0 * outgoing.iter().map(Vec::len).sum::<usize>() as f64;
        let incoming = self.comm.exchange(outgoing);
        for (slots, m) in self.receive.iter().zip(&incoming) {
            for (&i, v) in slots.iter().zip(m.chunks_exact(3)) {
                values[i as usize] = DVec3::from_slice(v);
            }
        }
        Some(bytes)
    }
}

/// The VC correction on ranks: its sums over the nodes and over the boundary points cut by
/// global index, as [`Domain::source_bounds`] cuts the force's, and the ghosts' `xi` their
/// owners' (the only per-step exchange besides the velocities).
impl Spread for Domain {
    fn owns(&self, node: usize) -> bool {
        Domain::owns(self, node)
    }

    fn node_chunks(&self, n: usize) -> [usize; TASKS + 1] {
        self.source_bounds(n)
    }

    fn facet_chunks(&self, n: usize) -> [usize; TASKS + 1] {
        self.chunks_by_global(&self.facet_global, self.global_facets, n)
    }

    fn share(&mut self, xi: &mut [DVec3]) {
        if let Some(bytes) = self.exchange_ghosts(xi) {
            self.counters.correction_bytes += bytes;
        }
    }

    fn any_failed(&self, failed: bool) -> bool {
        self.comm.any(failed)
    }
}

/// Why a simulation cannot be spread over ranks: more ranks than a deformable body's nodes.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("cannot run on {ranks} processes: {reason}; run it in one process (without mpirun, or with -np 1)")]
pub struct NotDistributable {
    /// The number of ranks asked for.
    pub ranks: usize,
    /// What stands in the way.
    pub reason: String,
}

impl Simulation {
    /// Why this simulation cannot run on `ranks` ranks, if it cannot: a deformable body with
    /// fewer nodes than ranks (docs/parallel.md, "What runs on ranks").
    pub fn distributable(&self, ranks: usize) -> Result<(), NotDistributable> {
        let refuse = |reason: String| Err(NotDistributable { ranks, reason });
        if let Some(body) = self
            .bodies
            .iter()
            .find(|b| !b.rigid() && b.nodes.len() < ranks)
        {
            return refuse(format!(
                "body '{}' has {} nodes, fewer than the ranks",
                body.name,
                body.nodes.len()
            ));
        }
        Ok(())
    }

    /// This simulation spread over the ranks of `comm` ([`Self::distributable`] first):
    /// every rank has set up the same whole simulation; each keeps the nodes of its part of
    /// a bisection of the deformable nodes and its ghosts, rank 0 a copy of the whole for
    /// the outputs. Collective.
    pub fn distribute(mut self, comm: Arc<dyn Comm>) -> Result<Simulation, NotDistributable> {
        self.distributable(comm.size())?;
        let n = self.particles.len();
        let rank = comm.rank();
        let cost: Vec<f64> = (0..n)
            .map(|i| {
                f64::from(u8::from(
                    !self.bodies[self.particles.body[i] as usize].rigid(),
                ))
            })
            .collect();
        let partition =
            Partition::bisect(&self.particles.position, &cost, comm.size(), &SingleProcess);
        // Rank 0's copy keeps the state, not the rows and operators the first step rebuilds.
        self.neighbours = NeighbourList::default();
        self.search = Default::default();
        self.operator = Default::default();
        self.force.clear();
        let template = (rank == 0).then(|| Box::new(self.clone()));
        let mine: Vec<usize> = (0..n)
            .filter(|&i| partition.owner(self.particles.position[i]) == rank)
            .collect();
        let mut records = Vec::new();
        for &i in &mine {
            pack(&self, i as u32, i, &mut records);
        }
        let length = self.record_length();
        let nodes = unpack(records.chunks_exact(length), self.facet_record());
        let margin = if self.in_contact() {
            SKIN_FRACTION * self.contact_radius()
        } else {
            0.0
        };
        self.domain = Domain {
            comm,
            partition,
            global: mine.iter().map(|&i| i as u32).collect(),
            owned: vec![true; mine.len()],
            rows: vec![true; mine.len()],
            send: Vec::new(),
            receive: Vec::new(),
            global_nodes: n,
            facet_global: Vec::new(),
            global_facets: self.facets.len(),
            body_start: self.bodies.iter().map(|b| b.nodes.start).collect(),
            reference: Vec::new(),
            margin,
            template,
            totals: None,
            counters: ParallelCounters::default(),
        };
        self.domain.counters.ranks = self.domain.comm.size();
        self.set_nodes(nodes);
        self.redistribute(false);
        Ok(self)
    }

    /// The bodies' ranges of the local nodes (in ascending global index, so each body's
    /// nodes are consecutive).
    fn set_local_bodies(&mut self) {
        let body = &self.particles.body;
        for (b, range) in self.bodies.iter_mut().enumerate() {
            let start = body.partition_point(|&x| (x as usize) < b);
            let end = body.partition_point(|&x| (x as usize) <= b);
            range.nodes = start..end;
        }
    }

    /// Whether the bodies meet through kernel contact (more than one body).
    fn in_contact(&self) -> bool {
        self.bodies.len() > 1
    }

    /// The largest kernel radius of the contact pairs (m).
    fn contact_radius(&self) -> f64 {
        self.bodies
            .iter()
            .map(|b| b.kernel.radius)
            .fold(0.0, f64::max)
    }

    /// The depths of the two ghost layers (collective). The first holds every node whose
    /// row, stress or contact state an owned node's force reads before the next
    /// redistribution: the nodes within the candidate radius `r_c` of the widest search group
    /// and, with kernel contact, those within two contact radii (a contact partner and the
    /// nodes of its own contact row, whose volumes and dilatations it reads), each widened
    /// by the margin the nodes may close by (the partner's contact stress carries the
    /// history of its rows since the redistribution). The second adds `r_c`: the rows of
    /// the first.
    fn ghost_depths(&self) -> (f64, f64) {
        let r_c = self
            .search_groups()
            .iter()
            .map(|g| candidate_radius(g.radius))
            .fold(0.0, f64::max);
        let contact = if self.in_contact() {
            2.0 * (self.contact_radius() + self.domain.margin)
        } else {
            0.0
        };
        let first = r_c.max(contact);
        (first, first + r_c)
    }

    /// Whether some two nodes may have come closer by more than the margin since the last
    /// redistribution (collective; never without kernel contact).
    pub(super) fn ghosts_stale(&self) -> bool {
        if self.domain.margin == 0.0 || !self.domain.distributed() {
            return false;
        }
        let moved = largest_move_over(
            &self.particles.position,
            &self.domain.reference,
            [false; 3],
            self.domain.comm(),
        );
        2.0 * moved >= self.domain.margin
    }

    /// Numbers per node in a record of [`pack`].
    fn record_length(&self) -> usize {
        1 + Particles::RECORD + self.stabilisation_record() + CONTACT_RECORD + self.facet_record()
    }

    /// Numbers per node in a record's VC boundary points: none unless corrected.
    fn facet_record(&self) -> usize {
        if self.discretisation.integration.variationally_consistent() {
            FACET_RECORD
        } else {
            0
        }
    }

    /// At a candidate search: the partition recomputed if it is out of balance (or
    /// `rebalance`), the owned nodes that left this rank's part sent to their new owners,
    /// and the ghost layers chosen again, whole. Collective.
    pub(super) fn redistribute(&mut self, rebalance: bool) {
        let comm = self.domain.comm.clone();
        let (size, rank) = (comm.size(), comm.rank());
        let (first_layer, reach) = self.ghost_depths();
        let p = &self.particles;
        let owned: Vec<usize> = (0..p.len()).filter(|&i| self.domain.owns(i)).collect();
        // A node's cost: its neighbour row (the work of its shape functions, stress and
        // force) and one more for a deformable node, and its contact row. A rigid node away
        // from contact costs nothing and does not widen its part (Partition::bisect).
        let cost: Vec<f64> = owned
            .iter()
            .map(|&i| {
                let own = if self.bodies[p.body[i] as usize].rigid() {
                    0
                } else {
                    1 + self.neighbours.row_len(i)
                };
                (own + self.contact.row_pairs(i)) as f64
            })
            .collect();
        // The balance the present partition would give once the nodes have moved to it.
        let mut load = vec![0.0; size];
        for (&i, &c) in owned.iter().zip(&cost) {
            load[self.domain.partition.owner(p.position[i])] += c;
        }
        comm.sum_all(&mut load);
        let mean = load.iter().sum::<f64>() / size as f64;
        let heaviest = load.iter().fold(0.0, |a: f64, &b| a.max(b));
        let imbalance = if mean > 0.0 { heaviest / mean } else { 1.0 };
        if rebalance || imbalance > REBALANCE_THRESHOLD {
            let x: Vec<DVec3> = owned.iter().map(|&i| p.position[i]).collect();
            self.domain.partition = Partition::bisect(&x, &cost, size, &*comm);
            self.domain.counters.rebalances += 1;
        }
        self.domain.counters.imbalance = imbalance;
        // Migration: every owned node to the owner of its part.
        let mut outgoing = vec![Vec::new(); size];
        let mut kept: Vec<f64> = Vec::new();
        let mut migrated = 0;
        for &i in &owned {
            let to = self.domain.partition.owner(p.position[i]);
            let out = if to == rank {
                &mut kept
            } else {
                migrated += 1;
                &mut outgoing[to]
            };
            pack(self, self.domain.global[i], i, out);
        }
        let record = self.record_length();
        let mut bytes = 8.0 * outgoing.iter().map(Vec::len).sum::<usize>() as f64;
        let arrived = comm.exchange(outgoing);
        let mut owned_records: Vec<f64> = kept;
        for m in &arrived {
            owned_records.extend_from_slice(m);
        }
        // Every rank's box of owned nodes.
        let (mut lo, mut hi) = (
            vec![f64::INFINITY; 3 * size],
            vec![f64::NEG_INFINITY; 3 * size],
        );
        for r in owned_records.chunks_exact(record) {
            for k in 0..3 {
                lo[3 * rank + k] = lo[3 * rank + k].min(r[1 + k]);
                hi[3 * rank + k] = hi[3 * rank + k].max(r[1 + k]);
            }
        }
        comm.min_all(&mut lo);
        comm.max_all(&mut hi);
        let rank_box = |r: usize| {
            (
                DVec3::from_slice(&lo[3 * r..3 * r + 3]),
                DVec3::from_slice(&hi[3 * r..3 * r + 3]),
            )
        };
        // Ghosts: to each other rank, the owned nodes within the second layer's depth of its box.
        let mut outgoing = vec![Vec::new(); size];
        let mut sent: Vec<Vec<u32>> = vec![Vec::new(); size];
        // Every rank holds each rigid body's first node: its pose is anchored there
        // (`crate::contact`), and the same anchor gives every rank the same normals.
        let anchors: Vec<u32> = self
            .bodies
            .iter()
            .zip(&self.domain.body_start)
            .filter(|(b, _)| b.rigid())
            .map(|(_, &start)| start as u32)
            .collect();
        for (r, out) in outgoing.iter_mut().enumerate().filter(|(r, _)| *r != rank) {
            let (blo, bhi) = rank_box(r);
            for rec in owned_records.chunks_exact(record) {
                let near = box_distance(DVec3::from_slice(&rec[1..4]), blo, bhi) < reach;
                if near || anchors.contains(&(rec[0] as u32)) {
                    out.extend_from_slice(rec);
                    sent[r].push(rec[0] as u32);
                }
            }
        }
        bytes += 8.0 * outgoing.iter().map(Vec::len).sum::<usize>() as f64;
        let ghosts = comm.exchange(outgoing);
        // The local nodes in ascending global index: (global, owned, first layer, owner, record).
        let (mlo, mhi) = rank_box(rank);
        let mut local: Vec<(u32, bool, bool, usize, &[f64])> = owned_records
            .chunks_exact(record)
            .map(|rec| (rec[0] as u32, true, true, rank, rec))
            .collect();
        for (r, m) in ghosts.iter().enumerate() {
            for rec in m.chunks_exact(record) {
                let first = box_distance(DVec3::from_slice(&rec[1..4]), mlo, mhi) < first_layer;
                local.push((rec[0] as u32, false, first, r, rec));
            }
        }
        local.sort_unstable_by_key(|l| l.0);
        let nodes = unpack(local.iter().map(|l| l.4), self.facet_record());
        let mut receive = vec![Vec::new(); size];
        for (k, &(_, owned, _, r, _)) in local.iter().enumerate() {
            if !owned {
                receive[r].push(k as u32);
            }
        }
        let global: Vec<u32> = local.iter().map(|l| l.0).collect();
        let local_index = |g: u32| global.binary_search(&g).expect("an owned node") as u32;
        // In ascending global index, the order the receiver keeps its ghosts in.
        self.domain.send = sent
            .iter_mut()
            .map(|nodes| {
                nodes.sort_unstable();
                nodes.iter().map(|&g| local_index(g)).collect()
            })
            .collect();
        self.domain.owned = local.iter().map(|l| l.1).collect();
        self.domain.rows = local.iter().map(|l| l.2).collect();
        self.domain.receive = receive;
        self.domain.counters.owned = owned_records.len() / record;
        self.domain.counters.ghosts = local.len() - self.domain.counters.owned;
        self.domain.counters.migrated += migrated;
        self.domain.counters.redistributions += 1;
        self.domain.counters.redistribution_bytes += bytes;
        self.domain.global = global;
        self.domain.reference = nodes.particles.position.clone();
        self.set_nodes(nodes);
        self.contact.forget_candidates();
    }

    /// Keep `nodes` as this rank's local nodes.
    fn set_nodes(&mut self, nodes: Unpacked) {
        self.domain.facet_global = nodes.facet_global;
        self.particles = nodes.particles;
        self.stabilisation = nodes.stabilisation;
        self.contact.stress = nodes.contact;
        self.facets = nodes.facets;
        self.set_local_bodies();
    }

    /// The whole simulation as set up, before it was spread over ranks: itself in a single
    /// process, rank 0's copy of it on rank 0 (its bodies are the whole bodies, for the
    /// recorders to open with), and this rank's share on the others.
    pub fn whole(&self) -> &Simulation {
        self.domain.template.as_deref().unwrap_or(self)
    }

    /// Spread over ranks, each free rigid body's nodes whole, in global order, gathered
    /// from every rank: their positions, masses and contact forces (per body; empty for the
    /// other bodies), for the sums of its force, torque and inertia
    /// ([`super::RigidBodies::accelerate`]). `None` in a single process or without free
    /// rigid bodies. Collective.
    pub(super) fn free_rigid_bodies(&self) -> Option<Vec<(Particles, Vec<DVec3>)>> {
        let free = |b: &crate::particles::Body| b.motion == Motion::Rigid;
        if !self.domain.distributed() || !self.bodies.iter().any(free) {
            return None;
        }
        let p = &self.particles;
        let mut mine = Vec::new();
        for body in self.bodies.iter().filter(|b| free(b)) {
            for i in body.nodes.clone().filter(|&i| self.domain.owns(i)) {
                let f = self.contact.force.get(i).copied().unwrap_or(DVec3::ZERO);
                mine.push(f64::from(self.domain.global[i]));
                mine.push(p.mass[i]);
                mine.extend_from_slice(&p.position[i].to_array());
                mine.extend_from_slice(&f.to_array());
            }
        }
        let size = self.domain.comm.size();
        let all = self.domain.comm.exchange(vec![mine; size]);
        let mut nodes: Vec<&[f64]> = all.iter().flat_map(|m| m.chunks_exact(8)).collect();
        nodes.sort_unstable_by_key(|r| r[0] as u32);
        let starts = &self.domain.body_start;
        Some(
            self.bodies
                .iter()
                .enumerate()
                .map(|(b, body)| {
                    let (mut q, mut fc) = (Particles::default(), Vec::new());
                    if free(body) {
                        let end = starts
                            .get(b + 1)
                            .copied()
                            .unwrap_or(self.domain.global_nodes);
                        for r in nodes
                            .iter()
                            .filter(|r| (starts[b]..end).contains(&(r[0] as usize)))
                        {
                            q.mass.push(r[1]);
                            q.position.push(DVec3::from_slice(&r[2..5]));
                            fc.push(DVec3::from_slice(&r[5..8]));
                        }
                    }
                    (q, fc)
                })
                .collect(),
        )
    }

    /// Numbers per node in a [`Stabilisation`] record: none unless stabilised.
    fn stabilisation_record(&self) -> usize {
        if self.discretisation.integration.stabilised() {
            Stabilisation::RECORD
        } else {
            0
        }
    }

    /// The whole simulation as one process would hold it, for the outputs: itself in a
    /// single process; spread over ranks, on rank 0 the set-up copy filled with every rank's
    /// owned nodes, the ledger summed over the ranks and the totals of the counters, and
    /// `None` on the other ranks. Collective.
    pub fn assembled(&self) -> Option<Cow<'_, Simulation>> {
        if !self.domain.distributed() {
            return Some(Cow::Borrowed(self));
        }
        let comm = self.domain.comm();
        let mut mine = Vec::new();
        for i in (0..self.particles.len()).filter(|&i| self.domain.owns(i)) {
            pack(self, self.domain.global[i], i, &mut mine);
        }
        let owned = || (0..self.particles.len()).filter(|&i| self.domain.owns(i));
        let pairs: usize = owned().map(|i| self.neighbours.row_len(i)).sum();
        let contact_pairs: usize = owned().map(|i| self.contact.row_pairs(i)).sum();
        let c = self.domain.counters;
        let mut ledger = self.ledger.to_array();
        comm.sum_all(&mut ledger);
        let mut totals = [
            pairs as f64,
            c.ghosts as f64,
            c.velocity_bytes,
            c.redistribution_bytes,
            c.migrated as f64,
            contact_pairs as f64,
            c.correction_bytes,
        ];
        comm.sum_all(&mut totals);
        let mut largest = [c.owned as f64];
        comm.max_all(&mut largest);
        let gathered = comm.gather(mine);
        let template = self.domain.template.as_ref()?;
        let record = self.record_length();
        let mut records: Vec<&[f64]> = gathered
            .iter()
            .flat_map(|m| m.chunks_exact(record))
            .collect();
        records.sort_unstable_by_key(|r| r[0] as u32);
        let mut view = (**template).clone();
        let nodes = unpack(records.into_iter(), self.facet_record());
        view.particles = nodes.particles;
        view.stabilisation = nodes.stabilisation;
        view.contact.stress = nodes.contact;
        view.facets = nodes.facets;
        view.time = self.time;
        view.step = self.step;
        view.dt = self.dt;
        view.ledger = EnergyLedger::from_array(ledger);
        view.stage_times = self.stage_times.clone();
        view.initial_kinetic = self.initial_kinetic;
        view.constant_basis_nodes = self.constant_basis_nodes;
        view.constant_basis_nodes_max = self.constant_basis_nodes_max;
        view.search.searches = self.search.searches;
        view.domain.totals = Some(RankTotals {
            neighbour_pairs: totals[0] as usize,
            contact_pairs: totals[5] as usize,
            contact_searches: self.contact.searches(),
            counters: ParallelCounters {
                owned: largest[0] as usize,
                ghosts: totals[1] as usize,
                velocity_bytes: totals[2],
                correction_bytes: totals[6],
                redistribution_bytes: totals[3],
                migrated: totals[4] as u64,
                ..c
            },
        });
        Some(Cow::Owned(view))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cuts put the share of the lower ranks' cost below them, and every point has
    /// exactly one owner, for 2 to 5 parts of a jittered lattice.
    #[test]
    fn bisection_balances_the_cost() {
        let mut x = Vec::new();
        for i in 0..12 {
            for j in 0..7 {
                for k in 0..30 {
                    let jitter = ((i * 31 + j * 17 + k * 7) % 11) as f64 * 0.01;
                    x.push(DVec3::new(i as f64 + jitter, j as f64, k as f64 - jitter));
                }
            }
        }
        let w = vec![1.0; x.len()];
        for parts in 2..=5 {
            let partition = Partition::bisect(&x, &w, parts, &SingleProcess);
            let mut count = vec![0usize; parts];
            for &p in &x {
                count[partition.owner(p)] += 1;
            }
            let mean = x.len() as f64 / parts as f64;
            for &c in &count {
                assert!(
                    (c as f64 - mean).abs() <= 0.02 * mean + 30.0,
                    "{parts} parts: {count:?}"
                );
            }
            assert_eq!(count.iter().sum::<usize>(), x.len());
        }
        assert_eq!(Partition::whole().owner(DVec3::ONE), 0);
    }

    /// More ranks than a deformable body's nodes are refused by name; a rigid body with
    /// fewer nodes than ranks is not (it needs no part of its own).
    #[test]
    fn only_more_ranks_than_nodes_are_refused() {
        let sim = |file: &str| {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
            Simulation::new(&crate::scenario::load(&path, &[]).expect("a scenario"))
        };
        let bar = sim("scenarios/taylor_bar_coarse.ron");
        assert_eq!(bar.distributable(8460), Ok(()));
        let too_many = bar.distributable(8461).unwrap_err();
        assert!(
            too_many.reason.contains("'bar' has 8460 nodes"),
            "{too_many}"
        );
        let rod = sim("scenarios/penetration_coarse.ron");
        let [rigid, target] = [0, 1].map(|b| rod.bodies[b].nodes.len());
        assert!(rod.bodies[0].rigid() && rigid < target, "{rigid} {target}");
        assert_eq!(rod.distributable(rigid + 1), Ok(()));
    }

    #[test]
    fn box_distance_is_zero_inside_and_euclidean_outside() {
        let (lo, hi) = (DVec3::ZERO, DVec3::ONE);
        assert_eq!(box_distance(DVec3::splat(0.5), lo, hi), 0.0);
        assert_eq!(box_distance(DVec3::new(2.0, 0.5, 0.5), lo, hi), 1.0);
        assert_eq!(box_distance(DVec3::new(4.0, 5.0, 0.5), lo, hi), 5.0);
        let empty = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        assert_eq!(box_distance(DVec3::ZERO, empty.0, empty.1), f64::INFINITY);
    }
}
