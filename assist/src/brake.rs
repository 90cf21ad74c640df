//! The braking-distance guard (our addition, after ArduPilot's `limit_velocity_3D` and PX4's
//! `computeMaxSpeedFromDistance`): whatever the SEPF asks for, the speed at which the vehicle
//! closes on any sensed point must leave room to react and then brake at `a_max` before the gap
//! to that point falls below the safety distance.
//!
//! For a point at gap `g = |p| - R_U - d_s`, reacting for `T` seconds and then braking at `a`
//! covers `c T + c^2 / (2 a)`, so the largest safe closing speed is
//! `c_max(g) = a (sqrt(T^2 + 2 g / a) - T)` (zero once `g <= 0`). A moving point's own velocity
//! shifts the bound: the constraint is `(V - v_o) . n <= c_max`, a half-space for `V`. A vehicle
//! follows its reference only with the lag of its velocity loop, so while it closes on a point
//! the cap is lowered for that lag (see [`BrakeLimits::lag_s`]). The guard
//! returns the closest velocity to the reference inside all of them (`qp.rs`), so it changes
//! nothing while nothing binds and never more than it must. It never answers faster than the
//! vehicle's top speed (or the reference, when that is faster): where the half-spaces meet only
//! beyond it (an obstacle closing faster than the vehicle can flee, or one pinning it against
//! the ground), the answer is the velocity within the speed that breaks the worst bound least.
//! A static point of the hazard memory stands for a box of raw returns, and its bound is
//! lowered in proportion to the speed (see [`spread_allowance_mps`]), always taken at a speed
//! the answer does not exceed. So where the bounds do not meet within the top speed they may
//! meet below it, with less allowance: the guard then solves again capped at its
//! least-violating answer's speed until that settles, and if the bounds still do not meet,
//! tries caps of 71, 50, 35 and 25 % of the top speed and takes the first at which they do
//! (a cycle in such a trap costs up to ten solves; a cycle whose bounds meet, one, or two when
//! it escapes faster than the reference).
//!
//! Braking comes first. A velocity loop's acceleration is limited as a whole (tilt, thrust),
//! so a reference that also changes the velocity along the way leaves less for braking: a
//! vehicle braking at full rate toward the ground while its stick reverses the horizontal
//! velocity brakes at a fraction of `a_max` and overruns the stop distance (an 8 cm overrun
//! flown from the keyboard; 20 cm turning at a wall in `guard`). While the vehicle closes on
//! a point faster than that point's bound allows, the guard therefore holds back the part of
//! the change across the point's direction, just enough that the braking still gets the rate
//! of the one-axis loop the bounds are made for (see [`VelocityLoop`]).
//!
//! Only points in the way count: those a straight path along the candidate velocity, or along
//! the vehicle's present velocity, would pass within the stop distance of (a tube of that
//! radius, plus a margin, ahead of the vehicle), and any point already inside the stop
//! distance. A point off every path cannot be reached before the vehicle stops. Without this,
//! the ground far ahead of a vehicle flying level at 1.5 m caps its speed (the point bound
//! grows as the square root of the gap, so distant points of a plane bind first), although a
//! level path never comes nearer the ground.

use nalgebra::Vector3;

use wide::{f32x4, CmpGt, CmpLt};

use crate::qp::{closest_feasible_in, ActiveSet, Projection};
use crate::{ObstaclePoint, VerticalRanges};

/// Parameters of the guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakeLimits {
    /// `R_U + d_s`: the centre distance at which the vehicle must have stopped.
    pub stop_distance_m: f64,
    /// Braking the vehicle can do.
    pub max_decel_mps2: f64,
    /// Time from a point being sensed to the vehicle braking: sensor latency, control period
    /// and the vehicle's response.
    pub delay_s: f64,
    /// Time constant `tau` of the vehicle's velocity loop (0: it follows at once). The cap
    /// `c_max(g)` falls as the gap closes, at `c dc_max/dg` for a closing speed `c`, and a vehicle
    /// that follows its reference with lag `tau` runs `tau` times that rate above a falling
    /// reference: unchecked, it overruns the cap and the stop distance (in the safety benchmark,
    /// up to 8 cm inside `d_s` at a static box). So while closing the cap is lowered by
    /// `tau c dc_max/dg`, which keeps `c_max(g) - c` from falling faster than `1/tau` lets it
    /// recover (a second-order barrier on the velocity loop, as `hocbf` is on its own bound).
    /// Near the stop distance that asks to back off, which is how a lagging loop brakes at full
    /// rate; never faster than the vehicle closes.
    pub lag_s: f64,
    /// The extent of the box a static point stands for (the hazard memory's voxel diagonal
    /// `D`; zero for raw points). A representative is the box's point nearest the vehicle, so no
    /// raw return is nearer, but a return's direction may differ from it by up to `D / |p|`;
    /// closing at `|V|` toward the representative then understates the closing speed toward the
    /// return by up to `|V| D / |p|`. The bound is lowered by that much, with `|V|` the speed of
    /// the reference being guarded (the answer is never faster), and never below zero.
    pub spread_m: f64,
    /// The fastest the vehicle flies (`AssistConfig::max_speed_mps`): the guard never answers
    /// faster than this or the reference, whichever is more, an escape from an approaching
    /// obstacle included (see `within_speed`).
    pub max_speed_mps: f64,
}

/// A cap on the closing speed toward a point as a function of the gap beyond the stop distance
/// (and, for a bound with [`SpeedBound::USES_CLOSING`], of the speed at which the vehicle is
/// closing on the point now); the guard keeps every point under its cap. Implemented by
/// [`BrakeLimits`] (braking distance) and by the control-barrier-function filters (`cbf.rs`).
pub trait SpeedBound {
    /// Whether the cap reads the vehicle's present closing speed; when false the guard passes
    /// zero and skips computing it.
    const USES_CLOSING: bool = false;
    /// Centre distance at which the gap is zero (`R_U + d_s`).
    fn stop_distance_m(&self) -> f64;
    /// The cap for a gap (which may be negative: already too close), the vehicle closing on the
    /// point at `closing_mps` now.
    fn bound_mps(&self, gap_m: f64, closing_mps: f64) -> f64;
    /// The same cap four lanes at a time, in single precision.
    fn bound_lanes(&self, gap_m: f32x4, closing_mps: f32x4) -> f32x4;
    /// Radius of the path tube outside which points are left out; `None` keeps every point.
    fn tube_radius_m(&self) -> Option<f64> {
        None
    }
    /// How far a static point may stand for raw returns around it (the hazard memory's voxel
    /// diagonal; zero for raw points). See [`BrakeLimits::spread_m`].
    fn spread_m(&self) -> f64 {
        0.0
    }
    /// The fastest answer the guard may give; infinite leaves the speed free.
    fn max_speed_mps(&self) -> f64 {
        f64::INFINITY
    }
    /// The velocity loop the bound is made for, for braking first (see [`VelocityLoop`]);
    /// `None` takes the velocity as flown and never holds a change back.
    fn velocity_loop(&self) -> Option<VelocityLoop> {
        None
    }
}

/// The vehicle's velocity loop as the guard models it: first order with time constant `lag_s`
/// (`1 / K` for the loop `a = K (V - v)`), its acceleration at most `max_accel_mps2` in all
/// directions together. Along a point's direction `n` the bounds assume the one-axis loop,
/// `min(K e_n, a)` of braking for a velocity error `e_n` along `n`. A saturated loop
/// (`K |e| > a`) accelerates along `e`, so along `n` only `a e_n / |e|`: less. The guard
/// restores the one-axis rate by shrinking the error across `n`, `e_t`, to
/// `|e_t|^2 <= (a / K)^2 - e_n^2` (none once `K e_n >= a`): the loop is then either not
/// saturated, or all of it brakes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityLoop {
    /// `tau`, the loop's time constant.
    pub lag_s: f64,
    /// The most acceleration the loop gives, in any direction.
    pub max_accel_mps2: f64,
}

/// Tube radius beyond the stop distance: rounding, noise and a path that curves a little.
pub const TUBE_MARGIN_M: f64 = 0.1;

impl SpeedBound for BrakeLimits {
    const USES_CLOSING: bool = true;

    fn stop_distance_m(&self) -> f64 {
        self.stop_distance_m
    }

    fn bound_mps(&self, gap_m: f64, closing_mps: f64) -> f64 {
        let cap = max_closing_speed_mps(gap_m, self);
        if self.lag_s <= 0.0 || closing_mps.is_nan() || closing_mps <= 0.0 || gap_m.is_nan() {
            return cap;
        }
        let (a, t) = (self.max_decel_mps2, self.delay_s);
        // dc_max/dg = 1 / sqrt(T^2 + 2 g / a).
        let root = (t * t + 2.0 * gap_m.max(0.0) / a).sqrt().max(1e-6);
        (cap - self.lag_s * closing_mps / root).max(-closing_mps)
    }

    fn tube_radius_m(&self) -> Option<f64> {
        Some(self.stop_distance_m + TUBE_MARGIN_M)
    }

    fn spread_m(&self) -> f64 {
        self.spread_m
    }

    fn max_speed_mps(&self) -> f64 {
        self.max_speed_mps
    }

    fn velocity_loop(&self) -> Option<VelocityLoop> {
        (self.lag_s > 0.0).then_some(VelocityLoop { lag_s: self.lag_s, max_accel_mps2: self.max_decel_mps2 })
    }

    fn bound_lanes(&self, gap_m: f32x4, closing_mps: f32x4) -> f32x4 {
        let a = f32x4::splat(self.max_decel_mps2 as f32);
        let t = f32x4::splat(self.delay_s as f32);
        let two_over_a = f32x4::splat((2.0 / self.max_decel_mps2) as f32);
        let root = (t * t + two_over_a * gap_m.max(f32x4::ZERO)).sqrt();
        let cap = a * (root - t);
        if self.lag_s <= 0.0 {
            return cap;
        }
        // As `bound_mps`: lowered while closing, never to backing off faster than it closes.
        let lag = f32x4::splat(self.lag_s as f32);
        let closing = closing_mps.max(f32x4::ZERO);
        (cap - lag * closing / root.max(f32x4::splat(1e-6))).max(-closing)
    }
}

/// The largest closing speed that still stops within `gap_m`.
pub fn max_closing_speed_mps(gap_m: f64, limits: &BrakeLimits) -> f64 {
    if gap_m.is_nan() || gap_m <= 0.0 {
        return 0.0;
    }
    let (a, t) = (limits.max_decel_mps2, limits.delay_s);
    a * ((t * t + 2.0 * gap_m / a).sqrt() - t)
}

/// The horizontal speed cap for `resolve_width_m` (see `AssistConfig::resolve_width_m`):
/// rays `spacing_deg` apart are sure to return an upright post `width_m` wide only once its
/// axis is within `(w/2) / sin(spacing/2)`, and from there the vehicle must still stop short of
/// the stop distance. The cap is the fastest closing speed the guard's own bound keeps at that
/// gap, lag allowance included (the largest `v` with `v <= bound(gap, v)`), so a vehicle at the
/// cap that first sees the post is already within the bound. `None` when the width is zero.
pub fn resolve_cap_mps(width_m: f64, spacing_deg: f64, limits: &impl SpeedBound) -> Option<f64> {
    if !(width_m.is_finite() && width_m > 0.0) {
        return None;
    }
    let half = (spacing_deg.to_radians() / 2.0).sin();
    let seen_m = width_m / 2.0 / half.max(1e-9);
    let gap = seen_m - width_m / 2.0 - limits.stop_distance_m();
    // The bound falls as the closing speed rises (the lag allowance), so halve on `v`.
    let (mut low, mut high) = (0.0, limits.bound_mps(gap, 0.0).max(0.0));
    for _ in 0..48 {
        let mid = 0.5 * (low + high);
        if mid <= limits.bound_mps(gap, mid) {
            low = mid;
        } else {
            high = mid;
        }
    }
    Some(low)
}

/// `v` with its horizontal part no faster than `cap_mps`.
pub fn cap_horizontal(v: &Vector3<f64>, cap_mps: f64) -> Vector3<f64> {
    let h = v.xy().norm();
    if h <= cap_mps || h <= 0.0 {
        return *v;
    }
    let k = cap_mps / h;
    Vector3::new(v.x * k, v.y * k, v.z)
}

/// What the guard did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakeOutcome {
    /// The guarded reference.
    pub reference: Vector3<f64>,
    /// Points whose constraint could bind.
    pub constraints: usize,
    /// False when no velocity within the speed limit satisfies every constraint (obstacles
    /// closing from opposite sides, or one closing faster than the vehicle can flee); the
    /// reference is then the velocity within the limit that breaks the worst constraint least.
    pub feasible: bool,
    /// The path directions whose tubes the guard counted points in (the reference, each answer
    /// it checked, and the vehicle's velocity), the first `path_count` of them.
    pub paths: [Vector3<f64>; MAX_PATHS],
    /// How many of `paths` are set.
    pub path_count: usize,
    /// Whether braking came first: part of the change across a point the vehicle closes on
    /// too fast was held back (see [`VelocityLoop`]).
    pub braking_first: bool,
}

/// Most path directions one guard call looks along: the reference, the vehicle's velocity, the
/// answer of each round, and each try of braking first.
pub const MAX_PATHS: usize = 2 + MAX_ROUNDS + BRAKING_ROUNDS;

/// Most tries of holding the answer back for braking first, each checked against the points in
/// its way; when the last still breaks a bound it had not met, the answer stays as it was.
const BRAKING_ROUNDS: usize = 3;

impl BrakeOutcome {
    /// The path directions the guard looked along.
    pub fn paths(&self) -> &[Vector3<f64>] {
        &self.paths[..self.path_count]
    }
}

/// How much a static point's bound is lowered for the raw returns it stands for: at speed
/// `speed_mps`, a return within `spread_m` of a representative at `distance_m` (and no nearer
/// the vehicle) lies at an angle `theta` with `sin theta <= D / |q|` (law of sines), so the unit
/// vectors differ by `2 sin(theta / 2) <= D / (|q| - D)`, and so do the closing speeds per m/s.
/// Within `D` of the vehicle, everything.
pub fn spread_allowance_mps(speed_mps: f64, spread_m: f64, distance_m: f64) -> f64 {
    if spread_m <= 0.0 {
        0.0
    } else if distance_m > spread_m {
        speed_mps * spread_m / (distance_m - spread_m)
    } else {
        f64::INFINITY
    }
}

/// The speed being guarded and the spread of static points ([`SpeedBound::spread_m`]).
#[derive(Clone, Copy)]
struct Spread {
    speed_mps: f64,
    spread_m: f64,
}

/// The half-space of one point: unit direction and bound, or `None` for points that cannot
/// constrain (non-finite, or on the centre). `vehicle_mps` gives the present closing speed.
fn constraint<L: SpeedBound>(
    p: &ObstaclePoint,
    vehicle_mps: &Vector3<f64>,
    limits: &L,
    spread: Spread,
) -> Option<(Vector3<f64>, f64)> {
    let distance = p.offset_m.norm();
    if !(distance.is_finite() && distance > 1e-9) {
        return None;
    }
    // A point with a velocity that is not finite is skipped, as the SEPF skips it (taking it
    // as static would let a garbage velocity bind, now that the bound reads the closing speed).
    if p.velocity_mps.is_some_and(|v| !v.iter().all(|c| c.is_finite())) {
        return None;
    }
    let n = p.offset_m / distance;
    let own = p.velocity_mps.map_or(0.0, |v| v.dot(&n));
    let closing = if L::USES_CLOSING { vehicle_mps.dot(&n) - own } else { 0.0 };
    let bound = limits.bound_mps(distance - limits.stop_distance_m(), closing);
    if moves(p) {
        return Some((n, bound + own));
    }
    let allowance = spread_allowance_mps(spread.speed_mps, spread.spread_m, distance);
    if allowance <= 0.0 {
        return Some((n, bound));
    }
    // Lowered, but a bound that asks to back off (a barrier's) is never raised.
    Some((n, (bound - allowance).max(bound.min(0.0))))
}

/// The half-spaces `n . V <= b` of the surfaces the vertical rangefinders read: the floor
/// `ground_m` straight below the vehicle's centre (`n` down) and the ceiling `ceiling_m`
/// straight above it (`n` up): [`VerticalRanges::surfaces`], so a reading that is not a positive
/// finite distance gives none.
fn plane_constraints<L: SpeedBound>(ranges: &VerticalRanges, vehicle_mps: &Vector3<f64>, limits: &L) -> TwoHalfSpaces {
    ranges.surfaces().map(|surface| {
        let (d, n) = surface?;
        let closing = if L::USES_CLOSING { vehicle_mps.dot(&n) } else { 0.0 };
        Some((n, limits.bound_mps(d - limits.stop_distance_m(), closing)))
    })
}

/// Up to two half-spaces `n . V <= b`, as `(n, b)`.
type TwoHalfSpaces = [Option<(Vector3<f64>, f64)>; 2];

/// What the guard keeps the vehicle from besides the points: the surfaces the vertical
/// rangefinders read, and the directions its obstacle sensor does not look in.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Keep {
    /// The floor and the ceiling (see [`guard_on_lanes`]).
    pub ranges: VerticalRanges,
    /// The horizontal directions outside the sensor's field of view, when limited.
    pub unseen: Option<Unseen>,
}

impl From<VerticalRanges> for Keep {
    fn from(ranges: VerticalRanges) -> Self {
        Self { ranges, unseen: None }
    }
}

/// A limit on horizontal motion outside a sensor's horizontal field of view (what PX4's
/// Collision Prevention does with `CP_GO_NO_DATA` off): the horizontal velocity's part across
/// either edge of the field, outward, at most `speed_mps`. The field is a wedge centred on
/// `heading_rad`, `half_fov_rad` either side; only a wedge narrower than a half-plane is
/// convex, so wider fields are not limited (see [`Unseen::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unseen {
    heading_rad: f64,
    half_fov_rad: f64,
    speed_mps: f64,
}

impl Unseen {
    /// The limit for a field of view `fov_deg` wide centred on `heading_rad`; `None` for a
    /// field of 180 degrees or more, or a limit no slower than `max_speed_mps` (nothing to do).
    pub fn new(heading_rad: f64, fov_deg: f64, speed_mps: f64, max_speed_mps: f64) -> Option<Self> {
        (fov_deg < 180.0 && speed_mps < max_speed_mps && heading_rad.is_finite()).then(|| Self {
            heading_rad,
            half_fov_rad: fov_deg.to_radians() / 2.0,
            speed_mps: speed_mps.max(0.0),
        })
    }

    /// Its two half-spaces `n . V <= speed`: `n` the outward normal of each edge of the wedge.
    fn constraints(&self) -> TwoHalfSpaces {
        let (left, right) = (self.heading_rad + self.half_fov_rad, self.heading_rad - self.half_fov_rad);
        [
            Some((Vector3::new(-left.sin(), left.cos(), 0.0), self.speed_mps)),
            Some((Vector3::new(right.sin(), -right.cos(), 0.0), self.speed_mps)),
        ]
    }
}

/// Whether a point moves (its constraint depends on more than its position).
fn moves(p: &ObstaclePoint) -> bool {
    p.velocity_mps.is_some_and(|v| is_moving(&v))
}

/// Whether a point's velocity makes it a moving point for the guard (anything but zero).
#[inline(always)]
pub(crate) fn is_moving(v: &Vector3<f64>) -> bool {
    v.x != 0.0 || v.y != 0.0 || v.z != 0.0
}

/// The straight paths a point must lie near to count: unit directions of travel and the tube
/// radius, in single precision for the lane tests.
#[derive(Clone, Copy)]
struct Paths {
    directions: [Option<[f32x4; 3]>; 2],
    radius_squared: f32x4,
}

impl Paths {
    /// Paths along `v` and `vehicle_mps`, or `None` when the bound keeps every point.
    fn new(v: &Vector3<f64>, vehicle_mps: &Vector3<f64>, limits: &impl SpeedBound) -> Option<Self> {
        let radius = limits.tube_radius_m()?;
        let lanes = |u: &Vector3<f64>| {
            let n = u.norm();
            (n > 1e-6).then(|| [u.x, u.y, u.z].map(|c| f32x4::splat((c / n) as f32)))
        };
        Some(Self {
            directions: [lanes(v), lanes(vehicle_mps)],
            radius_squared: f32x4::splat((radius * radius) as f32),
        })
    }

    /// Lanes whose point lies within the radius of the vehicle or of a path ahead of it.
    fn mask(&self, x: f32x4, y: f32x4, z: f32x4, distance_squared: f32x4) -> i32 {
        let mut mask = distance_squared.cmp_lt(self.radius_squared).move_mask();
        for [ux, uy, uz] in self.directions.iter().flatten() {
            let along = *ux * x + *uy * y + *uz * z;
            let lateral_squared = distance_squared - along * along;
            mask |= (along.cmp_gt(f32x4::ZERO) & lateral_squared.cmp_lt(self.radius_squared)).move_mask();
        }
        mask
    }
}

/// The points' offsets in single precision, four to a lane group, built once per cycle: the
/// assist's SEPF pass fills them as it goes (one conversion serves both SEPFs and every round of
/// the guard), and [`guard`] fills them itself for other callers. Kept between cycles so no
/// cycle allocates once the buffers have grown.
#[derive(Debug, Clone, Default)]
pub struct PointLanes {
    xyz: Vec<[f32x4; 3]>,
    /// Per lane group, a bit for each point that moves ([`moves`]): the guard keeps those
    /// whatever the lane test says, and skips a group with none and no lane near binding
    /// without reading its points.
    moving: Vec<u8>,
}

impl PointLanes {
    /// Empties the lanes, keeping their memory.
    pub fn clear(&mut self) {
        self.xyz.clear();
        self.moving.clear();
    }

    /// Appends the next four points' coordinates (a short last group padded with anything:
    /// lanes past the points' end are never read) and which of them move.
    #[inline(always)]
    pub fn push(&mut self, x: f32x4, y: f32x4, z: f32x4, moving: u8) {
        self.xyz.push([x, y, z]);
        self.moving.push(moving);
    }

    /// The lanes of `points`.
    pub fn fill(&mut self, points: &[ObstaclePoint]) {
        self.clear();
        for chunk in points.chunks(4) {
            let lane = |f: fn(&Vector3<f64>) -> f64| {
                f32x4::new(std::array::from_fn(|k| chunk.get(k).map_or(0.0, |p| f(&p.offset_m) as f32)))
            };
            let moving = chunk.iter().enumerate().fold(0, |bits, (k, p)| bits | (u8::from(moves(p)) << k));
            self.push(lane(|p| p.x), lane(|p| p.y), lane(|p| p.z), moving);
        }
    }

    /// Whether these are the lanes of `count` points.
    fn holds(&self, count: usize) -> bool {
        self.xyz.len() == count.div_ceil(4)
    }
}

/// What the lane test reads of each lane group whatever the velocity tested: the points'
/// distances and their bounds `c_max` (the closing speed allowed at each), made once per solve
/// ([`LaneBounds::fill`]) and read by its candidate pass and every check after it, which differ
/// only in the velocity (the square roots and divisions are most of the test).
#[derive(Debug, Clone, Default)]
struct LaneBounds {
    /// Per lane group: the distances, and `c_max`.
    groups: Vec<[f32x4; 2]>,
}

impl LaneBounds {
    /// Makes these the bounds of `lanes` for a vehicle at `vehicle_mps` under `limits`, with the
    /// spread's allowance taken at `spread`.
    fn fill<L: SpeedBound>(&mut self, vehicle_mps: &Vector3<f64>, lanes: &PointLanes, limits: &L, spread: Spread) {
        let spread_speed = f32x4::splat((spread.speed_mps * spread.spread_m) as f32);
        let spread_m = f32x4::splat(spread.spread_m as f32);
        let vehicle = vehicle_lanes(vehicle_mps);
        let stop = f32x4::splat(limits.stop_distance_m() as f32);
        self.groups.clear();
        self.groups.extend(lanes.xyz.iter().map(|&[x, y, z]| {
            let distance = (x * x + y * y + z * z).sqrt();
            let closing = closing_lanes::<L>(&vehicle, [x, y, z], distance);
            // The spread's allowance (see `spread_allowance_mps`); within the spread the bound
            // is zero, which single precision reaches through a huge allowance.
            let c_max = limits.bound_lanes(distance - stop, closing)
                - spread_speed / (distance - spread_m).max(f32x4::splat(1e-6));
            [distance, c_max]
        }));
    }
}

/// What a guard call works in: the lane bounds, the indices and half-spaces of each solve, and
/// the QP's active set. Kept by the caller between calls (the assist keeps one), so a warm
/// control cycle allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct GuardScratch {
    lane_bounds: LaneBounds,
    chosen: Vec<usize>,
    overrun: Vec<usize>,
    missing: Vec<usize>,
    normals: Vec<Vector3<f64>>,
    bounds: Vec<f64>,
    overrun_bounds: Vec<(Vector3<f64>, f64)>,
    known: Vec<(Vector3<f64>, f64)>,
    widened: Vec<f64>,
    set: ActiveSet,
}

/// `vehicle_mps` in lanes.
fn vehicle_lanes(vehicle_mps: &Vector3<f64>) -> [f32x4; 3] {
    [vehicle_mps.x, vehicle_mps.y, vehicle_mps.z].map(|c| f32x4::splat(c as f32))
}

/// The vehicle's closing speed on each point of a lane group (zero for a bound that does not
/// read it).
#[inline(always)]
fn closing_lanes<L: SpeedBound>(vehicle: &[f32x4; 3], [x, y, z]: [f32x4; 3], distance: f32x4) -> f32x4 {
    if L::USES_CLOSING {
        (vehicle[0] * x + vehicle[1] * y + vehicle[2] * z) / distance.max(f32x4::splat(1e-6))
    } else {
        f32x4::ZERO
    }
}

/// Indices of the points whose constraint `v` comes within `slack_mps` of, or violates, among
/// the points in the way (see [`Paths`]). Static points are tested four at a time in single
/// precision (`n . v > c_max - slack`) on their lanes, with the bounds of `bounds`; moving points
/// are always included, since their bounds move with them. With `overrun`, also the points in
/// the way whose bound the vehicle's own velocity breaks (candidates: the caller checks them
/// exactly), and every moving point.
#[allow(clippy::too_many_arguments)]
fn near_binding<L: SpeedBound>(
    v: &Vector3<f64>,
    vehicle_mps: &Vector3<f64>,
    paths: Option<&Paths>,
    points: &[ObstaclePoint],
    lanes: &PointLanes,
    bounds: &LaneBounds,
    slack_mps: f32,
    out: &mut Vec<usize>,
    mut overrun: Option<&mut Vec<usize>>,
) {
    let (vx, vy, vz) = (f32x4::splat(v.x as f32), f32x4::splat(v.y as f32), f32x4::splat(v.z as f32));
    let vehicle = vehicle_lanes(vehicle_mps);
    let slack = f32x4::splat(slack_mps);
    let rounding = f32x4::splat(CHECK_SLACK_MPS);
    for (c, (&[x, y, z], &[distance, c_max])) in lanes.xyz.iter().zip(&bounds.groups).enumerate() {
        // n . v > c_max - slack, multiplied through by the distance to avoid a division.
        let near = (vx * x + vy * y + vz * z).cmp_gt((c_max - slack) * distance).move_mask();
        // Single precision's rounding: a vehicle at its bound is not braking late.
        let over = match overrun {
            Some(_) => closing_lanes::<L>(&vehicle, [x, y, z], distance).cmp_gt(c_max + rounding).move_mask(),
            None => 0,
        };
        let moving = i32::from(lanes.moving[c]);
        if near | over | moving == 0 {
            // Most groups: nothing near binding, so their paths need no test.
            continue;
        }
        let in_way = match (near | over, paths) {
            (0, _) | (_, None) => !0,
            (_, Some(paths)) => paths.mask(x, y, z, x * x + y * y + z * z),
        };
        let base = c * 4;
        // Lanes past the points' end are padding.
        let real = (1 << points.len().saturating_sub(base).min(4)) - 1;
        push_bits(base, (near & in_way | moving) & real, out);
        if let Some(overrun) = overrun.as_deref_mut() {
            push_bits(base, (over & in_way | moving) & real, overrun);
        }
    }
}

/// Pushes `base + k` for each bit `k` set in `bits`.
#[inline(always)]
fn push_bits(base: usize, mut bits: i32, out: &mut Vec<usize>) {
    while bits != 0 {
        out.push(base + bits.trailing_zeros() as usize);
        bits &= bits - 1;
    }
}

/// Slack of the first candidate pass: constraints the answer may reach by moving the reference.
const CANDIDATE_SLACK_MPS: f32 = 0.5;
/// Slack of the check pass: single precision's rounding, so no violated constraint is missed.
const CHECK_SLACK_MPS: f32 = 1e-3;
/// Rounds of adding constraints the answer violates.
const MAX_ROUNDS: usize = 8;

/// Guards `reference` against `points` (offsets from the vehicle, world axes; non-finite ones
/// are ignored), the vehicle moving at `vehicle_mps`. Only constraints near binding enter the
/// QP; the answer is then checked against every point in its way and the solve repeated with
/// any it violates, so the result is the same as with all of them.
pub fn guard(
    reference: &Vector3<f64>,
    vehicle_mps: &Vector3<f64>,
    points: &[ObstaclePoint],
    limits: &impl SpeedBound,
) -> BrakeOutcome {
    let mut lanes = PointLanes::default();
    lanes.fill(points);
    guard_on_lanes(reference, vehicle_mps, points, &lanes, &Keep::default(), limits, &mut GuardScratch::default())
}

/// [`guard`] on lanes already made from `points` (by the assist's SEPF pass, or
/// [`PointLanes::fill`]; lanes of another length are remade), and what else it keeps
/// ([`Keep`]). With `keep.ranges` (what the vertical rangefinders read) the surface below is a
/// floor and the surface above a ceiling: one more half-space each, `-V_z <= c_max(ground_m - R_U - d_s)` and
/// `V_z <= c_max(ceiling_m - R_U - d_s)` at the vertical closing speed. A rangefinder reads a
/// plane, not a point, so these need no path test: a diagonal descent meets the floor wherever
/// it goes (a point below the vehicle would leave the path tube before the descent is braked),
/// a climb the ceiling. The reading is the sensor's own, so the memory's spread allowance does
/// not apply. With `keep.unseen` the horizontal velocity keeps inside the sensor's field of
/// view ([`Unseen`]): two more half-spaces, which braking first leaves alone (they are no
/// surface the vehicle overruns). Works in `scratch`'s buffers.
pub fn guard_on_lanes(
    reference: &Vector3<f64>,
    vehicle_mps: &Vector3<f64>,
    points: &[ObstaclePoint],
    lanes: &PointLanes,
    keep: &Keep,
    limits: &impl SpeedBound,
    scratch: &mut GuardScratch,
) -> BrakeOutcome {
    if !lanes.holds(points.len()) {
        let mut lanes = PointLanes::default();
        lanes.fill(points);
        return guard_on_lanes(reference, vehicle_mps, points, &lanes, keep, limits, scratch);
    }
    let planes = plane_constraints(&keep.ranges, vehicle_mps, limits);
    let unseen = keep.unseen.map_or([None, None], |u| u.constraints());
    // A pilot's stick may ask a little more than the top speed (full climb on top of full
    // horizontal speed); the guard leaves that to the vehicle and only never adds speed.
    let cap = limits.max_speed_mps().max(reference.norm());
    let mut at = |spread_speed_mps: f64, cap_mps: f64, least_violation: bool| {
        let speeds = Speeds { spread_speed_mps, cap_mps, least_violation };
        solve_at(reference, vehicle_mps, points, lanes, [&planes, &unseen], limits, speeds, scratch)
    };
    let mut out = at(reference.norm(), cap, true);
    if limits.spread_m() <= 0.0 {
        return out;
    }
    // The spread's allowance was taken at the reference's speed; an escape faster than the
    // reference needs it at the answer's cap.
    if out.reference.norm() > reference.norm() * (1.0 + 1e-9) {
        out = at(cap, cap, true);
    }
    // A slower answer takes less allowance, so where the bounds meet only beyond the speed they
    // may meet below it (the ground below and a sphere closing from above left no velocity at
    // 2.25 m/s, by 3 mm/s, and room at 1.1 m/s): solve again at the least-violating answer's
    // speed until it settles, then try slower caps from the top, the fastest first; those
    // tries skip the search for the least violation.
    if !out.feasible {
        for _ in 0..SPEED_RETRIES {
            let slower = out.reference.norm();
            let retry = at(slower, slower, true);
            let settled = retry.feasible || retry.reference.norm() >= slower * 0.99;
            out = retry;
            if settled {
                break;
            }
        }
    }
    if !out.feasible {
        for k in 1..=SPEED_RETRIES {
            let slower = cap * RETRY_FRACTION.powi(k as i32);
            let retry = at(slower, slower, false);
            if retry.feasible {
                return retry;
            }
        }
    }
    out
}

/// Most solves of each of [`guard_on_lanes`]'s two ways to a slower answer (the settling
/// one, and the caps each [`RETRY_FRACTION`] of the one before).
const SPEED_RETRIES: usize = 4;
const RETRY_FRACTION: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// The speeds of one guard solve.
#[derive(Clone, Copy)]
struct Speeds {
    /// The speed the spread's allowance is taken at: the answer is sound when it is no faster.
    spread_speed_mps: f64,
    /// The fastest answer.
    cap_mps: f64,
    /// Whether an infeasible solve searches for the least violation (otherwise it stops).
    least_violation: bool,
}

/// One guard solve at `speeds`, in `scratch`'s buffers.
#[allow(clippy::too_many_arguments)]
fn solve_at<L: SpeedBound>(
    reference: &Vector3<f64>,
    vehicle_mps: &Vector3<f64>,
    points: &[ObstaclePoint],
    lanes: &PointLanes,
    [planes, unseen]: [&TwoHalfSpaces; 2],
    limits: &L,
    speeds: Speeds,
    scratch: &mut GuardScratch,
) -> BrakeOutcome {
    let Speeds { spread_speed_mps, cap_mps, least_violation } = speeds;
    let GuardScratch { lane_bounds, chosen, overrun, missing, normals, bounds, overrun_bounds, known, widened, set } =
        scratch;
    // The other buffers are cleared where they are filled.
    chosen.clear();
    overrun.clear();
    normals.clear();
    bounds.clear();
    let mut paths_seen = [Vector3::zeros(); MAX_PATHS];
    paths_seen[0] = *vehicle_mps;
    paths_seen[1] = *reference;
    let mut path_count = 2;
    let velocity_loop = limits.velocity_loop();
    let spread = Spread { speed_mps: spread_speed_mps, spread_m: limits.spread_m() };
    let paths = Paths::new(reference, vehicle_mps, limits);
    lane_bounds.fill(vehicle_mps, lanes, limits, spread);
    let lane_bounds = &*lane_bounds;
    near_binding::<L>(
        reference,
        vehicle_mps,
        paths.as_ref(),
        points,
        lanes,
        lane_bounds,
        CANDIDATE_SLACK_MPS,
        chosen,
        velocity_loop.is_some().then_some(&mut *overrun),
    );
    for &(n, b) in planes.iter().chain(unseen).flatten() {
        normals.push(n);
        bounds.push(b);
    }
    let add = |indices: &[usize], normals: &mut Vec<Vector3<f64>>, bounds: &mut Vec<f64>| {
        for &i in indices {
            if let Some((n, b)) = constraint(&points[i], vehicle_mps, limits, spread) {
                normals.push(n);
                bounds.push(b);
            }
        }
    };
    add(chosen, normals, bounds);
    let mut answer = within_speed(reference, normals, bounds, cap_mps, least_violation, widened, set);
    for _ in 0..MAX_ROUNDS {
        if !answer.feasible && !least_violation {
            // More bounds cannot make it feasible.
            break;
        }
        paths_seen[path_count] = answer.v;
        path_count += 1;
        broken_in_way(&answer.v, vehicle_mps, points, lanes, lane_bounds, limits, spread, missing);
        chosen.sort_unstable();
        missing.retain(|i| chosen.binary_search(i).is_err());
        if missing.is_empty() {
            break;
        }
        add(missing, normals, bounds);
        chosen.append(missing);
        answer = within_speed(reference, normals, bounds, cap_mps, least_violation, widened, set);
    }
    let Projection { mut v, feasible } = answer;
    let mut braking_first = false;
    if let (Some(model), true) = (velocity_loop, feasible) {
        overrun_bounds.clear();
        overrun_bounds.extend(
            planes
                .iter()
                .flatten()
                .copied()
                .chain(overrun.iter().filter_map(|&i| constraint(&points[i], vehicle_mps, limits, spread)))
                .filter(|(n, b)| vehicle_mps.dot(n) > b + 1e-9),
        );
        if let Some(held) = braking_first_answer(&v, vehicle_mps, model, overrun_bounds) {
            // Held back toward the vehicle's velocity, the answer may come nearer other bounds:
            // it goes no further than the first of them allows (the answer met them all), and
            // each try is checked against the points in its own way, as the answer was.
            let step = held - v;
            known.clear();
            known.extend(normals.iter().copied().zip(bounds.iter().copied()).chain(overrun_bounds.iter().copied()));
            // Nor faster than the answer's cap.
            let within_cap = ball_exit(&v, &step, cap_mps).unwrap_or(1.0);
            for _ in 0..BRAKING_ROUNDS {
                let fraction = known.iter().fold(within_cap, |f, (n, b)| {
                    let rate = n.dot(&step);
                    if rate > 1e-12 {
                        f.min(((b - n.dot(&v)) / rate).max(0.0))
                    } else {
                        f
                    }
                });
                if fraction <= 1e-9 {
                    break;
                }
                let candidate = v + step * fraction;
                paths_seen[path_count] = candidate;
                path_count += 1;
                broken_in_way(&candidate, vehicle_mps, points, lanes, lane_bounds, limits, spread, missing);
                if missing.is_empty() {
                    v = candidate;
                    braking_first = true;
                    break;
                }
                known.extend(missing.iter().filter_map(|&i| constraint(&points[i], vehicle_mps, limits, spread)));
            }
        }
    }
    BrakeOutcome { reference: v, constraints: normals.len(), feasible, paths: paths_seen, path_count, braking_first }
}

/// The points in `v`'s way (found as [`near_binding`] finds them, at the check pass's slack)
/// whose constraint `v` breaks, into `flagged` (cleared first).
#[allow(clippy::too_many_arguments)]
fn broken_in_way<L: SpeedBound>(
    v: &Vector3<f64>,
    vehicle_mps: &Vector3<f64>,
    points: &[ObstaclePoint],
    lanes: &PointLanes,
    bounds: &LaneBounds,
    limits: &L,
    spread: Spread,
    flagged: &mut Vec<usize>,
) {
    flagged.clear();
    let paths = Paths::new(v, vehicle_mps, limits);
    near_binding::<L>(v, vehicle_mps, paths.as_ref(), points, lanes, bounds, CHECK_SLACK_MPS, flagged, None);
    flagged.retain(|&i| constraint(&points[i], vehicle_mps, limits, spread).is_some_and(|(n, b)| v.dot(&n) > b + 1e-9));
}

/// The largest `t` in `[0, 1]` with `|from + t step| <= radius_mps`, for a `from` within the
/// radius (`None` for no step).
fn ball_exit(from: &Vector3<f64>, step: &Vector3<f64>, radius_mps: f64) -> Option<f64> {
    let (a, b, c) = (step.norm_squared(), from.dot(step), from.norm_squared() - radius_mps * radius_mps);
    (a > 0.0).then(|| ((-b + (b * b - a * c).max(0.0).sqrt()) / a).clamp(0.0, 1.0))
}

/// The answer with braking first (see [`VelocityLoop`]), or `None` when it changes nothing:
/// the loop's error `answer - vehicle` split along the direction of the point the vehicle
/// overruns most (`overrun`: half-spaces `n . V <= b` with `n . vehicle > b`) and across it,
/// the part across shrunk so the loop either stays out of saturation or brakes with all of it.
fn braking_first_answer(
    answer: &Vector3<f64>,
    vehicle_mps: &Vector3<f64>,
    model: VelocityLoop,
    overrun: &[(Vector3<f64>, f64)],
) -> Option<Vector3<f64>> {
    let unsaturated = model.max_accel_mps2 * model.lag_s;
    let error = answer - vehicle_mps;
    if error.norm() <= unsaturated {
        return None;
    }
    let (n, _) =
        overrun.iter().max_by(|(n, b), (m, c)| (vehicle_mps.dot(n) - b).total_cmp(&(vehicle_mps.dot(m) - c)))?;
    let along = n.dot(&error);
    // Only a loop that brakes along `n` (its error lowering the closing speed) is starved.
    if along >= 0.0 {
        return None;
    }
    let across = error - n * along;
    let room = (unsaturated * unsaturated - along * along).max(0.0).sqrt();
    let size = across.norm();
    (size > room + 1e-9).then(|| answer - across * (1.0 - room / size))
}

/// Halvings of the slack in [`within_speed`]'s search for the least violation.
const SLACK_HALVINGS: usize = 24;

/// The guard's answer to one set of half-spaces `normals[i] . v <= bounds[i]`, no faster than
/// `max_speed_mps`:
///
/// - the closest point to `reference`, when it is within the speed (every call of a vehicle in
///   the open, so this costs nothing more there);
/// - otherwise, when the half-spaces share a point within the speed (the slowest of them,
///   `m`), the point where the segment from `m` to the closest point leaves the speed ball:
///   inside every half-space (they are convex) and as near the reference's choice as the speed
///   allows;
/// - otherwise (no common point at all, or only faster than the vehicle flies: a sphere closing
///   faster than it can flee), the slowest point of the half-spaces widened by the least
///   uniform slack `s` that lets them meet within the speed, found by halving: the velocity
///   within the speed that breaks the worst of them least. Marked infeasible.
///
/// Without the speed limit, an approaching obstacle pinning the vehicle against the ground
/// made the answer the far tip of a thin wedge of half-spaces: tens of metres per second, in
/// a direction that jumped from cycle to cycle, so the vehicle went nowhere and was hit.
/// `widened` and `set` are its buffers.
fn within_speed(
    reference: &Vector3<f64>,
    normals: &[Vector3<f64>],
    bounds: &[f64],
    max_speed_mps: f64,
    least_violation: bool,
    widened: &mut Vec<f64>,
    set: &mut ActiveSet,
) -> Projection {
    let closest = closest_feasible_in(reference, normals, bounds, set);
    // A reference at the limit stays as it is, rounding and all.
    if closest.feasible && closest.v.norm() <= max_speed_mps * (1.0 + 1e-12) {
        return closest;
    }
    if let Some(v) = within_ball(normals, bounds, max_speed_mps, closest, set) {
        return Projection { v, feasible: true };
    }
    if !least_violation {
        return Projection { v: closest.v, feasible: false };
    }
    // V = 0 meets every half-space widened by the largest bound below zero.
    let mut high = bounds.iter().fold(0.0f64, |m, &b| m.max(-b)) + 1e-9;
    let mut low = 0.0;
    widened.clear();
    widened.extend_from_slice(bounds);
    let widen = |s: f64, widened: &mut Vec<f64>| {
        for (w, b) in widened.iter_mut().zip(bounds) {
            *w = b + s;
        }
    };
    for _ in 0..SLACK_HALVINGS {
        let mid = 0.5 * (low + high);
        widen(mid, widened);
        let slowest = closest_feasible_in(&Vector3::zeros(), normals, widened, set);
        if slowest.feasible && slowest.v.norm() <= max_speed_mps {
            high = mid;
        } else {
            low = mid;
        }
    }
    // At the least slack the widened half-spaces meet the ball in a point; their slowest
    // point is it (the halving's last step leaves a sliver, not a choice).
    widen(high, widened);
    let slowest = closest_feasible_in(&Vector3::zeros(), normals, widened, set);
    let v =
        if slowest.feasible && slowest.v.norm() <= max_speed_mps * (1.0 + 1e-9) { slowest.v } else { Vector3::zeros() };
    Projection { v, feasible: false }
}

/// A point of the half-spaces within the speed ball near `q`, the reference's closest point of
/// them (see [`within_speed`]), or `None` when they share none within it.
fn within_ball(
    normals: &[Vector3<f64>],
    bounds: &[f64],
    max_speed_mps: f64,
    q: Projection,
    set: &mut ActiveSet,
) -> Option<Vector3<f64>> {
    let slowest = closest_feasible_in(&Vector3::zeros(), normals, bounds, set);
    let m = slowest.v;
    if !slowest.feasible || m.norm() > max_speed_mps * (1.0 + 1e-9) {
        return None;
    }
    if !q.feasible {
        return Some(m);
    }
    if q.v.norm() <= max_speed_mps {
        return Some(q.v);
    }
    // |m + t (q - m)| = max speed, the root in [0, 1].
    let d = q.v - m;
    Some(ball_exit(&m, &d, max_speed_mps).map_or(m, |t| m + d * t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A point of object 1 at `offset_m` moving at `velocity_mps`.
    fn closing(offset_m: Vector3<f64>, velocity_mps: Vector3<f64>) -> ObstaclePoint {
        ObstaclePoint { offset_m, velocity_mps: Some(velocity_mps), object_id: Some(1) }
    }

    const LIMITS: BrakeLimits = BrakeLimits {
        stop_distance_m: 0.65,
        max_decel_mps2: 1.0,
        delay_s: 0.15,
        lag_s: 0.0,
        spread_m: 0.0,
        max_speed_mps: 4.0,
    };

    #[test]
    fn the_bound_stops_exactly_within_the_gap() {
        for gap in [0.05, 0.5, 2.0, 10.0] {
            let c = max_closing_speed_mps(gap, &LIMITS);
            let travelled = c * LIMITS.delay_s + c * c / (2.0 * LIMITS.max_decel_mps2);
            assert!((travelled - gap).abs() < 1e-9, "{gap}: {travelled}");
        }
        assert_eq!(max_closing_speed_mps(0.0, &LIMITS), 0.0);
        assert_eq!(max_closing_speed_mps(-1.0, &LIMITS), 0.0);
        assert_eq!(max_closing_speed_mps(f64::NAN, &LIMITS), 0.0);
    }

    #[test]
    fn the_lag_lowers_the_cap_only_while_closing_and_never_below_backing_off_as_fast() {
        let limits = BrakeLimits { lag_s: 0.4, ..LIMITS };
        for gap in [0.05, 0.5, 2.0] {
            let cap = max_closing_speed_mps(gap, &LIMITS);
            assert_eq!(limits.bound_mps(gap, 0.0), cap);
            assert_eq!(limits.bound_mps(gap, -1.0), cap, "moving away: no lowering");
            let slope = 1.0 / (LIMITS.delay_s * LIMITS.delay_s + 2.0 * gap / LIMITS.max_decel_mps2).sqrt();
            let lowered = (cap - 0.4 * 1.5 * slope).max(-1.5);
            assert!((limits.bound_mps(gap, 1.5) - lowered).abs() < 1e-12, "{gap}");
            let lanes = limits.bound_lanes(f32x4::splat(gap as f32), f32x4::splat(1.5)).to_array();
            assert!(lanes.iter().all(|&l| (f64::from(l) - lowered).abs() < 1e-5), "{gap}: {lanes:?} vs {lowered}");
        }
        // Close and closing fast: it asks to back off, but no faster than it closes.
        assert!(limits.bound_mps(0.2, 1.5) < 0.0);
        assert_eq!(limits.bound_mps(0.05, 3.0), -3.0);
        assert_eq!(limits.bound_mps(-0.1, 1.0), -1.0);
        assert_eq!(limits.bound_mps(-0.1, 0.0), 0.0);
    }

    /// A lagging vehicle flown for `cycles` control cycles of 10 ms from `x`, `v`: each cycle's
    /// command comes from `command(seen, v)`, with `seen` the position `delay` cycles ago (the
    /// start until then; the present one for no delay), and the velocity follows it as a
    /// first-order loop of 0.4 s with at most 1 m/s² of change on each axis, in 2 ms steps.
    /// Returns the position after each cycle.
    fn fly_lagging(
        x: Vector3<f64>,
        v: Vector3<f64>,
        delay: usize,
        cycles: usize,
        command: impl FnMut(&Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
    ) -> Vec<Vector3<f64>> {
        fly_loop(x, v, delay, cycles, Accel::PerAxis, command)
    }

    /// How a lagging vehicle's acceleration is limited to 1 m/s².
    #[derive(Clone, Copy)]
    enum Accel {
        /// Each axis alone: braking never shares the limit.
        PerAxis,
        /// All axes together, as a tilting vehicle's (and the simulator's) loop.
        Whole,
    }

    /// [`fly_lagging`] with the acceleration limited as `accel` says.
    fn fly_loop(
        mut x: Vector3<f64>,
        mut v: Vector3<f64>,
        delay: usize,
        cycles: usize,
        accel: Accel,
        mut command: impl FnMut(&Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
    ) -> Vec<Vector3<f64>> {
        let mut seen_at = std::collections::VecDeque::from(vec![x; delay]);
        let mut path = Vec::with_capacity(cycles);
        for _ in 0..cycles {
            let u = command(seen_at.front().unwrap_or(&x), &v);
            for _ in 0..5 {
                let a = (u - v) / 0.4;
                let a = match accel {
                    Accel::PerAxis => a.map(|c| c.clamp(-1.0, 1.0)),
                    Accel::Whole => a * (1.0 / a.norm().max(1.0)),
                };
                v += a * 0.002;
                x += v * 0.002;
            }
            if delay > 0 {
                seen_at.pop_front();
                seen_at.push_back(x);
            }
            path.push(x);
        }
        path
    }

    /// The nearest a vehicle gets to a wall point 4 m ahead, flying full stick at it under the
    /// guard with `lag_s`: a lagging vehicle ([`fly_lagging`]) from 1.5 m/s, the guard seeing
    /// the wall 50 ms late.
    fn nearest_to_the_wall_m(lag_s: f64) -> f64 {
        let limits = BrakeLimits { lag_s, delay_s: 0.2, ..LIMITS };
        let wall = 4.0;
        let path = fly_lagging(Vector3::zeros(), Vector3::new(1.5, 0.0, 0.0), 5, 800, |seen, v| {
            let p = [ObstaclePoint::fixed(Vector3::new(wall - seen.x, 0.0, 0.0))];
            Vector3::new(guard(&Vector3::new(2.0, 0.0, 0.0), v, &p, &limits).reference.x, 0.0, 0.0)
        });
        path.iter().map(|x| wall - x.x).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn allowing_for_the_velocity_loop_keeps_a_lagging_vehicle_out_of_the_stop_distance() {
        let stop = LIMITS.stop_distance_m;
        let (without, with) = (nearest_to_the_wall_m(0.0), nearest_to_the_wall_m(0.4));
        assert!(without < stop - 0.03, "a lagging vehicle overruns the cap it was not allowed for: {without}");
        assert!(with >= stop - 0.01, "allowed for, it stops at the stop distance: {with}");
    }

    #[test]
    fn the_resolution_cap_lets_a_vehicle_that_first_sees_a_post_stop_in_time() {
        let limits = BrakeLimits { lag_s: 0.4, delay_s: 0.2, ..LIMITS };
        assert_eq!(resolve_cap_mps(0.0, 2.0, &limits), None);
        let cap = resolve_cap_mps(0.1, 2.0, &limits).unwrap();
        assert!((1.5..1.7).contains(&cap), "a 10 cm post, 2-degree rays: {cap}");
        let coarse = resolve_cap_mps(0.1, 5.0, &limits).unwrap();
        let thin = resolve_cap_mps(0.06, 2.0, &limits).unwrap();
        assert!(coarse < thin && thin < cap, "coarser rays or a thinner post cap lower: {coarse} {thin} {cap}");
        // Rays 2 degrees apart are sure to return a 10 cm post within 2.86 m of its axis.
        let seen_m = 0.05 / (1f64.to_radians()).sin();
        assert!((seen_m - 2.865).abs() < 1e-3);
        let gap = seen_m - 0.05 - limits.stop_distance_m;
        assert!(cap <= limits.bound_mps(gap, cap) + 1e-9, "at the cap the bound holds where the post is seen");
        assert!(cap + 0.01 > limits.bound_mps(gap, cap + 0.01), "and the cap is the fastest that holds");
        // A lagging vehicle (as in `nearest_to_the_wall_m`) at the cap, told of the post 0.1 s
        // late (a scan period and the sensor's latency) and only once the rays are sure to
        // return it, still stops short; from the top speed the same post is overrun.
        let post = seen_m - 0.05;
        let nearest_from = |speed: f64| {
            let path = fly_lagging(Vector3::zeros(), Vector3::new(speed, 0.0, 0.0), 10, 1000, |seen, v| {
                let p = [ObstaclePoint::fixed(Vector3::new(post - seen.x, 0.0, 0.0))];
                let p: &[ObstaclePoint] = if seen.x > 0.0 { &p } else { &[] };
                Vector3::new(guard(&Vector3::new(speed, 0.0, 0.0), v, p, &limits).reference.x, 0.0, 0.0)
            });
            path.iter().map(|x| post - x.x).fold(f64::INFINITY, f64::min)
        };
        let (capped, full) = (nearest_from(cap), nearest_from(2.0));
        let stop = limits.stop_distance_m;
        // (2 cm inside: the guard reads the post 0.1 s late, half its 0.2 s reaction time, and
        // a vehicle at the cap is at its bound from the first sight.)
        assert!(capped >= stop - 0.03, "at the cap it stops at {capped} against {stop}");
        // This toy loop brakes at its limit at once; the simulator's vehicle, with its attitude
        // and thrust lags, overruns far more from 2 m/s (the e2e test `pole-ahead-fixed-grid`).
        assert!(full < capped - 0.02, "from 2 m/s it gets to {full}, nearer than {capped}");
        // The cap limits the horizontal speed only.
        let v = cap_horizontal(&Vector3::new(3.0, 4.0, -1.0), 1.0);
        assert!((v.xy().norm() - 1.0).abs() < 1e-12 && v.z == -1.0, "{v}");
        assert_eq!(cap_horizontal(&Vector3::new(0.3, 0.0, 2.0), 1.0), Vector3::new(0.3, 0.0, 2.0));
    }

    /// Guards `reference` for a vehicle at `vehicle` over no points, with the rangefinders'
    /// readings `ranges`.
    fn ranged(
        reference: Vector3<f64>,
        vehicle: Vector3<f64>,
        ranges: VerticalRanges,
        limits: &impl SpeedBound,
    ) -> Vector3<f64> {
        let lanes = PointLanes::default();
        guard_on_lanes(&reference, &vehicle, &[], &lanes, &ranges.into(), limits, &mut GuardScratch::default())
            .reference
    }

    /// [`ranged`] with the floor `ground_m` alone.
    fn floored(
        reference: Vector3<f64>,
        vehicle: Vector3<f64>,
        ground_m: Option<f64>,
        limits: &impl SpeedBound,
    ) -> Vector3<f64> {
        ranged(reference, vehicle, VerticalRanges::ground(ground_m), limits)
    }

    #[test]
    fn outside_a_narrow_field_of_view_the_horizontal_motion_is_limited() {
        let lanes = PointLanes::default();
        let guarded = |reference: Vector3<f64>, unseen: Option<Unseen>| {
            let keep = Keep { ranges: VerticalRanges::default(), unseen };
            guard_on_lanes(&reference, &Vector3::zeros(), &[], &lanes, &keep, &LIMITS, &mut GuardScratch::default())
                .reference
        };
        // A 90-degree field facing +y; PX4's default, nothing out of it.
        let facing_y = Unseen::new(std::f64::consts::FRAC_PI_2, 90.0, 0.0, 2.0);
        assert!(facing_y.is_some());
        let ahead = Vector3::new(0.5, 1.5, 0.3);
        assert_eq!(guarded(ahead, facing_y), ahead, "inside the field: unchanged");
        let back = guarded(Vector3::new(0.0, -1.5, 0.4), facing_y);
        assert!(back.xy().norm() < 1e-9 && (back.z - 0.4).abs() < 1e-9, "no horizontal motion backward: {back}");
        // Sideways out of the field: slid to its edge (45 degrees), the climb kept.
        let side = guarded(Vector3::new(1.5, 0.0, 0.0), facing_y);
        assert!((side.x - 0.75).abs() < 1e-9 && (side.y - 0.75).abs() < 1e-9, "to the edge: {side}");
        // With some speed allowed out of it, no more than that across an edge.
        let slow = Unseen::new(std::f64::consts::FRAC_PI_2, 90.0, 0.3, 2.0);
        let back = guarded(Vector3::new(0.0, -1.5, 0.0), slow);
        let across = 0.5f64.sqrt();
        assert!((back.y + 0.3 / across).abs() < 1e-9 && back.x.abs() < 1e-9, "backward at the allowance: {back}");
        // No limit for a field of a half-plane or more, or a limit above the top speed.
        assert_eq!(Unseen::new(0.0, 180.0, 0.0, 2.0), None);
        assert_eq!(Unseen::new(0.0, 90.0, 2.0, 2.0), None);
        assert_eq!(guarded(Vector3::new(-1.5, 0.0, 0.0), None), Vector3::new(-1.5, 0.0, 0.0));
    }

    #[test]
    fn the_ceiling_is_the_floor_upside_down() {
        let mirror = |v: Vector3<f64>| Vector3::new(v.x, v.y, -v.z);
        let ceiling = |h: Option<f64>| VerticalRanges { ground_m: None, ceiling_m: h };
        let mut limited = 0;
        for limits in [LAGGING, LIMITS] {
            for h in [None, Some(40.0), Some(f64::NAN), Some(-1.0), Some(2.0), Some(1.0), Some(0.8), Some(0.5)] {
                for (stick, vehicle) in [
                    (Vector3::new(1.5, -0.5, 1.5), Vector3::new(1.5, -0.5, 0.0)),
                    (Vector3::new(1.5, -0.5, 1.5), Vector3::new(1.0, 0.0, 1.0)),
                    (Vector3::new(-2.0, 0.0, 1.0), Vector3::new(2.0, 0.0, 0.5)),
                    (Vector3::new(0.0, 0.0, -1.0), Vector3::new(0.0, 0.0, 0.5)),
                ] {
                    let up = ranged(stick, vehicle, ceiling(h), &limits);
                    let down = mirror(floored(mirror(stick), mirror(vehicle), h, &limits));
                    assert!((up - down).norm() < 1e-12, "{h:?} {stick} {vehicle}: {up} against {down}");
                    limited += usize::from((up - stick).norm() > 1e-9);
                }
            }
        }
        assert!(limited >= 10, "the ceiling limits some climbs: {limited}");
        // With both, each holds its own side: at 1 m from each, a climb and a descent are
        // both slowed alike.
        let both = VerticalRanges { ground_m: Some(1.0), ceiling_m: Some(1.0) };
        let climb = ranged(Vector3::new(0.0, 0.0, 1.5), Vector3::zeros(), both, &LIMITS);
        let descent = ranged(Vector3::new(0.0, 0.0, -1.5), Vector3::zeros(), both, &LIMITS);
        assert!(climb.z > 0.0 && climb.z < 1.5 && (climb.z + descent.z).abs() < 1e-12, "{climb} {descent}");
    }

    /// The highest a lagging vehicle ([`fly_lagging`]) gets, climbing full stick diagonally
    /// from 0.5 m under a ceiling 3 m up, with the ceiling read each cycle or not at all.
    fn highest_under_a_ceiling_m(read: bool) -> f64 {
        let limits = BrakeLimits { lag_s: 0.4, delay_s: 0.2, ..LIMITS };
        let stick = Vector3::new(1.5, 0.0, 1.5);
        let path = fly_lagging(Vector3::new(0.0, 0.0, 0.5), Vector3::zeros(), 0, 400, |at, v| {
            let ranges = VerticalRanges { ground_m: None, ceiling_m: read.then_some(3.0 - at.z) };
            ranged(stick, *v, ranges, &limits)
        });
        path.iter().map(|x| x.z).fold(f64::NEG_INFINITY, f64::max)
    }

    #[test]
    fn the_ceiling_holds_a_diagonal_climb() {
        let stop = LIMITS.stop_distance_m;
        let (unread, read) = (highest_under_a_ceiling_m(false), highest_under_a_ceiling_m(true));
        assert!(unread > 3.0, "unread, the roof is reached: {unread}");
        assert!(read <= 3.0 - stop + 0.01, "read, the climb stops at the stop distance: {read} against {}", 3.0 - stop);
        assert!(read >= 3.0 - stop - 0.1, "and not far below it: {read}");
    }

    #[test]
    fn the_floor_caps_the_descent_alone_and_leaves_the_rest_of_the_stick() {
        let limits = BrakeLimits { lag_s: 0.4, ..LIMITS };
        let diagonal = Vector3::new(1.5, -0.5, -1.5);
        // High up, or without a reading (or a nonsense one), nothing changes.
        for ground in [None, Some(40.0), Some(f64::NAN), Some(-1.0), Some(0.0)] {
            assert_eq!(floored(diagonal, Vector3::zeros(), ground, &limits), diagonal, "{ground:?}");
        }
        for (h, vz) in [(1.5, 0.0), (1.0, -0.5), (0.8, -1.0)] {
            let vehicle = Vector3::new(1.5, -0.5, vz);
            let out = floored(diagonal, vehicle, Some(h), &limits);
            let cap = limits.bound_mps(h - limits.stop_distance_m, -vz);
            assert!((-out.z - cap.max(-1.5)).abs() < 1e-9, "{h}: descends at {} against the cap {cap}", -out.z);
            assert!(-out.z < 1.5, "{h}: the descent is slowed");
            assert_eq!((out.x, out.y), (1.5, -0.5), "{h}: the horizontal stick is kept");
        }
        // Climbing away from the floor is never limited, even below the stop distance.
        let up = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(floored(up, Vector3::zeros(), Some(0.4), &limits), up);
        // Below the stop distance at rest it allows no descent.
        assert!(floored(-up, Vector3::zeros(), Some(0.5), &limits).z >= -1e-12);
    }

    /// The lowest a lagging vehicle ([`fly_lagging`]) gets, descending full stick diagonally
    /// from 3 m with the floor read each cycle, or with `floor` false, from a point of the ground
    /// straight below it (what a scan returns of a floor under the vehicle), until it reaches
    /// the ground.
    fn lowest_over_the_ground_m(floor: bool) -> f64 {
        let limits = BrakeLimits { lag_s: 0.4, delay_s: 0.2, ..LIMITS };
        let stick = Vector3::new(1.5, 0.0, -1.5);
        let path = fly_lagging(Vector3::new(0.0, 0.0, 3.0), Vector3::zeros(), 0, 1000, |at, v| {
            let below = [ObstaclePoint::fixed(Vector3::new(0.0, 0.0, -at.z))];
            if floor {
                floored(stick, *v, Some(at.z), &limits)
            } else {
                guard(&stick, v, &below, &limits).reference
            }
        });
        // Up to and including the first position on the ground.
        let landed = path.iter().position(|x| x.z <= 0.0).map_or(path.len(), |i| i + 1);
        path[..landed].iter().map(|x| x.z).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn the_floor_holds_a_diagonal_descent_that_a_point_below_does_not() {
        let stop = LIMITS.stop_distance_m;
        let (point, floor) = (lowest_over_the_ground_m(false), lowest_over_the_ground_m(true));
        // The point below enters the descent's path tube only 1.06 m up (0.75 m from a path at
        // 45 degrees), too late to brake from 1.5 m/s down: the vehicle reaches the ground.
        assert!(point <= 0.0, "the point below leaves the descent's path tube: {point}");
        assert!(floor >= stop - 0.01, "the floor stops it at the stop distance: {floor}");
    }

    /// The guard's limits without the velocity loop's model for braking first (the bounds the
    /// same): what the guard did before it braked first.
    struct WithoutBrakingFirst(BrakeLimits);

    impl SpeedBound for WithoutBrakingFirst {
        const USES_CLOSING: bool = true;
        fn stop_distance_m(&self) -> f64 {
            self.0.stop_distance_m()
        }
        fn bound_mps(&self, gap_m: f64, closing_mps: f64) -> f64 {
            self.0.bound_mps(gap_m, closing_mps)
        }
        fn bound_lanes(&self, gap_m: f32x4, closing_mps: f32x4) -> f32x4 {
            self.0.bound_lanes(gap_m, closing_mps)
        }
        fn tube_radius_m(&self) -> Option<f64> {
            self.0.tube_radius_m()
        }
        fn max_speed_mps(&self) -> f64 {
            self.0.max_speed_mps()
        }
    }

    const LAGGING: BrakeLimits = BrakeLimits { lag_s: 0.4, delay_s: 0.2, ..LIMITS };

    /// The lowest a vehicle whose loop limits its acceleration as a whole ([`fly_loop`]) gets,
    /// flying backwards at 2 m/s 1.87 m up when the stick swings to forward and down (2, 0, -1)
    /// over the floor.
    fn lowest_reversing_onto_the_floor_m(limits: &impl SpeedBound) -> f64 {
        let stick = Vector3::new(2.0, 0.0, -1.0);
        let start = Vector3::new(0.0, 0.0, 1.87);
        let path = fly_loop(start, Vector3::new(-2.0, 0.0, 0.0), 0, 1200, Accel::Whole, |at, v| {
            floored(stick, *v, Some(at.z), limits)
        });
        path.iter().map(|x| x.z).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn braking_comes_first_when_the_stick_reverses_the_flight_during_a_descent_onto_the_floor() {
        let stop = LAGGING.stop_distance_m;
        let first = lowest_reversing_onto_the_floor_m(&LAGGING);
        let shared = lowest_reversing_onto_the_floor_m(&WithoutBrakingFirst(LAGGING));
        // Reversing the horizontal velocity takes most of the loop's acceleration, so the
        // descent, sped up and then braked with what is left, overruns the floor's bound.
        assert!(shared < stop - 0.03, "sharing the acceleration overruns the stop distance: {shared}");
        assert!(first >= stop - 0.01, "braking first stops at the stop distance: {first}");
        // The per-axis loop the bounds are made for needs no priority.
        let per_axis = fly_lagging(Vector3::new(0.0, 0.0, 1.87), Vector3::new(-2.0, 0.0, 0.0), 0, 1200, |at, v| {
            floored(Vector3::new(2.0, 0.0, -1.0), *v, Some(at.z), &WithoutBrakingFirst(LAGGING))
        });
        let lowest = per_axis.iter().map(|x| x.z).fold(f64::INFINITY, f64::min);
        assert!(lowest >= stop - 0.01, "{lowest}");
    }

    /// The nearest a vehicle whose loop limits its acceleration as a whole gets to a wall 4.85 m
    /// ahead (a row of points 5 cm apart), flying full stick (2, -2) at it, the sideways half
    /// reversing after `swerve_s`.
    fn nearest_swerving_at_a_wall_m(limits: &impl SpeedBound, swerve_s: f64) -> f64 {
        let wall_x = 4.85;
        let mut cycle = 0;
        let path = fly_loop(Vector3::zeros(), Vector3::zeros(), 0, 1000, Accel::Whole, |at, v| {
            cycle += 1;
            let sideways = if f64::from(cycle) * 0.01 < swerve_s { -2.0 } else { 2.0 };
            let points: Vec<ObstaclePoint> = (-60..=60)
                .map(|k| ObstaclePoint::fixed(Vector3::new(wall_x - at.x, f64::from(k) * 0.05, 0.0)))
                .collect();
            guard(&Vector3::new(2.0, sideways, 0.0), v, &points, limits).reference
        });
        path.iter().map(|x| wall_x - x.x).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn braking_comes_first_when_the_stick_swerves_along_a_wall() {
        let stop = LAGGING.stop_distance_m;
        let (mut first_nearest, mut shared_nearest) = (f64::INFINITY, f64::INFINITY);
        for swerve_s in [1.5, 2.0, 2.5, 3.0] {
            first_nearest = first_nearest.min(nearest_swerving_at_a_wall_m(&LAGGING, swerve_s));
            shared_nearest = shared_nearest.min(nearest_swerving_at_a_wall_m(&WithoutBrakingFirst(LAGGING), swerve_s));
        }
        assert!(shared_nearest < stop - 0.03, "sharing the acceleration overruns: {shared_nearest}");
        assert!(first_nearest >= stop - 0.01, "braking first keeps the stop distance: {first_nearest}");
    }

    #[test]
    fn braking_first_shrinks_only_the_change_across_the_point_and_only_as_far_as_it_must() {
        let model = VelocityLoop { lag_s: 0.4, max_accel_mps2: 1.0 };
        let unsaturated = 0.4;
        let down = -Vector3::z();
        // The vehicle descends at 1 m/s where the floor allows 0.8: it overruns the bound.
        let vehicle = Vector3::new(-1.0, 0.0, -1.0);
        let overrun = [(down, 0.8)];
        // Braking by 0.3 m/s (under a/K = 0.4) while reversing 3 m/s sideways: the change across
        // shrinks to sqrt(0.4^2 - 0.3^2), the braking stays.
        let answer = Vector3::new(2.0, 0.0, -0.7);
        let held = braking_first_answer(&answer, &vehicle, model, &overrun).unwrap();
        let error = held - vehicle;
        assert!((error.z - 0.3).abs() < 1e-12, "{error}");
        assert!((error.x - (unsaturated * unsaturated - 0.09f64).sqrt()).abs() < 1e-12, "{error}");
        assert!(error.norm() <= unsaturated + 1e-12, "the loop stays out of saturation: {error}");
        // Braking by more than a/K: all of the loop brakes, nothing else changes.
        let hard = braking_first_answer(&Vector3::new(2.0, 0.0, 0.2), &vehicle, model, &overrun).unwrap();
        assert!((hard - Vector3::new(-1.0, 0.0, 0.2)).norm() < 1e-12, "{hard}");
        // A loop out of saturation, a change that does not brake, and no overrun: untouched.
        assert_eq!(braking_first_answer(&Vector3::new(-0.8, 0.0, -0.8), &vehicle, model, &overrun), None);
        assert_eq!(braking_first_answer(&Vector3::new(2.0, 0.0, -1.5), &vehicle, model, &overrun), None);
        assert_eq!(braking_first_answer(&answer, &vehicle, model, &[]), None);
        // Of several overrun points, the one overrun most sets the direction.
        let wall = (Vector3::x(), 0.5);
        let mostly_down = braking_first_answer(&answer, &vehicle, model, &[wall, (down, 0.1)]).unwrap();
        assert!((mostly_down.z - answer.z).abs() < 1e-12 && mostly_down.x < answer.x, "{mostly_down}");
    }

    #[test]
    fn free_space_is_untouched_and_a_wall_caps_the_approach() {
        let far = [ObstaclePoint::fixed(Vector3::new(40.0, 0.0, 0.0))];
        let v = Vector3::new(2.0, 0.5, 0.0);
        assert_eq!(guard(&v, &v, &far, &LIMITS).reference, v);
        let near = [ObstaclePoint::fixed(Vector3::new(1.15, 0.0, 0.0))];
        let out = guard(&v, &v, &near, &LIMITS);
        let cap = max_closing_speed_mps(0.5, &LIMITS);
        assert!((out.reference.x - cap).abs() < 1e-9 && (out.reference.y - 0.5).abs() < 1e-9, "{}", out.reference);
    }

    #[test]
    fn an_approaching_obstacle_pushes_the_vehicle_back() {
        let p = closing(Vector3::new(0.7, 0.0, 0.0), Vector3::new(-1.0, 0.0, 0.0));
        let out = guard(&Vector3::zeros(), &Vector3::zeros(), &[p], &LIMITS);
        assert!(out.reference.x < -0.5, "must back off at least as fast as it comes: {}", out.reference);
    }

    #[test]
    fn a_point_closing_from_off_every_path_still_binds() {
        // 3 m to the side, off the (empty) paths of a vehicle at rest, but closing at 3 m/s:
        // faster than it can be braked for, so the vehicle must move away from it.
        let p = closing(Vector3::new(0.0, 3.0, 0.0), Vector3::new(0.0, -3.0, 0.0));
        let still = ObstaclePoint::fixed(Vector3::new(4.0, 0.0, 0.0));
        let out = guard(&Vector3::zeros(), &Vector3::zeros(), &[still, still, still, still, p], &LIMITS);
        assert!(out.reference.y < -0.5, "must give way to the closing point: {}", out.reference);
    }

    /// Whether a straight path from the origin along `v` passes within `radius` of `p`.
    fn on_path(p: &Vector3<f64>, v: &Vector3<f64>, radius: f64) -> bool {
        if p.norm() < radius {
            return true;
        }
        let speed = v.norm();
        if speed < 1e-6 {
            return false;
        }
        let along = p.dot(v) / speed;
        along > 0.0 && p.norm_squared() - along * along < radius * radius
    }

    #[test]
    fn an_escape_faster_than_the_reference_takes_the_allowance_at_its_own_speed() {
        // At rest (reference zero), a point 0.8 m ahead closes at 1.548 m/s, so the vehicle
        // must back off at 1.13 m/s toward a point of the memory 1.5 m behind. Taken at the
        // reference's speed the allowance is nothing and the escape looks safe; at the
        // escape's own speed it is not, and no slower escape gets away.
        let limits = BrakeLimits { spread_m: 0.05 * 3f64.sqrt(), max_speed_mps: 2.0, ..LIMITS };
        let behind = ObstaclePoint::fixed(Vector3::new(-1.5, 0.0, 0.0));
        let ahead = closing(Vector3::new(0.8, 0.0, 0.0), Vector3::new(-1.548, 0.0, 0.0));
        let flee = 1.548 - max_closing_speed_mps(0.8 - limits.stop_distance_m, &limits);
        let room = |speed: f64| {
            max_closing_speed_mps(1.5 - limits.stop_distance_m, &limits)
                - spread_allowance_mps(speed, limits.spread_m, 1.5)
        };
        assert!(room(0.0) > flee && room(flee) < flee, "the scene must turn on the allowance's speed");
        let mut points = vec![behind; 4];
        points.push(ahead);
        let out = guard(&Vector3::zeros(), &Vector3::zeros(), &points, &limits);
        assert!(!out.feasible, "{} was called safe", out.reference);
        assert!(out.reference.norm() <= limits.max_speed_mps + 1e-9);
    }

    #[test]
    fn where_the_bounds_meet_only_below_the_top_speed_a_slower_answer_is_found() {
        // A point of the memory 1.0 m below (its bound lowered for the box it stands for, in
        // proportion to the speed) and a point 0.83 m above closing at 1 m/s: at 2.25 m/s the
        // allowance leaves no velocity that meets both, at 0.8 m/s it does.
        let limits = BrakeLimits { spread_m: 0.05 * 3f64.sqrt(), max_speed_mps: 2.25, delay_s: 0.2, ..LIMITS };
        let below = ObstaclePoint::fixed(Vector3::new(0.0, 0.0, -1.0));
        let above = closing(Vector3::new(0.0, 0.0, 0.83), Vector3::new(0.0, 0.0, -1.0));
        let flee = -(max_closing_speed_mps(0.83 - limits.stop_distance_m, &limits) - 1.0);
        let room = |speed: f64| {
            max_closing_speed_mps(1.0 - limits.stop_distance_m, &limits)
                - spread_allowance_mps(speed, limits.spread_m, 1.0)
        };
        assert!(room(2.25) < flee && room(0.8) > flee, "the scene must need the slower cap");
        let reference = Vector3::new(0.0, 0.0, -2.25);
        let mut points = vec![below; 4];
        points.push(above);
        let out = guard(&reference, &Vector3::zeros(), &points, &limits);
        assert!(out.feasible, "{}", out.reference);
        let (down, speed) = (-out.reference.z, out.reference.norm());
        assert!(
            down >= flee - 1e-9 && down <= room(speed) + 1e-9,
            "{} flees {down} of {flee}..{}",
            out.reference,
            room(speed)
        );
    }

    #[test]
    fn level_flight_over_the_ground_is_untouched_and_a_descent_is_capped() {
        // The ground 1.5 m below, sampled out to 5 m.
        let ground: Vec<ObstaclePoint> = (-20..=20)
            .flat_map(|i| (-20..=20).map(move |j| Vector3::new(i as f64 * 0.25, j as f64 * 0.25, -1.5)))
            .filter(|p| p.norm() < 5.0)
            .map(ObstaclePoint::fixed)
            .collect();
        let level = Vector3::new(2.0, 0.0, 0.0);
        assert_eq!(guard(&level, &level, &ground, &LIMITS).reference, level);
        let dive = Vector3::new(0.0, 0.0, -2.0);
        let out = guard(&dive, &dive, &ground, &LIMITS);
        let cap = max_closing_speed_mps(1.5 - LIMITS.stop_distance_m, &LIMITS);
        assert!((out.reference.z + cap).abs() < 1e-6, "{} vs {cap}", out.reference);
    }

    #[test]
    fn an_obstacle_closing_faster_than_the_vehicle_flies_gets_the_fastest_escape() {
        // 0.6 m ahead, inside the stop distance, closing at 5 m/s: fleeing needs V.x <= -5,
        // beyond the 4 m/s the vehicle flies. The answer is the fastest flight straight away.
        let p = closing(Vector3::new(0.6, 0.0, 0.0), Vector3::new(-5.0, 0.0, 0.0));
        let out = guard(&Vector3::new(1.0, 0.5, 0.0), &Vector3::zeros(), &[p], &LIMITS);
        assert!(!out.feasible);
        assert!((out.reference - Vector3::new(-4.0, 0.0, 0.0)).norm() < 1e-5, "{}", out.reference);
    }

    #[test]
    fn a_vehicle_pinned_between_the_ground_and_a_closing_obstacle_gets_a_steady_answer() {
        // The ground 0.7 m below and a ball above and ahead coming down at 1.2 m/s, the
        // vehicle too low to flee along its path: the half-spaces meet only far out in a wedge
        // (5.4 m/s here; in the simulator tens of m/s, swinging from cycle to cycle). Within
        // the speed, and small changes in the scene make small changes in the answer.
        let scene = |tilt: f64| {
            let mut points: Vec<ObstaclePoint> = (-6..=6)
                .flat_map(|i| {
                    (-6..=6).map(move |j| ObstaclePoint::fixed(Vector3::new(0.1 * i as f64, 0.1 * j as f64, -0.7)))
                })
                .collect();
            // A ball of radius 0.5 above and behind, its near cap sensed, moving along `towards`.
            let towards = Vector3::new(-1.0, -tilt, -0.5).normalize();
            let centre = -towards * 1.1;
            for i in -3..=3 {
                for j in -3..=3 {
                    let dir = (towards + Vector3::new(0.0, 0.15 * i as f64, 0.15 * j as f64)).normalize();
                    points.push(ObstaclePoint {
                        offset_m: centre + dir * 0.5,
                        velocity_mps: Some(towards * 1.2),
                        object_id: Some(7),
                    });
                }
            }
            guard(&Vector3::new(-0.5, -0.8, -1.9), &Vector3::new(-0.3, -0.5, 0.1), &points, &LIMITS)
        };
        let answers: Vec<Vector3<f64>> = (0..20).map(|k| scene(0.1 + 0.001 * k as f64).reference).collect();
        for pair in answers.windows(2) {
            assert!(pair[0].norm() <= 4.0 + 1e-9 && pair[1].norm() <= 4.0 + 1e-9, "{}", pair[0]);
            assert!((pair[0] - pair[1]).norm() < 0.05, "{} then {}", pair[0], pair[1]);
        }
    }

    /// The worst violation of `normals[i] . v <= bounds[i]`, never below zero.
    fn worst_violation(v: &Vector3<f64>, normals: &[Vector3<f64>], bounds: &[f64]) -> f64 {
        normals.iter().zip(bounds).map(|(n, b)| n.dot(v) - b).fold(0.0, f64::max)
    }

    proptest! {
        #[test]
        fn within_the_speed_the_answer_breaks_no_half_space_more_than_it_must(
            reference in prop::array::uniform3(-6.0f64..6.0),
            raw in prop::collection::vec((prop::array::uniform3(-1.0f64..1.0), -3.0f64..1.0), 1..10),
            probes in prop::collection::vec(prop::array::uniform3(-1.0f64..1.0), 64),
        ) {
            let max_speed = 2.0;
            let (normals, bounds): (Vec<Vector3<f64>>, Vec<f64>) = raw
                .into_iter()
                .map(|(n, b)| (Vector3::from(n), b))
                .filter(|(n, _)| n.norm() > 0.1)
                .map(|(n, b)| (n.normalize(), b))
                .unzip();
            let answer = within_speed(&Vector3::from(reference), &normals, &bounds, max_speed, true, &mut Vec::new(), &mut ActiveSet::default());
            prop_assert!(answer.v.norm() <= max_speed * (1.0 + 1e-9), "{} is too fast", answer.v);
            let worst = worst_violation(&answer.v, &normals, &bounds);
            if answer.feasible {
                prop_assert!(worst <= 1e-7, "feasible, yet {worst} over");
            }
            // No velocity within the speed does better: probes inside the ball, and on it.
            for probe in probes.iter().map(|p| Vector3::from(*p) * max_speed) {
                for candidate in [probe, probe.normalize() * max_speed] {
                    if candidate.norm() <= max_speed * (1.0 + 1e-9) {
                        prop_assert!(worst <= worst_violation(&candidate, &normals, &bounds) + 1e-5,
                            "{} breaks by {worst}, {} by less", answer.v, candidate);
                    }
                }
            }
        }

        #[test]
        fn never_closes_faster_than_the_bound_on_any_point_in_the_way(
            v in prop::array::uniform3(-2.0f64..2.0),
            vehicle in prop::array::uniform3(-2.0f64..2.0),
            raw in prop::collection::vec(prop::array::uniform3(-3.0f64..3.0), 1..40),
        ) {
            let (v0, vehicle) = (Vector3::from(v), Vector3::from(vehicle));
            let points: Vec<ObstaclePoint> = raw.into_iter().map(|p| ObstaclePoint::fixed(Vector3::from(p))).collect();
            let out = guard(&v0, &vehicle, &points, &LIMITS);
            prop_assert!(out.feasible, "static points always leave standing still");
            let radius = LIMITS.stop_distance_m + TUBE_MARGIN_M;
            for p in &points {
                let d = p.offset_m.norm();
                if d < 1e-9 { continue; }
                let n = p.offset_m / d;
                let bound = max_closing_speed_mps(d - LIMITS.stop_distance_m, &LIMITS);
                let closing = out.reference.dot(&n);
                // Single-precision lane tests decide what is in the way: a point on the tube's
                // wall may go either way, so test a little inside it.
                if on_path(&p.offset_m, &out.reference, radius - 1e-3) || on_path(&p.offset_m, &vehicle, radius - 1e-3) {
                    prop_assert!(closing <= bound + 1e-7, "{closing} > {bound} at {}", p.offset_m);
                }
            }
            // Never speeds up: projection onto a convex set that holds standing still never
            // lengthens the vector.
            prop_assert!(out.reference.norm() <= v0.norm() + 1e-9);
            prop_assert!((out.reference - v0).norm() <= v0.norm() + 1e-9);
        }

        #[test]
        fn allowing_for_the_lag_the_answer_keeps_every_lowered_bound_in_the_way(
            v in prop::array::uniform3(-2.0f64..2.0),
            vehicle in prop::array::uniform3(-2.0f64..2.0),
            raw in prop::collection::vec(prop::array::uniform3(-3.0f64..3.0), 1..40),
        ) {
            let limits = BrakeLimits { lag_s: 0.4, ..LIMITS };
            let (v0, vehicle) = (Vector3::from(v), Vector3::from(vehicle));
            let points: Vec<ObstaclePoint> = raw.into_iter().map(|p| ObstaclePoint::fixed(Vector3::from(p))).collect();
            let out = guard(&v0, &vehicle, &points, &limits);
            prop_assert!(out.reference.norm() <= v0.norm().max(limits.max_speed_mps) + 1e-9);
            if out.feasible {
                let radius = limits.stop_distance_m + TUBE_MARGIN_M;
                for p in &points {
                    let d = p.offset_m.norm();
                    if d < 1e-9 { continue; }
                    let n = p.offset_m / d;
                    let bound = limits.bound_mps(d - limits.stop_distance_m, vehicle.dot(&n));
                    prop_assert!(bound <= max_closing_speed_mps(d - limits.stop_distance_m, &limits) + 1e-12);
                    if on_path(&p.offset_m, &out.reference, radius - 1e-3) || on_path(&p.offset_m, &vehicle, radius - 1e-3) {
                        prop_assert!(out.reference.dot(&n) <= bound + 1e-6, "{} > {bound} at {}", out.reference.dot(&n), p.offset_m);
                    }
                }
            }
        }

        #[test]
        fn leaves_the_reference_alone_when_nothing_in_the_way_binds(
            v in prop::array::uniform3(-2.0f64..2.0),
            raw in prop::collection::vec(prop::array::uniform3(-5.0f64..5.0), 1..40),
        ) {
            let v0 = Vector3::from(v);
            let points: Vec<ObstaclePoint> = raw.into_iter().map(|p| ObstaclePoint::fixed(Vector3::from(p))).collect();
            let radius = LIMITS.stop_distance_m + TUBE_MARGIN_M;
            let binds = points.iter().any(|p| {
                let d = p.offset_m.norm();
                on_path(&p.offset_m, &v0, radius + 1e-3)
                    && v0.dot(&(p.offset_m / d)) > max_closing_speed_mps(d - LIMITS.stop_distance_m, &LIMITS) - 1e-3
            });
            prop_assume!(!binds);
            prop_assert_eq!(guard(&v0, &v0, &points, &LIMITS).reference, v0);
        }
    }
}
