//! Bad scene files fail with the file, the key and the reason.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::path::Path;

use link::{LinkError, Scene};

const GOOD: &str = r#"
name = "t"
duration_s = 5.0
[vehicle]
radius_m = 0.35
[[operator]]
t = 0.0
velocity = [1.0, 0.0, 0.0]
[[obstacle]]
shape = "sphere"
center = [3.0, 0.0, 1.5]
size = [0.5, 0.0, 0.0]
"#;

fn error_of(text: &str) -> String {
    match Scene::parse(text, Path::new("bad.toml")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn expect(text: &str, needles: &[&str]) {
    let message = error_of(text);
    assert!(message.starts_with("bad.toml"), "names the file: {message}");
    for n in needles {
        assert!(message.contains(n), "`{n}` missing from: {message}");
    }
}

#[test]
fn the_good_scene_parses() {
    Scene::parse(GOOD, Path::new("good.toml")).unwrap();
}

#[test]
fn missing_name() {
    expect(&GOOD.replace("name = \"t\"", ""), &["missing field `name`"]);
}

#[test]
fn unknown_keys_anywhere() {
    expect(&GOOD.replace("radius_m = 0.35", "radius_m = 0.35\nwingspan = 2"), &["unknown field `wingspan`"]);
    expect(&format!("colour = 1\n{GOOD}"), &["unknown field `colour`"]);
    expect(
        &GOOD.replace("[vehicle]", "[assist]\nsafety_distance = 0.3\n[vehicle]"),
        &["[assist]", "unknown field `safety_distance`"],
    );
}

#[test]
fn negative_radius() {
    expect(
        &GOOD.replace("size = [0.5, 0.0, 0.0]", "size = [-0.5, 0.0, 0.0]"),
        &["obstacle[0].size[0]", "above 0", "-0.5"],
    );
    expect(&GOOD.replace("radius_m = 0.35", "radius_m = -1.0"), &["vehicle.radius_m", "-1"]);
}

#[test]
fn nan_values() {
    expect(
        &GOOD.replace("center = [3.0, 0.0, 1.5]", "center = [3.0, nan, 1.5]"),
        &["obstacle[0].center[1]", "finite", "NaN"],
    );
    expect(
        &GOOD.replace("velocity = [1.0, 0.0, 0.0]", "velocity = [inf, 0.0, 0.0]"),
        &["operator[0].velocity[0]", "finite"],
    );
}

#[test]
fn wrong_types_and_shapes() {
    expect(&GOOD.replace("shape = \"sphere\"", "shape = \"cone\""), &["unknown variant `cone`"]);
    expect(&GOOD.replace("duration_s = 5.0", "duration_s = \"long\""), &["duration_s"]);
}

#[test]
fn operator_entries_need_exactly_one_target() {
    expect(&GOOD.replace("velocity = [1.0, 0.0, 0.0]", ""), &["operator[0].velocity", "either"]);
    expect(
        &GOOD.replace("velocity = [1.0, 0.0, 0.0]", "toward = [1.0, 0.0, 0.0]"),
        &["operator[0].speed_mps", "required"],
    );
}

#[test]
fn assist_overrides_are_validated_and_derived_keys_refused() {
    expect(
        &GOOD.replace("[vehicle]", "[assist]\nfront_exponent = 1.5\n[vehicle]"),
        &["assist.front_exponent", "above 2"],
    );
    expect(
        &GOOD.replace("[vehicle]", "[assist]\nsensor_range_m = 9.0\n[vehicle]"),
        &["assist.sensor_range_m", "sensor.range_m"],
    );
}

#[test]
fn a_missing_file_names_it() {
    let err = Scene::load(Path::new("/nonexistent/scene.toml")).unwrap_err();
    assert!(matches!(err, LinkError::Read { .. }));
    assert!(err.to_string().contains("/nonexistent/scene.toml"));
}

#[test]
fn every_shipped_scene_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(scene.duration_s.is_some(), "{}", path.display());
            count += 1;
        }
    }
    assert!(count >= 11, "one scene per behaviour of Figs. 4.2-4.10 plus two ablations: {count}");
    let regressions = std::fs::read_dir(dir.join("regressions")).unwrap().count();
    for entry in std::fs::read_dir(dir.join("regressions")).unwrap() {
        let path = entry.unwrap().path();
        Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    }
    assert!(regressions >= 6, "the benchmark's regression scenes: {regressions}");
}

#[test]
fn motion_tables_reject_unknown_keys_and_kinds() {
    let moving =
        |motion: &str| GOOD.replace("size = [0.5, 0.0, 0.0]", &format!("size = [0.5, 0.0, 0.0]\nmotion = {motion}"));
    Scene::parse(&moving("{ kind = \"linear\", velocity = [0.0, 1.0, 0.0] }"), Path::new("ok.toml")).unwrap();
    expect(&moving("{ kind = \"linear\", velocity = [0.0, 1.0, 0.0], speed = 2.0 }"), &["unknown field `speed`"]);
    expect(&moving("{ kind = \"spiral\" }"), &["unknown variant `spiral`"]);
    expect(
        &moving("{ kind = \"oscillate\", axis = [0.0, 0.0, 0.0], amplitude_m = 1.0, period_s = 2.0 }"),
        &["obstacle[0].motion.axis", "zero"],
    );
    expect(
        &moving("{ kind = \"oscillate\", axis = [0.0, 0.0, 1.0], amplitude_m = 1.0, period_s = 0.0 }"),
        &["obstacle[0].motion.period_s"],
    );
}

#[test]
fn absurd_ray_counts_are_refused() {
    expect(
        &GOOD.replace("radius_m = 0.35", "radius_m = 0.35\n[sensor]\nhorizontal_rays = 100000\nvertical_rays = 100000"),
        &["sensor.vertical_rays", "rays per scan"],
    );
    expect(
        &GOOD.replace("radius_m = 0.35", "radius_m = 0.35\n[sensor]\nhorizontal_rays = 0"),
        &["sensor.horizontal_rays", "at least 1"],
    );
}
