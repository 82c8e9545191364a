//! The deterministic policy of a run or a checkpoint on its own: the actor
//! (its mean; `log_std` is kept for callers that sample) and, with
//! `norm_obs`, the frozen observation statistics, which are part of the
//! policy. [`Policy::act`] is exactly what the deterministic evaluation
//! (`horde eval`) feeds the envs: raw observations normalised by the frozen
//! statistics, then the actor in fixed row chunks (the same bits whatever
//! the thread count).

use crate::net::{forward_chunks, INFER_CHUNK};
use crate::normalize::RunningMeanStd;
use crate::train::{TrainError, Trainer};
use crate::PpoConfig;
use horde_nn::{Mlp, NnError, Workspace};
use std::path::Path;

/// A policy taken out of a [`Trainer`] or a checkpoint.
pub struct Policy {
    /// The run's config (task, sizes, `norm_obs`, `clip_obs`).
    pub config: PpoConfig,
    /// The policy mean network.
    pub actor: Mlp,
    /// The state-independent log standard deviation `[act_dim]`.
    pub log_std: Vec<f32>,
    /// The observation statistics (used only with `config.norm_obs`).
    pub obs_rms: RunningMeanStd,
    ws: Vec<Workspace>,
    scratch: Vec<f32>,
}

impl Policy {
    /// The current policy of `trainer`.
    pub fn from_trainer(trainer: &Trainer) -> Policy {
        Policy {
            config: trainer.config().clone(),
            actor: trainer.net.actor.clone(),
            log_std: trainer.net.log_std.clone(),
            obs_rms: trainer.obs_rms.clone(),
            ws: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The policy of a checkpoint written by `horde train --save` (checked
    /// as `--resume` checks it: checksum, shapes, finite weights).
    pub fn load(path: &Path) -> Result<Policy, TrainError> {
        Ok(Policy::from_trainer(&crate::checkpoint::load(path, None)?))
    }

    /// Observation size.
    pub fn obs_dim(&self) -> usize {
        self.actor.n_in()
    }

    /// Action size.
    pub fn act_dim(&self) -> usize {
        self.actor.n_out()
    }

    /// The deterministic actions `[rows * act_dim]` (the policy mean) for
    /// the raw observations `obs` `[rows * obs_dim]`. Allocates only for
    /// more rows than any call before.
    pub fn act(&mut self, obs: &[f32], rows: usize, out: &mut [f32]) -> Result<(), NnError> {
        let od = self.obs_dim();
        for (what, expected, got) in [
            ("observations (rows * obs_dim)", rows * od, obs.len()),
            ("actions (rows * act_dim)", rows * self.act_dim(), out.len()),
        ] {
            if expected != got {
                return Err(NnError::Length {
                    what,
                    expected,
                    got,
                });
            }
        }
        let chunks = rows.div_ceil(INFER_CHUNK).max(1);
        while self.ws.len() < chunks {
            self.ws.push(Workspace::for_mlp(&self.actor));
        }
        self.scratch.clear();
        self.scratch.extend_from_slice(obs);
        if self.config.norm_obs {
            self.obs_rms
                .normalize(&mut self.scratch, self.config.clip_obs);
        }
        forward_chunks(&self.actor, &mut self.ws, &self.scratch, rows, out)
    }
}
