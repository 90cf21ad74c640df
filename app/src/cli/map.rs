//! `groundstation map SCENE --out FILE.bt`: a scene flown headless, its occupancy map saved in
//! OctoMap's formats.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context as _;
use link::Scene;

use super::parse;
use crate::flight::map::RESOLUTION_M;
use crate::headless::{fly, RunOptions};

/// `groundstation map`.
#[derive(Debug, clap::Args)]
pub struct MapArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Where to write the map: `.bt` (occupied/free, what OctoMap's tools read) or `.ot` (full
    /// log-odds).
    #[arg(long, value_name = "FILE.bt", value_parser = parse::octomap_file)]
    pub out: PathBuf,
    /// Voxel edge, metres.
    #[arg(long, default_value_t = RESOLUTION_M, value_parser = parse::voxel_m)]
    pub resolution: f64,
}

impl MapArgs {
    /// Flies the scene and writes its map.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let scene = Scene::load(&self.scene)?;
        let options = RunOptions { map_voxel_m: Some(self.resolution), ..Default::default() };
        let flight = fly(&scene, &self.scene, &options, scene.duration(&self.scene)?)?;
        let map = flight.map().context("the run kept no map")?;
        let bt = self.out.extension().is_some_and(|e| e == "bt");
        let bytes = if bt { map.to_bt() } else { map.to_ot() };
        std::fs::write(&self.out, &bytes).with_context(|| format!("{}: writing the map", self.out.display()))?;
        writeln!(
            out,
            "{}: {} occupied voxels at {} m, {} nodes, {:.1} MB in memory, {} bytes written",
            self.out.display(),
            map.occupied_voxels().len(),
            self.resolution,
            map.node_count(),
            map.memory_bytes() as f64 / 1e6,
            bytes.len()
        )?;
        Ok(())
    }
}
