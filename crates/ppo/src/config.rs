//! PPO hyperparameters, CleanRL's names, with validation separated from
//! construction: [`PpoConfig::validate`] rejects an impossible config before
//! any work starts, naming the parameter.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Errors in a PPO configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A parameter has an impossible value.
    #[error("invalid config: {param} = {value}: {reason}")]
    Invalid {
        /// the parameter's name, as in the TOML file and the `--flag`
        param: &'static str,
        /// its value, as written
        value: String,
        /// why it cannot be used
        reason: String,
    },
    /// The config file cannot be read.
    #[error("cannot read config file {path}: {cause}")]
    Read {
        /// the file
        path: String,
        /// the I/O error
        cause: std::io::Error,
    },
    /// The config file is not valid TOML for a [`PpoConfig`].
    #[error("config file {path}: {message}")]
    Parse {
        /// the file
        path: String,
        /// the parser's message (it names the key and the line)
        message: String,
    },
}

/// The physics precision an environment runs in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PrecisionName {
    /// 32-bit floats in SIMD lanes (the fastest).
    F32,
    /// 64-bit floats.
    F64,
}

/// Every PPO hyperparameter: the one source of the TOML keys (serde), the
/// `--kebab-case` flags of `horde train` and the experiments (clap: each
/// field's doc comment is its help, its default is [`PpoConfig::default`]'s),
/// and the config written into every JSON report. Field names are CleanRL's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// The task to train.
    #[arg(long, default_value_t = PpoConfig::default().task)]
    pub task: String,
    /// The task's parameters by name (Gymnasium's keyword arguments, e.g.
    /// `reset_noise_scale`), the others at the task's defaults: a TOML
    /// table `[task_params]`, the flag `--task-param NAME=VALUE`.
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    #[arg(skip)]
    pub task_params: horde_env::TaskParams,
    /// Root of every random key.
    #[arg(long, default_value_t = PpoConfig::default().seed)]
    pub seed: u64,
    /// Parallel environments.
    #[arg(long, default_value_t = PpoConfig::default().num_envs)]
    pub num_envs: usize,
    /// Rollout length per iteration, per env.
    #[arg(long, default_value_t = PpoConfig::default().num_steps)]
    pub num_steps: usize,
    /// Env-step budget; iterations = total_steps / (num_envs * num_steps).
    #[arg(long, default_value_t = PpoConfig::default().total_steps)]
    pub total_steps: usize,
    /// Adam step size (`lr` is an alias).
    #[serde(alias = "lr")]
    #[arg(long, visible_alias = "lr", default_value_t = PpoConfig::default().learning_rate)]
    pub learning_rate: f64,
    /// Discount.
    #[arg(long, default_value_t = PpoConfig::default().gamma)]
    pub gamma: f64,
    /// GAE lambda.
    #[arg(long, default_value_t = PpoConfig::default().gae_lambda)]
    pub gae_lambda: f64,
    /// Minibatches per epoch.
    #[arg(long, default_value_t = PpoConfig::default().num_minibatches)]
    pub num_minibatches: usize,
    /// Passes over the batch per iteration.
    #[arg(long, default_value_t = PpoConfig::default().update_epochs)]
    pub update_epochs: usize,
    /// Surrogate and value clipping range.
    #[arg(long, default_value_t = PpoConfig::default().clip_coef)]
    pub clip_coef: f64,
    /// Entropy bonus coefficient.
    #[arg(long, default_value_t = PpoConfig::default().ent_coef)]
    pub ent_coef: f64,
    /// Value loss coefficient.
    #[arg(long, default_value_t = PpoConfig::default().vf_coef)]
    pub vf_coef: f64,
    /// Global gradient-norm clip.
    #[arg(long, default_value_t = PpoConfig::default().max_grad_norm)]
    pub max_grad_norm: f64,
    /// Decay the learning rate linearly to 0 over the run, `lr * (1 -
    /// (iteration - 1) / num_iterations)` as CleanRL (`--anneal-lr` or
    /// `--anneal-lr false`).
    #[arg(long, default_value_t = PpoConfig::default().anneal_lr, num_args = 0..=1,
          default_missing_value = "true", action = clap::ArgAction::Set)]
    pub anneal_lr: bool,
    /// Normalise observations by their running mean and variance
    /// (Gymnasium's `NormalizeObservation`; part of the policy: saved in
    /// checkpoints, frozen at eval) and clip them to `[-clip_obs,
    /// clip_obs]`.
    #[arg(long, default_value_t = PpoConfig::default().norm_obs, num_args = 0..=1,
          default_missing_value = "true", action = clap::ArgAction::Set)]
    pub norm_obs: bool,
    /// Bound of the normalised observations.
    #[arg(long, default_value_t = PpoConfig::default().clip_obs)]
    pub clip_obs: f64,
    /// Divide rewards by the running std of the discounted return
    /// (Gymnasium's `NormalizeReward`) and clip them to `[-clip_reward,
    /// clip_reward]`; the reported returns stay the task's.
    #[arg(long, default_value_t = PpoConfig::default().norm_reward, num_args = 0..=1,
          default_missing_value = "true", action = clap::ArgAction::Set)]
    pub norm_reward: bool,
    /// Bound of the scaled rewards.
    #[arg(long, default_value_t = PpoConfig::default().clip_reward)]
    pub clip_reward: f64,
    /// Split each minibatch's gradient into this many shards (contiguous
    /// row ranges) whose gradients are added in shard order. 1 (the
    /// default) changes nothing. In a data-parallel run (`mpirun -np K`)
    /// rank `r` computes the shards `s` with `s % K == r`, so K shards
    /// split the update's work over K ranks; a run gives the same bits for
    /// any number of ranks, one process included, as long as this value is
    /// the same.
    #[arg(long, default_value_t = PpoConfig::default().grad_shards)]
    pub grad_shards: usize,
    /// Width of the two hidden layers of actor and critic.
    #[arg(long, default_value_t = PpoConfig::default().hidden)]
    pub hidden: usize,
    /// Fresh envs for the deterministic evaluation.
    #[arg(long, default_value_t = PpoConfig::default().eval_envs)]
    pub eval_envs: usize,
    /// Control steps of the deterministic evaluation; 0: the task's episode
    /// limit (500 for cartpole, 1000 for inverted_pendulum).
    #[arg(long, default_value_t = PpoConfig::default().eval_steps)]
    pub eval_steps: usize,
    /// Physics precision.
    #[arg(long, value_enum, default_value_t = PpoConfig::default().precision)]
    pub precision: PrecisionName,
}

// region: defaults
impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            task: "cartpole".into(),
            task_params: Default::default(),
            seed: 0,
            num_envs: 64,
            num_steps: 128,
            total_steps: 300_000,
            learning_rate: 3e-4,
            gamma: 0.99,
            gae_lambda: 0.95,
            num_minibatches: 4,
            update_epochs: 4,
            clip_coef: 0.2,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            anneal_lr: false,
            norm_obs: false,
            clip_obs: 10.0,
            norm_reward: false,
            clip_reward: 10.0,
            grad_shards: 1,
            hidden: 64,
            eval_envs: 64,
            eval_steps: 0,
            precision: PrecisionName::F32,
        }
    }
}
// endregion

/// A TOML value as JSON, with TOML's `inf`, `-inf` and `nan` (which JSON
/// cannot hold) as the strings `"inf"`, `"-inf"`, `"nan"`: what the task
/// parameters' interval bounds accept (`healthy_z_range = [0.7, inf]`).
fn toml_to_json(v: toml::Value) -> serde_json::Value {
    use serde_json::Value as J;
    match v {
        toml::Value::String(s) => J::String(s),
        toml::Value::Integer(i) => J::from(i),
        toml::Value::Float(x) if x.is_finite() => J::from(x),
        toml::Value::Float(x) => J::String(
            if x.is_nan() {
                "nan"
            } else if x > 0.0 {
                "inf"
            } else {
                "-inf"
            }
            .into(),
        ),
        toml::Value::Boolean(b) => J::Bool(b),
        toml::Value::Datetime(d) => J::String(d.to_string()),
        toml::Value::Array(a) => J::Array(a.into_iter().map(toml_to_json).collect()),
        toml::Value::Table(t) => {
            J::Object(t.into_iter().map(|(k, v)| (k, toml_to_json(v))).collect())
        }
    }
}

impl PpoConfig {
    /// Reads a TOML file (every key optional; unknown keys are errors).
    pub fn from_toml_file(path: &Path) -> Result<PpoConfig, ConfigError> {
        PpoConfig::default().overlay_toml_file(path)
    }

    /// This config with the keys of a TOML file set on top of it (every key
    /// optional; unknown keys are errors).
    pub fn overlay_toml_file(&self, path: &Path) -> Result<PpoConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: path.display().to_string(),
            cause,
        })?;
        let parse = |message: String| ConfigError::Parse {
            path: path.display().to_string(),
            message: message.trim_end().to_string(),
        };
        // Parsed once as a config (for its messages: key, line, type), then
        // as a table whose keys replace this config's.
        toml::from_str::<PpoConfig>(&text).map_err(|e| parse(e.to_string()))?;
        let file: toml::Table = toml::from_str(&text).map_err(|e| parse(e.to_string()))?;
        let mut base = serde_json::to_value(self).map_err(|e| parse(e.to_string()))?;
        let obj = base
            .as_object_mut()
            .ok_or_else(|| parse("config is not a table".into()))?;
        for (k, v) in file {
            // `lr` is an alias of learning_rate
            let k = if k == "lr" {
                "learning_rate".to_string()
            } else {
                k
            };
            obj.insert(k, toml_to_json(v));
        }
        serde_json::from_value(base).map_err(|e| parse(e.to_string()))
    }

    /// The fields of `self` that differ from `other`: (key, self's value,
    /// other's value), in declaration order.
    pub fn differences(&self, other: &PpoConfig) -> Vec<(String, String, String)> {
        let (a, b) = (
            serde_json::to_value(self).unwrap_or_default(),
            serde_json::to_value(other).unwrap_or_default(),
        );
        let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else {
            return Vec::new();
        };
        a.iter()
            .filter(|(k, v)| b.get(*k) != Some(*v))
            .map(|(k, v)| {
                let show = |v: &serde_json::Value| match v {
                    serde_json::Value::String(s) => s.clone(),
                    v => v.to_string(),
                };
                (k.clone(), show(v), b.get(k).map(show).unwrap_or_default())
            })
            .collect()
    }

    /// batch_size = num_envs * num_steps.
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.num_steps
    }

    /// Refuses a config that cannot be split over `ranks` processes: each
    /// rank steps a block of the `num_envs` training envs and of the
    /// `eval_envs` evaluation envs, so both need at least one env per rank.
    pub fn validate_ranks(&self, ranks: usize) -> Result<(), ConfigError> {
        for (param, v) in [("num_envs", self.num_envs), ("eval_envs", self.eval_envs)] {
            if v < ranks {
                return Err(ConfigError::Invalid {
                    param,
                    value: v.to_string(),
                    reason: format!(
                        "cannot be split over {ranks} ranks (every rank steps at least one env)"
                    ),
                });
            }
        }
        Ok(())
    }

    /// minibatch_size = batch_size / num_minibatches.
    pub fn minibatch_size(&self) -> usize {
        self.batch_size() / self.num_minibatches
    }

    /// num_iterations = total_steps / batch_size (rounded down, as CleanRL).
    pub fn num_iterations(&self) -> usize {
        self.total_steps / self.batch_size()
    }

    /// Checks every parameter; the first impossible one is reported by name.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn bad(param: &'static str, value: impl ToString, reason: &str) -> ConfigError {
            ConfigError::Invalid {
                param,
                value: value.to_string(),
                reason: reason.to_string(),
            }
        }
        let positive = [
            ("num_envs", self.num_envs),
            ("num_steps", self.num_steps),
            ("total_steps", self.total_steps),
            ("num_minibatches", self.num_minibatches),
            ("update_epochs", self.update_epochs),
            ("hidden", self.hidden),
            ("eval_envs", self.eval_envs),
            ("grad_shards", self.grad_shards),
        ];
        for (param, v) in positive {
            if v == 0 {
                return Err(bad(param, v, "must be at least 1"));
            }
        }
        if self.num_envs.checked_mul(self.num_steps).is_none() {
            return Err(bad(
                "num_steps",
                self.num_steps,
                "num_envs * num_steps overflows",
            ));
        }
        if !self.batch_size().is_multiple_of(self.num_minibatches) {
            return Err(bad(
                "num_minibatches",
                self.num_minibatches,
                &format!(
                    "must divide the batch size num_envs * num_steps = {} * {} = {}",
                    self.num_envs,
                    self.num_steps,
                    self.batch_size()
                ),
            ));
        }
        if self.grad_shards > self.minibatch_size() {
            return Err(bad(
                "grad_shards",
                self.grad_shards,
                &format!(
                    "is more than the {} rows of a minibatch (num_envs * num_steps / num_minibatches)",
                    self.minibatch_size()
                ),
            ));
        }
        if self.total_steps < self.batch_size() {
            return Err(bad(
                "total_steps",
                self.total_steps,
                &format!(
                    "is smaller than one iteration's batch num_envs * num_steps = {}",
                    self.batch_size()
                ),
            ));
        }
        let finite_positive = [
            ("learning_rate", self.learning_rate),
            ("max_grad_norm", self.max_grad_norm),
            ("clip_coef", self.clip_coef),
            ("clip_obs", self.clip_obs),
            ("clip_reward", self.clip_reward),
        ];
        for (param, v) in finite_positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(param, v, "must be a finite number > 0"));
            }
        }
        let unit = [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)];
        for (param, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(param, v, "must be in [0, 1]"));
            }
        }
        let nonneg = [("ent_coef", self.ent_coef), ("vf_coef", self.vf_coef)];
        for (param, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(param, v, "must be a finite number >= 0"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_give_36_iterations() {
        let c = PpoConfig::default();
        c.validate().unwrap();
        assert_eq!(c.batch_size(), 8192);
        assert_eq!(c.minibatch_size(), 2048);
        assert_eq!(c.num_iterations(), 36);
    }

    #[test]
    fn rejects_impossible_configs_by_name() {
        let cases: Vec<(PpoConfig, &str)> = vec![
            (
                PpoConfig {
                    num_envs: 0,
                    ..Default::default()
                },
                "num_envs",
            ),
            (
                PpoConfig {
                    num_minibatches: 3,
                    ..Default::default()
                },
                "num_minibatches",
            ),
            (
                PpoConfig {
                    num_minibatches: 0,
                    ..Default::default()
                },
                "num_minibatches",
            ),
            (
                PpoConfig {
                    total_steps: 100,
                    ..Default::default()
                },
                "total_steps",
            ),
            (
                PpoConfig {
                    learning_rate: -1.0,
                    ..Default::default()
                },
                "learning_rate",
            ),
            (
                PpoConfig {
                    learning_rate: f64::NAN,
                    ..Default::default()
                },
                "learning_rate",
            ),
            (
                PpoConfig {
                    gamma: 1.5,
                    ..Default::default()
                },
                "gamma",
            ),
            (
                PpoConfig {
                    update_epochs: 0,
                    ..Default::default()
                },
                "update_epochs",
            ),
        ];
        for (c, name) in cases {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
    }

    #[test]
    fn toml_round_trip_and_unknown_keys() {
        let dir = std::env::temp_dir().join(format!("horde-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.toml");
        std::fs::write(&p, "num_envs = 16\nlearning_rate = 1e-3\n").unwrap();
        let c = PpoConfig::from_toml_file(&p).unwrap();
        assert_eq!(c.num_envs, 16);
        assert_eq!(c.learning_rate, 1e-3);
        assert_eq!(c.num_steps, 128);
        std::fs::write(&p, "num_envz = 16\n").unwrap();
        let e = PpoConfig::from_toml_file(&p).unwrap_err().to_string();
        assert!(e.contains("num_envz"), "{e}");
        let e = PpoConfig::from_toml_file(&dir.join("missing.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.toml"), "{e}");
        // Shown through anyhow's chain, the OS error appears once.
        let chain = format!(
            "{:#}",
            anyhow::Error::from(PpoConfig::from_toml_file(&dir.join("missing.toml")).unwrap_err())
        );
        assert_eq!(chain.matches("os error").count(), 1, "{chain}");
        // Overlaying keeps what the file does not set.
        std::fs::write(&p, "lr = 0.01\n").unwrap();
        let base = PpoConfig {
            num_envs: 8,
            ..PpoConfig::default()
        };
        let c = base.overlay_toml_file(&p).unwrap();
        assert_eq!((c.num_envs, c.learning_rate), (8, 0.01));
        // TOML's inf in a task parameter reaches the task as "inf" (JSON has
        // no infinity)
        std::fs::write(&p, "[task_params]\nhealthy_z_range = [0.7, inf]\n").unwrap();
        let t = base.overlay_toml_file(&p).unwrap();
        assert_eq!(
            t.task_params["healthy_z_range"],
            serde_json::json!([0.7, "inf"])
        );
        let d = c.differences(&base);
        assert_eq!(
            d,
            vec![("learning_rate".into(), "0.01".into(), "0.0003".into())]
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
