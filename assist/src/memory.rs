//! The hazard memory: what the sensor has seen near the vehicle, kept between scans in
//! world-frame sparse voxels, so a thin obstacle hit once stays an obstacle although later scans
//! miss it, and the assist evaluates one point per voxel instead of every return.
//!
//! **Scan work** (once per scan), in two parts. [`ScanDigest::new`] is a pure function of the
//! scan and the settings, so it runs on any thread (the console runs it off the control loop):
//! it sets the moving returns aside, locates each static one (chunk, cell, its box in the cell)
//! and groups them by chunk, and bins the rays by direction for the clearing
//! ([`ScanDigest::remake`] does the same in the buffers of a digest the memory is done with).
//! The memory then takes the digest ([`HazardMemory::begin_digest`]) and, in slices of a
//! budget a control loop can spread over its cycles ([`HazardMemory::advance`]), its updates
//! and then the sweep;
//! [`HazardMemory::insert`] does it all at once. Between slices the memory holds what the last
//! sweep kept plus the updates taken so far (nothing is cleared before the sweep), so a cycle
//! that reads it mid-scan misses nothing the previous scan left.
//! - Each static return (speed at or below `moving_threshold_mps`) lands in the voxel of edge
//!   `memory_voxel_m` that holds it. A voxel keeps the box spanned by the returns it stands for
//!   (single precision, world frame), the time it was last hit and a miss count. The updates of
//!   one chunk are taken together, so its tables are fetched once a scan.
//! - Returns that move replace the last scan's moving points; they are carried forward by their
//!   velocity and forgotten `memory_moving_s` after their capture, never stored in voxels.
//! - A voxel not hit by this scan gains a miss only when one of this scan's rays passed through
//!   its box (grown by a quarter voxel) and ended at least `memory_hit_margin_m` beyond it: the
//!   ray saw through it. A hit resets the count. `memory_clear_scans` (at least 2) misses clear
//!   the voxel, so one scan that misses a thin pole, or that does not look, never does. To find
//!   the rays that may pass a voxel, the scan's returns are binned by direction from the sensor
//!   on a cube map (of returns that follow each other into one voxel, the first ray only);
//!   each candidate is decided by an exact segment-box test. A chunk whose directions hold no
//!   return beyond it (a coarse map of the farthest return) is skipped, and each chunk is
//!   looked through on one scan in [`EVIDENCE_EVERY`], so the sweep's cost is spread over
//!   scans.
//! - A voxel farther than the sensor's range from the sensor, or not hit for `memory_horizon_s`
//!   (checked on its chunk's turn), is dropped. Past `memory_max_voxels` the farthest chunks
//!   are dropped and their voxels counted.
//!
//! **Cycle work** ([`HazardMemory::points_into`], once per control cycle): each voxel within the
//! sensor's range gives the point of its box nearest the vehicle, so no raw return it stands
//! for is nearer the vehicle than its representative (the distances the SEPF and the guards
//! read are never overstated); the moving points follow, carried to the cycle's time. The
//! directions can differ from a raw return's by up to the box's extent over the distance; the
//! braking guard's bound allows for it (`brake.rs`, `BrakeLimits::spread_m`).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::{Point3, Vector3};
use wide::{f32x4, i32x4};

use crate::{AssistConfig, AssistInput, AssistOutput, Avoidance, ObstaclePoint, Region};

/// How a return moves, as the source reports it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointMotion {
    /// The surface's velocity, world frame (zero for a static surface or an unknown one).
    pub velocity_mps: Vector3<f64>,
    /// The obstacle it belongs to, when the source knows.
    pub object_id: Option<u32>,
}

/// The memory's settings, taken from [`AssistConfig`]'s `memory_*` keys.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemorySettings {
    /// Voxel edge, metres.
    pub voxel_m: f64,
    /// Voxels farther than this from the sensor are dropped; voxels farther from the vehicle
    /// are not handed to the assist.
    pub range_m: f64,
    /// A voxel not hit for this long is dropped.
    pub horizon_s: f64,
    /// Scans in a row whose rays see through a voxel before it is cleared.
    pub clear_scans: u32,
    /// A ray sees through a voxel only when its return lies this far beyond the voxel's box.
    pub hit_margin_m: f64,
    /// Most voxels kept; the farthest go first.
    pub max_voxels: usize,
    /// Moving points are forgotten this long after their capture.
    pub moving_s: f64,
    /// Returns faster than this are moving points.
    pub moving_threshold_mps: f64,
}

impl MemorySettings {
    /// The settings an assist configuration asks for.
    pub fn of(config: &AssistConfig) -> Self {
        Self {
            voxel_m: config.memory_voxel_m,
            range_m: config.sensor_range_m,
            horizon_s: config.memory_horizon_s,
            clear_scans: config.memory_clear_scans,
            hit_margin_m: config.memory_hit_margin_m,
            max_voxels: config.memory_max_voxels,
            moving_s: config.memory_moving_s,
            moving_threshold_mps: config.moving_threshold_mps,
        }
    }

    /// The longest a voxel's box can be: its diagonal.
    pub fn spread_m(&self) -> f64 {
        self.voxel_m * 3f64.sqrt()
    }
}

/// What the memory holds and has done, for the cycle's record and the run report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MemoryStats {
    /// Returns in the last scan.
    pub points_in: usize,
    /// Static voxels kept.
    pub voxels: usize,
    /// Moving points held from the last scan.
    pub moving: usize,
    /// Returns refused so far: non-finite, or beyond the keys' reach (about 50 km at 5 cm).
    pub rejected: u64,
    /// Voxels cleared so far by rays that saw through them.
    pub cleared: u64,
    /// Voxels dropped so far for leaving the range or the horizon.
    pub expired: u64,
    /// Voxels dropped so far because the memory was full.
    pub overflow: u64,
}

/// A multiplicative hash for the packed voxel keys (the standard SipHash costs more than the
/// rest of an insertion).
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn write_u64(&mut self, key: u64) {
        let h = (key ^ self.0).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.0 = h ^ (h >> 29);
    }
}

type KeyMap = HashMap<u64, u32, BuildHasherDefault<KeyHasher>>;

/// Bits per axis of a packed chunk key; grid indices are offset by half the range.
const KEY_BITS: u32 = 21;
const KEY_HALF: i64 = 1 << (KEY_BITS + CHUNK_BITS - 1);
/// A chunk is `2^CHUNK_BITS` voxels along each axis (0.4 m at 5 cm).
const CHUNK_BITS: u32 = 3;
const CHUNK_EDGE: usize = 1 << CHUNK_BITS;
const CELLS: usize = CHUNK_EDGE * CHUNK_EDGE * CHUNK_EDGE;

/// Steps of a voxel's box within its cell (the box is kept to 1/255 of a voxel, 0.2 mm at 5 cm,
/// rounded outward so it always holds its returns).
const STEPS: f64 = 255.0;

/// One remembered voxel: 16 bytes, so a scan's voxels stay in cache.
#[derive(Debug, Clone, Copy)]
struct Voxel {
    /// The box of its returns within the cell, in 1/255 steps of the edge.
    min: [u8; 3],
    max: [u8; 3],
    /// Which cell of the chunk.
    cell: u16,
    /// Scans in a row whose rays saw through it (on its chunk's turns).
    misses: u8,
    /// When it was last hit, seconds after the memory's first scan (single precision keeps
    /// milliseconds for hours).
    last_hit_s: f32,
}

const _: () = assert!(std::mem::size_of::<Voxel>() == 16);

/// A cube of voxels: the unit the assist's region culls and the cap drops.
///
/// Laid out in cache lines by use: every cycle reads the first line of every chunk (its
/// ball), the second of the chunks it hands out (their voxels and boxes), and only the scans
/// read the third; with the compiler's own order a chunk spread its ball over more lines.
#[derive(Debug, Clone)]
#[repr(C, align(64))]
struct Chunk {
    /// The cube's lowest corner, world frame; everything else is relative to it.
    origin: [f64; 3],
    /// The middle of the box below relative to `origin` and its half-diagonal, kept with it
    /// ([`Chunk::bound`]): every cycle reads them for every chunk.
    mid: Vector3<f64>,
    half_diagonal_m: f64,
    key: u64,
    voxels: Vec<Voxel>,
    /// The voxels' boxes four at a time, as [`Chunk::offsets`] reads them every cycle; the
    /// groups a scan changed (bit `g`: voxels `4g..4g + 4`; a chunk holds at most 512 voxels)
    /// are made again when a cycle next hands the chunk out ([`Chunk::refresh_boxes`]), and
    /// the boxes are read only while none is stale (otherwise made as they are read).
    boxes: Vec<BoxLanes>,
    stale: u128,
    /// Each cell's voxel slot plus one (0: none).
    cells: Box<[u16]>,
    /// The box of every return it took, relative to `origin` (it never shrinks: a bound, not a
    /// fit).
    lo: [f32; 3],
    hi: [f32; 3],
}

const _: () = assert!(std::mem::offset_of!(Chunk, key) + 8 == 64 && std::mem::offset_of!(Chunk, cells) == 128);

/// Four voxels' boxes relative to their chunk's origin, one lane each (a short group's lanes
/// past its end repeat its first voxel and are not read).
#[derive(Debug, Clone, Copy)]
struct BoxLanes {
    lo: [f32x4; 3],
    hi: [f32x4; 3],
}

impl BoxLanes {
    /// The boxes of up to four voxels of edge `voxel_m`: the single-precision arithmetic of
    /// [`Chunk::voxel_box`].
    #[inline(always)]
    fn of(group: &[Voxel], voxel_m: f64) -> Self {
        let step = f32x4::splat((voxel_m / STEPS) as f32);
        let edge = f32x4::splat(voxel_m as f32);
        let mask = i32x4::splat(CHUNK_EDGE as i32 - 1);
        let cell = voxel_lanes(group, |v| i32::from(v.cell));
        let corner = [cell >> (2 * CHUNK_BITS as i32), (cell >> CHUNK_BITS as i32) & mask, cell & mask];
        let base: [f32x4; 3] = std::array::from_fn(|a| corner[a].round_float() * edge);
        Self {
            lo: std::array::from_fn(|a| base[a] + voxel_lanes(group, |v| i32::from(v.min[a])).round_float() * step),
            hi: std::array::from_fn(|a| base[a] + voxel_lanes(group, |v| i32::from(v.max[a])).round_float() * step),
        }
    }
}

impl Chunk {
    /// The centre of its box, as an offset from `from`, and the box's half-diagonal.
    fn ball(&self, from: &Point3<f64>) -> (Vector3<f64>, f64) {
        (self.mid + (Vector3::from(self.origin) - from.coords), self.half_diagonal_m)
    }

    /// Grows the box to hold `lo` and `hi` (relative to the origin), returns of voxels of edge
    /// `voxel_m`, and its ball with it. The ball also holds the voxels' boxes, which are the
    /// returns' boxes rounded outward by up to a step ([`STEPS`]) on each axis, and single
    /// precision's rounding of them.
    fn bound(&mut self, lo: &[f32; 3], hi: &[f32; 3], voxel_m: f64) {
        grow(&mut self.lo, &mut self.hi, lo);
        grow(&mut self.lo, &mut self.hi, hi);
        let lo = Vector3::from(self.lo.map(f64::from));
        let hi = Vector3::from(self.hi.map(f64::from));
        self.mid = (lo + hi) * 0.5;
        self.half_diagonal_m = (hi - lo).norm() * 0.5 + voxel_m * 3f64.sqrt() / STEPS + 1e-6;
    }

    /// `from` relative to the chunk's origin, in single precision.
    fn local(&self, from: &Point3<f64>) -> [f32; 3] {
        [(from.x - self.origin[0]) as f32, (from.y - self.origin[1]) as f32, (from.z - self.origin[2]) as f32]
    }

    /// A voxel's box relative to the chunk's origin, for voxels of edge `voxel_m`.
    fn voxel_box(v: &Voxel, voxel_m: f64) -> ([f32; 3], [f32; 3]) {
        let corner = cell_corner(v.cell);
        let step = (voxel_m / STEPS) as f32;
        let edge = voxel_m as f32;
        let lo = std::array::from_fn(|a| corner[a] as f32 * edge + f32::from(v.min[a]) * step);
        let hi = std::array::from_fn(|a| corner[a] as f32 * edge + f32::from(v.max[a]) * step);
        (lo, hi)
    }

    /// Each voxel's nearest point to `at` (relative to the chunk's origin, as [`Chunk::local`]
    /// gives it), as an offset from `at`, and its square, for voxels of edge `voxel_m`; `each`
    /// takes the voxel's index, the offset and the square. Four voxels at a time: the same
    /// single-precision arithmetic as [`Chunk::voxel_box`] and a clamp, so the same numbers,
    /// from the boxes kept while they are fresh.
    #[inline(always)]
    fn offsets(&self, at: &[f32; 3], voxel_m: f64, mut each: impl FnMut(usize, [f32; 3], f32)) {
        let at = at.map(f32x4::splat);
        let mut emit = |g: usize, len: usize, b: &BoxLanes| {
            let d: [f32x4; 3] = std::array::from_fn(|a| at[a].fast_max(b.lo[a]).fast_min(b.hi[a]) - at[a]);
            let squared = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).to_array();
            let [x, y, z] = d.map(f32x4::to_array);
            for k in 0..len {
                each(g * 4 + k, [x[k], y[k], z[k]], squared[k]);
            }
        };
        if self.stale == 0 {
            for (g, (group, b)) in self.voxels.chunks(4).zip(&self.boxes).enumerate() {
                emit(g, group.len(), b);
            }
        } else {
            for (g, group) in self.voxels.chunks(4).enumerate() {
                emit(g, group.len(), &BoxLanes::of(group, voxel_m));
            }
        }
    }

    /// Marks voxel `i`'s group of kept boxes stale.
    fn touch(&mut self, i: usize) {
        self.stale |= 1 << (i / 4);
    }

    /// Makes the kept boxes of the groups a scan changed again.
    fn refresh_boxes(&mut self, voxel_m: f64) {
        if self.stale == 0 {
            return;
        }
        let empty = BoxLanes { lo: [f32x4::ZERO; 3], hi: [f32x4::ZERO; 3] };
        self.boxes.resize(self.voxels.len().div_ceil(4), empty);
        let mut stale = self.stale;
        while stale != 0 {
            let g = stale.trailing_zeros() as usize;
            stale &= stale - 1;
            // A group past the end (the last voxel of a full group removed) has gone.
            if 4 * g < self.voxels.len() {
                self.boxes[g] = BoxLanes::of(&self.voxels[4 * g..(4 * g + 4).min(self.voxels.len())], voxel_m);
            }
        }
        self.stale = 0;
    }

    /// Removes voxel `i` (the last one takes its place).
    fn remove(&mut self, i: usize) {
        let gone = self.voxels.swap_remove(i);
        // The last voxel moved to `i` (the last group's lanes past its new end are not read).
        self.touch(i);
        self.cells[usize::from(gone.cell)] = 0;
        if let Some(moved) = self.voxels.get(i) {
            self.cells[usize::from(moved.cell)] = i as u16 + 1;
        }
    }
}

/// The nearest static voxel point found so far, for [`HazardMemory::nearest`]: its distance,
/// its place in storage order (chunk, voxel), which decides a tie as a search in that order
/// would, so the answer does not depend on the order the chunks are looked through in, and its
/// offset from the vehicle.
struct NearestVoxel {
    best: Option<(f64, (usize, usize), Vector3<f64>)>,
    /// The squared distance, in single precision, beyond which no voxel can beat or tie it.
    beyond2: f32,
}

impl Default for NearestVoxel {
    fn default() -> Self {
        Self { best: None, beyond2: f32::INFINITY }
    }
}

impl NearestVoxel {
    /// Takes the voxel at `place` whose nearest point is `d` from the vehicle (`squared` its
    /// squared length).
    #[inline(always)]
    fn consider(&mut self, d: &[f32; 3], squared: f32, place: (usize, usize)) {
        // Most voxels are farther than the best by far more than single precision's rounding:
        // they cost no double-precision distance.
        if squared > self.beyond2 {
            return;
        }
        let offset = Vector3::new(f64::from(d[0]), f64::from(d[1]), f64::from(d[2]));
        let n = offset.norm();
        if self.best.is_none_or(|(b, at, _)| n < b || (n == b && place < at)) {
            self.best = Some((n, place, offset));
            self.beyond2 = ((n + NEAR_SLACK_M) * (n + NEAR_SLACK_M)) as f32;
        }
    }

    /// Whether no voxel of a chunk whose ball comes `near` can beat or tie the best (the margin
    /// allows for single precision in the voxels' distances).
    fn skips(&self, near: f64) -> bool {
        self.best.is_some_and(|(d, _, _)| d + NEAR_SLACK_M < near)
    }

    /// Takes every voxel of chunk `c`, for a vehicle at `position_m`.
    fn look_through(&mut self, c: usize, chunk: &Chunk, position_m: &Point3<f64>, voxel_m: f64) {
        chunk.offsets(&chunk.local(position_m), voxel_m, |v, d, squared| self.consider(&d, squared, (c, v)));
    }
}

/// `f` of each of up to four voxels, in lanes (a short group repeats its first voxel in the
/// lanes past its end, which are not read).
#[inline(always)]
fn voxel_lanes(group: &[Voxel], f: impl Fn(&Voxel) -> i32) -> i32x4 {
    i32x4::new(std::array::from_fn(|k| f(group.get(k).unwrap_or(&group[0]))))
}

/// A cell's position in its chunk, in voxels along each axis.
fn cell_corner(cell: u16) -> [u16; 3] {
    let mask = CHUNK_EDGE as u16 - 1;
    [cell >> (2 * CHUNK_BITS), (cell >> CHUNK_BITS) & mask, cell & mask]
}

/// Grows the box `[lo, hi]` to hold `at`.
fn grow(lo: &mut [f32; 3], hi: &mut [f32; 3], at: &[f32; 3]) {
    for ((l, h), &c) in lo.iter_mut().zip(hi.iter_mut()).zip(at) {
        *l = l.min(c);
        *h = h.max(c);
    }
}

/// Where the scan being taken stands: its digest, the next update to take, and once all are
/// in, the next chunk the sweep looks at.
#[derive(Debug, Clone)]
struct Pending {
    digest: ScanDigest,
    next_group: usize,
    next_update: usize,
    sweep: Option<usize>,
}

/// A moving return from the last scan.
#[derive(Debug, Clone, Copy)]
struct Moving {
    position_m: Point3<f64>,
    motion: PointMotion,
}

/// One static return as the memory takes it: the cell of its chunk and its box within the
/// cell (rounded outward), 8 bytes.
#[derive(Debug, Clone, Copy)]
struct Update {
    cell: u16,
    min: [u8; 3],
    max: [u8; 3],
}

/// The updates of one chunk: its key, where they start in [`ScanDigest::updates`], and the box
/// of their returns relative to the chunk's origin.
#[derive(Debug, Clone, Copy)]
struct Group {
    key: u64,
    start: u32,
    lo: [f32; 3],
    hi: [f32; 3],
}

/// One scan made ready for the memory, by a pure function of the scan and the memory's
/// settings, so it can be built on any thread (the console builds it beside the sensor, off the
/// control loop): the moving returns set aside, the static ones located (chunk, cell, box within
/// the cell) and grouped by chunk, so taking them touches each chunk's tables once, and the
/// rays binned by direction for the clearing. [`HazardMemory::begin_digest`] takes it.
///
/// A digest the memory has finished with ([`HazardMemory::take_finished`]) can be made again
/// for the next scan ([`ScanDigest::remake`]): its buffers are reused, so a scan costs no
/// allocation and no fresh pages once they have grown (for a dense scan, megabytes).
#[derive(Debug, Clone, Default)]
pub struct ScanDigest {
    voxel_m: f64,
    moving_threshold_mps: f64,
    time_s: f64,
    origin_m: Point3<f64>,
    points_in: usize,
    rejected: u64,
    moving: Vec<Moving>,
    groups: Vec<Group>,
    updates: Vec<Update>,
    bins: DirectionBins,
    scratch: DigestScratch,
}

/// What making a digest needs between its passes, kept with it so a remade digest allocates
/// nothing.
#[derive(Debug, Clone, Default)]
struct DigestScratch {
    index: KeyMap,
    origins: Vec<[f64; 3]>,
    /// Each located voxel update with its group, in scan order.
    located: Vec<(u32, Update)>,
    /// The same, in group order.
    grouped: Vec<Update>,
    next: Vec<u32>,
    slot_of: Vec<u32>,
    /// The returns whose rays the bins take: every moving one, and of the static ones that
    /// follow each other into one voxel, the first.
    rays: Vec<u32>,
}

impl ScanDigest {
    /// The digest of one scan for a memory with `settings`: `positions` are its returns in the
    /// world frame, `motions` their velocities and objects (same length, or empty for a source
    /// that reports neither), seen from `origin_m` at `time_s`.
    pub fn new(
        settings: &MemorySettings,
        time_s: f64,
        origin_m: &Point3<f64>,
        positions: &[Point3<f64>],
        motions: &[PointMotion],
    ) -> Self {
        let mut digest = Self::default();
        digest.remake(settings, time_s, origin_m, positions, motions);
        digest
    }

    /// Makes this digest again for another scan (as [`ScanDigest::new`] makes one), reusing its
    /// buffers.
    pub fn remake(
        &mut self,
        settings: &MemorySettings,
        time_s: f64,
        origin_m: &Point3<f64>,
        positions: &[Point3<f64>],
        motions: &[PointMotion],
    ) {
        let threshold2 = settings.moving_threshold_mps * settings.moving_threshold_mps;
        let mut rejected = 0;
        self.moving.clear();
        self.groups.clear();
        self.updates.clear();
        let DigestScratch { index, origins, located, grouped, next, slot_of, rays } = &mut self.scratch;
        let groups = &mut self.groups;
        index.clear();
        origins.clear();
        located.clear();
        rays.clear();
        // Pass 1: locate each static return and number its chunk's group (neighbouring rays
        // mostly land in the chunk of the one before, which costs no lookup, and often in its
        // voxel, whose update then grows instead of another being made).
        let mut last: Option<(u64, u32)> = None;
        for (i, p) in positions.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                rejected += 1;
                continue;
            }
            let motion = motions.get(i).copied().unwrap_or_default();
            if motion.velocity_mps.norm_squared() > threshold2 {
                self.moving.push(Moving { position_m: *p, motion });
                rays.push(i as u32);
                continue;
            }
            let Some((key, cell, within)) = locate(settings.voxel_m, p) else {
                rejected += 1;
                continue;
            };
            let g = match last {
                Some((k, g)) if k == key => g,
                _ => {
                    let next = groups.len() as u32;
                    let g = *index.entry(key).or_insert(next);
                    if g == next {
                        let (lo, hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                        groups.push(Group { key, start: 0, lo, hi });
                        origins.push(chunk_origin(settings.voxel_m, key));
                    }
                    last = Some((key, g));
                    g
                }
            };
            let group = &mut groups[g as usize];
            let o = &origins[g as usize];
            let local = [(p.x - o[0]) as f32, (p.y - o[1]) as f32, (p.z - o[2]) as f32];
            grow(&mut group.lo, &mut group.hi, &local);
            // Rounded outward, so the box holds the return.
            let (mut min, mut max) = ([0u8; 3], [0u8; 3]);
            for a in 0..3 {
                // `f` is in [0, 255): through `i32`, whose conversion is one instruction.
                let f = within[a] * STEPS;
                let t = f as i32;
                min[a] = t as u8;
                max[a] = (t + i32::from(f64::from(t) < f)).min(255) as u8;
            }
            match located.last_mut() {
                Some((lg, u)) if *lg == g && u.cell == cell => {
                    for a in 0..3 {
                        u.min[a] = u.min[a].min(min[a]);
                        u.max[a] = u.max[a].max(max[a]);
                    }
                    continue;
                }
                _ => {}
            }
            rays.push(i as u32);
            // Counts first; the starts follow from them.
            group.start += 1;
            located.push((g, Update { cell, min, max }));
        }
        // Pass 2: each group's start, then the updates in group order.
        next.clear();
        let mut at = 0u32;
        for group in groups.iter_mut() {
            let count = group.start;
            group.start = at;
            next.push(at);
            at += count;
        }
        let filler = Update { cell: 0, min: [0; 3], max: [0; 3] };
        grouped.clear();
        grouped.resize(located.len(), filler);
        for (g, update) in located.iter() {
            let slot = &mut next[*g as usize];
            grouped[*slot as usize] = *update;
            *slot += 1;
        }
        // Pass 3: one update per voxel of each chunk (neighbouring rays often hit one voxel),
        // its box the union of its returns' boxes.
        let updates = &mut self.updates;
        updates.reserve(grouped.len());
        slot_of.clear();
        slot_of.resize(CELLS, 0);
        for g in 0..groups.len() {
            let end = groups.get(g + 1).map_or(grouped.len(), |n| n.start as usize);
            let first = updates.len();
            for u in &grouped[groups[g].start as usize..end] {
                match slot_of[usize::from(u.cell)] {
                    0 => {
                        updates.push(*u);
                        slot_of[usize::from(u.cell)] = updates.len() as u32;
                    }
                    k => {
                        let v: &mut Update = &mut updates[k as usize - 1];
                        for a in 0..3 {
                            v.min[a] = v.min[a].min(u.min[a]);
                            v.max[a] = v.max[a].max(u.max[a]);
                        }
                    }
                }
            }
            for u in &updates[first..] {
                slot_of[usize::from(u.cell)] = 0;
            }
            groups[g].start = first as u32;
        }
        self.bins.fill(bins_per_face(positions.len()), origin_m, positions, rays);
        self.voxel_m = settings.voxel_m;
        self.moving_threshold_mps = settings.moving_threshold_mps;
        self.time_s = time_s;
        self.origin_m = *origin_m;
        self.points_in = positions.len();
        self.rejected = rejected;
    }

    /// Whether it was made for a memory with `settings` (the voxel size and what counts as
    /// moving decide it).
    pub fn fits(&self, settings: &MemorySettings) -> bool {
        self.voxel_m == settings.voxel_m && self.moving_threshold_mps == settings.moving_threshold_mps
    }

    /// The voxel updates it holds: one per voxel its static returns hit.
    pub fn voxel_updates(&self) -> usize {
        self.updates.len()
    }

    /// The updates of group `g`.
    fn range_of(&self, g: usize) -> std::ops::Range<usize> {
        let start = self.groups[g].start as usize;
        let end = self.groups.get(g + 1).map_or(self.updates.len(), |n| n.start as usize);
        start..end
    }
}

/// The chunk key and cell of a world position and where in the cell it lies (each axis in
/// `[0, 1)`), for voxels of edge `voxel_m`, or `None` beyond the keys' reach.
fn locate(voxel_m: f64, p: &Point3<f64>) -> Option<(u64, u16, [f64; 3])> {
    let inv = 1.0 / voxel_m;
    let (mut key, mut cell, mut within) = (0u64, 0u16, [0.0; 3]);
    for (a, c) in [p.x, p.y, p.z].into_iter().enumerate() {
        let g = c * inv + KEY_HALF as f64;
        if !(0.0..(1u64 << (KEY_BITS + CHUNK_BITS)) as f64).contains(&g) {
            return None;
        }
        // Truncation is the floor for `g >= 0` (and needs no libm call); through `i64`, whose
        // conversion is one instruction (`g` is below 2^24).
        let i = g as i64 as u64;
        within[a] = g - i as f64;
        key = (key << KEY_BITS) | (i >> CHUNK_BITS);
        cell = (cell << CHUNK_BITS) | (i as u16 & (CHUNK_EDGE as u16 - 1));
    }
    Some((key, cell, within))
}

/// The world corner of the chunk with `key`, for voxels of edge `voxel_m`.
fn chunk_origin(voxel_m: f64, key: u64) -> [f64; 3] {
    let mask = (1u64 << KEY_BITS) - 1;
    [2 * KEY_BITS, KEY_BITS, 0].map(|shift| {
        let i = (((key >> shift) & mask) << CHUNK_BITS) as i64 - KEY_HALF;
        i as f64 * voxel_m
    })
}

/// What the sweep's look at one voxel costs against taking one return, in
/// [`HazardMemory::advance`]'s budget: a voxel visited costs one unit, a voxel whose box is
/// tested against the scan's rays this many more (the ray tests cost about that much more than
/// an update, `assist_cost`).
pub const SWEEP_TEST_UNITS: usize = 8;

/// Digests taken in full that [`HazardMemory::take_finished`] keeps for its caller.
pub const MAX_FINISHED: usize = 4;

/// The hazard memory (see the module's doc).
#[derive(Debug, Clone)]
pub struct HazardMemory {
    settings: MemorySettings,
    index: KeyMap,
    chunks: Vec<Chunk>,
    voxel_count: usize,
    moving: Vec<Moving>,
    moving_time_s: f64,
    scan: u32,
    /// The first scan's time: voxels keep times after it.
    epoch_s: Option<f64>,
    /// The scan being taken, and the next one waiting for it.
    pending: Option<Pending>,
    queued: Option<ScanDigest>,
    /// Digests taken in full, kept for [`HazardMemory::take_finished`].
    finished: Vec<ScanDigest>,
    /// Chunks dropped, emptied, their tables kept for the next chunks made (at most
    /// [`SPARE_CHUNKS`]): chunks come and go as the vehicle moves, and a warm memory then
    /// allocates nothing for them.
    spare_chunks: Vec<Chunk>,
    stats: MemoryStats,
}

/// Dropped chunks whose tables the memory keeps for reuse (each 1 KB of cells and its voxels'
/// room, up to 8 KB).
const SPARE_CHUNKS: usize = 64;

impl HazardMemory {
    /// An empty memory.
    pub fn new(settings: MemorySettings) -> Self {
        Self {
            settings,
            index: KeyMap::default(),
            chunks: Vec::new(),
            voxel_count: 0,
            moving: Vec::new(),
            moving_time_s: f64::NEG_INFINITY,
            scan: 0,
            epoch_s: None,
            pending: None,
            queued: None,
            finished: Vec::new(),
            spare_chunks: Vec::new(),
            stats: MemoryStats::default(),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &MemorySettings {
        &self.settings
    }

    /// Takes new settings; a change of voxel size forgets everything.
    pub fn set_settings(&mut self, settings: MemorySettings) {
        if settings.voxel_m != self.settings.voxel_m {
            self.clear();
        }
        self.settings = settings;
    }

    /// Forgets everything (the counts stay).
    pub fn clear(&mut self) {
        self.index.clear();
        self.chunks.clear();
        self.voxel_count = 0;
        self.moving.clear();
        self.pending = None;
        self.queued = None;
        self.stats.voxels = 0;
        self.stats.moving = 0;
    }

    /// What it holds and has done.
    pub fn stats(&self) -> MemoryStats {
        self.stats
    }

    /// The chunk slot for `key`, made when missing.
    fn chunk_slot(&mut self, key: u64) -> usize {
        let next = self.chunks.len();
        let slot = *self.index.entry(key).or_insert(next as u32) as usize;
        if slot == next {
            let (lo, hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            let origin = chunk_origin(self.settings.voxel_m, key);
            // A dropped chunk's tables (emptied when it was dropped), or new ones.
            let (cells, voxels, boxes) = match self.spare_chunks.pop() {
                Some(spare) => (spare.cells, spare.voxels, spare.boxes),
                None => (vec![0; CELLS].into_boxed_slice(), Vec::new(), Vec::new()),
            };
            // An empty box: its ball is nowhere until the first update bounds it.
            let (mid, half_diagonal_m) = (Vector3::repeat(f64::NAN), f64::NAN);
            self.chunks.push(Chunk { key, origin, lo, hi, mid, half_diagonal_m, cells, voxels, boxes, stale: 0 });
        }
        slot
    }

    /// Keeps a dropped chunk's tables, emptied, for the next chunk made (while there is room).
    fn recycle(&mut self, mut chunk: Chunk) {
        if self.spare_chunks.len() < SPARE_CHUNKS {
            chunk.voxels.clear();
            chunk.boxes.clear();
            chunk.stale = 0;
            chunk.cells.fill(0);
            self.spare_chunks.push(chunk);
        }
    }

    /// Takes one scan at once: [`HazardMemory::begin`] and all of [`HazardMemory::advance`].
    pub fn insert(&mut self, time_s: f64, origin_m: &Point3<f64>, positions: &[Point3<f64>], motions: &[PointMotion]) {
        self.begin(time_s, origin_m, positions, motions);
        self.advance(usize::MAX);
    }

    /// Starts taking one scan: its [`ScanDigest`] made here, then [`HazardMemory::begin_digest`].
    pub fn begin(&mut self, time_s: f64, origin_m: &Point3<f64>, positions: &[Point3<f64>], motions: &[PointMotion]) {
        let digest = ScanDigest::new(&self.settings, time_s, origin_m, positions, motions);
        self.begin_digest(digest);
    }

    /// Starts taking one scan from its digest (made for other settings, only its rays count:
    /// the caller should check [`ScanDigest::fits`] and make it anew from the scan). Its moving
    /// points replace the last scan's now; its static returns and the sweep after them wait for
    /// [`HazardMemory::advance`], so a control loop can spread a dense scan over its cycles. A
    /// scan still being taken goes on first and this one waits its turn; a third scan finishes
    /// both at once (the budget was too small for the scan rate).
    pub fn begin_digest(&mut self, mut digest: ScanDigest) {
        self.epoch_s.get_or_insert(digest.time_s);
        let fits = digest.fits(&self.settings);
        // The digest's moving points become the memory's; the last scan's go with the digest,
        // to be freed where it is.
        self.moving.clear();
        if fits {
            std::mem::swap(&mut self.moving, &mut digest.moving);
        }
        self.moving_time_s = digest.time_s;
        self.stats.points_in = digest.points_in;
        self.stats.moving = self.moving.len();
        self.stats.rejected += digest.rejected;
        if !fits {
            // Nothing of it can be taken into voxels of another size.
            digest.groups.clear();
            digest.updates.clear();
        }
        if self.pending.is_none() {
            self.start(digest);
        } else if self.queued.is_none() {
            self.queued = Some(digest);
        } else {
            self.advance(usize::MAX);
            self.start(digest);
        }
    }

    fn start(&mut self, digest: ScanDigest) {
        if self.finished.len() >= MAX_FINISHED {
            self.finished.remove(0);
        }
        self.scan = self.scan.wrapping_add(1);
        self.pending = Some(Pending { digest, next_group: 0, next_update: 0, sweep: None });
    }

    /// Does up to `budget` units of the scans begun: each one's static returns first (one unit
    /// each), then the sweep after them (clearing, expiry, the cap; [`SWEEP_TEST_UNITS`]), then
    /// the next scan waiting. Returns whether there was anything to do.
    pub fn advance(&mut self, budget: usize) -> bool {
        let mut did = false;
        let mut left = budget;
        while let Some(mut pending) = self.pending.take() {
            did = true;
            if pending.sweep.is_none() {
                left = self.take_updates(&mut pending, left);
                if pending.next_group < pending.digest.groups.len() {
                    self.pending = Some(pending);
                    break;
                }
                pending.sweep = Some(0);
            }
            let from = pending.sweep.unwrap_or(0);
            let before = left;
            match self.sweep(&pending.digest, from, left) {
                (Some(next), _) => {
                    pending.sweep = Some(next);
                    self.pending = Some(pending);
                    break;
                }
                (None, spent) => {
                    if self.voxel_count > self.settings.max_voxels {
                        self.drop_farthest(&pending.digest.origin_m);
                    }
                    left = before.saturating_sub(spent);
                    self.finished.push(pending.digest);
                }
            }
            match self.queued.take() {
                Some(next) if left > 0 => self.start(next),
                Some(next) => {
                    self.start(next);
                    break;
                }
                None => break,
            }
        }
        self.stats.voxels = self.voxel_count;
        did
    }

    /// Takes the digest's updates from where `pending` stands, within `budget`; what is left
    /// of the budget.
    fn take_updates(&mut self, pending: &mut Pending, budget: usize) -> usize {
        let Pending { digest, next_group, next_update, .. } = pending;
        let epoch = self.epoch_s.unwrap_or(digest.time_s);
        let hit_s = (digest.time_s - epoch) as f32;
        let mut left = budget;
        while *next_group < digest.groups.len() && left > 0 {
            let group = digest.groups[*next_group];
            let range = digest.range_of(*next_group);
            let start = range.start.max(*next_update);
            let end = range.end.min(start.saturating_add(left));
            let slot = self.chunk_slot(group.key);
            let chunk = &mut self.chunks[slot];
            if start == range.start {
                chunk.bound(&group.lo, &group.hi, self.settings.voxel_m);
            }
            for u in &digest.updates[start..end] {
                let i = match chunk.cells[usize::from(u.cell)] {
                    0 => {
                        chunk.voxels.push(Voxel { min: u.min, max: u.max, cell: u.cell, misses: 0, last_hit_s: hit_s });
                        chunk.cells[usize::from(u.cell)] = chunk.voxels.len() as u16;
                        chunk.touch(chunk.voxels.len() - 1);
                        // Room for its group's boxes now, so the cycle that makes them
                        // allocates nothing.
                        let groups = chunk.voxels.len().div_ceil(4);
                        chunk.boxes.reserve(groups.saturating_sub(chunk.boxes.len()));
                        self.voxel_count += 1;
                        continue;
                    }
                    k => usize::from(k) - 1,
                };
                let v = &mut chunk.voxels[i];
                let (min, max) = (v.min, v.max);
                for a in 0..3 {
                    v.min[a] = v.min[a].min(u.min[a]);
                    v.max[a] = v.max[a].max(u.max[a]);
                }
                // Most hits fall within the box their voxel has.
                let grew = v.min != min || v.max != max;
                v.last_hit_s = hit_s;
                v.misses = 0;
                if grew {
                    chunk.touch(i);
                }
            }
            left -= end - start;
            *next_update = end;
            if end == range.end {
                *next_group += 1;
            }
        }
        left
    }

    /// The digests taken in full since the last call, so their buffers (megabytes for a dense
    /// scan) are reused for the next scans ([`ScanDigest::remake`]) or freed where the caller
    /// likes: freeing them costs milliseconds a control loop need not spend. At most
    /// [`MAX_FINISHED`] are kept; older ones are freed here.
    pub fn take_finished(&mut self) -> impl Iterator<Item = ScanDigest> + '_ {
        self.finished.drain(..)
    }

    /// Whether a scan is still being taken (or waits its turn).
    pub fn pending(&self) -> bool {
        self.pending.is_some() || self.queued.is_some()
    }

    /// The sweep after a scan, from chunk `from`, within `budget`: expiry, clearing by rays
    /// that saw through, and the cap. Returns the chunk to go on from (`None` when done) and the
    /// units spent. A chunk is looked at whole, so a slice may overrun its budget by one chunk.
    fn sweep(&mut self, digest: &ScanDigest, from: usize, budget: usize) -> (Option<usize>, usize) {
        let s = self.settings;
        let origin_m = &digest.origin_m;
        let bins = &digest.bins;
        let grow = (s.voxel_m / 4.0) as f32;
        let reach = s.range_m + s.spread_m();
        let now_s = (digest.time_s - self.epoch_s.unwrap_or(digest.time_s)) as f32;
        let horizon_s = s.horizon_s as f32;
        let mut spent = 0usize;
        let mut c = from;
        while c < self.chunks.len() {
            if spent >= budget {
                return (Some(c), spent);
            }
            let chunk = &mut self.chunks[c];
            let (centre, radius) = chunk.ball(origin_m);
            spent += 1;
            if centre.norm() - radius > reach {
                // Out of range as a whole.
                self.stats.expired += chunk.voxels.len() as u64;
                self.voxel_count -= chunk.voxels.len();
                chunk.voxels.clear();
                chunk.boxes.clear();
                chunk.stale = 0;
            }
            // Whether any voxel here can be out of range, or seen through by some ray.
            let inside = centre.norm() + radius <= reach;
            let near = (centre.norm() - radius - f64::from(grow)).max(0.0);
            // Each chunk is looked through on every `EVIDENCE_EVERY`-th scan (by a hash of its
            // key, so neighbours take turns): the sweep's cost is spread, and clearing takes
            // that many times `memory_clear_scans` scans.
            let turn = (chunk.key.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 32) as u32;
            let turn = turn.wrapping_add(self.scan).is_multiple_of(EVIDENCE_EVERY);
            if !turn && inside {
                // The horizon is checked on the chunk's turn too.
                c += 1;
                continue;
            }
            let seen = turn && bins.any_beyond(&centre, radius + f64::from(grow), near + s.hit_margin_m);
            // The chunk's corner relative to the sensor: each voxel's test is in single
            // precision from here on.
            let corner: [f32; 3] = std::array::from_fn(|a| (chunk.origin[a] - origin_m[a]) as f32);
            let (reach2, margin) = ((reach * reach) as f32, s.hit_margin_m as f32);
            let mut i = 0;
            while i < chunk.voxels.len() {
                let v = chunk.voxels[i];
                spent += 1;
                if v.last_hit_s == now_s {
                    // Hit by this scan.
                    i += 1;
                    continue;
                }
                let mut expired = now_s - v.last_hit_s > horizon_s;
                let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
                if !expired && (seen || !inside) {
                    let (l, h) = Chunk::voxel_box(&v, s.voxel_m);
                    lo = std::array::from_fn(|a| corner[a] + l[a] - grow);
                    hi = std::array::from_fn(|a| corner[a] + h[a] + grow);
                    let centre: [f32; 3] = std::array::from_fn(|a| (lo[a] + hi[a]) * 0.5);
                    expired = centre[0] * centre[0] + centre[1] * centre[1] + centre[2] * centre[2] > reach2;
                }
                let mut remove = expired;
                if !expired && seen {
                    spent += SWEEP_TEST_UNITS;
                    if bins.sees_through(&lo, &hi, margin) {
                        let v = &mut chunk.voxels[i];
                        v.misses = v.misses.saturating_add(1);
                        remove = u32::from(v.misses) >= s.clear_scans;
                        self.stats.cleared += u64::from(remove);
                    }
                }
                if remove {
                    self.stats.expired += u64::from(expired);
                    chunk.remove(i);
                    self.voxel_count -= 1;
                } else {
                    i += 1;
                }
            }
            if self.chunks[c].voxels.is_empty() {
                self.remove_chunk(c);
            } else {
                c += 1;
            }
        }
        (None, spent)
    }

    /// Removes chunk `c` (the last one takes its place).
    fn remove_chunk(&mut self, c: usize) {
        let gone = self.chunks.swap_remove(c);
        self.voxel_count -= gone.voxels.len();
        self.index.remove(&gone.key);
        if let Some(moved) = self.chunks.get(c) {
            self.index.insert(moved.key, c as u32);
        }
        self.recycle(gone);
    }

    /// Drops the chunks farthest from `origin_m` until the voxels fit the cap.
    fn drop_farthest(&mut self, origin_m: &Point3<f64>) {
        let distance = |c: &Chunk| c.ball(origin_m).0.norm_squared();
        self.chunks.sort_unstable_by(|a, b| distance(a).total_cmp(&distance(b)));
        while self.voxel_count > self.settings.max_voxels {
            let Some(gone) = self.chunks.pop() else { break };
            self.voxel_count -= gone.voxels.len();
            self.stats.overflow += gone.voxels.len() as u64;
            self.recycle(gone);
        }
        self.index.clear();
        for (i, c) in self.chunks.iter().enumerate() {
            self.index.insert(c.key, i as u32);
        }
    }

    /// The points the assist evaluates for a vehicle at `position_m` at `time_s`, into `out`
    /// (cleared first): one per voxel within range in the chunks that meet `region` (offsets
    /// from the vehicle), the nearest point of its box; then the moving points carried forward
    /// (while they are fresh), never culled.
    ///
    /// The handed chunks' boxes that a scan changed are made again as they are handed, and
    /// kept for the next cycles ([`Chunk::refresh_boxes`]): a chunk no cycle hands out costs
    /// nothing when a scan changes it.
    pub fn points_into(
        &mut self,
        position_m: &Point3<f64>,
        time_s: f64,
        region: &Region,
        out: &mut Vec<ObstaclePoint>,
    ) {
        self.walk(position_m, time_s, region, out, None);
    }

    /// [`Self::points_into`], and the nearest remembered point as [`Self::nearest`] finds it,
    /// from the same walk: the handed chunks' voxels are measured as they are handed out, and
    /// only the culled chunks that come nearer than the best of them are looked through after.
    pub fn points_and_nearest_into(
        &mut self,
        position_m: &Point3<f64>,
        time_s: f64,
        region: &Region,
        out: &mut Vec<ObstaclePoint>,
    ) -> Option<ObstaclePoint> {
        let mut nearest = NearestVoxel::default();
        self.walk(position_m, time_s, region, out, Some(&mut nearest));
        if nearest.best.is_none() {
            // Nothing handed out to start from.
            return self.nearest(position_m, time_s);
        }
        for (c, chunk) in self.chunks.iter().enumerate() {
            let (centre, radius) = chunk.ball(position_m);
            let distance = centre.norm();
            if nearest.skips(distance - radius) || hands_out(self.settings.range_m, &centre, distance, radius, region) {
                continue;
            }
            nearest.look_through(c, chunk, position_m, self.settings.voxel_m);
        }
        self.with_moving(nearest, position_m, time_s)
    }

    /// The walk of [`Self::points_into`]; with `nearest`, each handed chunk's voxels are also
    /// measured for the nearest (all of them, in range or not, as [`Self::nearest`] does).
    fn walk(
        &mut self,
        position_m: &Point3<f64>,
        time_s: f64,
        region: &Region,
        out: &mut Vec<ObstaclePoint>,
        mut nearest: Option<&mut NearestVoxel>,
    ) {
        out.clear();
        let range = self.settings.range_m;
        let range2 = (range * range) as f32;
        let voxel_m = self.settings.voxel_m;
        for (c, chunk) in self.chunks.iter_mut().enumerate() {
            let (centre, radius) = chunk.ball(position_m);
            let distance = centre.norm();
            if !hands_out(range, &centre, distance, radius, region) {
                continue;
            }
            chunk.refresh_boxes(voxel_m);
            let at = chunk.local(position_m);
            // A chunk wholly within range (most are) needs no test per voxel; the margin
            // covers single precision's rounding of the voxels' offsets.
            let within = distance + radius < range - IN_RANGE_SLACK_M;
            chunk.offsets(&at, voxel_m, |i, d, squared| {
                if let Some(nearest) = nearest.as_deref_mut() {
                    nearest.consider(&d, squared, (c, i));
                }
                if within || squared <= range2 {
                    out.push(ObstaclePoint::fixed(Vector3::new(f64::from(d[0]), f64::from(d[1]), f64::from(d[2]))));
                }
            });
        }
        let age_s = time_s - self.moving_time_s;
        if (0.0..=self.settings.moving_s).contains(&age_s) {
            out.extend(self.moving.iter().map(|m| ObstaclePoint {
                offset_m: m.position_m + m.motion.velocity_mps * age_s - position_m,
                velocity_mps: Some(m.motion.velocity_mps),
                object_id: m.motion.object_id,
            }));
        }
    }

    /// The nearest remembered point to `position_m` (an offset from it), static or moving, at
    /// `time_s`.
    pub fn nearest(&self, position_m: &Point3<f64>, time_s: f64) -> Option<ObstaclePoint> {
        // Every point of a chunk lies within its ball. The chunk whose ball comes nearest is
        // looked through first: its answer is usually the nearest or close to it, so most other
        // chunks' near sides lie beyond it and cost one ball each. The nearest ball's far side
        // bounds the answer before that.
        let mut bound = f64::INFINITY;
        let mut first = None;
        let mut first_near = f64::INFINITY;
        for (c, chunk) in self.chunks.iter().enumerate() {
            let (centre, radius) = chunk.ball(position_m);
            let distance = centre.norm();
            bound = bound.min(distance + radius);
            if distance - radius < first_near {
                first_near = distance - radius;
                first = Some(c);
            }
        }
        let mut nearest = NearestVoxel::default();
        let order = first.into_iter().chain((0..self.chunks.len()).filter(|&c| Some(c) != first));
        for c in order {
            let chunk = &self.chunks[c];
            let (centre, radius) = chunk.ball(position_m);
            let near = centre.norm() - radius;
            if near > bound + NEAR_SLACK_M || nearest.skips(near) {
                continue;
            }
            nearest.look_through(c, chunk, position_m, self.settings.voxel_m);
        }
        self.with_moving(nearest, position_m, time_s)
    }

    /// The nearer of the static point found and the moving points (a moving point wins only
    /// when strictly nearer), at `time_s`.
    fn with_moving(&self, nearest: NearestVoxel, position_m: &Point3<f64>, time_s: f64) -> Option<ObstaclePoint> {
        let mut best = nearest.best.map(|(n, _, offset)| (n, ObstaclePoint::fixed(offset)));
        let age_s = time_s - self.moving_time_s;
        if (0.0..=self.settings.moving_s).contains(&age_s) {
            for m in &self.moving {
                let offset = m.position_m + m.motion.velocity_mps * age_s - position_m;
                let n = offset.norm();
                if best.is_none_or(|(b, _)| n < b) {
                    let p = ObstaclePoint {
                        offset_m: offset,
                        velocity_mps: Some(m.motion.velocity_mps),
                        object_id: m.motion.object_id,
                    };
                    best = Some((n, p));
                }
            }
        }
        best.map(|(_, p)| p)
    }

    /// The remembered voxels' boxes (min and max corners, world frame), for views and tests.
    pub fn boxes(&self) -> impl Iterator<Item = (Point3<f64>, Point3<f64>)> + '_ {
        let voxel_m = self.settings.voxel_m;
        self.chunks.iter().flat_map(move |c| {
            let origin = Vector3::from(c.origin);
            c.voxels.iter().map(move |v| {
                let (lo, hi) = Chunk::voxel_box(v, voxel_m);
                (
                    Point3::from(origin + Vector3::from(lo.map(f64::from))),
                    Point3::from(origin + Vector3::from(hi.map(f64::from))),
                )
            })
        })
    }
}

/// A chunk's voxels are looked through for clearing on every this many scans.
pub const EVIDENCE_EVERY: u32 = 4;

/// How much wider than the guard's the tubes of a step's first region are: a reference that
/// turns by up to about `asin(slack / range)` (3 degrees at 5 m) stays inside.
pub const REGION_SLACK_M: f64 = 0.25;

/// Steps of [`step_on_memory`] on widened regions before the last one, on everything.
const MAX_REGION_PASSES: u32 = 3;

/// One step of `avoidance` on the memory for a vehicle at `position_m` at `time_s`: `input`
/// gives the command, velocity and scan view (its points are replaced), `points` is the buffer
/// for the memory's points (kept, so no cycle allocates). The memory hands out only the chunks
/// that meet the step's region ([`Avoidance::region`]); if the step read beyond it (a reference
/// the SEPF turned further than the region's slack), the region grows by what it read and the
/// step runs again, and the last pass takes everything, so the answer is always the one on all
/// the memory's points. `last_read` carries what the previous cycle's step read: its tubes,
/// widened by [`REGION_SLACK_M`], join the first region (the reference turns little from one
/// cycle to the next, so the first pass usually suffices), and it is replaced by this step's.
/// Also gives the nearest remembered point ([`HazardMemory::nearest`]), found in the first
/// pass's walk ([`HazardMemory::points_and_nearest_into`]).
pub fn step_on_memory(
    avoidance: &mut dyn Avoidance,
    memory: &mut HazardMemory,
    input: &AssistInput<'_>,
    position_m: &Point3<f64>,
    time_s: f64,
    points: &mut Vec<ObstaclePoint>,
    last_read: &mut Option<Region>,
) -> (AssistOutput, Option<ObstaclePoint>) {
    let mut region = avoidance.region(input);
    if let Some(last) = last_read.as_ref() {
        region.add_tubes_of(last, REGION_SLACK_M);
    }
    let spread_m = memory.settings().spread_m();
    let mut nearest = None;
    for pass in 1.. {
        if pass == MAX_REGION_PASSES {
            region = Region::everything();
        }
        if pass == 1 {
            nearest = memory.points_and_nearest_into(position_m, time_s, &region, points);
        } else {
            memory.points_into(position_m, time_s, &region, points);
        }
        let mut out = avoidance.step(&AssistInput { points, spread_m, ..*input });
        out.region_passes = pass;
        let read = avoidance.region_read(&out);
        if region.covers(&read) {
            *last_read = Some(read);
            return (out, nearest);
        }
        region.extend(&read);
    }
    unreachable!("the last pass covers everything")
}

/// Whether [`HazardMemory::points_into`] hands out the chunk whose ball is at `centre` (an
/// offset from the vehicle, `distance` its length, which the callers need too) of `radius`,
/// for a memory of range `range_m`.
fn hands_out(range_m: f64, centre: &Vector3<f64>, distance: f64, radius: f64, region: &Region) -> bool {
    distance - radius <= range_m && region.meets_ball(centre, radius)
}

/// How far inside the range a chunk's ball must lie for [`HazardMemory::points_into`] to
/// hand out all its voxels untested.
const IN_RANGE_SLACK_M: f64 = 1e-3;

/// How much nearer than a chunk's ball a voxel's distance, computed in single precision
/// relative to the chunk, may come out ([`HazardMemory::nearest`]).
const NEAR_SLACK_M: f64 = 1e-5;

/// Cells per cube-map face edge at most: about 1.8 degrees at a face's centre.
const BINS_PER_FACE: usize = 64;

/// Cells per face edge for a scan of `returns`: about one return per cell, so a sparse scan
/// does not pay for a dense scan's map (a multiple of [`COARSE`], 16 to [`BINS_PER_FACE`]).
fn bins_per_face(returns: usize) -> usize {
    let edge = ((returns as f64 / 6.0).sqrt() / COARSE as f64).ceil() as usize * COARSE;
    edge.clamp(16, BINS_PER_FACE)
}
/// Fine cells per coarse cell edge of the farthest-return map (about 5 degrees).
const COARSE: usize = 4;

/// One scan's returns binned by direction from the sensor on a cube map, to find the rays that
/// may pass a voxel.
#[derive(Debug, Clone, Default)]
struct DirectionBins {
    per_face: usize,
    /// Start of each bin's returns in `hits` (one more than the bins).
    starts: Vec<u32>,
    /// The returns' unit directions from the sensor, grouped by bin, with their range.
    hits: Vec<([f32; 3], f32)>,
    /// The farthest return in each coarse cell (`COARSE` fine cells along each edge).
    far: Vec<f32>,
    /// What filling needs, kept for the next scan: the rays' bins and directions in scan
    /// order, and each bin's next free place.
    bin_of: Vec<u32>,
    relative: Vec<([f32; 3], f32)>,
    next: Vec<u32>,
}

/// A direction's cube-map face and its coordinates on it, each in `[-1, 1]`.
fn face_of(d: &[f32; 3]) -> (usize, f32, f32) {
    let (ax, ay, az) = (d[0].abs(), d[1].abs(), d[2].abs());
    if ax >= ay && ax >= az {
        let inv = 1.0 / ax;
        (usize::from(d[0] < 0.0), d[1] * inv, d[2] * inv)
    } else if ay >= az {
        let inv = 1.0 / ay;
        (2 + usize::from(d[1] < 0.0), d[0] * inv, d[2] * inv)
    } else {
        let inv = 1.0 / az;
        (4 + usize::from(d[2] < 0.0), d[0] * inv, d[1] * inv)
    }
}

impl DirectionBins {
    fn cell(&self, u: f32) -> usize {
        let n = self.per_face;
        // Through `i32`, whose conversion is one instruction; `u` is in [-1, 1] give or take.
        (((u + 1.0) * 0.5 * n as f32) as i32).clamp(0, n as i32 - 1) as usize
    }

    /// Bins the rays to the returns `rays` (indices into `positions`) from `origin_m` on a map
    /// of `per_face` cells a face edge (returns on the sensor are left out), reusing its
    /// buffers.
    ///
    /// The rays are a subset of the scan's: of the returns that follow each other into one
    /// voxel, only the first ray is binned (in a dense scan, several rays end in each near
    /// voxel, along nearly one path). Every ray binned is a real one, so nothing is seen
    /// through that the scan did not see through; a voxel may only gather its evidence a
    /// little more slowly.
    fn fill(&mut self, per_face: usize, origin_m: &Point3<f64>, positions: &[Point3<f64>], rays: &[u32]) {
        let n = per_face;
        let coarse = n / COARSE;
        self.per_face = per_face;
        self.starts.clear();
        self.starts.resize(6 * n * n + 1, 0);
        self.far.clear();
        self.far.resize(6 * coarse * coarse, 0.0);
        // The returns in scan order and their bins, before they are grouped.
        self.bin_of.clear();
        self.relative.clear();
        for &r in rays {
            let p = &positions[r as usize];
            let d = [(p.x - origin_m.x) as f32, (p.y - origin_m.y) as f32, (p.z - origin_m.z) as f32];
            let range = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if !(range.is_finite() && range > 1e-3) {
                continue;
            }
            let (face, u, v) = face_of(&d);
            let (cu, cv) = (self.cell(u), self.cell(v));
            let bin = (face * n + cu) * n + cv;
            self.starts[bin + 1] += 1;
            self.bin_of.push(bin as u32);
            let far = &mut self.far[(face * coarse + cu / COARSE) * coarse + cv / COARSE];
            *far = far.max(range);
            // Unit directions: the candidates' tests need no division.
            let inv = 1.0 / range;
            self.relative.push(([d[0] * inv, d[1] * inv, d[2] * inv], range));
        }
        self.group();
    }

    /// Puts the returns (with their bins, counted in `starts`) in bin order, farthest first in
    /// each bin.
    fn group(&mut self) {
        for b in 1..self.starts.len() {
            self.starts[b] += self.starts[b - 1];
        }
        let Self { starts, hits, bin_of, relative, next, .. } = self;
        hits.clear();
        hits.resize(relative.len(), ([0.0; 3], 0.0));
        next.clear();
        next.extend_from_slice(&starts[..starts.len() - 1]);
        for (hit, bin) in relative.iter().zip(bin_of.iter()) {
            let at = &mut next[*bin as usize];
            hits[*at as usize] = *hit;
            *at += 1;
        }
        // Farthest first in each bin: a voxel's test stops at the first return that does not
        // reach past it (most voxels lie on the surfaces the rays end at).
        for b in 0..self.starts.len() - 1 {
            let (start, end) = (self.starts[b] as usize, self.starts[b + 1] as usize);
            if end - start > 1 {
                self.hits[start..end].sort_unstable_by(|a, c| c.1.total_cmp(&a.1));
            }
        }
    }

    /// The cells of a ball at `centre` (offset from the sensor, `distance` away) of `radius`:
    /// its face and the cell ranges along the face's two coordinates.
    fn window(&self, centre: &[f32; 3], distance: f32, radius: f32) -> (usize, [usize; 4]) {
        let (face, u, v) = face_of(centre);
        // Angular radius, and the most a face coordinate moves per radian (1 + u^2 + v^2 <= 3).
        let spread = (radius / distance.max(1e-6)).min(1.0) * (1.0 + u * u + v * v);
        (face, [self.cell(u - spread), self.cell(u + spread), self.cell(v - spread), self.cell(v + spread)])
    }

    /// Whether any return toward the ball at `centre` (offset from the sensor) of `radius`
    /// lies farther than `beyond_m`: if not, no ray sees through anything in the ball. Looks
    /// on the coarse map, so it may say yes when no fine cell would.
    fn any_beyond(&self, centre: &Vector3<f64>, radius_m: f64, beyond_m: f64) -> bool {
        let c = [centre.x as f32, centre.y as f32, centre.z as f32];
        if centre.norm() <= radius_m {
            return true;
        }
        let (face, [u0, u1, v0, v1]) = self.window(&c, centre.norm() as f32, radius_m as f32);
        let coarse = self.per_face / COARSE;
        let beyond = beyond_m as f32;
        (u0 / COARSE..=u1 / COARSE).any(|cu| {
            let row = (face * coarse + cu) * coarse;
            self.far[row + v0 / COARSE..=row + v1 / COARSE].iter().any(|&f| f > beyond)
        })
    }

    /// Whether some return's ray passes through the box `[lo, hi]` (relative to the sensor) and
    /// ends at least `margin` beyond the point where it was inside.
    fn sees_through(&self, lo: &[f32; 3], hi: &[f32; 3], margin: f32) -> bool {
        if lo.iter().all(|&c| c <= 0.0) && hi.iter().all(|&c| c >= 0.0) {
            return false; // The sensor is inside: every ray starts there.
        }
        let centre: [f32; 3] = std::array::from_fn(|a| (lo[a] + hi[a]) * 0.5);
        let distance2 = centre[0] * centre[0] + centre[1] * centre[1] + centre[2] * centre[2];
        let distance = distance2.sqrt();
        let size: [f32; 3] = std::array::from_fn(|a| hi[a] - lo[a]);
        let half = (size[0] * size[0] + size[1] * size[1] + size[2] * size[2]).sqrt() * 0.5;
        let near = (distance - half).max(0.0);
        let (face, [u0, u1, v0, v1]) = self.window(&centre, distance, half);
        let n = self.per_face;
        let sees = |(u, range): &([f32; 3], f32)| {
            // The ray passes within the box's half-diagonal of its centre, before the box.
            let along = u[0] * centre[0] + u[1] * centre[1] + u[2] * centre[2];
            if distance2 - along * along > half * half || along - half > range - margin {
                return false;
            }
            crate::slab::ray_box_entry(u, lo, hi, range - margin, 1e-12).is_some()
        };
        for cu in u0..=u1 {
            let row = (face * n + cu) * n;
            for bin in row + v0..=row + v1 {
                let hits = &self.hits[self.starts[bin] as usize..self.starts[bin + 1] as usize];
                // Farthest first: the first return that does not reach past the box ends the bin.
                if hits.iter().take_while(|h| h.1 - margin > near).any(sees) {
                    return true;
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests;
