//! `horde train --record`: feeds a [`horde_lab::recording::Recorder`] from the
//! training loop: per-iteration stats, and the qpos of every env per control
//! step for a few selected iterations and for the final deterministic eval.

use anyhow::{Context, Result};
use horde_env::BatchEnv;
use horde_lab::recording::{select_iterations, IterationStats, Recorder, RecordingError};
use horde_ppo::{IterTiming, IterationRecord, RunMetrics, Trainer};
use std::path::Path;

/// Training iterations that get a clip (spread over the run, first and last included).
const CLIPS: usize = 6;

/// The recorder of one training run.
pub struct TrainRecorder {
    rec: Recorder,
    selected: Vec<u32>,
    qpos: Vec<f32>,
    batch: usize,
    error: Option<RecordingError>,
}

impl TrainRecorder {
    /// A recorder for `trainer`'s task and config.
    pub fn new(trainer: &Trainer) -> TrainRecorder {
        let env = trainer.env();
        let cfg = serde_json::to_value(trainer.config()).unwrap_or_default();
        let mut rec = Recorder::new(env.task(), env.nq(), env.control_dt(), cfg);
        rec.set_solve_threshold(env.solve_threshold());
        let iters = trainer.config().num_iterations() as u32;
        TrainRecorder {
            rec,
            selected: select_iterations(iters, CLIPS)
                .iter()
                .map(|i| i + 1)
                .collect(),
            qpos: Vec::new(),
            batch: trainer.config().batch_size(),
            error: None,
        }
    }

    fn keep(&mut self, r: Result<(), RecordingError>) {
        if let (Err(e), None) = (r, &self.error) {
            self.error = Some(e);
        }
    }

    /// Whether iteration `it` (1-based) gets a clip.
    pub fn wants(&self, it: usize) -> bool {
        self.selected.contains(&(it as u32))
    }

    /// Opens the clip of iteration `it`, starting with the envs' current states.
    pub fn begin(&mut self, trainer: &Trainer, it: usize) {
        let env = trainer.env();
        let r = self
            .rec
            .begin_clip(&format!("iteration {it}"), it as u32, env.num_envs());
        self.keep(r);
        let none = vec![false; env.num_envs()];
        self.frame(env, &none);
    }

    /// Opens the clip of the final deterministic evaluation.
    pub fn begin_eval(&mut self, trainer: &Trainer) {
        let r = self.rec.begin_eval_clip(
            "deterministic eval",
            trainer.iteration as u32,
            trainer.config().eval_envs,
        );
        self.keep(r);
    }

    /// One frame: every env's qpos after a control step, with the envs that
    /// terminated in that step (their qpos is already the reset state).
    pub fn frame(&mut self, env: &dyn BatchEnv, terminated: &[bool]) {
        env.qpos_f32(&mut self.qpos);
        let r = self.rec.push_frame_with_terminated(&self.qpos, terminated);
        self.keep(r);
    }

    /// Closes the open clip.
    pub fn end(&mut self) {
        let r = self.rec.end_clip();
        self.keep(r);
    }

    /// Per-iteration statistics.
    pub fn iteration(&mut self, rec: &IterationRecord, t: &IterTiming) {
        let r = self.rec.push_iteration(IterationStats {
            iteration: rec.iteration as u32,
            env_steps: rec.env_steps,
            episode_return_mean: rec.episode_return,
            eval_return: None,
            env_steps_per_sec: self.batch as f64 / (t.rollout_s + t.update_s).max(1e-12),
            policy_loss: Some(rec.policy_loss),
            value_loss: Some(rec.value_loss),
            entropy: Some(rec.entropy),
            approx_kl: Some(rec.approx_kl),
        });
        self.keep(r);
    }

    /// Adds the eval result and writes the recording atomically.
    pub fn finish(mut self, metrics: &RunMetrics, path: &Path) -> Result<()> {
        let r = self
            .rec
            .set_eval(metrics.eval_return, metrics.eval_returns.len());
        self.keep(r);
        if let Some(e) = self.error {
            return Err(e).context("recording the run");
        }
        super::write_output(path, self.rec.finish().to_json().as_bytes())
    }
}
