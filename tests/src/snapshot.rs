//! Snapshot comparison for off-screen pictures.
//!
//! Goldens are small PNGs in `tests/snapshots/`. A pixel fails when any channel differs by more
//! than [`CHANNEL_TOLERANCE`]; a picture fails when more than [`FAILING_PIXELS_FRACTION`] of its
//! pixels fail, which absorbs rasterisation differences between software renderers without
//! hiding a missing or moved object. On failure `NAME.new.png` (what was rendered) and
//! `NAME.diff.png` (failing pixels in red over a dimmed golden) are written next to the golden;
//! `UPDATE_SNAPSHOTS=1` rewrites the goldens instead.

use std::path::PathBuf;

use image::{Rgba, RgbaImage};

/// Largest per-channel difference a pixel may have and still match: CI renders with the same
/// Mesa as the goldens, so this covers rounding, not a change of colour.
pub const CHANNEL_TOLERANCE: u8 = 16;
/// Largest fraction of failing pixels a matching picture may have: 0.05 %, 28 pixels of a
/// 320 x 180 picture, about half of what the thinnest element (the path, a line) covers
/// (`tests/tests/snapshots.rs` shows each element's removal failing).
pub const FAILING_PIXELS_FRACTION: f64 = 0.0005;

/// Whether `image` matches `golden` within the tolerances.
pub fn matches(image: &RgbaImage, golden: &RgbaImage) -> bool {
    failing_pixels(image, golden).is_some_and(|f| f.len() <= allowed_failing(image))
}

fn allowed_failing(image: &RgbaImage) -> usize {
    (FAILING_PIXELS_FRACTION * f64::from(image.width() * image.height())) as usize
}

/// Where goldens live.
pub fn snapshot_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("snapshots")
}

/// Pixels of `a` that differ from `b` beyond the tolerance, or `None` when the sizes differ.
pub fn failing_pixels(a: &RgbaImage, b: &RgbaImage) -> Option<Vec<(u32, u32)>> {
    if a.dimensions() != b.dimensions() {
        return None;
    }
    Some(
        a.enumerate_pixels()
            .filter(|(x, y, p)| {
                let q = b.get_pixel(*x, *y);
                (0..4).any(|k| p.0[k].abs_diff(q.0[k]) > CHANNEL_TOLERANCE)
            })
            .map(|(x, y, _)| (x, y))
            .collect(),
    )
}

fn diff_image(golden: &RgbaImage, failing: &[(u32, u32)]) -> RgbaImage {
    let mut out = RgbaImage::from_fn(golden.width(), golden.height(), |x, y| {
        let p = golden.get_pixel(x, y).0;
        Rgba([p[0] / 3, p[1] / 3, p[2] / 3, 255])
    });
    for &(x, y) in failing {
        out.put_pixel(x, y, Rgba([255, 0, 0, 255]));
    }
    out
}

/// Compares `image` with the golden `NAME.png`; panics with the reason on a mismatch.
pub fn assert_snapshot(name: &str, image: &RgbaImage) {
    let dir = snapshot_dir();
    let golden_path = dir.join(format!("{name}.png"));
    let new_path = dir.join(format!("{name}.new.png"));
    let diff_path = dir.join(format!("{name}.diff.png"));
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(&dir).expect("snapshot folder");
        image.save(&golden_path).expect("golden written");
        remove_stale(&[&new_path, &diff_path]);
        return;
    }
    let golden = match image::open(&golden_path) {
        Ok(g) => g.to_rgba8(),
        Err(e) => {
            image.save(&new_path).expect("new picture written");
            panic!(
                "{}: no golden ({e}); rendered {}; run with UPDATE_SNAPSHOTS=1 to accept it",
                golden_path.display(),
                new_path.display()
            );
        }
    };
    let Some(failing) = failing_pixels(image, &golden) else {
        image.save(&new_path).expect("new picture written");
        panic!(
            "{name}: size {:?} differs from the golden's {:?}; see {}",
            image.dimensions(),
            golden.dimensions(),
            new_path.display()
        );
    };
    let allowed = allowed_failing(image);
    if failing.len() > allowed {
        image.save(&new_path).expect("new picture written");
        diff_image(&golden, &failing).save(&diff_path).expect("diff written");
        panic!(
            "{name}: {} pixels differ by more than {CHANNEL_TOLERANCE} (allowed {allowed}); see {} and {}",
            failing.len(),
            new_path.display(),
            diff_path.display()
        );
    }
    remove_stale(&[&new_path, &diff_path]);
}

/// Removes the last failure's pictures; most runs have none to remove.
fn remove_stale(paths: &[&std::path::Path]) {
    for p in paths {
        if let Err(e) = std::fs::remove_file(p) {
            assert!(e.kind() == std::io::ErrorKind::NotFound, "{}: {e}", p.display());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerance_accepts_small_changes_and_rejects_a_moved_object() {
        let base = RgbaImage::from_pixel(100, 100, Rgba([10, 10, 10, 255]));
        let mut noisy = base.clone();
        noisy.put_pixel(5, 5, Rgba([20, 20, 20, 255]));
        assert_eq!(failing_pixels(&base, &noisy).unwrap().len(), 0);
        let mut moved = base.clone();
        for x in 0..20 {
            for y in 0..20 {
                moved.put_pixel(x, y, Rgba([200, 10, 10, 255]));
            }
        }
        let failing = failing_pixels(&base, &moved).unwrap().len();
        assert!(failing as f64 > FAILING_PIXELS_FRACTION * 10_000.0);
        assert!(matches(&noisy, &base) && !matches(&moved, &base));
        assert!(failing_pixels(&base, &RgbaImage::new(10, 10)).is_none());
    }
}
