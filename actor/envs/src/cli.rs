//! The environment flags of the binaries (`--env ID`, or ENV_ID positionals), as clap
//! arguments whose values must be one of [`registry::ENV_IDS`] (so `--help` lists them).

use clap::builder::PossibleValuesParser;
use clap::Args;

use crate::registry;

/// A value parser that accepts the ids [`registry::make`] knows.
pub fn env_id() -> PossibleValuesParser {
    PossibleValuesParser::new(registry::ENV_IDS)
}

/// `--env ID`: the environment a run trains or records on.
#[derive(Args, Clone, Debug)]
pub struct EnvArg {
    /// The environment (Gymnasium id, with Gymnasium's default arguments)
    #[arg(long, value_name = "ID", value_parser = env_id())]
    pub env: String,
}
