//! The scene file of `spec/scenes.md`: world, vehicle, sensor, scripted operator and
//! obstacles, loaded with serde + toml.
//!
//! Every table rejects unknown keys; after parsing, [`Scene::validate`] checks ranges (finite,
//! positive sizes and rates, one of `velocity`/`toward` per operator entry) and names the key
//! that failed. Optional keys beyond the spec's have defaults and only refine the vehicle model.

use std::path::Path;

use assist::AssistConfig;
use serde::{Deserialize, Serialize};

use crate::LinkError;

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The scene's name.
    pub name: String,
    /// Simulated time of a headless run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Seed of the sensor noise.
    #[serde(default)]
    pub seed: u64,
    /// Ground plane.
    #[serde(default)]
    pub world: World,
    /// The vehicle.
    #[serde(default)]
    pub vehicle: Vehicle,
    /// The range sensor.
    #[serde(default)]
    pub sensor: Sensor,
    /// Assist overrides.
    #[serde(default)]
    pub assist: AssistSection,
    /// The scripted stick, piecewise in time.
    #[serde(default)]
    pub operator: Vec<OperatorEntry>,
    /// Obstacles.
    #[serde(default)]
    pub obstacle: Vec<Obstacle>,
}

/// `[world]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct World {
    /// The plane z = 0 is sensed and collidable.
    pub ground: bool,
}

impl Default for World {
    fn default() -> Self {
        Self { ground: true }
    }
}

/// `[vehicle]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Vehicle {
    /// Start position, world frame (x forward, y left, z up), metres.
    pub start: [f64; 3],
    /// Start heading.
    pub yaw_deg: f64,
    /// `R_U`.
    pub radius_m: f64,
    /// Largest commanded speed.
    pub max_speed_mps: f64,
    /// `a_max`: the braking the vehicle can do, and the acceleration limit of its velocity
    /// controller.
    pub max_decel_mps2: f64,
    /// Largest tilt the attitude controller will command (extension, default 25°).
    pub max_tilt_deg: f64,
    /// Attitude response time constant (extension, default 0.12 s).
    pub attitude_time_constant_s: f64,
    /// Linear drag per unit mass (extension, default 0.35 1/s).
    pub drag_per_s: f64,
    /// Range of the simulated vehicle's downward rangefinder, which reads the distance from its
    /// centre straight down to the surface below (extension, default 6 m, about the AR.Drone's
    /// ultrasound; 0: none).
    pub rangefinder_m: f64,
    /// Range of the simulated vehicle's upward rangefinder, which reads the distance from its
    /// centre straight up to the surface above (extension, default 0: none, as most vehicles;
    /// ArduPilot's avoidance reads one facing up as a ceiling).
    pub upward_rangefinder_m: f64,
}

impl Default for Vehicle {
    fn default() -> Self {
        Self {
            start: [0.0, 0.0, 1.5],
            yaw_deg: 0.0,
            radius_m: 0.35,
            max_speed_mps: 2.0,
            max_decel_mps2: 1.0,
            max_tilt_deg: 25.0,
            attitude_time_constant_s: 0.12,
            drag_per_s: 0.35,
            rangefinder_m: 6.0,
            upward_rangefinder_m: 0.0,
        }
    }
}

/// `[sensor]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Sensor {
    /// `R_s`.
    pub range_m: f64,
    /// Horizontal field of view, centred on the heading.
    pub horizontal_fov_deg: f64,
    /// Vertical field of view, centred on the body's x-y plane.
    pub vertical_fov_deg: f64,
    /// Rays across the horizontal field.
    pub horizontal_rays: u32,
    /// Rays across the vertical field.
    pub vertical_rays: u32,
    /// Scans per second.
    pub rate_hz: f64,
    /// Standard deviation of the range noise.
    pub noise_std_m: f64,
    /// Delay from capture to delivery.
    pub latency_s: f64,
    /// Shift each scan's azimuths by a further golden-ratio fraction of the ray spacing, as a
    /// spinning sensor that is not phase-locked to its scan rate does, so objects narrower than
    /// the spacing are hit within a few scans. Off by default: the thesis's grid is fixed.
    pub interleave: bool,
}

impl Default for Sensor {
    fn default() -> Self {
        Self {
            range_m: 5.0,
            horizontal_fov_deg: 360.0,
            vertical_fov_deg: 180.0,
            horizontal_rays: 180,
            vertical_rays: 90,
            rate_hz: 20.0,
            noise_std_m: 0.0,
            latency_s: 0.0,
            interleave: false,
        }
    }
}

/// `[assist]`: `enabled` plus any field of [`AssistConfig`], kept as a table until
/// [`Scene::assist_config`] merges it with the vehicle and sensor.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(transparent)]
pub struct AssistSection(pub toml::Table);

/// One `[[operator]]` entry.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorEntry {
    /// From this time on.
    pub t: f64,
    /// Body-frame velocity (forward, left, up), m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 3]>,
    /// Or push toward this world point...
    #[serde(skip_serializing_if = "Option::is_none")]
    pub toward: Option<[f64; 3]>,
    /// ... at this speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed_mps: Option<f64>,
    /// Yaw rate.
    #[serde(default)]
    pub yaw_rate_dps: f64,
}

/// Obstacle shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// `size` = full extents.
    Box,
    /// `size[0]` = radius.
    Sphere,
    /// `size[0]` = radius, `size[2]` = height, axis along local z.
    Cylinder,
}

impl std::fmt::Display for ShapeKind {
    /// The word scene files use.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Box => "box",
            Self::Sphere => "sphere",
            Self::Cylinder => "cylinder",
        })
    }
}

/// How an obstacle moves.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Motion {
    /// Fixed.
    #[default]
    None,
    /// Constant velocity.
    Linear {
        /// m/s, world frame.
        velocity: [f64; 3],
    },
    /// `center + axis_unit * amplitude * sin(2 pi t / period)`.
    Oscillate {
        /// Direction of motion.
        axis: [f64; 3],
        /// Amplitude.
        amplitude_m: f64,
        /// Period.
        period_s: f64,
    },
}

/// One `[[obstacle]]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Shape.
    pub shape: ShapeKind,
    /// Centre at t = 0.
    pub center: [f64; 3],
    /// Size, by shape.
    pub size: [f64; 3],
    /// Roll, pitch, yaw.
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    /// Motion.
    #[serde(default)]
    pub motion: Motion,
}

/// Largest scan the simulator will cast (a 0.1° grid over the whole sphere is 6.5M).
pub const MAX_RAYS_PER_SCAN: u64 = 4_000_000;

/// Keys of [`AssistConfig`] that the scene sets from elsewhere.
const DERIVED_ASSIST_KEYS: [(&str, &str); 5] = [
    ("vehicle_radius_m", "vehicle.radius_m"),
    ("max_decel_mps2", "vehicle.max_decel_mps2"),
    ("max_speed_mps", "vehicle.max_speed_mps"),
    ("sensor_range_m", "sensor.range_m"),
    ("sensor_fov_deg", "sensor.horizontal_fov_deg"),
];

impl Scene {
    /// The scene as TOML in the format [`Scene::parse`] reads.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Reads, parses and validates a scene file.
    pub fn load(path: &Path) -> Result<Self, LinkError> {
        let text = std::fs::read_to_string(path).map_err(|source| LinkError::Read { file: path.to_owned(), source })?;
        Self::parse(&text, path)
    }

    /// Parses and validates scene text; `file` only labels errors.
    pub fn parse(text: &str, file: &Path) -> Result<Self, LinkError> {
        let mut scene: Scene =
            toml::from_str(text).map_err(|e| LinkError::Parse { file: file.to_owned(), message: e.to_string() })?;
        scene.validate(file)?;
        scene.operator.sort_by(|a, b| a.t.total_cmp(&b.t));
        Ok(scene)
    }

    /// Reads a stick script: a file of `[[operator]]` entries only, in the scene's form, checked
    /// as a scene's are and sorted by time.
    pub fn load_operator_script(path: &Path) -> Result<Vec<OperatorEntry>, LinkError> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Script {
            operator: Vec<OperatorEntry>,
        }
        let text = std::fs::read_to_string(path).map_err(|source| LinkError::Read { file: path.to_owned(), source })?;
        let mut script: Script =
            toml::from_str(&text).map_err(|e| LinkError::Parse { file: path.to_owned(), message: e.to_string() })?;
        let mut c = Checker { file: path };
        for (i, entry) in script.operator.iter().enumerate() {
            c.operator(i, entry)?;
        }
        script.operator.sort_by(|a, b| a.t.total_cmp(&b.t));
        Ok(script.operator)
    }

    /// Whether the scene asks for the assist (`[assist] enabled`, default true).
    pub fn assist_enabled(&self) -> bool {
        self.assist.0.get("enabled").and_then(toml::Value::as_bool).unwrap_or(true)
    }

    /// The assist configuration: defaults, then the vehicle and sensor, then `[assist]`.
    pub fn assist_config(&self, file: &Path) -> Result<AssistConfig, LinkError> {
        let mut table = self.assist.0.clone();
        table.remove("enabled");
        for (key, source) in DERIVED_ASSIST_KEYS {
            if table.contains_key(key) {
                return Err(invalid(file, format!("assist.{key}"), format!("is set by `{source}`")));
            }
        }
        let mut config: AssistConfig = toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| {
            LinkError::Parse { file: file.to_owned(), message: format!("[assist]: {e}") }
        })?;
        config.vehicle_radius_m = self.vehicle.radius_m;
        config.max_decel_mps2 = self.vehicle.max_decel_mps2;
        config.max_speed_mps = self.vehicle.max_speed_mps;
        config.sensor_range_m = self.sensor.range_m;
        config.sensor_fov_deg = self.sensor.horizontal_fov_deg;
        // The sensor's spacing unless `[assist]` names a vehicle's own sensor's.
        if !self.assist.0.contains_key("sensor_spacing_deg") {
            config.sensor_spacing_deg = self.sensor.horizontal_fov_deg / f64::from(self.sensor.horizontal_rays.max(1));
        }
        config.validate().map_err(|e| match e {
            assist::AssistError::InvalidConfig { key, reason } => invalid(file, format!("assist.{key}"), reason),
            other => invalid(file, "assist".into(), other.to_string()),
        })?;
        Ok(config)
    }

    /// The duration, or an error saying a headless run needs it.
    pub fn duration(&self, file: &Path) -> Result<f64, LinkError> {
        self.duration_s.ok_or_else(|| LinkError::Missing {
            file: file.to_owned(),
            key: "duration_s".into(),
            reason: "for a headless run".into(),
        })
    }

    /// Range checks of every value; the error names the key.
    pub fn validate(&self, file: &Path) -> Result<(), LinkError> {
        let mut c = Checker { file };
        if let Some(d) = self.duration_s {
            c.positive("duration_s", d)?;
        }
        if let Some(enabled) = self.assist.0.get("enabled") {
            if !enabled.is_bool() {
                return Err(invalid(file, "assist.enabled".into(), format!("must be true or false, got {enabled}")));
            }
        }
        let v = &self.vehicle;
        c.finite3("vehicle.start", &v.start)?;
        c.finite("vehicle.yaw_deg", v.yaw_deg)?;
        c.positive("vehicle.radius_m", v.radius_m)?;
        c.positive("vehicle.max_speed_mps", v.max_speed_mps)?;
        c.positive("vehicle.max_decel_mps2", v.max_decel_mps2)?;
        c.positive("vehicle.attitude_time_constant_s", v.attitude_time_constant_s)?;
        c.non_negative("vehicle.drag_per_s", v.drag_per_s)?;
        c.non_negative("vehicle.rangefinder_m", v.rangefinder_m)?;
        c.non_negative("vehicle.upward_rangefinder_m", v.upward_rangefinder_m)?;
        if !(v.max_tilt_deg.is_finite() && v.max_tilt_deg > 0.0 && v.max_tilt_deg < 80.0) {
            return Err(invalid(
                file,
                "vehicle.max_tilt_deg".into(),
                format!("must lie in (0, 80), got {}", v.max_tilt_deg),
            ));
        }
        let s = &self.sensor;
        c.positive("sensor.range_m", s.range_m)?;
        c.positive("sensor.rate_hz", s.rate_hz)?;
        c.non_negative("sensor.noise_std_m", s.noise_std_m)?;
        c.non_negative("sensor.latency_s", s.latency_s)?;
        c.within("sensor.horizontal_fov_deg", s.horizontal_fov_deg, 360.0)?;
        c.within("sensor.vertical_fov_deg", s.vertical_fov_deg, 180.0)?;
        for (key, rays) in [("sensor.horizontal_rays", s.horizontal_rays), ("sensor.vertical_rays", s.vertical_rays)] {
            if rays == 0 {
                return Err(invalid(file, key.into(), "must be at least 1".into()));
            }
        }
        let rays = u64::from(s.horizontal_rays) * u64::from(s.vertical_rays);
        if rays > MAX_RAYS_PER_SCAN {
            return Err(invalid(
                file,
                "sensor.vertical_rays".into(),
                format!("gives {rays} rays per scan with sensor.horizontal_rays; at most {MAX_RAYS_PER_SCAN}"),
            ));
        }
        for (i, entry) in self.operator.iter().enumerate() {
            c.operator(i, entry)?;
        }
        for (i, obstacle) in self.obstacle.iter().enumerate() {
            c.obstacle(i, obstacle)?;
        }
        self.assist_config(file).map(|_| ())
    }
}

fn invalid(file: &Path, key: String, reason: String) -> LinkError {
    LinkError::Invalid { file: file.to_owned(), key, reason }
}

/// Range checks that name the file and key.
struct Checker<'a> {
    file: &'a Path,
}

impl Checker<'_> {
    fn fail(&self, key: impl Into<String>, reason: String) -> Result<(), LinkError> {
        Err(invalid(self.file, key.into(), reason))
    }

    fn finite(&mut self, key: impl Into<String>, value: f64) -> Result<(), LinkError> {
        if value.is_finite() {
            Ok(())
        } else {
            self.fail(key, format!("must be a finite number, got {value}"))
        }
    }

    fn finite3(&mut self, key: &str, value: &[f64; 3]) -> Result<(), LinkError> {
        for (i, v) in value.iter().enumerate() {
            self.finite(format!("{key}[{i}]"), *v)?;
        }
        Ok(())
    }

    fn positive(&mut self, key: impl Into<String>, value: f64) -> Result<(), LinkError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            self.fail(key, format!("must be a finite number above 0, got {value}"))
        }
    }

    fn non_negative(&mut self, key: impl Into<String>, value: f64) -> Result<(), LinkError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            self.fail(key, format!("must be a finite number at or above 0, got {value}"))
        }
    }

    fn within(&mut self, key: &str, value: f64, max: f64) -> Result<(), LinkError> {
        if value.is_finite() && value > 0.0 && value <= max {
            Ok(())
        } else {
            self.fail(key, format!("must lie in (0, {max}], got {value}"))
        }
    }

    fn operator(&mut self, i: usize, entry: &OperatorEntry) -> Result<(), LinkError> {
        let key = |k: &str| format!("operator[{i}].{k}");
        self.non_negative(key("t"), entry.t)?;
        self.finite(key("yaw_rate_dps"), entry.yaw_rate_dps)?;
        match (&entry.velocity, &entry.toward) {
            (Some(v), None) => {
                if entry.speed_mps.is_some() {
                    return self.fail(key("speed_mps"), "goes with `toward`, not `velocity`".into());
                }
                self.finite3(&key("velocity"), v)
            }
            (None, Some(p)) => {
                self.finite3(&key("toward"), p)?;
                match entry.speed_mps {
                    Some(s) => self.non_negative(key("speed_mps"), s),
                    None => self.fail(key("speed_mps"), "is required with `toward`".into()),
                }
            }
            (Some(_), Some(_)) => self.fail(key("toward"), "give either `velocity` or `toward`, not both".into()),
            (None, None) => self.fail(key("velocity"), "give either `velocity` or `toward`".into()),
        }
    }

    fn obstacle(&mut self, i: usize, o: &Obstacle) -> Result<(), LinkError> {
        let key = |k: &str| format!("obstacle[{i}].{k}");
        self.finite3(&key("center"), &o.center)?;
        self.finite3(&key("rotation_deg"), &o.rotation_deg)?;
        let used: &[usize] = match o.shape {
            ShapeKind::Box => &[0, 1, 2],
            ShapeKind::Sphere => &[0],
            ShapeKind::Cylinder => &[0, 2],
        };
        for &j in used {
            self.positive(format!("{}[{j}]", key("size")), o.size[j])?;
        }
        match o.motion {
            Motion::None => Ok(()),
            Motion::Linear { velocity } => self.finite3(&key("motion.velocity"), &velocity),
            Motion::Oscillate { axis, amplitude_m, period_s } => {
                self.finite3(&key("motion.axis"), &axis)?;
                if axis.iter().map(|a| a * a).sum::<f64>() < 1e-12 {
                    return self.fail(key("motion.axis"), "must not be zero".into());
                }
                self.non_negative(key("motion.amplitude_m"), amplitude_m)?;
                self.positive(key("motion.period_s"), period_s)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// Any text as a scene: a scene or an error naming the file, never a panic.
        #[test]
        fn any_text_is_a_scene_or_an_error_naming_the_file(text in "\\PC{0,300}") {
            if let Err(e) = Scene::parse(&text, Path::new("fuzz.toml")) {
                proptest::prop_assert!(e.to_string().contains("fuzz.toml"), "{e}");
            }
        }

        /// TOML-shaped keys and values in the scene's tables: the same.
        #[test]
        fn scene_shaped_text_is_a_scene_or_an_error_naming_the_file(
            table in proptest::sample::select(vec!["", "[vehicle]", "[sensor]", "[assist]", "[[obstacle]]", "[[operator]]", "[world]"]),
            key in "[a-z_]{1,12}",
            value in proptest::sample::select(vec!["1", "-1e308", "nan", "inf", "\"box\"", "[1.0, 2.0]", "[]", "true", "{}"]),
        ) {
            let text = format!("name = \"f\"\n{table}\n{key} = {value}\n");
            if let Err(e) = Scene::parse(&text, Path::new("fuzz.toml")) {
                proptest::prop_assert!(e.to_string().contains("fuzz.toml"), "{e}");
            }
        }
    }

    #[test]
    fn the_vehicle_sets_the_assist_numbers_it_owns_and_the_assist_table_may_not() {
        let text = "name = \"v\"\n[vehicle]\nradius_m = 0.3\nmax_decel_mps2 = 2.0\nmax_speed_mps = 3.5\n";
        let config = Scene::parse(text, Path::new("v.toml")).unwrap().assist_config(Path::new("v.toml")).unwrap();
        assert_eq!((config.vehicle_radius_m, config.max_decel_mps2, config.max_speed_mps), (0.3, 2.0, 3.5));
        for (key, source) in DERIVED_ASSIST_KEYS {
            let text = format!("name = \"v\"\n[assist]\n{key} = 1.0\n");
            let e = Scene::parse(&text, Path::new("v.toml")).unwrap_err().to_string();
            assert!(e.contains("v.toml") && e.contains(&format!("assist.{key}")) && e.contains(source), "{e}");
        }
    }

    #[test]
    fn the_ray_spacing_comes_from_the_sensor_unless_the_assist_names_another() {
        let config = |extra: &str| {
            let text = format!("name = \"s\"\n[sensor]\nhorizontal_fov_deg = 90.0\nhorizontal_rays = 60\n{extra}");
            Scene::parse(&text, Path::new("s.toml")).and_then(|s| s.assist_config(Path::new("s.toml")))
        };
        assert_eq!(config("").unwrap().sensor_spacing_deg, 1.5);
        assert_eq!(
            config("[assist]\nsensor_spacing_deg = 5.0\n").unwrap().sensor_spacing_deg,
            5.0,
            "a vehicle's own bins"
        );
        let e = config("[assist]\nsensor_spacing_deg = 0.0\n").unwrap_err().to_string();
        assert!(e.contains("s.toml") && e.contains("assist.sensor_spacing_deg"), "{e}");
    }

    #[test]
    fn a_scene_survives_toml_and_back() {
        let text = r#"
name = "round-trip"
duration_s = 4.0
[assist]
mode = "sepf"
[[operator]]
t = 0.0
toward = [3.0, 1.0, 1.5]
speed_mps = 1.0
[[obstacle]]
shape = "sphere"
center = [3.0, 0.0, 1.5]
size = [0.5, 0.0, 0.0]
motion = { kind = "oscillate", axis = [0.0, 1.0, 0.0], amplitude_m = 1.0, period_s = 4.0 }
"#;
        let scene = Scene::parse(text, Path::new("a.toml")).unwrap();
        let again = Scene::parse(&scene.to_toml().unwrap(), Path::new("b.toml")).unwrap();
        assert_eq!(scene, again);
    }

    #[test]
    fn a_stick_script_loads_sorted_and_bad_ones_name_the_file_and_key() {
        let dir = std::env::temp_dir().join(format!("groundstation-script-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.toml");
        std::fs::write(&good, "[[operator]]\nt = 2.0\nvelocity = [1.0, 0.0, 0.0]\n[[operator]]\nt = 0.0\ntoward = [1.0, 2.0, 1.5]\nspeed_mps = 1.0\n").unwrap();
        let entries = Scene::load_operator_script(&good).unwrap();
        assert_eq!(entries.iter().map(|e| e.t).collect::<Vec<_>>(), vec![0.0, 2.0]);
        let unknown = dir.join("unknown.toml");
        std::fs::write(&unknown, "name = \"not a script\"\n[[operator]]\nt = 0.0\nvelocity = [1.0, 0.0, 0.0]\n")
            .unwrap();
        let e = Scene::load_operator_script(&unknown).unwrap_err().to_string();
        assert!(e.contains("unknown.toml") && e.contains("name"), "{e}");
        let both = dir.join("both.toml");
        std::fs::write(
            &both,
            "[[operator]]\nt = 0.0\nvelocity = [1.0, 0.0, 0.0]\ntoward = [1.0, 0.0, 0.0]\nspeed_mps = 1.0\n",
        )
        .unwrap();
        let e = Scene::load_operator_script(&both).unwrap_err().to_string();
        assert!(e.contains("both.toml") && e.contains("operator[0]"), "{e}");
        assert!(Scene::load_operator_script(&dir.join("missing.toml")).is_err());
    }
}
