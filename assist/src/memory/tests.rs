use super::*;
use crate::brake::{self, max_closing_speed_mps, spread_allowance_mps, BrakeLimits, TUBE_MARGIN_M};
use crate::{Assist, AssistMode, Command, ScanView};
use proptest::prelude::*;

fn settings() -> MemorySettings {
    MemorySettings::of(&AssistConfig::default())
}

fn still(n: usize) -> Vec<PointMotion> {
    vec![PointMotion::default(); n]
}

/// Returns of rays from `origin` toward `targets`, as a sensor would report hits there.
fn scan(memory: &mut HazardMemory, t: f64, origin: Point3<f64>, targets: &[Point3<f64>]) {
    memory.insert(t, &origin, targets, &still(targets.len()));
}

/// A wall at x = 4 m seen from the origin: a grid of returns 2 cm apart.
fn wall() -> Vec<Point3<f64>> {
    (-25..=25).flat_map(|j| (-10..=10).map(move |k| Point3::new(4.0, j as f64 * 0.02, 1.5 + k as f64 * 0.02))).collect()
}

/// [`wall`] moved by `by`.
fn wall_moved(by: Vector3<f64>) -> Vec<Point3<f64>> {
    wall().iter().map(|p| p + by).collect()
}

/// Takes what the memory has begun in slices of 20 units; how many slices did something.
fn slices_to_finish(memory: &mut HazardMemory) -> usize {
    let mut slices = 0;
    while memory.advance(20) {
        slices += 1;
    }
    slices
}

#[test]
fn a_pole_hit_once_stays_while_scans_miss_it() {
    let mut m = HazardMemory::new(settings());
    let origin = Point3::new(0.0, 0.0, 1.5);
    let pole = Point3::new(3.0, 0.0, 1.5);
    scan(&mut m, 0.0, origin, &[pole]);
    assert_eq!(m.stats().voxels, 1);
    // Later scans hit only things beside the pole (rays 6 cm to either side): none passes it.
    for i in 1..=20 {
        let beside = [Point3::new(4.0, 0.08, 1.5), Point3::new(4.0, -0.08, 1.5)];
        scan(&mut m, f64::from(i) * 0.1, origin, &beside);
    }
    let mut out = Vec::new();
    m.points_into(&origin, 2.0, &Region::everything(), &mut out);
    let nearest = out.iter().map(|p| p.offset_m.norm()).fold(f64::INFINITY, f64::min);
    assert!((nearest - 3.0).abs() < 1e-6, "the pole is still there: {nearest}");
}

#[test]
fn rays_that_see_through_clear_a_voxel_only_after_several_scans() {
    let s = settings();
    let mut m = HazardMemory::new(s);
    let origin = Point3::new(0.0, 0.0, 1.5);
    let ghost = Point3::new(2.0, 0.0, 1.5);
    scan(&mut m, 0.0, origin, &[ghost]);
    // The ray toward the ghost now returns from the wall 2 m behind it.
    let through = [Point3::new(4.0, 0.0, 1.5)];
    let has_ghost = |m: &HazardMemory| m.boxes().any(|(lo, _)| (lo.x - 2.0).abs() < 0.05);
    // Each chunk is looked through on one scan in EVIDENCE_EVERY: the ghost goes within that
    // many times `clear_scans` scans, and never before `clear_scans`.
    let most = s.clear_scans * EVIDENCE_EVERY;
    let mut cleared_at = None;
    for i in 1..=most {
        scan(&mut m, f64::from(i) * 0.1, origin, &through);
        if !has_ghost(&m) {
            cleared_at = Some(i);
            break;
        }
    }
    let cleared_at = cleared_at.unwrap_or_else(|| panic!("not cleared after {most} scans"));
    assert!(cleared_at >= s.clear_scans, "cleared after {cleared_at} scans");
    assert_eq!(m.stats().cleared, 1);
}

#[test]
fn a_hit_in_between_resets_the_misses() {
    let s = settings();
    let mut m = HazardMemory::new(s);
    let origin = Point3::new(0.0, 0.0, 1.5);
    let ghost = Point3::new(2.0, 0.0, 1.5);
    let through = [Point3::new(4.0, 0.0, 1.5)];
    scan(&mut m, 0.0, origin, &[ghost]);
    for round in 0..5 {
        for i in 1..=(s.clear_scans - 1) * EVIDENCE_EVERY {
            scan(&mut m, f64::from(round * 10 + i) * 0.01, origin, &through);
        }
        scan(&mut m, f64::from(round * 10 + 9) * 0.01, origin, &[ghost]);
    }
    assert_eq!(m.stats().cleared, 0);
}

#[test]
fn a_noisy_wall_seen_again_and_again_is_never_cleared() {
    let mut m = HazardMemory::new(settings());
    let origin = Point3::new(0.0, 0.0, 1.5);
    let base = wall();
    for i in 0..40 {
        // 1 cm of range noise, a different draw each scan, and the rays a little turned.
        let noisy: Vec<Point3<f64>> = base
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let e = (((k * 7919 + i * 104_729) % 1000) as f64 / 1000.0 - 0.5) * 0.04;
                let d = p - origin;
                origin + d * (1.0 + e / d.norm()) + Vector3::new(0.0, (i % 3) as f64 * 0.007, 0.0)
            })
            .collect();
        scan(&mut m, f64::from(i as u32) * 0.05, origin, &noisy);
    }
    assert_eq!(m.stats().cleared, 0, "{:?}", m.stats());
    assert!(m.stats().voxels > 100);
}

#[test]
fn moving_points_are_carried_forward_and_then_forgotten() {
    let mut m = HazardMemory::new(settings());
    let origin = Point3::origin();
    let motion = [PointMotion { velocity_mps: Vector3::new(-1.0, 0.0, 0.0), object_id: Some(4) }];
    m.insert(1.0, &origin, &[Point3::new(3.0, 0.0, 0.0)], &motion);
    assert_eq!((m.stats().voxels, m.stats().moving), (0, 1), "a moving return is not a voxel");
    let mut out = Vec::new();
    m.points_into(&origin, 1.25, &Region::everything(), &mut out);
    assert_eq!(out.len(), 1);
    assert!((out[0].offset_m - Vector3::new(2.75, 0.0, 0.0)).norm() < 1e-12, "{}", out[0].offset_m);
    assert_eq!((out[0].velocity_mps, out[0].object_id), (Some(motion[0].velocity_mps), Some(4)));
    m.points_into(&origin, 1.0 + settings().moving_s + 0.01, &Region::everything(), &mut out);
    assert!(out.is_empty(), "stale moving points are dropped");
}

#[test]
fn range_and_horizon_forget_and_the_cap_keeps_the_nearest() {
    let s = MemorySettings { max_voxels: 10, ..settings() };
    let mut m = HazardMemory::new(s);
    let line: Vec<Point3<f64>> = (1..=30).map(|i| Point3::new(f64::from(i) * 0.1 + 0.01, 0.01, 0.01)).collect();
    scan(&mut m, 0.0, Point3::origin(), &line);
    // Whole chunks (0.4 m) go, the farthest first: 0.1 to 0.7 m stay (the next chunk would
    // make eleven).
    let kept = m.stats().voxels;
    assert_eq!(kept, 7, "{:?}", m.stats());
    assert_eq!(m.stats().overflow, 30 - kept as u64);
    assert!(m.boxes().all(|(lo, _)| lo.x < 0.8), "the nearest stay");
    // Flying 10 m away: all of it is out of range.
    scan(&mut m, 0.1, Point3::new(10.0, 0.0, 0.0), &[]);
    assert_eq!(m.stats().voxels, 0);
    assert_eq!(m.stats().expired, kept as u64);
    let mut m = HazardMemory::new(settings());
    scan(&mut m, 0.0, Point3::origin(), &[Point3::new(1.0, 0.0, 0.0)]);
    for k in 0..EVIDENCE_EVERY {
        scan(&mut m, settings().horizon_s - 1.0 + f64::from(k) * 0.1, Point3::origin(), &[]);
    }
    assert_eq!(m.stats().voxels, 1, "before the horizon");
    for k in 0..EVIDENCE_EVERY {
        scan(&mut m, settings().horizon_s + 0.5 + f64::from(k) * 0.1, Point3::origin(), &[]);
    }
    assert_eq!(m.stats().voxels, 0, "past the horizon (checked on the chunk's turn)");
}

#[test]
fn bad_returns_are_refused_and_counted() {
    let mut m = HazardMemory::new(settings());
    let bad = [Point3::new(f64::NAN, 0.0, 0.0), Point3::new(1e9, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)];
    scan(&mut m, 0.0, Point3::origin(), &bad);
    assert_eq!((m.stats().rejected, m.stats().voxels), (2, 1));
}

fn cloud() -> impl Strategy<Value = Vec<Point3<f64>>> {
    prop::collection::vec(prop::array::uniform3(-2.5f64..2.5), 1..120)
        .prop_map(|v| v.into_iter().map(Point3::from).collect())
}

proptest! {
    #[test]
    fn no_raw_return_is_nearer_than_its_representative(
        raw in cloud(),
        at in prop::array::uniform3(-1.0f64..1.0),
    ) {
        let mut m = HazardMemory::new(settings());
        scan(&mut m, 0.0, Point3::origin(), &raw);
        let vehicle = Point3::from(at);
        let mut out = Vec::new();
        m.points_into(&vehicle, 0.0, &Region::everything(), &mut out);
        let spread = settings().spread_m() + 1e-6;
        for p in &raw {
            let d = (p - vehicle).norm();
            if d > settings().range_m {
                continue;
            }
            // Its own voxel's representative: within the voxel's diagonal, and no farther.
            let found = out.iter().any(|q| (vehicle + q.offset_m - p).norm() <= spread && q.offset_m.norm() <= d + 1e-5);
            prop_assert!(found, "{p} at {d} has no representative");
        }
    }

    #[test]
    fn the_braking_bound_holds_for_every_raw_return(
        raw in cloud(),
        v in prop::array::uniform3(-2.0f64..2.0),
        vehicle in prop::array::uniform3(-2.0f64..2.0),
    ) {
        let s = settings();
        let mut m = HazardMemory::new(s);
        // Returns outside the vehicle's sphere only: 0.35 m.
        let raw: Vec<Point3<f64>> = raw.into_iter().filter(|p| p.coords.norm() > 0.4).collect();
        scan(&mut m, 0.0, Point3::origin(), &raw);
        let mut reps = Vec::new();
        m.points_into(&Point3::origin(), 0.0, &Region::everything(), &mut reps);
        let limits = BrakeLimits { stop_distance_m: 0.65, max_decel_mps2: 1.0, delay_s: 0.2, lag_s: 0.0, spread_m: s.spread_m(), max_speed_mps: 2.0 };
        let (v0, vehicle) = (Vector3::from(v), Vector3::from(vehicle));
        let out = brake::guard(&v0, &vehicle, &reps, &limits);
        let radius = limits.stop_distance_m + TUBE_MARGIN_M - 1e-3 - s.spread_m();
        let on_path = |p: &Vector3<f64>, u: &Vector3<f64>| {
            let along = p.dot(u) / u.norm().max(1e-9);
            p.norm() < radius || (along > 0.0 && p.norm_squared() - along * along < radius * radius)
        };
        for p in &raw {
            let p = p.coords;
            if !(on_path(&p, &out.reference) || on_path(&p, &vehicle)) {
                continue;
            }
            let d = p.norm();
            let bound = max_closing_speed_mps(d - limits.stop_distance_m, &limits);
            let closing = out.reference.dot(&(p / d));
            // Where the allowance for the representative's direction takes the whole bound
            // (within centimetres of the stop distance), the guard holds the vehicle off the box
            // instead: no approach to the representative, so its distance does not shrink.
            let rep = reps.iter().filter(|q| (q.offset_m - p).norm() <= s.spread_m() + 1e-6)
                .min_by(|a, b| a.offset_m.norm().total_cmp(&b.offset_m.norm())).unwrap();
            let q = rep.offset_m.norm();
            let clamped = max_closing_speed_mps(q - limits.stop_distance_m, &limits) <= spread_allowance_mps(v0.norm(), s.spread_m(), q);
            if clamped {
                prop_assert!(out.reference.dot(&(rep.offset_m / q)) <= 1e-7);
            } else {
                prop_assert!(closing <= bound + 1e-6, "{closing} > {bound} at {p} (representative at {q})");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn a_step_on_the_culled_memory_is_the_step_on_all_of_it(
        walls in prop::collection::vec((prop::array::uniform3(-4.0f64..4.0), prop::array::uniform3(0.05f64..1.5)), 1..6),
        command in prop::array::uniform3(-2.0f64..2.0),
        velocity in prop::array::uniform3(-2.0f64..2.0),
        mode in prop::sample::select(vec![AssistMode::SepfGuard, AssistMode::Sepf, AssistMode::Guard, AssistMode::None]),
        angle in any::<bool>(),
    ) {
        // Boxes of returns on a 4 cm grid around the vehicle, and the ground below it.
        let mut raw = Vec::new();
        for (c, size) in &walls {
            let n = size.map(|s| (s / 0.04).ceil() as i32);
            for i in 0..=n[0] { for j in 0..=n[1] { for k in 0..=n[2] {
                let p = Point3::new(c[0] + f64::from(i) * 0.04, c[1] + f64::from(j) * 0.04, c[2] + f64::from(k) * 0.04);
                if p.coords.norm() > 0.5 { raw.push(p); }
            }}}
        }
        raw.extend((-60..=60).flat_map(|i| (-60..=60).map(move |j| Point3::new(f64::from(i) * 0.07, f64::from(j) * 0.07, -1.5))));
        let mut m = HazardMemory::new(settings());
        scan(&mut m, 0.0, Point3::origin(), &raw);
        let config = AssistConfig { mode, ..AssistConfig::default() };
        let mut assist = Assist::new(config).unwrap();
        let command = Vector3::from(command);
        let input = AssistInput {
            command: if angle { Command::Angle(command * 0.4) } else { Command::Velocity(command) },
            vehicle_velocity_mps: Vector3::from(velocity),
            points: &[],
            scan: ScanView::default(),
            spread_m: 0.0,
            ranges: crate::VerticalRanges::default(),
        };
        let mut points = Vec::new();
        // Twice: the second step starts from the first one's paths.
        let mut last = None;
        step_on_memory(&mut assist, &mut m, &input, &Point3::origin(), 0.0, &mut points, &mut last);
        prop_assert!(last.is_some());
        let (culled, nearest) = step_on_memory(&mut assist, &mut m, &input, &Point3::origin(), 0.0, &mut points, &mut last);
        let culled_points = points.len();
        // The nearest found in the culled walk is the one a search of everything finds.
        prop_assert_eq!(nearest, m.nearest(&Point3::origin(), 0.0));
        let mut all = Vec::new();
        m.points_into(&Point3::origin(), 0.0, &Region::everything(), &mut all);
        let full = assist.step(&AssistInput { points: &all, spread_m: m.settings().spread_m(), ..input });
        prop_assert!(culled_points <= all.len());
        prop_assert!(culled.region_passes >= 1);
        // Equal up to the last bits: the lanes group the points differently.
        let close = |a: &Vector3<f64>, b: &Vector3<f64>| (a - b).norm() <= 1e-9;
        prop_assert!(close(&culled.reference, &full.reference), "{} vs {}", culled.reference, full.reference);
        prop_assert!(close(&culled.static_avoidance, &full.static_avoidance));
        prop_assert!(close(&culled.guard_removed, &full.guard_removed));
        prop_assert_eq!(culled.shells, full.shells);
        prop_assert_eq!(
            (culled.active_points, culled.inner_points, culled.brake_constraints, culled.brake_infeasible),
            (full.active_points, full.inner_points, full.brake_constraints, full.brake_infeasible)
        );
    }
}

#[test]
fn level_flight_reads_a_fraction_of_the_memory() {
    let mut m = HazardMemory::new(settings());
    let ground: Vec<Point3<f64>> = (-70..=70)
        .flat_map(|i| (-70..=70).map(move |j| Point3::new(f64::from(i) * 0.05, f64::from(j) * 0.05, -1.5)))
        .collect();
    scan(&mut m, 0.0, Point3::origin(), &ground);
    let mut assist = Assist::new(AssistConfig::default()).unwrap();
    let input = AssistInput {
        command: Command::Velocity(Vector3::new(2.0, 0.0, 0.0)),
        vehicle_velocity_mps: Vector3::new(2.0, 0.0, 0.0),
        points: &[],
        scan: ScanView::default(),
        spread_m: 0.0,
        ranges: crate::VerticalRanges::default(),
    };
    let mut points = Vec::new();
    let (out, _) = step_on_memory(&mut assist, &mut m, &input, &Point3::origin(), 0.0, &mut points, &mut None);
    assert_eq!(out.region_passes, 1);
    assert!(points.len() * 20 < m.stats().voxels, "{} of {}", points.len(), m.stats().voxels);
    assert_eq!(out.reference, Vector3::new(2.0, 0.0, 0.0));
}

/// A memory's voxel boxes in a fixed order, to compare two memories.
fn boxes(m: &HazardMemory) -> Vec<[f64; 6]> {
    let mut b: Vec<_> = m.boxes().map(|(lo, hi)| [lo.x, lo.y, lo.z, hi.x, hi.y, hi.z]).collect();
    b.sort_by(|a, c| a.partial_cmp(c).unwrap());
    b
}

#[test]
fn chunks_made_from_dropped_ones_tables_hold_only_their_own_voxels() {
    let mut m = HazardMemory::new(settings());
    let origin = Point3::new(0.0, 0.0, 1.5);
    scan(&mut m, 0.0, origin, &wall());
    // Flying 10 m away drops every chunk (out of range as a whole), and their tables are kept.
    scan(&mut m, 0.1, Point3::new(-10.0, 0.0, 1.5), &[]);
    assert_eq!(m.stats().voxels, 0);
    assert!(!m.spare_chunks.is_empty(), "the dropped chunks' tables are kept");
    // Back, the wall one chunk (0.4 m) aside, so its returns fall in the cells the old ones
    // did: its chunks are made from those tables, and hold what a new memory makes of it.
    let other = wall_moved(Vector3::new(0.0, 0.4, 0.0));
    scan(&mut m, 0.2, origin, &other);
    let mut fresh = HazardMemory::new(settings());
    scan(&mut fresh, 0.2, origin, &other);
    assert_eq!(m.stats().voxels, fresh.stats().voxels);
    assert_eq!(boxes(&m), boxes(&fresh));
}

#[test]
fn a_scan_taken_in_slices_is_the_scan_taken_at_once() {
    let (mut whole, mut sliced) = (HazardMemory::new(settings()), HazardMemory::new(settings()));
    let origin = Point3::new(0.0, 0.0, 1.5);
    for k in 0..6 {
        let t = f64::from(k) * 0.05;
        let shifted = wall_moved(Vector3::new(0.0, 0.01 * f64::from(k), 0.0));
        whole.insert(t, &origin, &shifted, &[]);
        sliced.begin(t, &origin, &shifted, &[]);
        let mut slices = 0;
        while sliced.pending() {
            assert!(sliced.advance(20));
            slices += 1;
        }
        assert!(slices > 5, "{slices} slices");
        assert!(!sliced.advance(20), "nothing left");
    }
    assert_eq!(boxes(&whole), boxes(&sliced));
    assert_eq!(whole.stats(), sliced.stats());
}

#[test]
fn a_digest_made_elsewhere_is_the_scan_begun_here() {
    let (mut here, mut elsewhere) = (HazardMemory::new(settings()), HazardMemory::new(settings()));
    let origin = Point3::new(0.0, 0.0, 1.5);
    // The wall steps back after two scans: rays through its old place clear it.
    for k in 0..16 {
        let t = f64::from(k) * 0.05;
        let back = if k < 2 { 0.0 } else { 0.5 };
        let shifted = wall_moved(Vector3::new(back, 0.0, 0.0));
        here.insert(t, &origin, &shifted, &[]);
        let digest =
            std::thread::spawn(move || ScanDigest::new(&settings(), t, &origin, &shifted, &[])).join().unwrap();
        assert!(digest.fits(elsewhere.settings()));
        elsewhere.begin_digest(digest);
        // Sweep slices too: a budget smaller than the memory's voxels.
        let slices = slices_to_finish(&mut elsewhere);
        assert!(slices > 5, "{slices} slices");
    }
    assert_eq!(boxes(&here), boxes(&elsewhere));
    assert_eq!(here.stats(), elsewhere.stats());
    assert!(here.stats().cleared > 0, "the shifted walls cleared voxels: the sweep ran");
}

#[test]
fn a_digest_remade_in_a_finished_one_s_buffers_is_the_digest_made_new() {
    let origin = Point3::new(0.0, 0.0, 1.5);
    let (mut fresh, mut remade) = (HazardMemory::new(settings()), HazardMemory::new(settings()));
    let mut spare: Option<ScanDigest> = None;
    // The wall steps back and forth, then back for good (rays through its old place clear
    // it), with a moving return and a non-finite one and scans of changing length, so every
    // buffer is filled, emptied and filled again to another length.
    for k in 0..24u32 {
        let t = f64::from(k) * 0.05;
        let back = if k < 4 { 0.2 * f64::from(k % 2) } else { 0.6 };
        let mut scan = wall_moved(Vector3::new(back, 0.01 * f64::from(k % 5), 0.0));
        scan.truncate(scan.len() - 40 * (k % 4) as usize);
        scan.push(Point3::new(f64::NAN, 0.0, 0.0));
        scan.push(Point3::new(2.0, 0.5, 1.5));
        let mut motions = still(scan.len());
        motions[scan.len() - 1].velocity_mps = Vector3::new(-1.0, 0.0, 0.0);
        let new = ScanDigest::new(&settings(), t, &origin, &scan, &motions);
        let mut digest = spare.take().unwrap_or_default();
        digest.remake(&settings(), t, &origin, &scan, &motions);
        assert_eq!(digest.voxel_updates(), new.voxel_updates(), "scan {k}");
        fresh.begin_digest(new);
        fresh.advance(usize::MAX);
        remade.begin_digest(digest);
        remade.advance(usize::MAX);
        drop(fresh.take_finished());
        spare = remade.take_finished().last();
        assert!(spare.is_some(), "the memory hands back what it finished");
    }
    assert_eq!(boxes(&fresh), boxes(&remade));
    assert_eq!(fresh.stats(), remade.stats());
    let stats = fresh.stats();
    assert!(stats.cleared > 0 && stats.moving == 1 && stats.rejected == 24, "{stats:?}");
    let (mut a, mut b) = (Vec::new(), Vec::new());
    fresh.points_into(&origin, 0.6, &Region::everything(), &mut a);
    remade.points_into(&origin, 0.6, &Region::everything(), &mut b);
    assert_eq!(a, b);
}

#[test]
fn returns_that_follow_each_other_into_a_voxel_make_one_update() {
    // 50 returns along a 2 mm line: all in one voxel.
    let origin = Point3::new(0.0, 0.0, 1.5);
    let run: Vec<Point3<f64>> = (0..50).map(|i| Point3::new(3.01, 0.01 + f64::from(i) * 4e-5, 1.51)).collect();
    let digest = ScanDigest::new(&settings(), 0.0, &origin, &run, &[]);
    assert_eq!(digest.voxel_updates(), 1);
    let mut m = HazardMemory::new(settings());
    m.begin_digest(digest);
    m.advance(usize::MAX);
    let (lo, hi) = m.boxes().next().expect("one voxel");
    // The box holds every return of the run, rounded outward by at most a step.
    let step = settings().voxel_m / 255.0;
    for p in &run {
        for a in 0..3 {
            assert!(lo[a] <= p[a] && p[a] <= hi[a], "{p:?} outside {lo:?}..{hi:?}");
        }
    }
    assert!(hi.y - lo.y < 50.0 * 4e-5 + 2.0 * step, "{}", hi.y - lo.y);
}

#[test]
fn a_digest_for_another_voxel_size_takes_no_voxels() {
    let mut m = HazardMemory::new(settings());
    let other = MemorySettings { voxel_m: 0.1, ..settings() };
    let digest = ScanDigest::new(&other, 0.0, &Point3::new(0.0, 0.0, 1.5), &wall(), &[]);
    assert!(!digest.fits(m.settings()));
    m.begin_digest(digest);
    while m.advance(usize::MAX) {}
    assert_eq!(m.stats().voxels, 0);
    assert_eq!(m.stats().points_in, wall().len());
}

#[test]
fn a_scan_that_comes_while_one_is_taken_waits_its_turn() {
    let origin = Point3::new(0.0, 0.0, 1.5);
    let walls: Vec<Vec<Point3<f64>>> = (0..3).map(|k| wall_moved(Vector3::new(0.3 * f64::from(k), 0.0, 0.0))).collect();
    let mut whole = HazardMemory::new(settings());
    for (k, w) in walls.iter().enumerate().take(2) {
        whole.insert(k as f64 * 0.05, &origin, w, &[]);
    }
    let mut queued = HazardMemory::new(settings());
    queued.begin(0.0, &origin, &walls[0], &[]);
    assert!(queued.advance(20));
    queued.begin(0.05, &origin, &walls[1], &[]);
    let slices = slices_to_finish(&mut queued);
    assert!(slices > 5, "{slices} slices");
    assert_eq!(boxes(&whole), boxes(&queued));
    assert_eq!(whole.stats(), queued.stats());
    // A third scan while one is taken and one waits: the two are finished at once.
    let mut three = HazardMemory::new(settings());
    for (k, w) in walls.iter().enumerate() {
        three.begin(k as f64 * 0.05, &origin, w, &[]);
    }
    whole.begin(0.1, &origin, &walls[2], &[]);
    assert_eq!(boxes(&whole), boxes(&three), "only the third is left to take");
    while three.advance(usize::MAX) {}
    whole.advance(usize::MAX);
    assert_eq!(boxes(&whole), boxes(&three));
}

#[test]
fn the_direction_map_is_sized_to_the_scan() {
    // About one return per cell, whole coarse cells, between 16 and 64 cells an edge.
    assert_eq!(bins_per_face(0), 16);
    assert_eq!(bins_per_face(9_000), 40);
    assert_eq!(bins_per_face(161_000), BINS_PER_FACE);
    for returns in [10, 1_000, 5_000, 9_000, 20_000, 50_000] {
        let edge = bins_per_face(returns);
        assert_eq!(edge % COARSE, 0, "{returns} returns: {edge}");
        assert!(6 * edge * edge >= returns.min(6 * BINS_PER_FACE * BINS_PER_FACE), "{returns} returns: {edge}");
    }
}

proptest! {
    /// The nearest remembered point is the nearest point of every voxel's box, whichever chunk
    /// holds it and from wherever it is asked.
    #[test]
    fn the_nearest_is_the_nearest_of_every_box(
        points in proptest::collection::vec((-3.0f64..3.0, -3.0f64..3.0, 0.0f64..3.0), 1..300),
        from in (-4.0f64..4.0, -4.0f64..4.0, -1.0f64..4.0),
    ) {
        let mut m = HazardMemory::new(settings());
        let targets: Vec<Point3<f64>> = points.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
        scan(&mut m, 0.0, Point3::new(0.0, 0.0, 1.0), &targets);
        let at = Point3::new(from.0, from.1, from.2);
        let brute = m
            .boxes()
            .map(|(lo, hi)| (at.coords.zip_zip_map(&lo.coords, &hi.coords, |a, l, h| a.clamp(l, h)) - at.coords).norm())
            .fold(f64::INFINITY, f64::min);
        let nearest = m.nearest(&at, 0.0).map(|p| p.offset_m.norm());
        prop_assert!(nearest.is_some());
        prop_assert!((nearest.unwrap_or(f64::NAN) - brute).abs() < 1e-5, "{:?} against {brute}", nearest);
    }
}

proptest! {
    /// The voxels' offsets four at a time are the numbers the one-at-a-time box and clamp give,
    /// to the bit, for any count of voxels (a short last group included).
    #[test]
    fn four_voxels_at_a_time_are_the_voxels_one_at_a_time(
        voxels in proptest::collection::vec((0u16..512, [0u8..=255, 0u8..=255, 0u8..=255], [0u8..=255, 0u8..=255, 0u8..=255]), 1..11),
        at in [-1.0f32..1.5, -1.0f32..1.5, -1.0f32..1.5],
    ) {
        let voxel_m = 0.05;
        let mut chunk = Chunk {
            key: 0,
            origin: [0.0; 3],
            lo: [0.0; 3],
            hi: [0.4; 3],
            mid: Vector3::zeros(),
            half_diagonal_m: 0.0,
            cells: vec![0; CELLS].into_boxed_slice(),
            voxels: Vec::new(),
            boxes: Vec::new(),
            // Every group stale: the first walk makes the boxes as it goes.
            stale: u128::MAX,
        };
        for (cell, a, b) in &voxels {
            let (min, max) = (std::array::from_fn(|k| a[k].min(b[k])), std::array::from_fn(|k| a[k].max(b[k])));
            chunk.voxels.push(Voxel { min, max, cell: *cell, misses: 0, last_hit_s: 0.0 });
        }
        // From the boxes made as it goes, then from the boxes kept.
        let mut seen = Vec::new();
        chunk.offsets(&at, voxel_m, |i, d, squared| seen.push((i, d, squared)));
        chunk.refresh_boxes(voxel_m);
        let mut kept = Vec::new();
        chunk.offsets(&at, voxel_m, |i, d, squared| kept.push((i, d, squared)));
        prop_assert_eq!(seen.len(), voxels.len());
        prop_assert_eq!(kept.len(), voxels.len());
        for (&(i, d, squared), &(j, e, kept_squared)) in seen.iter().zip(&kept) {
            prop_assert_eq!(i, j);
            prop_assert_eq!(d.map(f32::to_bits), e.map(f32::to_bits));
            prop_assert_eq!(squared.to_bits(), kept_squared.to_bits());
        }
        for (i, d, squared) in seen {
            let (lo, hi) = Chunk::voxel_box(&chunk.voxels[i], voxel_m);
            let one: [f32; 3] = std::array::from_fn(|a| at[a].clamp(lo[a], hi[a]) - at[a]);
            prop_assert_eq!(d.map(f32::to_bits), one.map(f32::to_bits), "voxel {}", i);
            prop_assert_eq!(squared.to_bits(), (one[0] * one[0] + one[1] * one[1] + one[2] * one[2]).to_bits());
        }
    }
}

/// Every chunk's kept boxes, checked against its voxels: each group not marked stale holds the
/// numbers [`BoxLanes::of`] makes of its voxels now, to the bit, before and after a walk over
/// everything from `from`; after it, every chunk the walk handed out has none stale and one
/// group per four voxels. Returns how many chunks had stale groups before the walk.
fn assert_boxes_kept(m: &mut HazardMemory, from: &Point3<f64>) -> usize {
    let check = |m: &HazardMemory| {
        for chunk in &m.chunks {
            for (g, group) in chunk.voxels.chunks(4).enumerate() {
                if chunk.stale & (1 << g) != 0 {
                    continue;
                }
                let kept = *chunk.boxes.get(g).expect("a group not marked stale has kept boxes");
                let made = BoxLanes::of(group, m.settings.voxel_m);
                for k in 0..group.len() {
                    for a in 0..3 {
                        assert_eq!(kept.lo[a].to_array()[k].to_bits(), made.lo[a].to_array()[k].to_bits());
                        assert_eq!(kept.hi[a].to_array()[k].to_bits(), made.hi[a].to_array()[k].to_bits());
                    }
                }
            }
        }
    };
    check(m);
    let stale_before = m.chunks.iter().filter(|c| c.stale != 0).count();
    let mut out = Vec::new();
    m.points_into(from, 0.0, &Region::everything(), &mut out);
    check(m);
    for chunk in &m.chunks {
        let (centre, radius) = chunk.ball(from);
        if hands_out(m.settings.range_m, &centre, centre.norm(), radius, &Region::everything()) {
            assert_eq!(chunk.stale, 0, "chunk {:x} was handed out with stale boxes", chunk.key);
            assert_eq!(chunk.boxes.len(), chunk.voxels.len().div_ceil(4));
        }
    }
    stale_before
}

#[test]
fn the_kept_boxes_follow_every_change_to_the_voxels() {
    let mut m = HazardMemory::new(MemorySettings { max_voxels: 300, ..settings() });
    let origin = Point3::new(0.0, 0.0, 1.5);
    let (mut changed, mut stale) = (0, 0);
    for k in 0..40 {
        let t = f64::from(k) * 0.05;
        // A wall that creeps sideways (new voxels, boxes that grow), then one seen through
        // from nearer (cleared voxels), a pole hit once, a step away (expiry) and the cap
        // (dropped chunks).
        let mut targets = wall_moved(Vector3::new(0.0, 0.004 * f64::from(k), 0.0));
        if k == 3 {
            targets.push(Point3::new(2.0, 0.3, 1.5));
        }
        if k >= 20 {
            targets = wall_moved(Vector3::new(1.0, 0.0, 0.0)).into_iter().step_by(2).collect();
        }
        let from = if k >= 30 { Point3::new(-2.0, 0.0, 1.5) } else { origin };
        let before = boxes(&m);
        scan(&mut m, t, from, &targets);
        changed += usize::from(before != boxes(&m));
        stale += assert_boxes_kept(&mut m, &from);
    }
    assert!(changed >= 5, "the boxes changed in {changed} scans");
    assert!(stale >= 5, "{stale} chunks were stale after a scan");
    assert!(m.stats().cleared > 0 && m.stats().overflow > 0, "{:?}", m.stats());
}
