//! horde-mjcf (under construction)
