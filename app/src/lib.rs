//! The `groundstation` application, in layers whose imports only point down (ARCHITECTURE.md
//! at the workspace root has the table, and `app/tests/layers.rs` holds the code to it):
//!
//! 0. [`flight`]: the one control cycle, its records, the held scan, the maps, the phases.
//! 1. [`view`]: a flight as the renderer's plain data.
//! 2. [`log`]: MCAP flight logs: writer, recorder, reader, info, what-if, pictures.
//! 3. [`headless`]: the scenario runner; [`console`]: the pilot's window and its drivers.
//! 4. [`bench`]: the safety benchmark.
//! 5. [`cli`]: the command line, one file per subcommand.
//!
//! The items below are the facade tests and benchmarks use.

pub mod bench;
pub mod cli;
pub mod console;
pub mod flight;
pub mod headless;
pub mod log;
pub mod view;

pub use cli::picture;
pub use console::control::{ControlLoop, Finished};
pub use console::input::gate::{Closed, GateState};
pub use console::input::pilot::PilotCommand;
pub use console::protocol::{StickReport, Telemetry, ToControl};
pub use flight::map::octree_scan;
pub use flight::record::{CycleRecord, CycleSink, InputJson, ReferenceJson, ScanRecord};
pub use flight::stats::percentile;
pub use flight::{
    AngleMode, CommandMode, CommandSource, FlightCycle, Phase, Phases, PilotDemand, Request, CONTROL_PERIOD_S,
};
pub use headless::{fly, fly_recorded, run_scene, Flight, Report, Run, RunOptions, TraceSample};
pub use log::info::{markers, Marker, MarkerKind};
pub use log::reader::Log;
pub use log::recorder::Recorder;
pub use log::{topics, whatif};
pub use view::{scene_frame, CameraChoice};
