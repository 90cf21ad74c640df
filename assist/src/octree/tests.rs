use std::collections::HashMap;

use proptest::prelude::*;

use super::*;

fn tree(res: f64) -> OccupancyOctree {
    OccupancyOctree::new(OccupancyParams::new(res))
}

#[test]
fn defaults_are_octomaps() {
    let p = OccupancyParams::new(0.1);
    assert!((p.hit_log_odds - 0.847_298).abs() < 1e-5);
    assert!((p.miss_log_odds + 0.405_465).abs() < 1e-5);
    assert!((p.clamp_min_log_odds + 2.000_028).abs() < 1e-4);
    assert!((p.clamp_max_log_odds - 3.511_031).abs() < 1e-4);
}

#[test]
fn hits_accumulate_to_the_clamp_and_misses_clear() {
    let mut t = tree(0.1);
    let k = t.frame().key([1.0, 2.0, 0.5]).unwrap();
    t.update(k, true);
    assert!((t.search(k).unwrap().0 - 0.847_298).abs() < 1e-5);
    assert_eq!(t.is_occupied([1.0, 2.0, 0.5]), Some(true));
    for _ in 0..10 {
        t.update(k, true);
    }
    assert_eq!(t.search(k).unwrap().0, t.params().clamp_max_log_odds);
    for _ in 0..20 {
        t.update(k, false);
    }
    assert_eq!(t.search(k).unwrap().0, t.params().clamp_min_log_odds);
    assert_eq!(t.is_occupied([1.0, 2.0, 0.5]), Some(false));
    assert_eq!(t.is_occupied([-1.0, 2.0, 0.5]), None, "never seen");
}

#[test]
fn a_scan_clears_the_rays_and_marks_the_ends() {
    let mut t = tree(0.1);
    let wall: Vec<[f32; 3]> = (-5..=5).map(|i| [2.05, i as f32 * 0.1 + 0.05, 0.05]).collect();
    let stats = t.insert_scan([0.05, 0.05, 0.05], &wall);
    assert_eq!(stats.points, 11);
    assert_eq!(stats.occupied_voxels, 11);
    assert_eq!(t.is_occupied([2.05, 0.05, 0.05]), Some(true));
    assert_eq!(t.is_occupied([1.05, 0.05, 0.05]), Some(false));
    assert_eq!(t.is_occupied([0.05, 0.05, 0.05]), Some(false), "the origin's voxel is free");
    assert_eq!(t.is_occupied([3.05, 0.05, 0.05]), None, "behind the wall: unknown");
}

#[test]
fn occupied_wins_and_each_voxel_moves_once_per_scan() {
    let mut t = tree(0.1);
    // The second point's ray crosses the first point's voxel.
    let stats = t.insert_scan([0.05, 0.05, 0.05], &[[1.05, 0.05, 0.05], [2.05, 0.05, 0.05], [2.06, 0.06, 0.06]]);
    assert_eq!(stats.occupied_voxels, 2);
    let hit = t.frame().key([1.05, 0.05, 0.05]).unwrap();
    assert!((t.search(hit).unwrap().0 - t.params().hit_log_odds).abs() < 1e-6, "once, and as a hit");
}

#[test]
fn bad_points_are_counted_not_used() {
    let mut t = tree(0.1);
    let stats = t
        .insert_scan([0.0; 3], &[[f32::NAN, 0.0, 0.0], [f32::INFINITY, 1.0, 1.0], [5000.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    assert_eq!((stats.non_finite, stats.out_of_range, stats.points), (2, 1, 1));
    let stats = t.insert_scan([f32::NAN, 0.0, 0.0], &[[1.0, 0.0, 0.0]]);
    assert_eq!(stats.out_of_range, 1);
}

#[test]
fn beyond_max_range_only_clears() {
    let mut p = OccupancyParams::new(0.1);
    p.max_range_m = Some(1.0);
    let mut t = OccupancyOctree::new(p);
    t.insert_scan([0.05, 0.05, 0.05], &[[3.05, 0.05, 0.05]]);
    assert_eq!(t.is_occupied([0.55, 0.05, 0.05]), Some(false));
    assert_eq!(t.is_occupied([3.05, 0.05, 0.05]), None);
    assert_eq!(t.is_occupied([2.05, 0.05, 0.05]), None, "not cleared past the range");
}

#[test]
fn eight_equal_leaves_prune_and_an_update_expands_them() {
    let mut t = tree(0.1);
    let base = [32768u16, 32768, 32768];
    for i in 0..8u16 {
        let k = OcKey([base[0] + (i & 1), base[1] + ((i >> 1) & 1), base[2] + ((i >> 2) & 1)]);
        t.update(k, true);
    }
    let before = t.node_count();
    assert_eq!(t.search(OcKey(base)).unwrap().1, DEPTH - 1, "the eight leaves became one node");
    t.update(OcKey(base), true);
    assert_eq!(t.search(OcKey(base)).unwrap().1, DEPTH, "expanded again");
    assert!(t.node_count() > before);
    let other = OcKey([base[0] + 1, base[1], base[2]]);
    assert!((t.search(other).unwrap().0 - t.params().hit_log_odds).abs() < 1e-6, "siblings keep the value");
    assert_eq!(t.occupied_voxels().len(), 8);
}

/// The same rules on a plain map of leaves, without a tree: the oracle for the tree.
fn reference(scans: &[([f32; 3], Vec<[f32; 3]>)], p: &OccupancyParams) -> HashMap<OcKey, f32> {
    let frame = KeyFrame::new(p.resolution_m);
    let mut map = HashMap::new();
    let mut ray = Vec::new();
    for (origin, points) in scans {
        let mut free = std::collections::HashSet::new();
        let mut occupied = std::collections::HashSet::new();
        for q in points {
            ray.clear();
            if ray::ray_keys(&frame, *origin, *q, &mut ray) {
                free.extend(ray.iter().copied());
                if let Some(k) = frame.key(*q) {
                    occupied.insert(k);
                }
            }
        }
        let mut apply = |k: OcKey, d: f32| {
            let v: &mut f32 = map.entry(k).or_insert(0.0);
            *v = (*v + d).clamp(p.clamp_min_log_odds, p.clamp_max_log_odds);
        };
        for k in free.difference(&occupied) {
            apply(*k, p.miss_log_odds);
        }
        for k in &occupied {
            apply(*k, p.hit_log_odds);
        }
    }
    map
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn the_pruned_tree_agrees_with_a_plain_voxel_map(
        scans in prop::collection::vec(
            (prop::array::uniform3(-0.5f32..0.5), prop::collection::vec(prop::array::uniform3(-1.2f32..1.2), 1..60)),
            1..12,
        ),
    ) {
        let p = OccupancyParams::new(0.2);
        let mut t = OccupancyOctree::new(p);
        for (origin, points) in &scans {
            t.insert_scan(*origin, points);
        }
        let want = reference(&scans, &p);
        for (k, v) in &want {
            let got = t.search(*k).map(|(l, _)| l);
            prop_assert_eq!(got, Some(*v), "voxel {:?}", k);
        }
        let mut occupied: Vec<OcKey> = want.iter().filter(|(_, v)| **v >= 0.0).map(|(k, _)| *k).collect();
        occupied.sort_unstable();
        prop_assert_eq!(t.occupied_voxels(), occupied);
    }
}

#[test]
fn morton_codes_interleave_x_y_z_from_the_low_bit() {
    assert_eq!(morton(OcKey([1, 0, 0])), 1);
    assert_eq!(morton(OcKey([0, 1, 0])), 2);
    assert_eq!(morton(OcKey([0, 0, 1])), 4);
    assert_eq!(morton(OcKey([2, 0, 0])), 8);
    assert_eq!(morton(OcKey([u16::MAX; 3])), (1u64 << 48) - 1);
}
