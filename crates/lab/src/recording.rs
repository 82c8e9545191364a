//! The replay recording: what `horde train --record PATH.json` writes and
//! `horde replay` reads.
//!
//! # Format (version 2)
//!
//! One JSON object:
//!
//! ```text
//! {
//!   "format": "horde-recording", "version": 2,
//!   "task": "hopper", "horde_version": "0.1.0",
//!   "config": { ...the training config, free-form... },
//!   "control_dt": 0.008,           // seconds per control step (one frame)
//!   "scene": {
//!     "bodies": ["torso", "thigh", "leg", "foot"],   // MuJoCo's bodies 1..nbody
//!     "geoms": [ {"name":"floor", "type":"plane", "size":[20,20,0.125], "body":null,
//!                 "pos":[0,0,0], "quat":[1,0,0,0], "rgba":[0.8,0.9,0.8,1]}, ... ],
//!     "camera": {"mode":"planar", "normal":[0,1,0], "track":0}
//!   },
//!   "solve_threshold": 350.0,      // optional
//!   "iterations": [ {"iteration":0, "env_steps":8192, "episode_return_mean":21.3,
//!                    "eval_return":null, "env_steps_per_sec":80123.0,
//!                    "policy_loss":..., "value_loss":..., "entropy":..., "approx_kl":...}, ... ],
//!   "clips": [ {"label":"iteration 10", "kind":"train", "iteration":10,
//!               "num_envs":36, "num_frames":200, "encoding":"i16",
//!               "offset":[...width], "scale":[...width], "data":"<base64>",
//!               "terminated":"<base64>"}, ... ],
//!   "eval": {"mean_return":407.2, "num_episodes":64},   // optional
//!   "sweep": [ {"num_envs":16, "env_steps_per_sec":50154.0}, ... ]  // optional
//! }
//! ```
//!
//! A frame holds the pose of every body of the scene for each recorded env:
//! `width = 7 x bodies` values per env, `xpos` (3) then `xquat` (4, `w x y
//! z`) of each body in order, as MuJoCo's kinematics computes them from the
//! env's `qpos`. The page places each geom at its body's pose
//! (`geom_pos`/`geom_quat` in the body frame; world geoms are static), so it
//! needs no joint or kinematics code of its own and draws any model.
//! Clips are frame-major: value `k = (frame * num_envs + env) * width + j`.
//! `data` is standard padded base64 (what the browser's `atob` reads) of
//! little-endian numbers:
//!
//! * `"encoding": "i16"` (the default): one `i16` per value, per-channel
//!   affine quantisation over the clip, `value = offset[j] + scale[j] * q`,
//!   with `q` in `-32767..=32767` spanning the clip's min..max of that
//!   channel (error at most `scale/2`: 0.15 mm over a 20 m run, 1.5e-5 in a
//!   quaternion component). `q = -32768` marks a non-finite value (decoded
//!   as NaN). A constant channel (`scale[j] == 0`: the `y` of a planar
//!   walker's bodies, two components of their quaternions) is `offset[j]`
//!   in every frame and is left out of `data`, which holds the other
//!   channels in the same order.
//! * `"encoding": "f32"`: one `f32` per value, exact; `offset`/`scale` empty.
//!
//! `terminated` (optional) is a bitset, one bit per `(frame, env)` in the same
//! order, least significant bit first within each byte: 1 where the episode
//! ended by a real failure at that step (the task's termination rule; not a
//! time-limit truncation). The frame then holds the env's post-autoreset
//! state, as the env holds it.
//!
//! Size: 36 envs x 200 frames x 4 bodies (Hopper) in i16 is 400 KiB raw,
//! 540 KiB in base64.
//!
//! Version 1 (cart-pole qpos only, before the page drew any model) is not
//! read: record the run again.

use crate::codec;
use crate::sweep_analysis::SweepPoint;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `format` tag of a recording.
pub const FORMAT: &str = "horde-recording";
/// The recording format version this crate writes and reads.
pub const VERSION: u32 = 2;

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
    #[error("frame has {found} values, expected num_envs * width = {expected}")]
    FrameLength {
        /// num_envs * width (or num_envs for terminated flags).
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

/// How a clip's values are stored (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Per-channel affine 16-bit quantisation.
    #[default]
    I16,
    /// Exact 32-bit floats.
    F32,
}

/// One recorded clip: the body poses of every recorded env per control step.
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
    /// Per-channel offsets (`i16` only).
    #[serde(default)]
    pub offset: Vec<f64>,
    /// Per-channel scales (`i16` only).
    #[serde(default)]
    pub scale: Vec<f64>,
    /// Base64 of the little-endian values.
    pub data: String,
    /// Base64 of the terminated bitset, if recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub terminated: Option<String>,
}

impl Clip {
    /// Decodes the values, frame-major (`(frame * num_envs + env) * width + j`).
    pub fn decode(&self, width: usize) -> Result<Vec<f32>, RecordingError> {
        let bytes = codec::base64_decode(&self.data)
            .map_err(|e| RecordingError::Invalid(format!("clip {:?} data: {e}", self.label)))?;
        let points = self.num_frames * self.num_envs;
        if self.encoding == Encoding::I16
            && (self.offset.len() != width || self.scale.len() != width)
        {
            return Err(RecordingError::Invalid(format!(
                "clip {:?} has {} offsets and {} scales, expected width = {width}",
                self.label,
                self.offset.len(),
                self.scale.len()
            )));
        }
        // i16 leaves out the constant channels (scale 0)
        let (stored, per_value) = match self.encoding {
            Encoding::I16 => (self.scale.iter().filter(|&&s| s != 0.0).count(), 2),
            Encoding::F32 => (width, 4),
        };
        if bytes.len() != points * stored * per_value {
            return Err(RecordingError::Invalid(format!(
                "clip {:?} data holds {} bytes, expected num_frames {} x num_envs {} x {stored} \
                 stored of width {width} x {per_value} = {}",
                self.label,
                bytes.len(),
                self.num_frames,
                self.num_envs,
                points * stored * per_value
            )));
        }
        Ok(match self.encoding {
            Encoding::F32 => codec::le_to_f32(&bytes),
            Encoding::I16 => {
                let q = codec::le_to_i16(&bytes);
                let mut next = q.iter();
                let mut out = Vec::with_capacity(points * width);
                for _ in 0..points {
                    for d in 0..width {
                        let v = match self.scale[d] {
                            0.0 => self.offset[d],
                            s => match *next.next().expect("length checked") {
                                i16::MIN => f64::NAN,
                                q => self.offset[d] + s * f64::from(q),
                            },
                        };
                        out.push(v as f32);
                    }
                }
                out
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

    fn validate(&self, width: usize) -> Result<(), RecordingError> {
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
        self.decode(width)?;
        self.decode_terminated()?;
        Ok(())
    }
}

/// Values per body in a frame: `xpos` (3) then `xquat` (4, `w x y z`).
pub const POSE: usize = 7;

/// The geom shapes the page draws (MJCF's spelling).
pub const GEOM_TYPES: &[&str] = &["plane", "sphere", "capsule", "ellipsoid", "cylinder", "box"];

/// One geom of the scene, as MuJoCo's model holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneGeom {
    /// `geom_name` (may be empty).
    #[serde(default)]
    pub name: String,
    /// `geom_type`, one of [`GEOM_TYPES`].
    #[serde(rename = "type")]
    pub kind: String,
    /// `geom_size` (half-sizes, radius, half-length as MuJoCo stores them).
    pub size: [f64; 3],
    /// Index into [`Scene::bodies`] of the body it is fixed to; `None` for
    /// the world (a static geom, drawn at `pos`/`quat` in every frame).
    pub body: Option<usize>,
    /// `geom_pos`: position in the body frame.
    pub pos: [f64; 3],
    /// `geom_quat`: orientation in the body frame (`w x y z`).
    pub quat: [f64; 4],
    /// `geom_rgba`.
    pub rgba: [f64; 4],
}

/// How the page looks at each env.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraMode {
    /// Orthographic, looking along the normal of the plane the model moves
    /// in (a side view of the planar walkers, a top view of Reacher).
    Planar,
    /// Perspective, from above and behind (free-moving models, e.g. Ant).
    Perspective,
}

/// The camera of the page.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Orthographic planar view or perspective.
    pub mode: CameraMode,
    /// [`CameraMode::Planar`]: the unit normal of the plane of motion, the
    /// direction the camera looks in; ignored otherwise.
    pub normal: [f64; 3],
    /// Index into [`Scene::bodies`] of the body the camera follows (the
    /// root of the model's tree) when the clip moves it far.
    pub track: usize,
}

/// What the clips show: the bodies whose poses each frame holds, and the
/// geoms drawn on them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The bodies of the model (MuJoCo's bodies `1..nbody`, the world
    /// left out), by name; a frame holds [`POSE`] values of each, in this
    /// order.
    pub bodies: Vec<String>,
    /// Every geom of the model.
    pub geoms: Vec<SceneGeom>,
    /// The camera.
    pub camera: Camera,
}

impl Scene {
    /// Values per env in a frame: [`POSE`] per body.
    pub fn width(&self) -> usize {
        POSE * self.bodies.len()
    }

    /// Checks that the page can draw it: at least one body, known geom
    /// types, finite numbers, body and tracked indices in range, a unit
    /// planar normal.
    pub fn validate(&self) -> Result<(), RecordingError> {
        let bad = |m: String| Err(RecordingError::Invalid(format!("scene: {m}")));
        if self.bodies.is_empty() {
            return bad("no bodies (a clip would hold nothing)".into());
        }
        for (i, g) in self.geoms.iter().enumerate() {
            if !GEOM_TYPES.contains(&g.kind.as_str()) {
                return bad(format!(
                    "geom {i} has type {:?}, expected one of {}",
                    g.kind,
                    GEOM_TYPES.join(", ")
                ));
            }
            if let Some(b) = g.body.filter(|&b| b >= self.bodies.len()) {
                return bad(format!(
                    "geom {i} is on body {b}, but there are {} bodies",
                    self.bodies.len()
                ));
            }
            let numbers = g.size.iter().chain(&g.pos).chain(&g.quat).chain(&g.rgba);
            if numbers.clone().any(|v| !v.is_finite()) {
                return bad(format!("geom {i} has a non-finite size, pos, quat or rgba"));
            }
        }
        let c = &self.camera;
        if c.track >= self.bodies.len() {
            return bad(format!(
                "the camera tracks body {}, but there are {} bodies",
                c.track,
                self.bodies.len()
            ));
        }
        let n2: f64 = c.normal.iter().map(|v| v * v).sum();
        if c.mode == CameraMode::Planar && !(n2 - 1.0).abs().lt(&1e-6) {
            return bad(format!(
                "the planar camera's normal {:?} is not a unit vector",
                c.normal
            ));
        }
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
    /// What the clips show: the bodies whose poses they hold, the geoms
    /// to draw on them, the camera.
    pub scene: Scene,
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

    /// Checks internal consistency: a drawable scene, a positive control_dt,
    /// every clip's data size matching its num_frames x num_envs x
    /// [`Scene::width`], finite evaluation.
    pub fn validate(&self) -> Result<(), RecordingError> {
        if self.format != FORMAT {
            return Err(RecordingError::WrongFormat(format!("{:?}", self.format)));
        }
        if self.version != VERSION {
            return Err(RecordingError::UnsupportedVersion {
                found: self.version.to_string(),
            });
        }
        self.scene.validate()?;
        if !(self.control_dt.is_finite() && self.control_dt > 0.0) {
            return Err(RecordingError::Invalid(format!(
                "control_dt must be a positive number, got {}",
                self.control_dt
            )));
        }
        for c in &self.clips {
            c.validate(self.scene.width())?;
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
/// use horde_lab::recording::{Camera, CameraMode, IterationStats, Recorder, Scene, SceneGeom};
/// // one body carrying a sphere, seen from the side
/// let scene = Scene {
///     bodies: vec!["ball".into()],
///     geoms: vec![SceneGeom {
///         name: "ball".into(), kind: "sphere".into(), size: [0.1, 0.0, 0.0], body: Some(0),
///         pos: [0.0; 3], quat: [1.0, 0.0, 0.0, 0.0], rgba: [0.8, 0.6, 0.4, 1.0],
///     }],
///     camera: Camera { mode: CameraMode::Planar, normal: [0.0, 1.0, 0.0], track: 0 },
/// };
/// let mut rec = Recorder::new("ball", scene, 0.02, serde_json::json!({"num_envs": 2})).unwrap();
/// rec.begin_clip("iteration 0", 0, 2).unwrap();
/// // per env: the body's xpos (3) and xquat (4)
/// rec.push_frame(&[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
///     .unwrap();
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
    /// Starts a recording for `task` whose clips show `scene`, with
    /// `control_dt` seconds per frame; `config` is stored as-is. An invalid
    /// scene is an error.
    pub fn new(
        task: &str,
        scene: Scene,
        control_dt: f64,
        config: serde_json::Value,
    ) -> Result<Recorder, RecordingError> {
        scene.validate()?;
        Ok(Recorder {
            rec: Recording {
                format: FORMAT.into(),
                version: VERSION,
                task: task.into(),
                horde_version: env!("CARGO_PKG_VERSION").into(),
                config,
                control_dt,
                scene,
                solve_threshold: None,
                iterations: Vec::new(),
                clips: Vec::new(),
                eval: None,
                sweep: None,
            },
            encoding: Encoding::I16,
            open: None,
        })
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

    /// Renames the open clip (e.g. once it is known to span several
    /// iterations); nothing happens when no clip is open.
    pub fn set_open_label(&mut self, label: &str) {
        if let Some(o) = &mut self.open {
            o.label = label.into();
        }
    }

    /// Appends one frame: the body poses of every env, `num_envs * width`
    /// values, env-major (`env * width + j`, see [`Scene::width`]). Just a
    /// copy; encoding happens in `end_clip`.
    pub fn push_frame(&mut self, poses: &[f32]) -> Result<(), RecordingError> {
        let width = self.rec.scene.width();
        let o = self.open.as_mut().ok_or(RecordingError::NoOpenClip)?;
        if poses.len() != o.num_envs * width {
            return Err(RecordingError::FrameLength {
                expected: o.num_envs * width,
                found: poses.len(),
            });
        }
        if o.dones.is_some() {
            return Err(RecordingError::Invalid(
                "this clip records terminated flags: use push_frame_with_terminated for every frame".into(),
            ));
        }
        o.frames.extend_from_slice(poses);
        Ok(())
    }

    /// Like [`Recorder::push_frame`], plus one flag per env: true where the
    /// episode terminated (a real failure, not a time-limit truncation) at
    /// this step; `poses` are then the env's post-autoreset state. The page
    /// flashes those envs. Use it for every frame of a clip or for none.
    pub fn push_frame_with_terminated(
        &mut self,
        poses: &[f32],
        terminated: &[bool],
    ) -> Result<(), RecordingError> {
        let width = self.rec.scene.width();
        let o = self.open.as_mut().ok_or(RecordingError::NoOpenClip)?;
        if poses.len() != o.num_envs * width {
            return Err(RecordingError::FrameLength {
                expected: o.num_envs * width,
                found: poses.len(),
            });
        }
        if terminated.len() != o.num_envs {
            return Err(RecordingError::FrameLength {
                expected: o.num_envs,
                found: terminated.len(),
            });
        }
        let frames_so_far = o.frames.len() / (o.num_envs * width);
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
        o.frames.extend_from_slice(poses);
        Ok(())
    }

    /// Appends one frame without an intermediate buffer: `fill(env, slots)`
    /// is called once per env, in order, to write that env's `width` pose values
    /// into `slots` (e.g. straight from the batched physics state, converting
    /// from `f64`). `terminated` as in [`Recorder::push_frame_with_terminated`];
    /// pass `None` for clips without termination flags.
    pub fn push_frame_with(
        &mut self,
        terminated: Option<&[bool]>,
        mut fill: impl FnMut(usize, &mut [f32]),
    ) -> Result<(), RecordingError> {
        let width = self.rec.scene.width();
        let o = self.open.as_mut().ok_or(RecordingError::NoOpenClip)?;
        let frames_so_far = o.frames.len() / (o.num_envs * width);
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
        o.frames.resize(start + o.num_envs * width, 0.0);
        for (env, slots) in o.frames[start..].chunks_exact_mut(width).enumerate() {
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
        let clip = encode_clip(o, self.rec.scene.width(), self.encoding);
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
                let clip = encode_clip(o, self.rec.scene.width(), self.encoding);
                self.rec.clips.push(clip);
            }
        }
        self.rec
    }
}

fn encode_clip(o: OpenClip, width: usize, encoding: Encoding) -> Clip {
    let num_frames = o.frames.len() / (o.num_envs * width);
    let (offset, scale, bytes) = match encoding {
        Encoding::F32 => (Vec::new(), Vec::new(), codec::f32_to_le(&o.frames)),
        Encoding::I16 => {
            let mut lo = vec![f64::INFINITY; width];
            let mut hi = vec![f64::NEG_INFINITY; width];
            let mut nonfinite = vec![false; width];
            for (k, &v) in o.frames.iter().enumerate() {
                let d = k % width;
                if v.is_finite() {
                    lo[d] = lo[d].min(f64::from(v));
                    hi[d] = hi[d].max(f64::from(v));
                } else {
                    nonfinite[d] = true;
                }
            }
            let mut offset = Vec::with_capacity(width);
            let mut scale = Vec::with_capacity(width);
            for d in 0..width {
                if lo[d] > hi[d] {
                    // No finite value for this channel at all: stored, all NaN.
                    offset.push(0.0);
                    scale.push(1.0);
                } else if lo[d] == hi[d] {
                    // Constant: scale 0 leaves it out of `data` unless a
                    // non-finite value must be marked.
                    offset.push(lo[d]);
                    scale.push(if nonfinite[d] { 1.0 } else { 0.0 });
                } else {
                    offset.push((lo[d] + hi[d]) / 2.0);
                    scale.push((hi[d] - lo[d]) / 65534.0);
                }
            }
            let q: Vec<i16> = o
                .frames
                .iter()
                .enumerate()
                .filter(|(k, _)| scale[k % width] != 0.0)
                .map(|(k, &v)| {
                    let d = k % width;
                    if !v.is_finite() {
                        i16::MIN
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
pub(crate) mod tests {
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

    /// A scene of `n` bodies with a box on each and a floor.
    pub(crate) fn scene(n: usize) -> Scene {
        let mut geoms = vec![SceneGeom {
            name: "floor".into(),
            kind: "plane".into(),
            size: [0.0, 0.0, 1.0],
            body: None,
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            rgba: [0.8, 0.9, 0.8, 1.0],
        }];
        geoms.extend((0..n).map(|b| SceneGeom {
            name: format!("g{b}"),
            kind: "box".into(),
            size: [0.2, 0.1, 0.1],
            body: Some(b),
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            rgba: [0.5, 0.5, 0.5, 1.0],
        }));
        Scene {
            bodies: (0..n).map(|b| format!("b{b}")).collect(),
            geoms,
            camera: Camera {
                mode: CameraMode::Planar,
                normal: [0.0, 1.0, 0.0],
                track: 0,
            },
        }
    }

    /// One body's pose per env at time `t`: a box sliding and turning.
    fn pose(t: f32, env: usize) -> [f32; POSE] {
        let a = 0.3 * t + env as f32;
        [
            0.1 * t - env as f32,
            0.0,
            1.0,
            (a / 2.0).cos(),
            0.0,
            (a / 2.0).sin(),
            0.0,
        ]
    }

    /// Two envs, three frames, one body; returns (recording, raw frames).
    fn sample(encoding: Encoding) -> (Recording, Vec<Vec<f32>>) {
        let mut r = Recorder::new(
            "cartpole",
            scene(1),
            0.02,
            serde_json::json!({"num_envs": 2, "seed": 0}),
        )
        .unwrap()
        .with_encoding(encoding);
        r.set_solve_threshold(Some(350.0));
        let frames: Vec<Vec<f32>> = (0..3)
            .map(|t| (0..2).flat_map(|e| pose(t as f32, e)).collect())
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
        assert_eq!(back.scene, scene(1));
        assert_eq!(back.iterations.len(), 3);
        assert_eq!(back.iterations[2].eval_return, Some(123.5));
        assert_eq!(back.eval.unwrap().mean_return, 407.25);
        assert_eq!(back.clips.len(), 2);
        let c = &back.clips[0];
        assert_eq!((c.num_envs, c.num_frames, c.kind), (2, 3, ClipKind::Train));
        let q = c.decode(POSE).unwrap();
        let flat: Vec<f32> = frames.concat();
        assert_eq!(q.len(), flat.len());
        for d in 0..POSE {
            let vals: Vec<f32> = flat.iter().skip(d).step_by(POSE).copied().collect();
            let range = vals.iter().cloned().fold(f32::MIN, f32::max)
                - vals.iter().cloned().fold(f32::MAX, f32::min);
            for (k, (&a, &b)) in q
                .iter()
                .zip(&flat)
                .enumerate()
                .filter(|(k, _)| k % POSE == d)
            {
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
        assert_eq!(back.clips[0].decode(POSE).unwrap(), frames.concat());
        let mut r = Recorder::new("t", scene(1), 0.01, serde_json::Value::Null).unwrap();
        r.begin_clip("c", 0, 1).unwrap();
        let mut a = [1.0; POSE];
        a[1] = f32::NAN;
        a[2] = 3.0;
        let mut b = [1.0; POSE];
        b[1] = 2.0;
        b[2] = f32::INFINITY;
        r.push_frame(&a).unwrap();
        r.push_frame(&b).unwrap();
        r.end_clip().unwrap();
        let q = r.finish().clips[0].decode(POSE).unwrap();
        assert_eq!(q[0], 1.0);
        assert!(q[1].is_nan() && q[POSE + 2].is_nan());
        assert!((q[POSE + 1] - 2.0).abs() < 1e-4 && (q[2] - 3.0).abs() < 1e-4);
    }

    #[test]
    fn constant_channel_quantises_exactly() {
        let mut r = Recorder::new("t", scene(1), 0.01, serde_json::Value::Null).unwrap();
        r.begin_clip("c", 0, 1).unwrap();
        let f = [0.25, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        for _ in 0..4 {
            r.push_frame(&f).unwrap();
        }
        r.end_clip().unwrap();
        let q = r.finish().clips[0].decode(POSE).unwrap();
        assert_eq!(q, f.repeat(4));
    }

    #[test]
    fn constant_channels_are_left_out_unless_they_mark_nan() {
        let (rec, frames) = sample(Encoding::I16);
        let c = &rec.clips[0];
        // y, z and two quaternion components never change: 3 of 7 stored
        assert_eq!(c.scale.iter().filter(|&&s| s == 0.0).count(), 4);
        assert_eq!(codec::base64_decode(&c.data).unwrap().len(), 3 * 2 * 3 * 2);
        let q = c.decode(POSE).unwrap();
        let flat = frames.concat();
        for k in [1, 2, 4, 6, 8, 9, 11, 13] {
            assert_eq!(q[k], flat[k], "constant channel value {k} is exact");
        }
        // a constant channel with a NaN in it is stored, so the NaN survives
        let mut r = Recorder::new("t", scene(1), 0.01, serde_json::Value::Null).unwrap();
        r.begin_clip("c", 0, 1).unwrap();
        r.push_frame(&[1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
        r.push_frame(&[1.0, f32::NAN, 3.0, 1.0, 0.0, 0.0, 0.0])
            .unwrap();
        r.end_clip().unwrap();
        let q = r.finish().clips[0].decode(POSE).unwrap();
        assert_eq!(q[1], 2.0);
        assert!(q[POSE + 1].is_nan());
        assert_eq!(q[POSE], 1.0);
    }

    #[test]
    fn push_frame_with_matches_push_frame() {
        let frames: Vec<Vec<f64>> = (0..5)
            .map(|t| {
                (0..3)
                    .flat_map(|e| pose(t as f32, e).map(f64::from))
                    .collect()
            })
            .collect();
        let mut a = Recorder::new("t", scene(1), 0.02, serde_json::Value::Null).unwrap();
        let mut b = Recorder::new("t", scene(1), 0.02, serde_json::Value::Null).unwrap();
        a.begin_clip("c", 0, 3).unwrap();
        b.begin_clip("c", 0, 3).unwrap();
        for (k, f) in frames.iter().enumerate() {
            let fell = [k == 2, false, k == 4];
            let q: Vec<f32> = f.iter().map(|&v| v as f32).collect();
            a.push_frame_with_terminated(&q, &fell).unwrap();
            b.push_frame_with(Some(&fell), |env, slots| {
                for (d, s) in slots.iter_mut().enumerate() {
                    *s = f[env * POSE + d] as f32;
                }
            })
            .unwrap();
        }
        assert!(b.push_frame_with(None, |_, _| {}).is_err());
        assert!(b.push_frame_with(Some(&[false]), |_, _| {}).is_err());
        a.end_clip().unwrap();
        b.end_clip().unwrap();
        assert_eq!(a.finish(), b.finish());
        let mut c = Recorder::new("t", scene(1), 0.02, serde_json::Value::Null).unwrap();
        c.begin_clip("c", 0, 2).unwrap();
        c.push_frame_with(None, |env, s| s[0] = env as f32).unwrap();
        assert!(c.push_frame_with(Some(&[true, false]), |_, _| {}).is_err());
        c.end_clip().unwrap();
        let r = c.finish();
        let q = r.clips[0].decode(POSE).unwrap();
        assert_eq!((q[0], q[POSE]), (0.0, 1.0));
        assert_eq!(r.clips[0].terminated, None);
    }

    #[test]
    fn scenes_the_page_cannot_draw_are_refused() {
        let err = |f: &dyn Fn(&mut Scene)| {
            let mut s = scene(2);
            f(&mut s);
            Recorder::new("t", s, 0.01, serde_json::Value::Null)
                .err()
                .expect("refused")
                .to_string()
        };
        assert!(err(&|s| s.bodies.clear()).contains("no bodies"));
        let e = err(&|s| s.geoms[1].kind = "mesh".into());
        assert!(
            e.contains("geom 1 has type \"mesh\"") && e.contains("capsule"),
            "{e}"
        );
        assert!(err(&|s| s.geoms[2].body = Some(2)).contains("geom 2 is on body 2"));
        assert!(err(&|s| s.geoms[0].size[0] = f64::NAN).contains("non-finite"));
        assert!(err(&|s| s.camera.track = 5).contains("tracks body 5"));
        assert!(err(&|s| s.camera.normal = [0.0, 2.0, 0.0]).contains("not a unit vector"));
        assert_eq!(scene(2).width(), 14);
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
        let mut r = Recorder::new("t", scene(1), 0.02, serde_json::Value::Null).unwrap();
        assert!(matches!(
            r.push_frame(&[0.0; 14]),
            Err(RecordingError::NoOpenClip)
        ));
        assert!(matches!(r.end_clip(), Err(RecordingError::NoOpenClip)));
        r.begin_clip("a", 0, 2).unwrap();
        assert!(matches!(r.begin_clip("b", 0, 2), Err(RecordingError::ClipOpen(l)) if l == "a"));
        assert!(matches!(
            r.push_frame(&[0.0; 3]),
            Err(RecordingError::FrameLength {
                expected: 14,
                found: 3
            })
        ));
        assert!(matches!(r.end_clip(), Err(RecordingError::EmptyClip(_))));
        r.begin_clip("a", 0, 2).unwrap();
        r.push_frame(&[0.0; 14]).unwrap();
        assert!(r
            .push_frame_with_terminated(&[0.0; 14], &[false; 2])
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
        let e = with(&|v| v["version"] = 1.into());
        assert!(e.contains("unsupported recording version 1"), "{e}");
        let e = with(&|v| {
            v["scene"]["bodies"]
                .as_array_mut()
                .unwrap()
                .push("b1".into())
        });
        assert!(
            e.contains("has 7 offsets and 7 scales, expected width = 14"),
            "{e}"
        );
        let e = with(&|v| v["scene"]["camera"]["track"] = 3.into());
        assert!(e.contains("tracks body 3"), "{e}");
        let e = with(&|v| v["clips"][0]["num_frames"] = 4.into());
        assert!(
            e.contains("clip \"iteration 0\" data holds 36 bytes")
                && e.contains("x 3 stored of width 7"),
            "{e}"
        );
        let e = with(&|v| v["clips"][0]["data"] = "!!!!".into());
        assert!(e.contains("invalid base64"), "{e}");
        let e = with(&|v| v["clips"][1]["terminated"] = "AAAA".into());
        assert!(e.contains("terminated holds 3 bytes"), "{e}");
        let e = with(&|v| v["clips"][0]["scale"] = serde_json::json!([1.0]));
        assert!(e.contains("expected width = 7"), "{e}");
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
