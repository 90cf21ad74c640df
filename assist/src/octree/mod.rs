//! An occupancy octree with OctoMap's sensor model, keys and update rules
//! (`spec/map-and-logs.md`), so the same scans give the same map voxel for voxel.
//!
//! - Log-odds per node in `f32`; a hit adds `+0.847`, a miss `-0.405`, clamped to
//!   `[-2.0, +3.51]`; occupied at `l >= 0`. An inner node holds the maximum of its children.
//! - Depth 16, keys of `key.rs`; a scan from origin `o` marks the voxels its rays cross free and
//!   the end voxels occupied (`ray.rs`), each voxel once per scan, occupied winning; returns
//!   beyond the maximum range only clear space up to it.
//! - Eight leaf children with one value collapse into their parent (pruning); an update inside
//!   a collapsed node expands it first, unless the update could not change it (already at the
//!   clamp in that direction), as OctoMap does.
//!
//! Storage is an arena: nodes are 8 bytes (value and the index of their children's block of
//! eight), blocks are reused after pruning. No pointers, no per-node allocation.

mod batch;
mod io;
pub mod key;
pub mod ray;

pub use key::{KeyFrame, OcKey};

/// Tree depth.
pub const DEPTH: u32 = 16;
const NONE: u32 = u32::MAX;

/// The sensor model, OctoMap's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OccupancyParams {
    /// Voxel edge at the leaves.
    pub resolution_m: f64,
    /// Log-odds added by a hit (`logodds(0.7)`).
    pub hit_log_odds: f32,
    /// Log-odds added by a miss (`logodds(0.4)`).
    pub miss_log_odds: f32,
    /// Lower clamp (`logodds(0.1192)`).
    pub clamp_min_log_odds: f32,
    /// Upper clamp (`logodds(0.971)`).
    pub clamp_max_log_odds: f32,
    /// Occupied at or above this (`logodds(0.5)`).
    pub occupied_log_odds: f32,
    /// Returns farther than this clear space only up to it; `None` for no limit.
    pub max_range_m: Option<f64>,
}

/// `ln(p / (1 - p))` in single precision, as OctoMap's `logodds`.
pub fn log_odds(p: f64) -> f32 {
    (p / (1.0 - p)).ln() as f32
}

impl OccupancyParams {
    /// OctoMap's defaults at `resolution_m`.
    pub fn new(resolution_m: f64) -> Self {
        Self {
            resolution_m,
            hit_log_odds: log_odds(0.7),
            miss_log_odds: log_odds(0.4),
            clamp_min_log_odds: log_odds(0.1192),
            clamp_max_log_odds: log_odds(0.971),
            occupied_log_odds: 0.0,
            max_range_m: None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    log_odds: f32,
    children: u32,
}

/// What one scan insertion did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InsertStats {
    /// Points used.
    pub points: usize,
    /// NaN or infinite points skipped.
    pub non_finite: usize,
    /// Points (or the origin) outside the key range, rejected.
    pub out_of_range: usize,
    /// Voxels updated free.
    pub free_voxels: usize,
    /// Voxels updated occupied.
    pub occupied_voxels: usize,
}

/// A key's Morton code: the child index at each level, root level in the top bits, so the
/// voxels under any node are one run of a sorted list.
pub fn morton(key: OcKey) -> u64 {
    let spread = |v: u16| {
        let mut x = u64::from(v);
        x = (x | (x << 16)) & 0x0000_ff00_00ff;
        x = (x | (x << 8)) & 0x00f0_0f00_f00f;
        x = (x | (x << 4)) & 0x0003_0c30_c30c_30c3;
        (x | (x << 2)) & 0x0009_2492_4924_9249
    };
    spread(key.0[0]) | (spread(key.0[1]) << 1) | (spread(key.0[2]) << 2)
}

/// The child index at `level` of a Morton code.
fn morton_child(code: u64, level: u32) -> usize {
    ((code >> (3 * level)) & 7) as usize
}

/// The occupancy octree.
#[derive(Debug, Clone)]
pub struct OccupancyOctree {
    params: OccupancyParams,
    frame: KeyFrame,
    nodes: Vec<Node>,
    /// Blocks of eight child node indices (`NONE` where a child does not exist).
    blocks: Vec<[u32; 8]>,
    free_blocks: Vec<u32>,
    free_nodes: Vec<u32>,
    root: u32,
    scratch_codes: Vec<u64>,
    scratch_sort: Vec<u64>,
    scratch_recent: batch::Recent,
    scratch_batch: Vec<(u64, bool)>,
}

impl OccupancyOctree {
    /// An empty map.
    pub fn new(params: OccupancyParams) -> Self {
        Self {
            frame: KeyFrame::new(params.resolution_m),
            params,
            nodes: Vec::new(),
            blocks: Vec::new(),
            free_blocks: Vec::new(),
            free_nodes: Vec::new(),
            root: NONE,
            scratch_codes: Vec::new(),
            scratch_sort: Vec::new(),
            scratch_recent: batch::Recent::default(),
            scratch_batch: Vec::new(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &OccupancyParams {
        &self.params
    }

    /// Key conversions.
    pub fn frame(&self) -> &KeyFrame {
        &self.frame
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.nodes.clear();
        self.blocks.clear();
        self.free_blocks.clear();
        self.free_nodes.clear();
        self.root = NONE;
    }

    /// Nodes in the tree (inner and leaves, pruned ones counted once).
    pub fn node_count(&self) -> usize {
        self.nodes.len() - self.free_nodes.len()
    }

    /// Bytes the tree's live nodes and child blocks take, counted the way OctoMap's
    /// `memoryUsage()` counts its own (node count times node size plus the child arrays), so
    /// the two compare.
    pub fn memory_bytes(&self) -> usize {
        let blocks = self.blocks.len() - self.free_blocks.len();
        self.node_count() * std::mem::size_of::<Node>() + blocks * std::mem::size_of::<[u32; 8]>()
    }

    /// Bytes allocated for the storage, spare capacity and free lists included.
    pub fn allocated_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.blocks.capacity() * std::mem::size_of::<[u32; 8]>()
            + (self.free_blocks.capacity() + self.free_nodes.capacity()) * 4
    }

    fn new_node(&mut self, log_odds: f32) -> u32 {
        let node = Node { log_odds, children: NONE };
        match self.free_nodes.pop() {
            Some(i) => {
                self.nodes[i as usize] = node;
                i
            }
            None => {
                self.nodes.push(node);
                (self.nodes.len() - 1) as u32
            }
        }
    }

    fn new_block(&mut self) -> u32 {
        match self.free_blocks.pop() {
            Some(b) => {
                self.blocks[b as usize] = [NONE; 8];
                b
            }
            None => {
                self.blocks.push([NONE; 8]);
                (self.blocks.len() - 1) as u32
            }
        }
    }

    /// The deepest existing node on the way to `key`: its value and depth.
    pub fn search(&self, key: OcKey) -> Option<(f32, u32)> {
        if self.root == NONE {
            return None;
        }
        let mut node = self.root;
        for depth in 0..DEPTH {
            let block = self.nodes[node as usize].children;
            if block == NONE {
                return Some((self.nodes[node as usize].log_odds, depth));
            }
            let child = self.blocks[block as usize][key.child_index(DEPTH - 1 - depth)];
            if child == NONE {
                return None;
            }
            node = child;
        }
        Some((self.nodes[node as usize].log_odds, DEPTH))
    }

    /// Log-odds at a point, `None` where the map knows nothing.
    pub fn log_odds_at(&self, p: [f32; 3]) -> Option<f32> {
        self.search(self.frame.key(p)?).map(|(l, _)| l)
    }

    /// Whether a point lies in an occupied voxel (`None`: unknown or outside the key range).
    pub fn is_occupied(&self, p: [f32; 3]) -> Option<bool> {
        self.log_odds_at(p).map(|l| l >= self.params.occupied_log_odds)
    }

    /// One voxel's update by a hit or a miss: a batch of one.
    pub fn update(&mut self, key: OcKey, hit: bool) {
        self.apply_sorted(&[(morton(key), hit)]);
    }

    /// Applies one scan's updates (Morton code, hit), sorted by code, each voxel at most once:
    /// in one descent that visits every touched node once, pruning and updating each inner
    /// node's value once on the way back, instead of once per voxel. Values do not depend on
    /// the order, so the result is that of OctoMap's voxel-by-voxel `updateNode`.
    fn apply_sorted(&mut self, batch: &[(u64, bool)]) {
        if batch.is_empty() {
            return;
        }
        let created = self.root == NONE;
        if created {
            self.root = self.new_node(0.0);
        }
        self.apply_recursive(self.root, created, batch, 0);
    }

    fn apply_recursive(&mut self, node: u32, just_created: bool, updates: &[(u64, bool)], depth: u32) {
        let (lo, hi) = (self.params.clamp_min_log_odds, self.params.clamp_max_log_odds);
        if depth == DEPTH {
            let delta = if updates[0].1 { self.params.hit_log_odds } else { self.params.miss_log_odds };
            let n = &mut self.nodes[node as usize];
            n.log_odds = (n.log_odds + delta).clamp(lo, hi);
            return;
        }
        if self.nodes[node as usize].children == NONE && !just_created {
            // A pruned node (or an untouched leaf above the leaf depth): leave it when no update
            // could change it, as OctoMap's early exit in `updateNode` does; else expand it.
            let l = self.nodes[node as usize].log_odds;
            if updates.iter().all(|&(_, hit)| if hit { l >= hi } else { l <= lo }) {
                return;
            }
            self.expand(node);
        }
        let level = DEPTH - 1 - depth;
        let mut start = 0;
        while start < updates.len() {
            let pos = morton_child(updates[start].0, level);
            let mut end = start + 1;
            while end < updates.len() && morton_child(updates[end].0, level) == pos {
                end += 1;
            }
            let mut block = self.nodes[node as usize].children;
            if block == NONE {
                block = self.new_block();
                self.nodes[node as usize].children = block;
            }
            let mut child = self.blocks[block as usize][pos];
            let created = child == NONE;
            if created {
                child = self.new_node(0.0);
                self.blocks[block as usize][pos] = child;
            }
            self.apply_recursive(child, created, &updates[start..end], depth + 1);
            start = end;
        }
        if !self.prune(node) {
            self.set_max_of_children(node);
        }
    }

    /// An inner node's value: the maximum of its children's.
    fn set_max_of_children(&mut self, node: u32) {
        let block = self.nodes[node as usize].children;
        if block == NONE {
            return;
        }
        let max = self.blocks[block as usize]
            .iter()
            .filter(|&&c| c != NONE)
            .map(|&c| self.nodes[c as usize].log_odds)
            .fold(f32::NEG_INFINITY, f32::max);
        self.nodes[node as usize].log_odds = max;
    }

    fn expand(&mut self, node: u32) {
        let value = self.nodes[node as usize].log_odds;
        let block = self.new_block();
        for i in 0..8 {
            let c = self.new_node(value);
            self.blocks[block as usize][i] = c;
        }
        self.nodes[node as usize].children = block;
    }

    /// Collapses eight childless children of one value into `node`.
    fn prune(&mut self, node: u32) -> bool {
        let block = self.nodes[node as usize].children;
        if block == NONE {
            return false;
        }
        let children = self.blocks[block as usize];
        let first = children[0];
        if first == NONE {
            return false;
        }
        let value = self.nodes[first as usize].log_odds;
        let collapsible = children
            .iter()
            .all(|&c| c != NONE && self.nodes[c as usize].children == NONE && self.nodes[c as usize].log_odds == value);
        if !collapsible {
            return false;
        }
        self.free_nodes.extend_from_slice(&children);
        self.free_blocks.push(block);
        let n = &mut self.nodes[node as usize];
        n.children = NONE;
        n.log_odds = value;
        true
    }

    /// Inserts one scan: `points` in the world frame seen from `origin`. Its updates are
    /// gathered, sorted and reduced to one per voxel by `batch.rs`, then applied in one descent.
    pub fn insert_scan(&mut self, origin: [f32; 3], points: &[[f32; 3]]) -> InsertStats {
        let mut stats = InsertStats::default();
        let mut codes = std::mem::take(&mut self.scratch_codes);
        let recent = &mut self.scratch_recent;
        codes.clear();
        recent.clear();
        // A Morton code with the hit in its lowest bit, unless it was pushed lately.
        let mut push = |code: u64, hit: bool| {
            let code = (code << 1) | u64::from(hit);
            if !recent.seen(code) {
                codes.push(code);
            }
        };
        let max_range = self.params.max_range_m;
        if origin.iter().all(|c| c.is_finite()) && self.frame.key(origin).is_some() {
            for p in points {
                if !p.iter().all(|c| c.is_finite()) {
                    stats.non_finite += 1;
                    continue;
                }
                let d = [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]];
                let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let within = max_range.is_none_or(|r| f64::from(length) <= r);
                let end = match max_range {
                    // OctoMap: origin + normalised direction * maxrange, in single precision.
                    Some(r) if !within => {
                        let r = r as f32;
                        [0, 1, 2].map(|i| origin[i] + d[i] / length * r)
                    }
                    _ => *p,
                };
                if !ray::walk_ray(&self.frame, origin, end, |_, code| push(code, false)) {
                    stats.out_of_range += 1;
                    continue;
                }
                if within {
                    if let Some(k) = self.frame.key(*p) {
                        push(morton(k), true);
                    }
                }
                stats.points += 1;
            }
        } else {
            stats.out_of_range += points.len();
        }
        batch::radix_sort(&mut codes, &mut self.scratch_sort);
        let mut updates = std::mem::take(&mut self.scratch_batch);
        stats.free_voxels = batch::one_per_voxel(&codes, &mut updates);
        stats.occupied_voxels = updates.len() - stats.free_voxels;
        self.apply_sorted(&updates);
        self.scratch_batch = updates;
        self.scratch_codes = codes;
        stats
    }

    /// Every leaf (pruned nodes as one leaf of their depth): key of its first voxel, depth and
    /// log-odds, depth-first in child order.
    pub fn leaves(&self) -> Vec<(OcKey, u32, f32)> {
        let mut out = Vec::new();
        if self.root != NONE {
            self.collect(self.root, [0, 0, 0], 0, &mut out);
        }
        out
    }

    fn collect(&self, node: u32, key: [u16; 3], depth: u32, out: &mut Vec<(OcKey, u32, f32)>) {
        let n = self.nodes[node as usize];
        if n.children == NONE {
            out.push((OcKey(key), depth, n.log_odds));
            return;
        }
        let level = DEPTH - 1 - depth;
        for (i, &c) in self.blocks[n.children as usize].iter().enumerate() {
            if c == NONE {
                continue;
            }
            let mut k = key;
            for (axis, bit) in [(0, 1), (1, 2), (2, 4)] {
                if i & bit != 0 {
                    k[axis] |= 1 << level;
                }
            }
            self.collect(c, k, depth + 1, out);
        }
    }

    /// Occupied leaf voxels expanded to the leaf depth: their keys, sorted.
    pub fn occupied_voxels(&self) -> Vec<OcKey> {
        let mut out = Vec::new();
        for (k, depth, l) in self.leaves() {
            if l < self.params.occupied_log_odds {
                continue;
            }
            let span = 1u32 << (DEPTH - depth);
            for dx in 0..span {
                for dy in 0..span {
                    for dz in 0..span {
                        out.push(OcKey([k.0[0] + dx as u16, k.0[1] + dy as u16, k.0[2] + dz as u16]));
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Centres and edges of the occupied leaves (pruned ones as one larger cube), for drawing.
    pub fn occupied_cubes(&self) -> Vec<([f64; 3], f64)> {
        let res = self.params.resolution_m;
        self.leaves()
            .into_iter()
            .filter(|(_, _, l)| *l >= self.params.occupied_log_odds)
            .map(|(k, depth, _)| {
                let edge = res * f64::from(1u32 << (DEPTH - depth));
                let first = self.frame.centre(k);
                (first.map(|c| c - res / 2.0 + edge / 2.0), edge)
            })
            .collect()
    }

    /// Occupied voxels whose centres lie within `radius_m` of `p`.
    pub fn occupied_within(&self, p: [f64; 3], radius_m: f64) -> Vec<[f64; 3]> {
        let r2 = radius_m * radius_m;
        let res = self.params.resolution_m;
        let mut out = Vec::new();
        for (centre, edge) in self.occupied_cubes() {
            // Cubes wholly out of reach are skipped before expanding them.
            let gap: f64 = (0..3).map(|i| ((centre[i] - p[i]).abs() - edge / 2.0).max(0.0).powi(2)).sum();
            if gap > r2 {
                continue;
            }
            let n = (edge / res).round() as i32;
            for i in 0..n {
                for j in 0..n {
                    for k in 0..n {
                        let c = [i, j, k].map(|a| f64::from(a) * res + res / 2.0 - edge / 2.0);
                        let v = [centre[0] + c[0], centre[1] + c[1], centre[2] + c[2]];
                        let d2: f64 = (0..3).map(|a| (v[a] - p[a]).powi(2)).sum();
                        if d2 <= r2 {
                            out.push(v);
                        }
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests;
