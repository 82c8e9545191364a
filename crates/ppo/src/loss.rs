//! The PPO loss on one minibatch and its gradient with respect to the network
//! outputs (the Gaussian mean, the value, and the state-independent log-std):
//! clipped surrogate with per-minibatch advantage normalisation, clipped value
//! loss, entropy bonus. The networks' backward passes take it from there.

/// ln(2 pi) / 2.
const HALF_LN_2PI: f32 = 0.918_938_5;

/// The coefficients of the loss.
#[derive(Clone, Copy, Debug)]
pub struct LossCoefs {
    /// clip_coef: surrogate ratio and value clipping range.
    pub clip_coef: f32,
    /// ent_coef: entropy bonus coefficient.
    pub ent_coef: f32,
    /// vf_coef: value loss coefficient.
    pub vf_coef: f32,
}

/// One minibatch, gathered: `b` rows.
pub struct LossInput<'a> {
    /// act_dim.
    pub act_dim: usize,
    /// actor output: the Gaussian mean, `[b * act_dim]`.
    pub mean: &'a [f32],
    /// log_std, `[act_dim]`.
    pub log_std: &'a [f32],
    /// critic output: the value, `[b]`.
    pub value: &'a [f32],
    /// sampled actions (unclipped), `[b * act_dim]`.
    pub actions: &'a [f32],
    /// log-probabilities of the actions under the rollout policy, `[b]`.
    pub old_logprob: &'a [f32],
    /// GAE advantages (normalised here, per minibatch), `[b]`.
    pub advantages: &'a [f32],
    /// returns = advantages + old values, `[b]`.
    pub returns: &'a [f32],
    /// values from the rollout, `[b]`.
    pub old_values: &'a [f32],
}

/// Scalar results of one minibatch (CleanRL's logged quantities).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossStats {
    /// total loss = pg_loss - ent_coef * entropy + vf_coef * v_loss.
    pub loss: f32,
    /// clipped surrogate loss.
    pub pg_loss: f32,
    /// clipped value loss (with the 1/2).
    pub v_loss: f32,
    /// mean entropy of the policy.
    pub entropy: f32,
    /// approx_kl = mean((ratio - 1) - log ratio).
    pub approx_kl: f32,
    /// fraction of rows whose ratio was outside [1 - clip, 1 + clip].
    pub clipfrac: f32,
}

/// Gradients of the loss with respect to the network outputs.
pub struct LossGrads<'a> {
    /// dL/dmean, `[b * act_dim]`.
    pub d_mean: &'a mut [f32],
    /// dL/dvalue, `[b]`.
    pub d_value: &'a mut [f32],
    /// dL/dlog_std, `[act_dim]` (overwritten).
    pub d_log_std: &'a mut [f32],
}

/// Gaussian log-density of `a` under N(mean, exp(log_std)^2), summed over dims.
#[inline]
pub fn gaussian_logprob(a: &[f32], mean: &[f32], log_std: &[f32]) -> f32 {
    let mut lp = 0.0;
    for j in 0..a.len() {
        let z = (a[j] - mean[j]) * (-log_std[j]).exp();
        lp += -0.5 * z * z - log_std[j] - HALF_LN_2PI;
    }
    lp
}

/// Entropy of the diagonal Gaussian, summed over dims.
pub fn gaussian_entropy(log_std: &[f32]) -> f32 {
    log_std.iter().map(|&s| s + 0.5 + HALF_LN_2PI).sum()
}

/// Statistics of the policy half of the loss.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolicyStats {
    /// clipped surrogate loss.
    pub pg_loss: f32,
    /// mean entropy of the policy.
    pub entropy: f32,
    /// approx_kl = mean((ratio - 1) - log ratio).
    pub approx_kl: f32,
    /// fraction of rows whose ratio was outside [1 - clip, 1 + clip].
    pub clipfrac: f32,
}

/// The running sums of [`PolicyLoss`] over some rows of a minibatch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolicySums {
    /// sum of the rows' clipped surrogate terms.
    pub pg_sum: f64,
    /// sum of the rows' `(ratio - 1) - log ratio`.
    pub kl_sum: f64,
    /// rows whose ratio was outside the clip range.
    pub clipped: usize,
}

impl PolicySums {
    /// Adds the sums of the rows that follow (in row order).
    pub fn add(&mut self, later: PolicySums) {
        self.pg_sum += later.pg_sum;
        self.kl_sum += later.kl_sum;
        self.clipped += later.clipped;
    }
}

/// The policy half of the loss, accumulated block by block of rows (so the
/// network's fused training pass can feed it one block of outputs at a time):
/// advantage normalisation uses the minibatch's raw advantages only, so it is
/// computed up front; every row's gradient then depends on that row alone.
pub struct PolicyLoss<'a> {
    inp: &'a LossInput<'a>,
    c: LossCoefs,
    mean_adv: f32,
    inv_std: f32,
    /// exp(-2 log_std), `[act_dim]`
    inv_s2: Vec<f32>,
    inv_b: f32,
    pg_sum: f64,
    kl_sum: f64,
    clipped: usize,
}

impl<'a> PolicyLoss<'a> {
    /// Normalises the advantages of `inp` (population std, as `jnp.std`).
    /// Reads `log_std`, `actions`, `old_logprob` and `advantages` of `inp`
    /// (its `mean` is not read: rows come through [`PolicyLoss::rows`]).
    pub fn new(inp: &'a LossInput<'a>, c: LossCoefs) -> PolicyLoss<'a> {
        let b = inp.advantages.len();
        let mut sum = 0.0f64;
        for &a in inp.advantages {
            sum += a as f64;
        }
        let mean_adv = (sum / b as f64) as f32;
        let mut var = 0.0f64;
        for &a in inp.advantages {
            let d = (a - mean_adv) as f64;
            var += d * d;
        }
        let inv_std = 1.0 / (((var / b as f64) as f32).sqrt() + 1e-8);
        let inv_s2 = inp.log_std[..inp.act_dim]
            .iter()
            .map(|&l| (-2.0 * l).exp())
            .collect();
        PolicyLoss {
            inp,
            c,
            mean_adv,
            inv_std,
            inv_s2,
            inv_b: 1.0 / b as f32,
            pg_sum: 0.0,
            kl_sum: 0.0,
            clipped: 0,
        }
    }

    // region: policy-rows
    /// Rows `row0..row0 + rows` with their policy means `mean`
    /// (`[rows * act_dim]`): writes dL/dmean for them into `d_mean` and adds
    /// their dL/dlog_std into `d_log_std`. Call in row order.
    #[allow(clippy::needless_range_loop)] // act-dim index into several arrays
    pub fn rows(&mut self, row0: usize, mean: &[f32], d_mean: &mut [f32], d_log_std: &mut [f32]) {
        let inp = self.inp;
        let ad = inp.act_dim;
        let (lo, hi) = (1.0 - self.c.clip_coef, 1.0 + self.c.clip_coef);
        for r in 0..mean.len() / ad {
            let i = row0 + r;
            let a = &inp.actions[i * ad..(i + 1) * ad];
            let m = &mean[r * ad..(r + 1) * ad];
            let logratio = gaussian_logprob(a, m, inp.log_std) - inp.old_logprob[i];
            let ratio = logratio.exp();
            let adv = (inp.advantages[i] - self.mean_adv) * self.inv_std;
            let unclipped = -adv * ratio;
            let clipped_term = -adv * ratio.clamp(lo, hi);
            self.pg_sum += unclipped.max(clipped_term) as f64;
            self.kl_sum += ((ratio - 1.0) - logratio) as f64;
            if (ratio - 1.0).abs() > self.c.clip_coef {
                self.clipped += 1;
            }
            // d pg_i / d ratio: the unclipped branch is active when it is the
            // max (ties happen only inside the clip range, where both slopes agree).
            let d_ratio = if unclipped >= clipped_term {
                -adv * self.inv_b
            } else {
                0.0
            };
            let d_logp = d_ratio * ratio;
            for j in 0..ad {
                let diff = a[j] - m[j];
                d_mean[r * ad + j] = d_logp * diff * self.inv_s2[j];
                d_log_std[j] += d_logp * (diff * diff * self.inv_s2[j] - 1.0);
            }
        }
    }
    // endregion

    /// The sums over the rows seen since the last call (or since
    /// [`PolicyLoss::new`]), which start again from zero: one gradient
    /// shard's part of the minibatch (see [`crate::net::GradShards`]).
    pub fn take_sums(&mut self) -> PolicySums {
        let s = PolicySums {
            pg_sum: self.pg_sum,
            kl_sum: self.kl_sum,
            clipped: self.clipped,
        };
        (self.pg_sum, self.kl_sum, self.clipped) = (0.0, 0.0, 0);
        s
    }

    /// The statistics, once every row went through [`PolicyLoss::rows`];
    /// adds the entropy bonus's gradient to `d_log_std`.
    pub fn finish(self, d_log_std: &mut [f32]) -> PolicyStats {
        let sums = PolicySums {
            pg_sum: self.pg_sum,
            kl_sum: self.kl_sum,
            clipped: self.clipped,
        };
        let b = self.inp.advantages.len();
        policy_stats(sums, b, self.inp.log_std, self.c, d_log_std)
    }
}

/// [`PolicyLoss::finish`] from the sums over all `b` rows of a minibatch
/// (the shards' sums added in shard order, see [`crate::net::GradShards`]):
/// the statistics, and the entropy bonus's gradient added to `d_log_std`.
pub fn policy_stats(
    sums: PolicySums,
    b: usize,
    log_std: &[f32],
    c: LossCoefs,
    d_log_std: &mut [f32],
) -> PolicyStats {
    for d in d_log_std.iter_mut() {
        *d -= c.ent_coef; // d(-ent_coef * entropy) / d log_std
    }
    let bf = b as f64;
    PolicyStats {
        pg_loss: (sums.pg_sum / bf) as f32,
        entropy: gaussian_entropy(log_std),
        approx_kl: (sums.kl_sum / bf) as f32,
        clipfrac: sums.clipped as f32 * (1.0 / b as f32),
    }
}

/// The policy half: clipped surrogate on normalised advantages and entropy
/// bonus, over the whole minibatch at once; writes dL/dmean and dL/dlog_std.
pub fn policy_loss(
    inp: &LossInput<'_>,
    c: LossCoefs,
    d_mean: &mut [f32],
    d_log_std: &mut [f32],
) -> PolicyStats {
    d_log_std.iter_mut().for_each(|d| *d = 0.0);
    let mut p = PolicyLoss::new(inp, c);
    p.rows(0, inp.mean, d_mean, d_log_std);
    p.finish(d_log_std)
}

// region: value-rows
/// Rows `row0..row0 + value.len()` of the value half: writes dL/dvalue
/// (including vf_coef) for them and returns their sum of
/// `max((v-R)^2, (v_clip-R)^2)`. `b` is the minibatch size.
pub fn value_rows(
    inp: &LossInput<'_>,
    c: LossCoefs,
    b: usize,
    row0: usize,
    value: &[f32],
    d_value: &mut [f32],
) -> f64 {
    let bf = b as f32;
    let mut v_sum = 0.0f64;
    for (r, (&v, d)) in value.iter().zip(d_value.iter_mut()).enumerate() {
        let i = row0 + r;
        let ret = inp.returns[i];
        let old = inp.old_values[i];
        let dv = v - old;
        let v_clip = old + dv.clamp(-c.clip_coef, c.clip_coef);
        let lu = (v - ret) * (v - ret);
        let lc = (v_clip - ret) * (v_clip - ret);
        v_sum += lu.max(lc) as f64;
        let slope = if lu >= lc {
            2.0 * (v - ret)
        } else if dv.abs() < c.clip_coef {
            2.0 * (v_clip - ret)
        } else {
            0.0
        };
        *d = c.vf_coef * 0.5 * slope / bf;
    }
    v_sum
}
// endregion

/// The value half: clipped value loss `0.5 * mean(max((v-R)^2, (v_clip-R)^2))`
/// (returned without vf_coef); writes dL/dvalue including vf_coef. Reads
/// `value`, `returns`, `old_values` of `inp`.
pub fn value_loss(inp: &LossInput<'_>, c: LossCoefs, d_value: &mut [f32]) -> f32 {
    let b = inp.value.len();
    0.5 * (value_rows(inp, c, b, 0, inp.value, d_value) / b as f64) as f32
}

/// Both halves: the loss statistics, and the gradients written into `g`.
pub fn ppo_loss(inp: &LossInput<'_>, c: LossCoefs, g: LossGrads<'_>) -> LossStats {
    let p = policy_loss(inp, c, g.d_mean, g.d_log_std);
    let v_loss = value_loss(inp, c, g.d_value);
    LossStats {
        loss: p.pg_loss - c.ent_coef * p.entropy + c.vf_coef * v_loss,
        pg_loss: p.pg_loss,
        v_loss,
        entropy: p.entropy,
        approx_kl: p.approx_kl,
        clipfrac: p.clipfrac,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loss written straightforwardly in f64, for finite differences.
    fn reference_loss(
        mean: &[f64],
        log_std: &[f64],
        value: &[f64],
        inp: &LossInput<'_>,
        c: LossCoefs,
    ) -> f64 {
        let b = value.len();
        let ad = inp.act_dim;
        let adv: Vec<f64> = inp.advantages.iter().map(|&a| a as f64).collect();
        let m = adv.iter().sum::<f64>() / b as f64;
        let s = (adv.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / b as f64).sqrt();
        let clip = c.clip_coef as f64;
        let (mut pg, mut vl) = (0.0, 0.0);
        for i in 0..b {
            let mut lp = 0.0;
            for j in 0..ad {
                let z = (inp.actions[i * ad + j] as f64 - mean[i * ad + j]) / log_std[j].exp();
                lp += -0.5 * z * z - log_std[j] - 0.5 * (2.0 * std::f64::consts::PI).ln();
            }
            let ratio = (lp - inp.old_logprob[i] as f64).exp();
            let a = (adv[i] - m) / (s + 1e-8);
            pg += (-a * ratio).max(-a * ratio.clamp(1.0 - clip, 1.0 + clip));
            let old = inp.old_values[i] as f64;
            let ret = inp.returns[i] as f64;
            let vc = old + (value[i] - old).clamp(-clip, clip);
            vl += ((value[i] - ret).powi(2)).max((vc - ret).powi(2));
        }
        let ent: f64 = log_std
            .iter()
            .map(|s| s + 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln())
            .sum();
        pg / b as f64 - c.ent_coef as f64 * ent + c.vf_coef as f64 * 0.5 * vl / b as f64
    }

    #[test]
    fn gradients_match_finite_differences_of_a_reference() {
        let key = horde_rng::Key::from_seed(11);
        let (b, ad) = (64, 2);
        let u = |c: u64| key.uniform(c) as f32 * 2.0 - 1.0;
        let mean: Vec<f32> = (0..b * ad).map(|k| u(k as u64) * 0.5).collect();
        let actions: Vec<f32> = (0..b * ad).map(|k| u(1000 + k as u64)).collect();
        let log_std = vec![-0.3f32, 0.2];
        let old_logprob: Vec<f32> = (0..b)
            .map(|i| {
                let m: Vec<f32> = mean[i * ad..(i + 1) * ad]
                    .iter()
                    .map(|x| x + 0.1 * u(2000 + i as u64))
                    .collect();
                gaussian_logprob(&actions[i * ad..(i + 1) * ad], &m, &log_std)
            })
            .collect();
        let value: Vec<f32> = (0..b).map(|i| u(3000 + i as u64)).collect();
        let old_values: Vec<f32> = (0..b)
            .map(|i| value[i] + 0.3 * u(4000 + i as u64))
            .collect();
        let advantages: Vec<f32> = (0..b).map(|i| u(5000 + i as u64) * 3.0).collect();
        let returns: Vec<f32> = (0..b).map(|i| advantages[i] + old_values[i]).collect();
        let c = LossCoefs {
            clip_coef: 0.2,
            ent_coef: 0.01,
            vf_coef: 0.5,
        };
        let inp = LossInput {
            act_dim: ad,
            mean: &mean,
            log_std: &log_std,
            value: &value,
            actions: &actions,
            old_logprob: &old_logprob,
            advantages: &advantages,
            returns: &returns,
            old_values: &old_values,
        };
        let mut d_mean = vec![0.0; b * ad];
        let mut d_value = vec![0.0; b];
        let mut d_log_std = vec![0.0; ad];
        let stats = ppo_loss(
            &inp,
            c,
            LossGrads {
                d_mean: &mut d_mean,
                d_value: &mut d_value,
                d_log_std: &mut d_log_std,
            },
        );
        let m64: Vec<f64> = mean.iter().map(|&x| x as f64).collect();
        let s64: Vec<f64> = log_std.iter().map(|&x| x as f64).collect();
        let v64: Vec<f64> = value.iter().map(|&x| x as f64).collect();
        let l0 = reference_loss(&m64, &s64, &v64, &inp, c);
        assert!(
            (stats.loss as f64 - l0).abs() < 1e-5 * (1.0 + l0.abs()),
            "{} vs {l0}",
            stats.loss
        );
        let h = 1e-6;
        let fd = |f: &dyn Fn(f64) -> f64| (f(h) - f(-h)) / (2.0 * h);
        for k in 0..b * ad {
            let g = fd(&|e| {
                let mut m = m64.clone();
                m[k] += e;
                reference_loss(&m, &s64, &v64, &inp, c)
            });
            assert!(
                (g - d_mean[k] as f64).abs() < 1e-4,
                "d_mean[{k}]: {g} vs {}",
                d_mean[k]
            );
        }
        for k in 0..b {
            let g = fd(&|e| {
                let mut v = v64.clone();
                v[k] += e;
                reference_loss(&m64, &s64, &v, &inp, c)
            });
            assert!(
                (g - d_value[k] as f64).abs() < 1e-4,
                "d_value[{k}]: {g} vs {}",
                d_value[k]
            );
        }
        for k in 0..ad {
            let g = fd(&|e| {
                let mut s = s64.clone();
                s[k] += e;
                reference_loss(&m64, &s, &v64, &inp, c)
            });
            assert!(
                (g - d_log_std[k] as f64).abs() < 1e-4,
                "d_log_std[{k}]: {g} vs {}",
                d_log_std[k]
            );
        }
        assert!(
            stats.clipfrac > 0.0 && stats.clipfrac < 1.0,
            "{}",
            stats.clipfrac
        );
    }
}
