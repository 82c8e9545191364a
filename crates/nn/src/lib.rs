//! horde-nn (under construction)
