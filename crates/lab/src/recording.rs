//! The replay recording: what `horde train --record PATH.json` writes and
//! `horde replay` reads.
//!
//! # Format (version 1)
//!
//! One JSON object:
//!
//! ```text
//! {
//!   "format": "horde-recording", "version": 1,
//!   "task": "cartpole", "horde_version": "0.1.0",
//!   "config": { ...the training config, free-form... },
//!   "control_dt": 0.02,            // seconds per control step (one frame)
//!   "nq": 2,                       // qpos entries per env per frame
//!   "solve_threshold": 350.0,      // optional
//!   "iterations": [ {"iteration":0, "env_steps":8192, "episode_return_mean":21.3,
//!                    "eval_return":null, "env_steps_per_sec":80123.0,
//!                    "policy_loss":..., "value_loss":..., "entropy":..., "approx_kl":...}, ... ],
//!   "clips": [ {"label":"iteration 10", "kind":"train", "iteration":10,
//!               "num_envs":64, "num_frames":128, "encoding":"i16",
//!               "offset":[...nq], "scale":[...nq], "data":"<base64>",
//!               "terminated":"<base64>"}, ... ],
//!   "eval": {"mean_return":407.2, "num_episodes":64},   // optional
//!   "sweep": [ {"num_envs":16, "env_steps_per_sec":50154.0}, ... ]  // optional
//! }
//! ```
//!
//! A clip holds the qpos of **every** env at every control step, frame-major:
//! value `k = (frame * num_envs + env) * nq + dof`. `data` is standard padded
//! base64 (what the browser's `atob` reads) of little-endian numbers:
//!
//! * `"encoding": "i16"` (the default): one `i16` per value, per-dof affine
//!   quantisation over the clip, `qpos = offset[dof] + scale[dof] * q`, with
//!   `q` in `-32767..=32767` spanning the clip's min..max of that dof (error at
//!   most `scale/2`, i.e. range/131068: 0.04 mm on a 4.8 m rail). `q = -32768`
//!   marks a non-finite value (decoded as NaN).
//! * `"encoding": "f32"`: one `f32` per value, exact; `offset`/`scale` empty.
//!
//! `terminated` (optional) is a bitset, one bit per `(frame, env)` in the same
//! order, least significant bit first within each byte: 1 where the episode
//! ended by a real failure at that step (the pole fell or the cart left the
//! rail; not a time-limit truncation). The frame then holds the env's
//! post-autoreset qpos, as the env holds it.
//!
//! Size: 64 envs x 128 frames x nq 2 in i16 is 32 KiB raw, 43 KiB in base64.

use crate::codec;
use crate::sweep_analysis::SweepPoint;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `format` tag of a recording.
pub const FORMAT: &str = "horde-recording";
/// The recording format version this crate writes and reads.
pub const VERSION: u32 = 1;

/// Errors reading, writing or building recordings.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// File system error.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (part of the message, not a chained source, so it is
        /// printed once).
        cause: std::io::Error,
    },
    /// Malformed JSON or a field of the wrong type (the parser's message is
    /// part of this one, not a chained source, so it is printed once).
    #[error("not a valid recording: {0}")]
    Json(serde_json::Error),
    /// An error about the recording in a file, naming the file once.
    #[error("recording {path}: {cause}")]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        cause: Box<RecordingError>,
    },
    /// The `format` field is missing or not `horde-recording`.
    #[error("not a horde recording: format is {0}, expected \"horde-recording\"")]
    WrongFormat(String),
    /// A `version` this build cannot read.
    #[error("unsupported recording version {found} (this horde reads version {VERSION})")]
    UnsupportedVersion {
        /// The version found.
        found: String,
    },
    /// A structurally inconsistent recording.
    #[error("invalid recording: {0}")]
    Invalid(String),
    /// `push_frame`/`end_clip` without `begin_clip`.
    #[error("no clip is open: call begin_clip first")]
    NoOpenClip,
    /// `begin_clip` while another clip is open.
    #[error("clip {0:?} is still open: call end_clip first")]
    ClipOpen(String),
    /// A frame of the wrong length.
    #[error("frame has {found} values, expected num_envs * nq = {expected}")]
    FrameLength {
        /// num_envs * nq (or num_envs for terminated flags).
        expected: usize,
        /// What was given.
        found: usize,
    },
    /// `end_clip` on a clip without frames.
    #[error("clip {0:?} has no frames")]
    EmptyClip(String),
    /// A required number that is NaN or infinite.
    #[error("{0} must be finite")]
    NonFinite(&'static str),
}

/// Statistics of one training iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationStats {
    /// Iteration index (0-based).
    pub iteration: u32,
    /// Total env steps consumed after this iteration.
    pub env_steps: u64,
    /// Mean return of the training episodes that finished during this
    /// iteration's rollout (`None` when none finished).
    pub episode_return_mean: Option<f64>,
    /// Mean return of a deterministic evaluation run after this iteration, if
    /// one ran (the "eval or not" flag of the iteration).
    #[serde(default)]
    pub eval_return: Option<f64>,
    /// Env steps per second of this iteration (rollout + update).
    pub env_steps_per_sec: f64,
    /// Mean clipped-surrogate policy loss.
    #[serde(default)]
    pub policy_loss: Option<f64>,
    /// Mean value loss.
    #[serde(default)]
    pub value_loss: Option<f64>,
    /// Mean policy entropy.
    #[serde(default)]
    pub entropy: Option<f64>,
    /// Mean approximate KL divergence between old and new policy.
    #[serde(default)]
    pub approx_kl: Option<f64>,
}

/// Whether a clip comes from a training rollout or the deterministic eval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClipKind {
    /// Stochastic training rollout of an iteration.
    Train,
    /// Deterministic evaluation.
    Eval,
}

/// How a clip's qpos values are stored (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Per-dof affine 16-bit quantisation.
    #[default]
    I16,
    /// Exact 32-bit floats.
    F32,
}

/// One recorded clip: qpos of every env per control step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clip {
    /// Human label, e.g. `"iteration 10"` or `"final eval"`.
    pub label: String,
    /// Train or eval.
    pub kind: ClipKind,
    /// The iteration whose policy produced the clip.
    pub iteration: u32,
    /// Number of envs in every frame.
    pub num_envs: usize,
    /// Number of frames (control steps).
    pub num_frames: usize,
    /// Storage encoding of `data`.
    pub encoding: Encoding,
    /// Per-dof offsets (`i16` only).
    #[serde(default)]
    pub offset: Vec<f64>,
    /// Per-dof scales (`i16` only).
    #[serde(default)]
    pub scale: Vec<f64>,
    /// Base64 of the little-endian values.
    pub data: String,
    /// Base64 of the terminated bitset, if recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terminated: Option<String>,
}

impl Clip {
    /// Decodes the qpos values, frame-major (`(frame * num_envs + env) * nq + dof`).
    pub fn decode(&self, nq: usize) -> Result<Vec<f32>, RecordingError> {
        let bytes = codec::base64_decode(&self.data)
            .map_err(|e| RecordingError::Invalid(format!("clip {:?} data: {e}", self.label)))?;
        let n = self.num_frames * self.num_envs * nq;
        let width = match self.encoding {
            Encoding::I16 => 2,
            Encoding::F32 => 4,
        };
        if bytes.len() != n * width {
            return Err(RecordingError::Invalid(format!(
                "clip {:?} data holds {} bytes, expected num_frames {} x num_envs {} x nq {nq} x {width} = {}",
                self.label,
                bytes.len(),
                self.num_frames,
                self.num_envs,
                n * width
            )));
        }
        Ok(match self.encoding {
            Encoding::F32 => codec::le_to_f32(&bytes),
            Encoding::I16 => {
                if self.offset.len() != nq || self.scale.len() != nq {
                    return Err(RecordingError::Invalid(format!(
                        "clip {:?} has {} offsets and {} scales, expected nq = {nq}",
                        self.label,
                        self.offset.len(),
                        self.scale.len()
                    )));
                }
                codec::le_to_i16(&bytes)
                    .iter()
                    .enumerate()
                    .map(|(k, &q)| {
                        if q == i16::MIN {
                            f32::NAN
                        } else {
                            let d = k % nq;
                            (self.offset[d] + self.scale[d] * f64::from(q)) as f32
                        }
                    })
                    .collect()
            }
        })
    }

    /// Decodes the terminated flags (`frame * num_envs + env`), if recorded.
    pub fn decode_terminated(&self) -> Result<Option<Vec<bool>>, RecordingError> {
        let Some(d) = &self.terminated else {
            return Ok(None);
        };
        let bytes = codec::base64_decode(d).map_err(|e| {
            RecordingError::Invalid(format!("clip {:?} terminated: {e}", self.label))
        })?;
        let n = self.num_frames * self.num_envs;
        if bytes.len() != n.div_ceil(8) {
            return Err(RecordingError::Invalid(format!(
                "clip {:?} terminated holds {} bytes, expected {} for {n} flags",
                self.label,
                bytes.len(),
                n.div_ceil(8)
            )));
        }
        Ok(Some(
            (0..n).map(|i| bytes[i / 8] >> (i % 8) & 1 == 1).collect(),
        ))
    }

    fn validate(&self, nq: usize) -> Result<(), RecordingError> {
        if self.num_envs == 0 || self.num_frames == 0 {
            return Err(RecordingError::Invalid(format!(
                "clip {:?} has num_envs {} and num_frames {}; both must be at least 1",
                self.label, self.num_envs, self.num_frames
            )));
        }
        if self.encoding == Encoding::I16
            && self
                .offset
                .iter()
                .chain(&self.scale)
                .any(|v| !v.is_finite())
        {
            return Err(RecordingError::Invalid(format!(
                "clip {:?} has a non-finite offset or scale",
                self.label
            )));
        }
        self.decode(nq)?;
        self.decode_terminated()?;
        Ok(())
    }
}

/// Result of the final deterministic evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Mean episode return.
    pub mean_return: f64,
    /// Episodes averaged.
    pub num_episodes: usize,
}

/// A complete recording (see the module docs for the JSON layout).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// Task name, e.g. `"cartpole"`.
    pub task: String,
    /// Version of horde that wrote it.
    #[serde(default)]
    pub horde_version: String,
    /// Training configuration (free-form).
    pub config: serde_json::Value,
    /// Seconds per control step (one frame of a clip).
    pub control_dt: f64,
    /// qpos entries per env.
    pub nq: usize,
    /// Return at which the task counts as solved, if it has one.
    #[serde(default)]
    pub solve_threshold: Option<f64>,
    /// Per-iteration statistics.
    pub iterations: Vec<IterationStats>,
    /// Recorded clips, in recording order.
    pub clips: Vec<Clip>,
    /// Final deterministic evaluation.
    #[serde(default)]
    pub eval: Option<EvalSummary>,
    /// Optional throughput sweep to show beside the replay.
    #[serde(default)]
    pub sweep: Option<Vec<SweepPoint>>,
}

impl Recording {
    /// Parses and validates a recording from JSON text. The format tag and
    /// version are checked before anything else, so a wrong file gives a clear
    /// error rather than a missing-field message.
    pub fn from_json(text: &str) -> Result<Recording, RecordingError> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(RecordingError::Json)?;
        match v.get("format") {
            Some(serde_json::Value::String(s)) if s == FORMAT => {}
            Some(other) => return Err(RecordingError::WrongFormat(other.to_string())),
            None => return Err(RecordingError::WrongFormat("missing".into())),
        }
        match v.get("version") {
            Some(serde_json::Value::Number(n)) if n.as_u64() == Some(u64::from(VERSION)) => {}
            Some(other) => {
                return Err(RecordingError::UnsupportedVersion {
                    found: other.to_string(),
                })
            }
            None => {
                return Err(RecordingError::UnsupportedVersion {
                    found: "missing".into(),
                })
            }
        }
        let r: Recording = serde_json::from_value(v).map_err(RecordingError::Json)?;
        r.validate()?;
        Ok(r)
    }

    /// Checks internal consistency: positive nq and control_dt, every clip's
    /// data size matching its num_frames x num_envs x nq, finite evaluation.
    pub fn validate(&self) -> Result<(), RecordingError> {
        if self.format != FORMAT {
            return Err(RecordingError::WrongFormat(format!("{:?}", self.format)));
        }
        if self.version != VERSION {
            return Err(RecordingError::UnsupportedVersion {
                found: self.version.to_string(),
            });
        }
        if self.nq == 0 {
            return Err(RecordingError::Invalid("nq must be at least 1".into()));
        }
        if !(self.control_dt.is_finite() && self.control_dt > 0.0) {
            return Err(RecordingError::Invalid(format!(
                "control_dt must be a positive number, got {}",
                self.control_dt
            )));
        }
        for c in &self.clips {
            c.validate(self.nq)?;
        }
        if let Some(e) = &self.eval {
            if !e.mean_return.is_finite() {
                return Err(RecordingError::Invalid(
                    "eval mean_return is not finite".into(),
                ));
            }
        }
        if let Some(s) = &self.sweep {
            crate::sweep_analysis::sorted_points(s)
                .map_err(|e| RecordingError::Invalid(format!("sweep: {e}")))?;
        }
        Ok(())
    }

    /// Reads and validates a recording file.
    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        let text = std::fs::read_to_string(path).map_err(|cause| RecordingError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Recording::from_json(&text).map_err(|cause| RecordingError::InFile {
            path: path.to_path_buf(),
            cause: Box::new(cause),
        })
    }

    /// Serialises to compact JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a Recording always serialises")
    }

    /// Writes the recording atomically (temp file + rename in the same directory).
    pub fn write(&self, path: &Path) -> Result<(), RecordingError> {
        crate::write_atomic(path, self.to_json().as_bytes()).map_err(|cause| RecordingError::Io {
            path: path.to_path_buf(),
            cause,
        })
    }

    /// The final deterministic evaluation clip, if recorded (the last eval clip).
    pub fn eval_clip(&self) -> Option<&Clip> {
        self.clips.iter().rev().find(|c| c.kind == ClipKind::Eval)
    }
}

/// Which iterations to record clips of: `count` iterations spread evenly
/// over `0..num_iterations`, always including the first and the last,
/// ascending and distinct (fewer when there are fewer iterations).
pub fn select_iterations(num_iterations: u32, count: usize) -> Vec<u32> {
    if num_iterations == 0 || count == 0 {
        return Vec::new();
    }
    if count == 1 {
        return vec![num_iterations - 1];
    }
    let last = f64::from(num_iterations - 1);
    let mut v: Vec<u32> = (0..count)
        .map(|k| (last * k as f64 / (count - 1) as f64).round() as u32)
        .collect();
    v.dedup();
    v
}

struct OpenClip {
    label: String,
    kind: ClipKind,
    iteration: u32,
    num_envs: usize,
    frames: Vec<f32>,
    dones: Option<Vec<bool>>,
}

/// Builds a [`Recording`] incrementally from a training loop.
///
/// ```
/// use horde_lab::recording::{IterationStats, Recorder};
/// let mut rec = Recorder::new("cartpole", 2, 0.02, serde_json::json!({"num_envs": 2}));
/// rec.begin_clip("iteration 0", 0, 2).unwrap();
/// rec.push_frame(&[0.0, 0.01, 0.1, -0.02]).unwrap(); // env 0 (x, theta), env 1 (x, theta)
/// rec.end_clip().unwrap();
/// rec.push_iteration(IterationStats {
///     iteration: 0, env_steps: 256, episode_return_mean: Some(21.0), eval_return: None,
///     env_steps_per_sec: 1e5, policy_loss: None, value_loss: None, entropy: None, approx_kl: None,
/// }).unwrap();
/// let recording = rec.finish();
/// assert_eq!(recording.clips[0].num_frames, 1);
/// ```
pub struct Recorder {
    rec: Recording,
    encoding: Encoding,
    open: Option<OpenClip>,
}

fn finite_or_none(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

impl Recorder {
    /// Starts a recording for `task` with `nq` qpos entries per env and
    /// `control_dt` seconds per frame; `config` is stored as-is.
    pub fn new(task: &str, nq: usize, control_dt: f64, config: serde_json::Value) -> Recorder {
        Recorder {
            rec: Recording {
                format: FORMAT.into(),
                version: VERSION,
                task: task.into(),
                horde_version: env!("CARGO_PKG_VERSION").into(),
                config,
                control_dt,
                nq,
                solve_threshold: None,
                iterations: Vec::new(),
                clips: Vec::new(),
                eval: None,
                sweep: None,
            },
            encoding: Encoding::I16,
            open: None,
        }
    }

    /// Chooses how clips are stored (default [`Encoding::I16`]).
    pub fn with_encoding(mut self, encoding: Encoding) -> Recorder {
        self.encoding = encoding;
        self
    }

    /// Sets the return at which the task counts as solved (shown on the page).
    pub fn set_solve_threshold(&mut self, threshold: Option<f64>) {
        self.rec.solve_threshold = threshold.filter(|t| t.is_finite());
    }

    fn begin(
        &mut self,
        label: &str,
        kind: ClipKind,
        iteration: u32,
        num_envs: usize,
    ) -> Result<(), RecordingError> {
        if let Some(o) = &self.open {
            return Err(RecordingError::ClipOpen(o.label.clone()));
        }
        if num_envs == 0 {
            return Err(RecordingError::Invalid(
                "a clip needs at least one env".into(),
            ));
        }
        self.open = Some(OpenClip {
            label: label.into(),
            kind,
            iteration,
            num_envs,
            frames: Vec::new(),
            dones: None,
        });
        Ok(())
    }

    /// Opens a training-rollout clip for `iteration` with `num_envs` envs.
    pub fn begin_clip(
        &mut self,
        label: &str,
        iteration: u32,
        num_envs: usize,
    ) -> Result<(), RecordingError> {
        self.begin(label, ClipKind::Train, iteration, num_envs)
    }

    /// Opens a deterministic-evaluation clip (the policy of `iteration`).
    pub fn begin_eval_clip(
        &mut self,
        label: &str,
        iteration: u32,
        num_envs: usize,
    ) -> Result<(), RecordingError> {
        self.begin(label, ClipKind::Eval, iteration, num_envs)
    }

    /// True while a clip is open.
    pub fn clip_open(&self) -> bool {
        self.open.is_some()
    }

    /// Appends one frame: the qpos of every env, `num_envs * nq` values,
    /// env-major (`env * nq + dof`). Just a copy; encoding happens in `end_clip`.
    pub fn push_frame(&mut self, qpos: &[f32]) -> Result<(), RecordingError> {
        let nq = self.rec.nq;
        let o = self.open.as_mut().ok_or(RecordingError::NoOpenClip)?;
        if qpos.len() != o.num_envs * nq {
            return Err(RecordingError::FrameLength {
                expected: o.num_envs * nq,
                found: qpos.len(),
            });
        }
        if o.dones.is_some() {
            return Err(RecordingError::Invalid(
                "this clip records terminated flags: use push_frame_with_terminated for every frame".into(),
            ));
        }
        o.frames.extend_from_slice(qpos);
        Ok(())
    }

    /// Like [`Recorder::push_frame`], plus one flag per env: true where the
    /// episode terminated (a real failure, not a time-limit truncation) at
    /// this step; `qpos` is then the env's post-autoreset state. The page
    /// flashes those envs. Use it for every frame of a clip or for none.
    pub fn push_frame_with_terminated(
        &mut self,
        qpos: &[f32],
        terminated: &[bool],
    ) -> Result<(), RecordingError> {
        let nq = self.rec.nq;
        let o = self.open.as_mut().ok_or(RecordingError::NoOpenClip)?;
        if qpos.len() != o.num_envs * nq {
            return Err(RecordingError::FrameLength {
                expected: o.num_envs * nq,
                found: qpos.len(),
            });
        }
        if terminated.len() != o.num_envs {
            return Err(RecordingError::FrameLength {
                expected: o.num_envs,
                found: terminated.len(),
            });
        }
        let frames_so_far = o.frames.len() / (o.num_envs * nq);
        let d =
            match &mut o.dones {
                Some(d) => d,
                None if frames_so_far == 0 => o.dones.insert(Vec::new()),
                None => return Err(RecordingError::Invalid(
                    "this clip started without terminated flags: use push_frame for every frame"
                        .into(),
                )),
            };
        d.extend_from_slice(terminated);
        o.frames.extend_from_slice(qpos);
        Ok(())
    }

    /// Appends one frame without an intermediate buffer: `fill(env, slots)`
    /// is called once per env, in order, to write that env's `nq` qpos values
    /// into `slots` (e.g. straight from the batched physics state, converting
    /// from `f64`). `terminated` as in [`Recorder::push_frame_with_terminated`];
    /// pass `None` for clips without termination flags.
    pub fn push_frame_with(
        &mut self,
        terminated: Option<&[bool]>,
        mut fill: impl FnMut(usize, &mut [f32]),
    ) -> Result<(), RecordingError> {
        let nq = self.rec.nq;
        let o = self.open.as_mut().ok_or(RecordingError::NoOpenClip)?;
        let frames_so_far = o.frames.len() / (o.num_envs * nq);
        match (terminated, &o.dones) {
            (Some(t), _) if t.len() != o.num_envs => {
                return Err(RecordingError::FrameLength {
                    expected: o.num_envs,
                    found: t.len(),
                })
            }
            (Some(_), None) if frames_so_far > 0 => {
                return Err(RecordingError::Invalid(
                    "this clip started without terminated flags: pass None for every frame".into(),
                ))
            }
            (None, Some(_)) => {
                return Err(RecordingError::Invalid(
                    "this clip records terminated flags: pass them for every frame".into(),
                ))
            }
            _ => {}
        }
        let start = o.frames.len();
        o.frames.resize(start + o.num_envs * nq, 0.0);
        for (env, slots) in o.frames[start..].chunks_exact_mut(nq).enumerate() {
            fill(env, slots);
        }
        if let Some(t) = terminated {
            o.dones.get_or_insert_with(Vec::new).extend_from_slice(t);
        }
        Ok(())
    }

    /// Closes the open clip, encoding its frames.
    pub fn end_clip(&mut self) -> Result<(), RecordingError> {
        let o = self.open.take().ok_or(RecordingError::NoOpenClip)?;
        if o.frames.is_empty() {
            return Err(RecordingError::EmptyClip(o.label));
        }
        let clip = encode_clip(o, self.rec.nq, self.encoding);
        self.rec.clips.push(clip);
        Ok(())
    }

    /// Appends one iteration's statistics. Non-finite optional values become
    /// `None`; a non-finite throughput is an error.
    pub fn push_iteration(&mut self, stats: IterationStats) -> Result<(), RecordingError> {
        if !stats.env_steps_per_sec.is_finite() {
            return Err(RecordingError::NonFinite("env_steps_per_sec"));
        }
        self.rec.iterations.push(IterationStats {
            episode_return_mean: finite_or_none(stats.episode_return_mean),
            eval_return: finite_or_none(stats.eval_return),
            policy_loss: finite_or_none(stats.policy_loss),
            value_loss: finite_or_none(stats.value_loss),
            entropy: finite_or_none(stats.entropy),
            approx_kl: finite_or_none(stats.approx_kl),
            ..stats
        });
        Ok(())
    }

    /// Records the final deterministic evaluation.
    pub fn set_eval(
        &mut self,
        mean_return: f64,
        num_episodes: usize,
    ) -> Result<(), RecordingError> {
        if !mean_return.is_finite() {
            return Err(RecordingError::NonFinite("eval mean_return"));
        }
        self.rec.eval = Some(EvalSummary {
            mean_return,
            num_episodes,
        });
        Ok(())
    }

    /// Attaches a throughput sweep to show beside the replay.
    pub fn set_sweep(&mut self, points: Vec<SweepPoint>) -> Result<(), RecordingError> {
        crate::sweep_analysis::sorted_points(&points)
            .map_err(|e| RecordingError::Invalid(format!("sweep: {e}")))?;
        self.rec.sweep = Some(points);
        Ok(())
    }

    /// Finishes the recording. A clip still open is closed first (dropped if
    /// it has no frames).
    pub fn finish(mut self) -> Recording {
        if let Some(o) = self.open.take() {
            if !o.frames.is_empty() {
                let clip = encode_clip(o, self.rec.nq, self.encoding);
                self.rec.clips.push(clip);
            }
        }
        self.rec
    }
}

fn encode_clip(o: OpenClip, nq: usize, encoding: Encoding) -> Clip {
    let num_frames = o.frames.len() / (o.num_envs * nq);
    let (offset, scale, bytes) = match encoding {
        Encoding::F32 => (Vec::new(), Vec::new(), codec::f32_to_le(&o.frames)),
        Encoding::I16 => {
            let mut lo = vec![f64::INFINITY; nq];
            let mut hi = vec![f64::NEG_INFINITY; nq];
            for (k, &v) in o.frames.iter().enumerate() {
                if v.is_finite() {
                    let d = k % nq;
                    lo[d] = lo[d].min(f64::from(v));
                    hi[d] = hi[d].max(f64::from(v));
                }
            }
            let mut offset = Vec::with_capacity(nq);
            let mut scale = Vec::with_capacity(nq);
            for d in 0..nq {
                if lo[d] > hi[d] {
                    // No finite value for this dof at all.
                    offset.push(0.0);
                    scale.push(0.0);
                } else {
                    offset.push((lo[d] + hi[d]) / 2.0);
                    scale.push((hi[d] - lo[d]) / 65534.0);
                }
            }
            let q: Vec<i16> = o
                .frames
                .iter()
                .enumerate()
                .map(|(k, &v)| {
                    let d = k % nq;
                    if !v.is_finite() {
                        i16::MIN
                    } else if scale[d] == 0.0 {
                        0
                    } else {
                        ((f64::from(v) - offset[d]) / scale[d])
                            .round()
                            .clamp(-32767.0, 32767.0) as i16
                    }
                })
                .collect();
            (offset, scale, codec::i16_to_le(&q))
        }
    };
    let terminated = o.dones.map(|d| {
        let mut bits = vec![0u8; d.len().div_ceil(8)];
        for (i, &b) in d.iter().enumerate() {
            if b {
                bits[i / 8] |= 1 << (i % 8);
            }
        }
        codec::base64_encode(&bits)
    });
    Clip {
        label: o.label,
        kind: o.kind,
        iteration: o.iteration,
        num_envs: o.num_envs,
        num_frames,
        encoding,
        offset,
        scale,
        data: codec::base64_encode(&bytes),
        terminated,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(i: u32) -> IterationStats {
        IterationStats {
            iteration: i,
            env_steps: u64::from(i + 1) * 8192,
            episode_return_mean: Some(20.0 + 10.0 * f64::from(i)),
            eval_return: if i == 2 { Some(123.5) } else { None },
            env_steps_per_sec: 80_000.0 + f64::from(i),
            policy_loss: Some(-0.01),
            value_loss: Some(3.5),
            entropy: Some(1.4),
            approx_kl: Some(0.004),
        }
    }

    /// Two envs, three frames, a swinging pole; returns (recording, raw frames).
    fn sample(encoding: Encoding) -> (Recording, Vec<Vec<f32>>) {
        let mut r = Recorder::new(
            "cartpole",
            2,
            0.02,
            serde_json::json!({"num_envs": 2, "seed": 0}),
        )
        .with_encoding(encoding);
        r.set_solve_threshold(Some(350.0));
        let frames: Vec<Vec<f32>> = (0..3)
            .map(|t| {
                let t = t as f32;
                vec![0.1 * t, (0.3 * t).sin() * 0.2, -1.5 + t, -0.05 * t]
            })
            .collect();
        r.begin_clip("iteration 0", 0, 2).unwrap();
        for f in &frames {
            r.push_frame(f).unwrap();
        }
        r.end_clip().unwrap();
        for i in 0..3 {
            r.push_iteration(stats(i)).unwrap();
        }
        r.begin_eval_clip("final eval", 2, 2).unwrap();
        for (t, f) in frames.iter().enumerate() {
            r.push_frame_with_terminated(f, &[t == 1, t == 2]).unwrap();
        }
        r.end_clip().unwrap();
        r.set_eval(407.25, 2).unwrap();
        r.set_sweep(vec![
            SweepPoint {
                num_envs: 16,
                env_steps_per_sec: 5e4,
            },
            SweepPoint {
                num_envs: 64,
                env_steps_per_sec: 8e4,
            },
        ])
        .unwrap();
        (r.finish(), frames)
    }

    #[test]
    fn roundtrip_through_a_file_i16() {
        let (rec, frames) = sample(Encoding::I16);
        let dir = std::env::temp_dir().join(format!("horde-lab-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rec.json");
        rec.write(&path).unwrap();
        let back = Recording::read(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back, rec);
        assert_eq!(back.format, FORMAT);
        assert_eq!(back.version, VERSION);
        assert_eq!(back.iterations.len(), 3);
        assert_eq!(back.iterations[2].eval_return, Some(123.5));
        assert_eq!(back.eval.unwrap().mean_return, 407.25);
        assert_eq!(back.clips.len(), 2);
        let c = &back.clips[0];
        assert_eq!((c.num_envs, c.num_frames, c.kind), (2, 3, ClipKind::Train));
        let q = c.decode(2).unwrap();
        let flat: Vec<f32> = frames.concat();
        assert_eq!(q.len(), flat.len());
        for d in 0..2 {
            let vals: Vec<f32> = flat.iter().skip(d).step_by(2).copied().collect();
            let range = vals.iter().cloned().fold(f32::MIN, f32::max)
                - vals.iter().cloned().fold(f32::MAX, f32::min);
            for (k, (&a, &b)) in q.iter().zip(&flat).enumerate().filter(|(k, _)| k % 2 == d) {
                assert!(
                    (a - b).abs() <= range / 65534.0 + 1e-6,
                    "value {k}: {a} vs {b}"
                );
            }
        }
        assert_eq!(c.decode_terminated().unwrap(), None);
        let e = back.eval_clip().unwrap();
        assert_eq!(e.label, "final eval");
        assert_eq!(
            e.decode_terminated().unwrap().unwrap(),
            [false, false, true, false, false, true]
        );
        assert_eq!(back.solve_threshold, Some(350.0));
        assert_eq!(back.sweep.as_ref().unwrap().len(), 2);
    }

    #[test]
    fn f32_encoding_is_exact_and_handles_nan() {
        let (rec, frames) = sample(Encoding::F32);
        let back = Recording::from_json(&rec.to_json()).unwrap();
        assert_eq!(back.clips[0].decode(2).unwrap(), frames.concat());
        let mut r = Recorder::new("t", 1, 0.01, serde_json::Value::Null);
        r.begin_clip("c", 0, 3).unwrap();
        r.push_frame(&[1.0, f32::NAN, 3.0]).unwrap();
        r.push_frame(&[1.0, 2.0, f32::INFINITY]).unwrap();
        r.end_clip().unwrap();
        let q = r.finish().clips[0].decode(1).unwrap();
        assert_eq!(q[0], 1.0);
        assert!(q[1].is_nan() && q[5].is_nan());
        assert!((q[4] - 2.0).abs() < 1e-4 && (q[2] - 3.0).abs() < 1e-4);
    }

    #[test]
    fn constant_dof_quantises_exactly() {
        let mut r = Recorder::new("t", 2, 0.01, serde_json::Value::Null);
        r.begin_clip("c", 0, 1).unwrap();
        for _ in 0..4 {
            r.push_frame(&[0.25, -1.0]).unwrap();
        }
        r.end_clip().unwrap();
        let q = r.finish().clips[0].decode(2).unwrap();
        assert_eq!(q, [0.25, -1.0, 0.25, -1.0, 0.25, -1.0, 0.25, -1.0]);
    }

    #[test]
    fn push_frame_with_matches_push_frame() {
        let frames: Vec<[f64; 6]> = (0..5)
            .map(|t| {
                let t = f64::from(t);
                [0.1 * t, -0.01 * t, 1.0 - t, 0.2, 0.5 * t, t.sin() * 0.1]
            })
            .collect();
        let mut a = Recorder::new("t", 2, 0.02, serde_json::Value::Null);
        let mut b = Recorder::new("t", 2, 0.02, serde_json::Value::Null);
        a.begin_clip("c", 0, 3).unwrap();
        b.begin_clip("c", 0, 3).unwrap();
        for (k, f) in frames.iter().enumerate() {
            let fell = [k == 2, false, k == 4];
            let q: Vec<f32> = f.iter().map(|&v| v as f32).collect();
            a.push_frame_with_terminated(&q, &fell).unwrap();
            b.push_frame_with(Some(&fell), |env, slots| {
                for (d, s) in slots.iter_mut().enumerate() {
                    *s = f[env * 2 + d] as f32;
                }
            })
            .unwrap();
        }
        assert!(b.push_frame_with(None, |_, _| {}).is_err());
        assert!(b.push_frame_with(Some(&[false]), |_, _| {}).is_err());
        a.end_clip().unwrap();
        b.end_clip().unwrap();
        assert_eq!(a.finish(), b.finish());
        let mut c = Recorder::new("t", 1, 0.02, serde_json::Value::Null);
        c.begin_clip("c", 0, 2).unwrap();
        c.push_frame_with(None, |env, s| s[0] = env as f32).unwrap();
        assert!(c.push_frame_with(Some(&[true, false]), |_, _| {}).is_err());
        c.end_clip().unwrap();
        let r = c.finish();
        assert_eq!(r.clips[0].decode(1).unwrap(), [0.0, 1.0]);
        assert_eq!(r.clips[0].terminated, None);
    }

    #[test]
    fn iteration_selection() {
        assert_eq!(select_iterations(36, 5), [0, 9, 18, 26, 35]);
        assert_eq!(select_iterations(3, 5), [0, 1, 2]);
        assert_eq!(select_iterations(10, 1), [9]);
        assert_eq!(select_iterations(1, 4), [0]);
        assert!(select_iterations(0, 4).is_empty());
        assert!(select_iterations(10, 0).is_empty());
    }

    #[test]
    fn recorder_misuse_is_an_error() {
        let mut r = Recorder::new("t", 2, 0.02, serde_json::Value::Null);
        assert!(matches!(
            r.push_frame(&[0.0; 4]),
            Err(RecordingError::NoOpenClip)
        ));
        assert!(matches!(r.end_clip(), Err(RecordingError::NoOpenClip)));
        r.begin_clip("a", 0, 2).unwrap();
        assert!(matches!(r.begin_clip("b", 0, 2), Err(RecordingError::ClipOpen(l)) if l == "a"));
        assert!(matches!(
            r.push_frame(&[0.0; 3]),
            Err(RecordingError::FrameLength {
                expected: 4,
                found: 3
            })
        ));
        assert!(matches!(r.end_clip(), Err(RecordingError::EmptyClip(_))));
        r.begin_clip("a", 0, 2).unwrap();
        r.push_frame(&[0.0; 4]).unwrap();
        assert!(r
            .push_frame_with_terminated(&[0.0; 4], &[false; 2])
            .is_err());
        assert!(matches!(
            r.push_iteration(IterationStats {
                env_steps_per_sec: f64::NAN,
                ..stats(0)
            }),
            Err(RecordingError::NonFinite(_))
        ));
        r.push_iteration(IterationStats {
            episode_return_mean: Some(f64::NAN),
            ..stats(0)
        })
        .unwrap();
        assert!(r.set_eval(f64::INFINITY, 1).is_err());
        // finish closes the open clip.
        let rec = r.finish();
        assert_eq!(rec.clips.len(), 1);
        assert_eq!(rec.iterations[0].episode_return_mean, None);
        assert!(Recording::from_json(&rec.to_json()).is_ok());
    }

    #[test]
    fn reading_rejects_wrong_files_clearly() {
        let (rec, _) = sample(Encoding::I16);
        let good: serde_json::Value = serde_json::from_str(&rec.to_json()).unwrap();
        let with = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut v = good.clone();
            f(&mut v);
            Recording::from_json(&v.to_string())
                .unwrap_err()
                .to_string()
        };
        let e = with(&|v| v["format"] = "horde-sweep".into());
        assert!(
            e.contains("not a horde recording") && e.contains("horde-sweep"),
            "{e}"
        );
        let e = with(&|v| {
            v.as_object_mut().unwrap().remove("format");
        });
        assert!(e.contains("missing"), "{e}");
        let e = with(&|v| v["version"] = 2.into());
        assert!(e.contains("unsupported recording version 2"), "{e}");
        let e = with(&|v| v["nq"] = 3.into());
        assert!(
            e.contains("expected num_frames 3 x num_envs 2 x nq 3"),
            "{e}"
        );
        let e = with(&|v| v["clips"][0]["num_frames"] = 4.into());
        assert!(
            e.contains("clip \"iteration 0\" data holds 24 bytes"),
            "{e}"
        );
        let e = with(&|v| v["clips"][0]["data"] = "!!!!".into());
        assert!(e.contains("invalid base64"), "{e}");
        let e = with(&|v| v["clips"][1]["terminated"] = "AAAA".into());
        assert!(e.contains("terminated holds 3 bytes"), "{e}");
        let e = with(&|v| v["clips"][0]["scale"] = serde_json::json!([1.0]));
        assert!(e.contains("expected nq = 2"), "{e}");
        let e = with(&|v| v["control_dt"] = 0.into());
        assert!(e.contains("control_dt"), "{e}");
        let e = with(&|v| v["clips"][0]["num_envs"] = 0.into());
        assert!(e.contains("at least 1"), "{e}");
        let e = with(&|v| v["sweep"][1]["num_envs"] = 16.into());
        assert!(e.contains("more than once"), "{e}");
        let e = with(&|v| {
            v.as_object_mut().unwrap().remove("clips");
        });
        assert!(e.contains("clips"), "{e}");
        assert!(Recording::from_json("{")
            .unwrap_err()
            .to_string()
            .contains("not a valid recording"));
        let missing = Recording::read(Path::new("/nonexistent/rec.json"))
            .unwrap_err()
            .to_string();
        assert!(missing.starts_with("/nonexistent/rec.json"), "{missing}");
    }
}
