//! Per-env episode bookkeeping and the random-key scheme.
//!
//! Everything here is scalar and per env: the batched kernel calls it once per
//! lane after the lane-wise physics, observation, reward and termination.
//!
//! # Episode semantics (as the reference `ppo_mjx_ref.py` counts them)
//! - A control step increments the env's step counter and adds the step's
//!   reward to the running return, the terminating step included: an episode
//!   that fails on its 10th control step has length 10 and (cartpole) return 10.
//! - `terminated` (a real failure) wins over `truncated` (the time limit): an
//!   episode whose termination condition holds on exactly its last allowed step
//!   is terminated, not truncated. `truncated` is true only when the step
//!   counter reached the limit and the task did not terminate.
//!
//! # Random keys
//! `reset(key)` stores `env_key[i] = key.fold_in(i)` for every env `i` (the
//! `i`-th key of `jax.random.split(key, num_envs)`, so the first states are
//! those of JAX's `reset_batch(split(key, num_envs))`) and starts env `i`'s
//! first episode from `env_key[i]` itself. By default the `e`-th episode
//! (`e >= 1`, counting from 0 after `reset`) draws its initial state from
//! [`episode_key`]`(env_key[i], e) = env_key[i].fold_in(2^63 + e)`, a
//! counter no task's reset splits `env_key[i]` into; a step given a
//! reset key `k` (`BatchEnv::try_step_with_reset_key`) instead starts env
//! `i`'s next episode from `k.fold_in(i)`, the Brax/JAX autoreset pattern
//! `reset_batch(split(k, num_envs))` with a fresh `k` every step.
//! Streams therefore depend only on (seed, env index, episode index or step),
//! never on the thread count, the chunking or the SIMD width.

use horde_rng::Key;

/// The key of env `env`'s stream, derived from the key given to `reset`.
#[inline]
pub fn env_key(root: Key, env: usize) -> Key {
    root.fold_in(env as u64)
}

/// The first counter of the later episodes' keys: far above the counters a
/// task's reset splits the first episode's key into (`split` uses 0 and 1).
pub const LATER_EPISODES: u64 = 1 << 63;

/// The key of the `episode`-th episode of an env whose stream is `env_key`:
/// the env key itself for the first episode, `env_key.fold_in(2^63 +
/// episode)` after (so no later episode's key is a key the first episode's
/// reset drew from).
#[inline]
pub fn episode_key(env_key: Key, episode: u64) -> Key {
    if episode == 0 {
        env_key
    } else {
        env_key.fold_in(LATER_EPISODES + episode)
    }
}

// region: classify
/// How one control step of one env ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct StepEnd {
    /// The task's failure condition holds (no value bootstrap).
    pub terminated: bool,
    /// The step counter reached the time limit and the task did not terminate.
    pub truncated: bool,
}

impl StepEnd {
    /// Whether the episode ended (and the env is reset).
    #[inline]
    pub fn done(self) -> bool {
        self.terminated || self.truncated
    }
}

/// Classifies a step given the task's termination condition after the step
/// and the episode's step count *including* this step.
#[inline]
pub fn classify(terminated: bool, steps: u32, max_episode_steps: u32) -> StepEnd {
    StepEnd {
        terminated,
        truncated: !terminated && steps >= max_episode_steps,
    }
}
// endregion

/// Running state of one env's current episode.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct EpisodeState {
    /// Control steps taken in the current episode.
    pub steps: u32,
    /// Sum of rewards in the current episode.
    pub ret: f32,
    /// Index of the current episode of this env since `reset` (0-based).
    pub episode: u64,
}

/// What the step reports for one env.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct StepRecord {
    /// How the step ended.
    pub end: StepEnd,
    /// The finished episode's return where it ended, else 0.
    pub episode_return: f32,
    /// The finished episode's length where it ended, else 0.
    pub episode_length: u32,
}

impl EpisodeState {
    /// Accounts one control step with `reward`; `terminated` is the task's
    /// condition after the step. Where the episode ended, the state moves on to
    /// the next episode (counter and return cleared, episode index + 1): the
    /// caller must then reset the env's world from
    /// [`episode_key`]`(env_key, self.episode)`.
    #[inline]
    pub fn advance(&mut self, reward: f32, terminated: bool, max_episode_steps: u32) -> StepRecord {
        self.steps += 1;
        self.ret += reward;
        let end = classify(terminated, self.steps, max_episode_steps);
        if end.done() {
            let rec = StepRecord {
                end,
                episode_return: self.ret,
                episode_length: self.steps,
            };
            self.steps = 0;
            self.ret = 0.0;
            self.episode += 1;
            rec
        } else {
            StepRecord {
                end,
                episode_return: 0.0,
                episode_length: 0,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminated_wins_at_the_time_limit() {
        assert_eq!(
            classify(true, 500, 500),
            StepEnd {
                terminated: true,
                truncated: false
            }
        );
        assert_eq!(
            classify(false, 500, 500),
            StepEnd {
                terminated: false,
                truncated: true
            }
        );
        assert_eq!(classify(false, 499, 500), StepEnd::default());
        assert!(classify(true, 1, 500).done());
        assert!(!classify(false, 1, 500).done());
    }

    #[test]
    fn episode_counts_the_terminating_step() {
        let mut s = EpisodeState::default();
        for _ in 0..9 {
            let r = s.advance(1.0, false, 500);
            assert_eq!(r, StepRecord::default());
        }
        let r = s.advance(1.0, true, 500);
        assert!(r.end.terminated && !r.end.truncated);
        assert_eq!(r.episode_length, 10);
        assert_eq!(r.episode_return, 10.0);
        assert_eq!(
            s,
            EpisodeState {
                steps: 0,
                ret: 0.0,
                episode: 1
            }
        );
    }

    #[test]
    fn truncation_after_max_steps() {
        let mut s = EpisodeState::default();
        for _ in 0..4 {
            assert!(!s.advance(0.5, false, 5).end.done());
        }
        let r = s.advance(0.5, false, 5);
        assert!(r.end.truncated && !r.end.terminated);
        assert_eq!(r.episode_length, 5);
        assert_eq!(r.episode_return, 2.5);
        assert_eq!(s.episode, 1);
    }

    #[test]
    fn keys_depend_on_env_and_episode_only() {
        let root = Key::from_seed(7);
        let a = episode_key(env_key(root, 3), 2);
        assert_eq!(a, episode_key(env_key(Key::from_seed(7), 3), 2));
        assert_ne!(a, episode_key(env_key(root, 3), 1));
        assert_ne!(a, episode_key(env_key(root, 2), 2));
        assert_ne!(a, episode_key(env_key(Key::from_seed(8), 3), 2));
        // The first episode of env i starts from jax.random.split(root, n)[i];
        // no later episode reuses a key the first one split off.
        let k = env_key(root, 3);
        assert_eq!(episode_key(k, 0), root.split_n(5)[3]);
        let (kq, kv) = k.split();
        for e in 1..100 {
            assert!(![k, kq, kv].contains(&episode_key(k, e)), "episode {e}");
        }
    }
}
