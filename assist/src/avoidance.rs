//! Every assist mode behind one trait, so a control loop flies any of them: the SEPF
//! ([`crate::Assist`]: `none`, `sepf`, `sepf+guard`) and the baselines `px4-cp`, `cbf` and `hocbf`.

use crate::brake::SpeedBound;
use crate::cbf::Cbf;
use crate::px4cp::Px4Cp;
use crate::{Assist, AssistConfig, AssistError, AssistInput, AssistMode, AssistOutput, Region};

/// A collision-avoidance method run once per control cycle.
pub trait Avoidance: Send {
    /// One control cycle.
    fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput;

    /// Where a step for `input` (its points aside) will look, for a source that culls what it
    /// hands out ([`crate::step_on_memory`]). Everywhere unless the method knows better.
    fn region(&self, _input: &AssistInput<'_>) -> Region {
        Region::everything()
    }

    /// Where the step that gave `out` looked: a culled step is exact when its region covered
    /// this.
    fn region_read(&self, _out: &AssistOutput) -> Region {
        Region::everything()
    }
}

impl Avoidance for Assist {
    fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        Assist::step(self, input)
    }

    fn region(&self, input: &AssistInput<'_>) -> Region {
        Assist::region(self, input)
    }

    fn region_read(&self, out: &AssistOutput) -> Region {
        Assist::region_read(self, out)
    }
}

impl Avoidance for Px4Cp {
    fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        Px4Cp::step(self, input)
    }
}

impl<B: SpeedBound + Send> Avoidance for Cbf<B> {
    fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        Cbf::step(self, input)
    }
}

/// The method `config.mode` names, validated.
pub fn build(config: AssistConfig) -> Result<Box<dyn Avoidance>, AssistError> {
    Ok(match config.mode {
        AssistMode::None | AssistMode::Sepf | AssistMode::SepfGuard | AssistMode::Guard => {
            Box::new(Assist::new(config)?)
        }
        AssistMode::Px4Cp => Box::new(Px4Cp::new(&config)?),
        AssistMode::Cbf => Box::new(Cbf::new(&config)?),
        AssistMode::Hocbf => Box::new(Cbf::braking(&config)?),
    })
}
