//! The registered tasks. Adding a task: a file here with a unit struct
//! implementing [`crate::Task`], and one line in the `registry!` call below.

pub mod cartpole;

use crate::{BatchEnv, EnvConfig, EnvError, Precision, Task, VecEnv};
use horde_physics::{F32x16, F64x8};

macro_rules! registry {
    ($($task:ty),* $(,)?) => {
        /// Names of the registered tasks, in registry order.
        pub(crate) const NAMES: &[&str] = &[$(<$task as Task>::NAME),*];

        /// Builds the registered task named `name`.
        pub(crate) fn make(name: &str, cfg: &EnvConfig) -> Result<Box<dyn BatchEnv>, EnvError> {
            $(
                if name == <$task as Task>::NAME {
                    return Ok(match cfg.precision {
                        Precision::F32 => Box::new(VecEnv::<$task, F32x16>::new(cfg.num_envs)?),
                        Precision::F64 => Box::new(VecEnv::<$task, F64x8>::new(cfg.num_envs)?),
                    });
                }
            )*
            Err(EnvError::UnknownTask(name.to_string()))
        }
    };
}

// region: registry
registry!(cartpole::Cartpole);
// endregion
