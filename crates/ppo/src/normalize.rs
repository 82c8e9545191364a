//! Observation and reward normalisation as CleanRL's `ppo_continuous_action`
//! wraps its envs (Gymnasium's `NormalizeObservation`, `NormalizeReward`,
//! then a clip to `[-10, 10]`): running mean and variance in `f64`, updated
//! batch by batch in env order, so the bits do not depend on the thread
//! count. The observation statistics are part of the policy (saved in
//! checkpoints, frozen at evaluation).

/// Running mean and variance of a vector quantity (Gymnasium's
/// `RunningMeanStd`: `mean = 0`, `var = 1`, `count = 1e-4` at the start,
/// merged batch by batch with the parallel-variance rule). Equality
/// compares the statistics (`mean`, `var`, `count`), not the scratch.
#[derive(Clone, Debug)]
pub struct RunningMeanStd {
    /// mean, per coordinate.
    pub mean: Vec<f64>,
    /// variance (population), per coordinate.
    pub var: Vec<f64>,
    /// number of samples merged (starts at 1e-4, as Gymnasium's).
    pub count: f64,
    batch_mean: Vec<f64>,
    batch_var: Vec<f64>,
}

/// Gymnasium's `epsilon` of the normalisers: `x / sqrt(var + EPSILON)`.
pub const EPSILON: f64 = 1e-8;
/// The start count of a [`RunningMeanStd`] (Gymnasium's `epsilon = 1e-4`).
pub const START_COUNT: f64 = 1e-4;

impl PartialEq for RunningMeanStd {
    fn eq(&self, other: &Self) -> bool {
        (&self.mean, &self.var, self.count) == (&other.mean, &other.var, other.count)
    }
}

impl RunningMeanStd {
    /// Zero mean, unit variance, count 1e-4, for `dim` coordinates.
    pub fn new(dim: usize) -> RunningMeanStd {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: START_COUNT,
            batch_mean: vec![0.0; dim],
            batch_var: vec![0.0; dim],
        }
    }

    /// A state read back (e.g. from a checkpoint); `None` when the sizes
    /// disagree or a value is not finite or the variance is negative.
    pub fn from_state(mean: Vec<f64>, var: Vec<f64>, count: f64) -> Option<RunningMeanStd> {
        let ok = mean.len() == var.len()
            && mean.iter().all(|m| m.is_finite())
            && var.iter().all(|v| v.is_finite() && *v >= 0.0)
            && count.is_finite()
            && count > 0.0;
        ok.then(|| {
            let dim = mean.len();
            RunningMeanStd {
                mean,
                var,
                count,
                batch_mean: vec![0.0; dim],
                batch_var: vec![0.0; dim],
            }
        })
    }

    /// The number of coordinates.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Merges the `rows` rows of `x` (`[rows * dim]`, row-major): the
    /// batch's mean and population variance, then Gymnasium's
    /// `update_mean_var_count_from_moments`.
    pub fn update(&mut self, x: &[f32], rows: usize) {
        let d = self.dim();
        debug_assert_eq!(x.len(), rows * d);
        if rows == 0 {
            return;
        }
        let n = rows as f64;
        self.batch_mean.fill(0.0);
        for row in x.chunks_exact(d) {
            for (m, &v) in self.batch_mean.iter_mut().zip(row) {
                *m += v as f64;
            }
        }
        self.batch_mean.iter_mut().for_each(|m| *m /= n);
        self.batch_var.fill(0.0);
        for row in x.chunks_exact(d) {
            for ((s, &v), m) in self.batch_var.iter_mut().zip(row).zip(&self.batch_mean) {
                let e = v as f64 - m;
                *s += e * e;
            }
        }
        self.batch_var.iter_mut().for_each(|s| *s /= n);
        let tot = self.count + n;
        for j in 0..d {
            let delta = self.batch_mean[j] - self.mean[j];
            let m2 = self.var[j] * self.count
                + self.batch_var[j] * n
                + delta * delta * self.count * n / tot;
            self.mean[j] += delta * n / tot;
            self.var[j] = m2 / tot;
        }
        self.count = tot;
    }

    /// `x = clip((x - mean) / sqrt(var + EPSILON), -clip, clip)` for every
    /// row of `x` (`[rows * dim]`).
    pub fn normalize(&self, x: &mut [f32], clip: f64) {
        let d = self.dim();
        for row in x.chunks_exact_mut(d) {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.var) {
                let z = (*v as f64 - m) / (s + EPSILON).sqrt();
                *v = z.clamp(-clip, clip) as f32;
            }
        }
    }
}

/// Reward scaling by the running discounted return's standard deviation
/// (Gymnasium's `NormalizeReward`, then a clip): per env
/// `ret = ret * gamma + reward`, zeroed after the episode ends (terminated
/// or truncated, as CleanRL's `gym` wrapper did), the returns of the batch
/// merged into a [`RunningMeanStd`], `reward / sqrt(var + EPSILON)`.
/// Equality compares the statistics and the returns, not the scratch.
#[derive(Clone, Debug)]
pub struct RewardScaler {
    /// statistics of the discounted returns.
    pub rms: RunningMeanStd,
    /// the running discounted return of each env.
    pub returns: Vec<f64>,
    ret_f32: Vec<f32>,
}

impl PartialEq for RewardScaler {
    fn eq(&self, other: &Self) -> bool {
        (&self.rms, &self.returns) == (&other.rms, &other.returns)
    }
}

impl RewardScaler {
    /// Zero returns for `num_envs` envs.
    pub fn new(num_envs: usize) -> RewardScaler {
        RewardScaler {
            rms: RunningMeanStd::new(1),
            returns: vec![0.0; num_envs],
            ret_f32: vec![0.0; num_envs],
        }
    }

    /// A state read back; `None` when the statistics are not valid.
    pub fn from_state(rms: RunningMeanStd, returns: Vec<f64>) -> Option<RewardScaler> {
        (rms.dim() == 1 && returns.iter().all(|r| r.is_finite())).then(|| RewardScaler {
            rms,
            ret_f32: vec![0.0; returns.len()],
            returns,
        })
    }

    /// Scales one step's rewards of all envs in place (`ended[i]`: env `i`'s
    /// episode ended at this step).
    pub fn scale(
        &mut self,
        rewards: &mut [f32],
        ended: impl Fn(usize) -> bool,
        gamma: f64,
        clip: f64,
    ) {
        for (i, (ret, &r)) in self.returns.iter_mut().zip(rewards.iter()).enumerate() {
            *ret = *ret * gamma + r as f64;
            self.ret_f32[i] = *ret as f32;
        }
        self.rms.update(&self.ret_f32, self.ret_f32.len());
        let s = (self.rms.var[0] + EPSILON).sqrt();
        for (i, r) in rewards.iter_mut().enumerate() {
            *r = (*r as f64 / s).clamp(-clip, clip) as f32;
            if ended(i) {
                self.returns[i] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Merging batch by batch gives the statistics of the whole sample
    /// (with Gymnasium's start count of 1e-4 at mean 0, variance 1).
    #[test]
    fn batch_merges_match_the_whole_sample() {
        let xs: Vec<f32> = (0..60)
            .map(|i| ((i * 37 % 11) as f32) * 0.5 - 2.0)
            .collect();
        let mut rms = RunningMeanStd::new(3);
        for chunk in xs.chunks(3 * 4) {
            rms.update(chunk, chunk.len() / 3);
        }
        for j in 0..3 {
            let col: Vec<f64> = xs.iter().skip(j).step_by(3).map(|&v| v as f64).collect();
            let n = col.len() as f64;
            let mean = col.iter().sum::<f64>() / n;
            let var = col.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
            // the start sample (count 1e-4, var 1) shifts the figures by ~1e-5
            assert!((rms.mean[j] - mean).abs() < 1e-4, "{} {mean}", rms.mean[j]);
            assert!((rms.var[j] - var).abs() < 1e-4, "{} {var}", rms.var[j]);
        }
        assert!((rms.count - (20.0 + START_COUNT)).abs() < 1e-12);
    }

    #[test]
    fn normalize_centres_scales_and_clips() {
        let rms = RunningMeanStd::from_state(vec![1.0, -2.0], vec![4.0, 0.0], 10.0).unwrap();
        let mut x = [3.0f32, -2.0, 1.0, 1.0];
        rms.normalize(&mut x, 10.0);
        assert!((x[0] - 1.0).abs() < 1e-6);
        assert_eq!(x[1], 0.0);
        assert_eq!(x[2], 0.0);
        assert_eq!(x[3], 10.0, "3 / sqrt(1e-8) is clipped");
        assert!(RunningMeanStd::from_state(vec![0.0], vec![-1.0], 1.0).is_none());
        assert!(RunningMeanStd::from_state(vec![f64::NAN], vec![1.0], 1.0).is_none());
    }

    /// The discounted return restarts after an episode ends, and the
    /// rewards are divided by the returns' running standard deviation.
    #[test]
    fn reward_scaler_follows_the_discounted_return() {
        let mut s = RewardScaler::new(2);
        let mut r = [1.0f32, 2.0];
        s.scale(&mut r, |i| i == 1, 0.5, 10.0);
        assert_eq!(s.returns, vec![1.0, 0.0]);
        let sd = (s.rms.var[0] + EPSILON).sqrt();
        assert!((r[0] as f64 - 1.0 / sd).abs() < 1e-6);
        let mut r = [1.0f32, 1.0];
        s.scale(&mut r, |_| false, 0.5, 10.0);
        assert_eq!(s.returns, vec![1.5, 1.0]);
    }
}
