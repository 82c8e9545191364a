//! Generalised advantage estimation with termination and truncation kept
//! apart (as Brax and the JAX reference do): a terminated transition has no
//! future value; a truncated one bootstraps from V(real next state); both cut
//! the advantage recursion, since the next stored transition belongs to a new
//! episode.

/// One rollout's per-step data, `[num_steps][num_envs]` flattened as `t * num_envs + i`.
pub struct GaeInput<'a> {
    /// num_envs: N.
    pub num_envs: usize,
    /// rewards r_t.
    pub rewards: &'a [f32],
    /// values V(s_t) from the rollout.
    pub values: &'a [f32],
    /// terminated_t: the episode failed at this step (no bootstrap).
    pub terminated: &'a [bool],
    /// truncated_t: the episode hit its time limit at this step (bootstrap).
    pub truncated: &'a [bool],
    /// V(final_obs_t), the real next state, where the episode ended (read where truncated).
    pub final_values: &'a [f32],
    /// V(s_T) of the obs after the last rollout step, per env.
    pub last_values: &'a [f32],
}

// region: gae
/// Writes advantages and returns (`advantages + values`), `[num_steps][num_envs]`.
pub fn compute_gae(
    input: &GaeInput<'_>,
    gamma: f32,
    gae_lambda: f32,
    advantages: &mut [f32],
    returns: &mut [f32],
) {
    let n = input.num_envs;
    let len = input.rewards.len();
    assert!(
        n > 0 && len.is_multiple_of(n),
        "rollout length must be a multiple of num_envs"
    );
    let t_max = len / n;
    for i in 0..n {
        let mut gae = 0.0f32;
        let mut next_value = input.last_values[i];
        for t in (0..t_max).rev() {
            let k = t * n + i;
            let term = input.terminated[k];
            let done = term || input.truncated[k];
            let next_v = if term {
                0.0
            } else if done {
                input.final_values[k]
            } else {
                next_value
            };
            let delta = input.rewards[k] + gamma * next_v - input.values[k];
            gae = if done {
                delta
            } else {
                delta + gamma * gae_lambda * gae
            };
            advantages[k] = gae;
            returns[k] = gae + input.values[k];
            next_value = input.values[k];
        }
    }
}
// endregion

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference's formulation (JAX `lax.scan` over reversed steps, with
    /// masks instead of branches), written out as a second implementation.
    fn masked_reference(inp: &GaeInput<'_>, gamma: f32, lam: f32) -> Vec<f32> {
        let n = inp.num_envs;
        let t_max = inp.rewards.len() / n;
        let mut out = vec![0.0; inp.rewards.len()];
        let mut gae = vec![0.0f32; n];
        let mut next_value: Vec<f32> = inp.last_values.to_vec();
        for t in (0..t_max).rev() {
            for i in 0..n {
                let k = t * n + i;
                let term = inp.terminated[k] as u8 as f32;
                let done = (inp.terminated[k] || inp.truncated[k]) as u8 as f32;
                let nv = if done > 0.0 {
                    inp.final_values[k]
                } else {
                    next_value[i]
                };
                let delta = inp.rewards[k] + gamma * nv * (1.0 - term) - inp.values[k];
                gae[i] = delta + gamma * lam * (1.0 - done) * gae[i];
                out[k] = gae[i];
                next_value[i] = inp.values[k];
            }
        }
        out
    }

    #[test]
    fn matches_masked_formulation_on_random_data() {
        let key = horde_rng::Key::from_seed(5);
        let (t, n) = (37, 11);
        let len = t * n;
        let f = |c: u64| key.uniform(c) as f32 * 2.0 - 1.0;
        let rewards: Vec<f32> = (0..len).map(|k| f(k as u64)).collect();
        let values: Vec<f32> = (0..len).map(|k| f(10_000 + k as u64)).collect();
        let final_values: Vec<f32> = (0..len).map(|k| f(20_000 + k as u64)).collect();
        let terminated: Vec<bool> = (0..len)
            .map(|k| key.uniform(30_000 + k as u64) < 0.1)
            .collect();
        let truncated: Vec<bool> = (0..len)
            .map(|k| !terminated[k] && key.uniform(40_000 + k as u64) < 0.1)
            .collect();
        let last_values: Vec<f32> = (0..n).map(|i| f(50_000 + i as u64)).collect();
        let inp = GaeInput {
            num_envs: n,
            rewards: &rewards,
            values: &values,
            terminated: &terminated,
            truncated: &truncated,
            final_values: &final_values,
            last_values: &last_values,
        };
        let mut adv = vec![0.0; len];
        let mut ret = vec![0.0; len];
        compute_gae(&inp, 0.99, 0.95, &mut adv, &mut ret);
        let reference = masked_reference(&inp, 0.99, 0.95);
        for k in 0..len {
            assert!(
                (adv[k] - reference[k]).abs() < 1e-5,
                "{k}: {} vs {}",
                adv[k],
                reference[k]
            );
            assert!((ret[k] - adv[k] - values[k]).abs() < 1e-6);
        }
    }

    #[test]
    fn termination_does_not_bootstrap_truncation_does() {
        // One env, two steps; the first step ends the episode.
        let run = |terminated: bool, truncated: bool| {
            let inp = GaeInput {
                num_envs: 1,
                rewards: &[1.0, 1.0],
                values: &[0.5, 0.25],
                terminated: &[terminated, false],
                truncated: &[truncated, false],
                final_values: &[10.0, 0.0],
                last_values: &[3.0],
            };
            let mut adv = [0.0; 2];
            let mut ret = [0.0; 2];
            compute_gae(&inp, 0.9, 0.8, &mut adv, &mut ret);
            adv
        };
        let [a0, a1] = run(true, false);
        assert_eq!(a0, 1.0 - 0.5); // no future value, no leak from step 1
        assert_eq!(a1, 1.0 + 0.9 * 3.0 - 0.25);
        let [a0, _] = run(false, true);
        assert_eq!(a0, 1.0 + 0.9 * 10.0 - 0.5); // V(real next state), not V(reset state)
        let [a0, a1] = run(false, false);
        let d0 = 1.0 + 0.9 * 0.25 - 0.5;
        assert!((a0 - (d0 + 0.9 * 0.8 * a1)).abs() < 1e-6);
    }
}
