//! horde-ppo (under construction)
