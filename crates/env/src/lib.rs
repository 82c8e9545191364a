//! horde-env (under construction)
