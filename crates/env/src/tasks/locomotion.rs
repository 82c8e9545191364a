//! What Gymnasium's planar locomotion tasks (HalfCheetah-v5, Hopper-v5,
//! Walker2d-v5) share: forward progress of the root slide `qpos[0]` over
//! the control step, the control cost, the observation `qpos[skip..]` then
//! `qvel`, healthy intervals, and Gymnasium's keyword-argument intervals
//! (`healthy_z_range = (0.7, inf)`) as serde values.

use crate::task::clip;
use horde_physics::{Block, Model, Real};

/// `pre[0] = qpos[0]`: the root's x, kept for the next control step.
#[inline(always)]
pub(crate) fn keep_x<R: Real>(b: &Block<R>, pre: &mut [R]) {
    pre[0] = b.qpos[0];
}

/// `x_velocity = (qpos[0] - x_before) / dt` (Gymnasium's
/// `(x_position_after - x_position_before) / self.dt`).
#[inline(always)]
pub(crate) fn x_velocity<R: Real>(pre: &[R], b: &Block<R>, dt: f64) -> R {
    (b.qpos[0] - pre[0]) / R::splat(dt)
}

/// `ctrl_cost_weight * sum(action^2)` of the action clipped to `[-bound,
/// bound]` (what the model was driven with).
#[inline(always)]
pub(crate) fn ctrl_cost<R: Real>(action: &[R], bound: f64, weight: f64) -> R {
    let mut s = R::splat(0.0);
    for &a in action {
        let a = clip(a, -bound, bound);
        s += a * a;
    }
    s * R::splat(weight)
}

/// Writes `qpos[skip..]` then `qvel` (clipped to `[-vclip, vclip]` where
/// `vclip` is given) into `obs`.
#[inline(always)]
pub(crate) fn observe_state<R: Real>(b: &Block<R>, skip: usize, vclip: Option<f64>, obs: &mut [R]) {
    let nq = b.qpos.len() - skip;
    obs[..nq].copy_from_slice(&b.qpos[skip..]);
    for (o, &v) in obs[nq..nq + b.qvel.len()].iter_mut().zip(&b.qvel) {
        *o = match vclip {
            Some(c) => clip(v, -c, c),
            None => v,
        };
    }
}

/// Lane mask `lo < x < hi` (false for NaN), Gymnasium's healthy test.
#[inline(always)]
pub(crate) fn inside<R: Real>(x: R, range: [f64; 2]) -> R::Mask {
    R::splat(range[0]).lt_mask(x) & x.lt_mask(R::splat(range[1]))
}

/// 1 where `mask`, else 0.
#[inline(always)]
pub(crate) fn one_where<R: Real>(mask: R::Mask) -> R {
    R::blend(mask, R::splat(1.0), R::splat(0.0))
}

/// Checks that the model's timestep is the one the task's `dt` assumes.
pub(crate) fn check_timestep(task: &str, m: &Model, timestep: f64) -> Result<(), String> {
    if m.opt.timestep != timestep {
        return Err(format!(
            "{task} needs timestep {timestep}, the model has {}",
            m.opt.timestep
        ));
    }
    Ok(())
}

/// Checks an interval parameter: `lo < hi`, neither NaN.
pub(crate) fn check_interval(name: &str, r: [f64; 2]) -> Result<(), String> {
    if r[0] < r[1] {
        Ok(())
    } else {
        Err(format!(
            "{name} must be (low, high) with low < high, got {r:?}"
        ))
    }
}

/// serde for an interval `[low, high]` whose bounds may be infinite
/// (Gymnasium's `(0.7, float("inf"))`): JSON and TOML arrays of numbers or
/// the strings `"inf"`, `"-inf"` (JSON has no infinity), or one string
/// `"[0.7, inf]"` / `"(0.7, inf)"` (what `--task-param
/// healthy_z_range=(0.7,inf)` gives). Infinite bounds are written as
/// `"inf"` / `"-inf"`.
pub(crate) mod interval {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Bound {
        Number(f64),
        Text(String),
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Interval {
        Pair([Bound; 2]),
        Text(String),
    }

    fn number(s: &str) -> Result<f64, String> {
        let t = s.trim();
        let v = match t.to_ascii_lowercase().as_str() {
            "inf" | "+inf" | "infinity" => f64::INFINITY,
            "-inf" | "-infinity" => f64::NEG_INFINITY,
            _ => t.parse().map_err(|_| format!("{s:?} is not a number"))?,
        };
        Ok(v)
    }

    fn bound(b: Bound) -> Result<f64, String> {
        match b {
            Bound::Number(x) => Ok(x),
            Bound::Text(s) => number(&s),
        }
    }

    fn parse(v: Interval) -> Result<[f64; 2], String> {
        match v {
            Interval::Pair([a, b]) => Ok([bound(a)?, bound(b)?]),
            Interval::Text(s) => {
                let t = s.trim();
                let inner = t
                    .strip_prefix(['[', '('])
                    .and_then(|t| t.strip_suffix([']', ')']))
                    .ok_or_else(|| format!("{s:?}: expected [low, high]"))?;
                let parts: Vec<&str> = inner.split(',').collect();
                if parts.len() != 2 {
                    return Err(format!("{s:?}: expected two bounds"));
                }
                Ok([number(parts[0])?, number(parts[1])?])
            }
        }
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        parse(Interval::deserialize(d).map_err(|_| {
            D::Error::custom("expected an interval [low, high] (bounds may be \"inf\", \"-inf\")")
        })?)
        .map_err(D::Error::custom)
    }

    pub(crate) fn serialize<S: Serializer>(r: &[f64; 2], s: S) -> Result<S::Ok, S::Error> {
        let b = |x: f64| -> serde_json::Value {
            if x.is_finite() {
                serde_json::json!(x)
            } else if x > 0.0 {
                serde_json::json!("inf")
            } else {
                serde_json::json!("-inf")
            }
        };
        [b(r[0]), b(r[1])].serialize(s)
    }
}

/// The [`crate::Task`] impl that Gymnasium's planar walkers (Hopper-v5,
/// Walker2d-v5) share: 4 physics steps per control step, 1000-step
/// episodes, `qpos = qpos0 + U(-s, s)` and `qvel = U(-s, s)` at reset, the
/// action clipped to `[-ACTION_BOUND, ACTION_BOUND]`, the obs `qpos[1..]`
/// (or `qpos`) then `clip(qvel, -10, 10)`, termination where unhealthy
/// (when `terminate_when_unhealthy`), and the reward `reward_forward +
/// reward_survive - ctrl cost`. The task's module supplies `ACTION_BOUND`
/// and `TIMESTEP`; its struct the parameters of those names,
/// `healthy(&self, b)` (Gymnasium's `is_healthy`, per lane) and
/// `check_params(&self)` (the checks of `from_params`); the call names the
/// task, its model file, `nq` (= `nv`), `nu` and its solve return.
macro_rules! planar_walker_task {
    ($t:ty, name: $name:literal, file: $file:literal, nq: $nq:literal, nu: $nu:literal, solve: $solve:expr) => {
        impl $crate::task::Task for $t {
            const NAME: &'static str = $name;
            const MJCF: &'static str = include_str!(concat!("../../../../", $file));
            const MJCF_FILE: &'static str = $file;
            const ACT_DIM: usize = $nu;
            const FRAME_SKIP: usize = 4;
            const MAX_EPISODE_STEPS: u32 = 1000;
            const REWARD_TERMS: &'static [&'static str] =
                &["reward_forward", "reward_ctrl", "reward_survive"];
            /// The root's x, kept for the next step.
            const PRE_DIM: usize = 1;
            const SOLVE_RETURN: Option<f64> = $solve;

            fn obs_dim(&self) -> usize {
                2 * $nq - self.exclude_current_positions_from_observation as usize
            }

            fn from_params(params: &$crate::task::TaskParams) -> Result<Self, String> {
                $crate::task::params_from_serde(Self::NAME, params, |t: &Self| t.check_params())
            }

            fn params(&self) -> $crate::task::TaskParams {
                $crate::task::params_to_serde(self)
            }

            fn check_model(&self, m: &horde_physics::Model) -> Result<(), String> {
                super::check_sizes(Self::NAME, m, $nq, $nq, $nu)?;
                super::locomotion::check_timestep(Self::NAME, m, TIMESTEP)?;
                (0..$nu).try_for_each(|j| super::check_ctrlrange(m, j, -ACTION_BOUND, ACTION_BOUND))
            }

            /// `kq, kv = split(key)`; `qpos[j] = qpos0[j] + U(-s, s)` from `kq`,
            /// `qvel[j] = U(-s, s)` from `kv` (f64, counter `j`).
            fn reset(
                &self,
                m: &horde_physics::Model,
                key: horde_rng::Key,
                qpos: &mut [f64],
                qvel: &mut [f64],
            ) {
                let (kq, kv) = key.split();
                let s = self.reset_noise_scale;
                super::qpos0_plus_uniform(m, kq, s, qpos);
                super::uniform_noise(kv, s, qvel);
            }

            #[inline(always)]
            fn apply_action<R: horde_physics::Real>(&self, action: &[R], ctrl: &mut [R]) {
                super::clip_actions(action, ctrl, ACTION_BOUND);
            }

            #[inline(always)]
            fn keep<R: horde_physics::Real>(&self, b: &horde_physics::Block<R>, pre: &mut [R]) {
                super::locomotion::keep_x(b, pre);
            }

            #[inline(always)]
            fn observe<R: horde_physics::Real>(&self, b: &horde_physics::Block<R>, obs: &mut [R]) {
                let skip = self.exclude_current_positions_from_observation as usize;
                super::locomotion::observe_state(b, skip, Some(10.0), obs);
            }

            #[inline(always)]
            fn terminated<R: horde_physics::Real>(
                &self,
                _pre: &[R],
                b: &horde_physics::Block<R>,
                _obs: &[R],
            ) -> R {
                if self.terminate_when_unhealthy {
                    super::locomotion::one_where::<R>(!self.healthy(b))
                } else {
                    R::splat(0.0)
                }
            }

            #[inline(always)]
            fn reward<R: horde_physics::Real>(
                &self,
                pre: &[R],
                b: &horde_physics::Block<R>,
                action: &[R],
                _: R,
                terms: &mut [R],
            ) -> R {
                use super::locomotion::{ctrl_cost, one_where, x_velocity};
                let dt = TIMESTEP * Self::FRAME_SKIP as f64;
                let forward = R::splat(self.forward_reward_weight) * x_velocity(pre, b, dt);
                let ctrl = ctrl_cost(action, ACTION_BOUND, self.ctrl_cost_weight);
                let survive = R::splat(self.healthy_reward) * one_where::<R>(self.healthy(b));
                terms[0] = forward;
                terms[1] = -ctrl;
                terms[2] = survive;
                forward + survive - ctrl
            }
        }
    };
}
pub(crate) use planar_walker_task;

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
    struct P {
        #[serde(with = "interval")]
        r: [f64; 2],
    }

    fn read(v: serde_json::Value) -> Result<[f64; 2], String> {
        serde_json::from_value::<P>(serde_json::json!({ "r": v }))
            .map(|p| p.r)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn intervals_read_infinities_and_round_trip() {
        let inf = f64::INFINITY;
        assert_eq!(read(serde_json::json!([0.7, "inf"])).unwrap(), [0.7, inf]);
        assert_eq!(read(serde_json::json!([-1, 1])).unwrap(), [-1.0, 1.0]);
        assert_eq!(read(serde_json::json!("(0.7, inf)")).unwrap(), [0.7, inf]);
        assert_eq!(read(serde_json::json!("[-inf,2]")).unwrap(), [-inf, 2.0]);
        assert!(read(serde_json::json!([1.0])).is_err());
        assert!(read(serde_json::json!("0.7")).is_err());
        assert!(read(serde_json::json!(["a", 1]))
            .unwrap_err()
            .contains("not a number"));
        let p = P { r: [0.7, inf] };
        let v = serde_json::to_value(&p).unwrap();
        assert_eq!(v, serde_json::json!({"r": [0.7, "inf"]}));
        assert_eq!(serde_json::from_value::<P>(v).unwrap(), p);
        // TOML's own infinity
        let t: P = toml::from_str("r = [0.7, inf]").unwrap();
        assert_eq!(t, p);
    }

    #[test]
    fn inside_is_open_and_false_for_nan() {
        let r = [0.0, 1.0];
        assert!(inside(0.5f64, r));
        assert!(!inside(0.0f64, r) && !inside(1.0f64, r));
        assert!(!inside(f64::NAN, r));
        assert!(inside(1e300f64, [0.0, f64::INFINITY]));
    }
}
