//! `horde train --record`: feeds a [`horde_lab::recording::Recorder`] from the
//! training loop: per-iteration stats, and the body poses of the first envs
//! per control step for a few selected iterations and for the final
//! deterministic eval. The poses are MuJoCo's kinematics (`xpos`, `xquat`)
//! of each env's `qpos`, computed by the physics crate; the scene (geoms,
//! camera) comes from the task's compiled model.

use anyhow::{Context, Result};
use horde_env::BatchEnv;
use horde_lab::recording::{select_iterations, IterationStats, Recorder, RecordingError, POSE};
use horde_lab::scene::{scene, Poser};
use horde_ppo::{IterTiming, IterationRecord, RunMetrics, Trainer};
use std::path::Path;

/// Training iterations that get a clip (spread over the run, first and last included).
const CLIPS: usize = 6;
/// Most envs a clip holds (the page's grid shows up to 64).
const MAX_ENVS: usize = 64;
/// Pose values per frame a clip holds at most: the clip keeps
/// `FRAME_VALUES / (7 x bodies)` envs (64 cart-poles, 18 hoppers, 5 ants),
/// so a 1000-frame eval clip stays near 1 MiB.
const FRAME_VALUES: usize = 512;
/// Fewest frames of a training clip: one that starts at a selected
/// iteration goes on through the next iterations' rollouts until it has
/// this many (short Brax-style rollouts would otherwise give 20-frame clips).
const MIN_TRAIN_FRAMES: usize = 200;

/// How many of `num_envs` envs a clip of a model with `nbody` bodies
/// (the world included) keeps.
fn envs_kept(num_envs: usize, nbody: usize) -> usize {
    let per_env = POSE * (nbody - 1).max(1);
    num_envs.min(MAX_ENVS).min((FRAME_VALUES / per_env).max(1))
}

/// The recorder of one training run.
pub struct TrainRecorder {
    rec: Recorder,
    selected: Vec<u32>,
    train: Poser,
    eval: Poser,
    qpos: Vec<f32>,
    poses: Vec<f32>,
    /// The open training clip: its first and last iteration, its frames so far.
    open: Option<(usize, usize, usize)>,
    batch: usize,
    error: Option<RecordingError>,
}

impl TrainRecorder {
    /// A recorder for `trainer`'s task and config.
    pub fn new(trainer: &Trainer) -> Result<TrainRecorder> {
        let env = trainer.env();
        let m = env.model();
        let cfg = serde_json::to_value(trainer.config()).unwrap_or_default();
        let mut rec = Recorder::new(env.task(), scene(m)?, env.control_dt(), cfg)?;
        rec.set_solve_threshold(env.solve_threshold());
        let iters = trainer.config().num_iterations() as u32;
        Ok(TrainRecorder {
            rec,
            selected: select_iterations(iters, CLIPS)
                .iter()
                .map(|i| i + 1)
                .collect(),
            train: Poser::new(m, envs_kept(env.num_envs(), m.nbody))?,
            eval: Poser::new(m, envs_kept(trainer.config().eval_envs, m.nbody))?,
            qpos: Vec::new(),
            poses: Vec::new(),
            open: None,
            batch: trainer.config().batch_size(),
            error: None,
        })
    }

    fn keep(&mut self, r: Result<(), RecordingError>) {
        if let (Err(e), None) = (r, &self.error) {
            self.error = Some(e);
        }
    }

    /// Whether iteration `it` (1-based) is recorded: a selected one, or one
    /// that continues a training clip still short of its frames.
    pub fn wants(&self, it: usize) -> bool {
        self.open.is_some() || self.selected.contains(&(it as u32))
    }

    /// Before iteration `it`'s rollout: opens its clip, starting with the
    /// envs' current states, unless a clip is still open (it goes on).
    pub fn begin(&mut self, trainer: &Trainer, it: usize) {
        if self.open.is_some() {
            return;
        }
        let n = self.train.worlds();
        let r = self
            .rec
            .begin_clip(&format!("iteration {it}"), it as u32, n);
        self.keep(r);
        self.open = Some((it, it, 0));
        let none = vec![false; n];
        self.frame(trainer.env(), &none);
    }

    /// Opens the clip of the final deterministic evaluation (closing a
    /// training clip still open).
    pub fn begin_eval(&mut self, trainer: &Trainer) {
        self.close();
        let r = self.rec.begin_eval_clip(
            "deterministic eval",
            trainer.iteration as u32,
            self.eval.worlds(),
        );
        self.keep(r);
    }

    /// One frame: the recorded envs' poses after a control step, with the
    /// envs that terminated in that step (their state is already the reset
    /// state). Every rank calls it: reading the envs' `qpos` is collective.
    pub fn frame(&mut self, env: &dyn BatchEnv, terminated: &[bool]) {
        env.qpos_f32(&mut self.qpos);
        let poser = match self.open {
            Some((_, _, ref mut frames)) => {
                *frames += 1;
                &mut self.train
            }
            None => &mut self.eval,
        };
        let n = poser.worlds();
        poser.poses(&self.qpos, &mut self.poses);
        let r = self
            .rec
            .push_frame_with_terminated(&self.poses, &terminated[..n]);
        self.keep(r);
    }

    /// After iteration `it`'s rollout: closes the training clip once it has
    /// [`MIN_TRAIN_FRAMES`] frames.
    pub fn end(&mut self, it: usize) {
        if let Some((_, last, frames)) = &mut self.open {
            *last = it;
            if *frames >= MIN_TRAIN_FRAMES {
                self.close();
            }
        }
    }

    /// Closes the eval clip.
    pub fn end_eval(&mut self) {
        self.close();
    }

    /// Closes the open clip; a training clip that spans several iterations
    /// is labelled with them.
    fn close(&mut self) {
        if let Some((first, last, _)) = self.open.take() {
            if last > first {
                self.rec
                    .set_open_label(&format!("iterations {first}-{last}"));
            }
        }
        if self.rec.clip_open() {
            let r = self.rec.end_clip();
            self.keep(r);
        }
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
