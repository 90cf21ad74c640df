//! One scan's voxel updates, gathered without a hash set: each update is a Morton code with
//! the hit in its lowest bit, pushed as the rays walk, sorted by a radix sort and reduced to
//! one update per voxel (a hit wins: it sorts after the miss of the same voxel).
//!
//! The rays of a scan start at one origin and neighbouring rays cross the same voxels for
//! most of their length near it, so most free voxels come many times. A small direct-mapped
//! table of the codes pushed lately ([`Recent`]) drops most of those repeats for one load and
//! one compare, where a hash set paid a probe for every one. What it misses (a voxel evicted
//! and seen again) the sort's reduction removes, so the result is exact either way.

/// Codes the recent-voxel table remembers (a power of two; 64 kB, in L2).
const RECENT_SLOTS: usize = 1 << 13;

/// The codes pushed lately, one per slot, by a multiplicative hash of the code.
#[derive(Debug, Clone)]
pub(super) struct Recent {
    slots: Vec<u64>,
}

impl Default for Recent {
    fn default() -> Self {
        // No Morton code with its flag bit is all ones (codes have 48 bits).
        Self { slots: vec![u64::MAX; RECENT_SLOTS] }
    }
}

impl Recent {
    /// Forgets every code (a new scan).
    pub(super) fn clear(&mut self) {
        self.slots.fill(u64::MAX);
    }

    /// Whether `code` was pushed lately; remembers it if not.
    #[inline]
    pub(super) fn seen(&mut self, code: u64) -> bool {
        let slot = (code.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - RECENT_SLOTS.trailing_zeros())) as usize;
        let seen = self.slots[slot] == code;
        self.slots[slot] = code;
        seen
    }
}

/// Bits of a radix pass.
const RADIX_BITS: u32 = 11;
const BUCKETS: usize = 1 << RADIX_BITS;

/// Sorts `codes` ascending (least significant digit first, 11 bits a pass; a pass whose digit
/// is the same for every code is skipped, as the high digits of one map's codes mostly are).
/// `scratch` is reused between calls.
pub(super) fn radix_sort(codes: &mut Vec<u64>, scratch: &mut Vec<u64>) {
    let n = codes.len();
    if n < 2 {
        return;
    }
    let (mut any_set, mut all_set) = (0u64, u64::MAX);
    for &c in codes.iter() {
        any_set |= c;
        all_set &= c;
    }
    let varying = any_set & !all_set;
    let bits = 64 - varying.leading_zeros();
    scratch.clear();
    scratch.resize(n, 0);
    let mut counts = vec![0usize; BUCKETS];
    let mut shift = 0;
    while shift < bits {
        let digit_mask = (BUCKETS as u64 - 1) << shift;
        if varying & digit_mask != 0 {
            counts.fill(0);
            for &c in codes.iter() {
                counts[((c >> shift) as usize) & (BUCKETS - 1)] += 1;
            }
            let mut at = 0;
            for count in counts.iter_mut() {
                let here = *count;
                *count = at;
                at += here;
            }
            for &c in codes.iter() {
                let bucket = &mut counts[((c >> shift) as usize) & (BUCKETS - 1)];
                scratch[*bucket] = c;
                *bucket += 1;
            }
            std::mem::swap(codes, scratch);
        }
        shift += RADIX_BITS;
    }
}

/// Sorted codes (Morton code shifted up one, hit in bit 0) to one update per voxel, in order:
/// the last of each voxel's run, which is its hit when it has one. Returns the updates
/// (Morton code, hit) into `out` and how many were free.
pub(super) fn one_per_voxel(sorted: &[u64], out: &mut Vec<(u64, bool)>) -> usize {
    out.clear();
    let mut free = 0;
    for (i, &c) in sorted.iter().enumerate() {
        if sorted.get(i + 1).is_some_and(|next| next >> 1 == c >> 1) {
            continue;
        }
        let hit = c & 1 == 1;
        free += usize::from(!hit);
        out.push((c >> 1, hit));
    }
    free
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radix_sort_sorts_like_the_standard_one() {
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut scratch = Vec::new();
        for (n, mask) in [(0, u64::MAX), (1, u64::MAX), (1000, u64::MAX), (5000, 0xffff), (3000, 0xff_0000_0f00)] {
            let mut codes: Vec<u64> = (0..n).map(|_| next() & mask).collect();
            let mut expected = codes.clone();
            expected.sort_unstable();
            radix_sort(&mut codes, &mut scratch);
            assert_eq!(codes, expected, "{n} codes under {mask:#x}");
        }
    }

    #[test]
    fn a_voxel_hit_and_missed_is_one_hit_and_repeats_are_one_update() {
        let code = |m: u64, hit: bool| (m << 1) | u64::from(hit);
        let mut codes = vec![code(7, false), code(3, false), code(7, true), code(3, false), code(9, false)];
        let mut scratch = Vec::new();
        radix_sort(&mut codes, &mut scratch);
        let mut out = Vec::new();
        let free = one_per_voxel(&codes, &mut out);
        assert_eq!(out, vec![(3, false), (7, true), (9, false)]);
        assert_eq!(free, 2);
    }

    #[test]
    fn the_recent_table_remembers_what_it_was_shown_until_cleared() {
        let mut recent = Recent::default();
        assert!(!recent.seen(42));
        assert!(recent.seen(42));
        recent.clear();
        assert!(!recent.seen(42));
    }
}
