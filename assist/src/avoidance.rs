//! Every assist mode behind one trait, so a control loop flies any of them: the SEPF
//! ([`crate::Assist`]: `none`, `sepf`, `sepf+guard`) and the baselines `px4-cp`, `cbf` and `hocbf`.

use crate::brake::SpeedBound;
use crate::cbf::Cbf;
use crate::px4cp::Px4Cp;
use crate::{Assist, AssistConfig, AssistError, AssistInput, AssistMode, AssistOutput};

/// A collision-avoidance method run once per control cycle.
pub trait Avoidance: Send {
    /// One control cycle.
    fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput;
}

impl Avoidance for Assist {
    fn step(&mut self, input: &AssistInput<'_>) -> AssistOutput {
        Assist::step(self, input)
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
