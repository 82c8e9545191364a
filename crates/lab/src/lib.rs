//! horde-lab (under construction)
