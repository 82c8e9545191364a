//! Checkpoints as safetensors: the policy (actor, log_std), the critic, and
//! the Adam state as tensors; the config, progress, per-iteration records and
//! the env state (so `--resume` continues bit for bit) as metadata. Written
//! atomically (temp file + rename). Version 3 adds a SHA-256 checksum of the
//! tensors and the metadata (metadata key `checksum`), so a changed byte is
//! reported as a corrupt checkpoint; non-finite weights are refused alike.
//! Version 4 adds the normalisers' state (`obs_rms.*`, `ret_rms.*` as F64
//! tensors); version 2 (no checksum) and 3 files are still read, their
//! normalisers at the start state.

use crate::metrics::{write_atomic, IterationRecord};
use crate::net::Net;
use crate::normalize::{RewardScaler, RunningMeanStd};
use crate::train::{TrainError, Trainer};
use crate::PpoConfig;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::Path;

const FORMAT: &str = "horde-ppo-checkpoint";
const VERSION: &str = "4";
/// Read, without the normalisers' state.
const V3: &str = "3";
/// Read without a checksum.
const OLD_VERSION: &str = "2";
const CHECKSUM_KEY: &str = "checksum";

fn err(path: &Path, message: impl ToString) -> TrainError {
    TrainError::Checkpoint {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

fn corrupt(path: &Path, what: impl std::fmt::Display) -> TrainError {
    err(path, format!("corrupt checkpoint: {what}"))
}

/// SHA-256 over the metadata (every key but the checksum, in key order) and
/// the tensors (in name order: name, dtype, shape, bytes), as hex.
fn checksum<'a>(
    meta: &HashMap<String, String>,
    tensors: impl IntoIterator<Item = (&'a str, &'a str, &'a [usize], &'a [u8])>,
) -> String {
    let mut h = Sha256::new();
    let mut keys: Vec<&String> = meta.keys().filter(|k| *k != CHECKSUM_KEY).collect();
    keys.sort();
    for k in keys {
        for part in [k.as_bytes(), &[0], meta[k].as_bytes(), &[0]] {
            h.update(part);
        }
    }
    let mut ts: Vec<_> = tensors.into_iter().collect();
    ts.sort_by(|a, b| a.0.cmp(b.0));
    for (name, dtype, shape, data) in ts {
        h.update(name.as_bytes());
        h.update([0]);
        h.update(dtype.as_bytes());
        h.update([0]);
        h.update((shape.len() as u64).to_le_bytes());
        for &d in shape {
            h.update((d as u64).to_le_bytes());
        }
        h.update((data.len() as u64).to_le_bytes());
        h.update(data);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn f32_bytes(x: &[f32]) -> Vec<u8> {
    x.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn f64_bytes(x: &[f64]) -> Vec<u8> {
    x.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The named f64 tensors of the normalisers, in checkpoint order.
fn norm_tensors(trainer: &Trainer) -> Vec<(String, Vec<usize>, Vec<u8>)> {
    let (o, r) = (&trainer.obs_rms, &trainer.reward_scaler);
    [
        ("obs_rms.mean", o.mean.as_slice()),
        ("obs_rms.var", o.var.as_slice()),
        ("obs_rms.count", std::slice::from_ref(&o.count)),
        ("ret_rms.mean", r.rms.mean.as_slice()),
        ("ret_rms.var", r.rms.var.as_slice()),
        ("ret_rms.count", std::slice::from_ref(&r.rms.count)),
        ("ret_rms.returns", r.returns.as_slice()),
    ]
    .into_iter()
    .map(|(n, v)| (n.to_string(), vec![v.len()], f64_bytes(v)))
    .collect()
}

/// The named f32 tensors of a network state, in checkpoint order.
fn tensors(net: &Net) -> Vec<(String, Vec<usize>, Vec<u8>)> {
    let mut out = Vec::new();
    for (prefix, mlp) in [("actor", &net.actor), ("critic", &net.critic)] {
        for t in mlp.layout() {
            let data = &mlp.params()[t.offset..t.offset + t.len()];
            out.push((
                format!("{prefix}.{}", t.name),
                t.shape.clone(),
                f32_bytes(data),
            ));
        }
    }
    out.push((
        "actor.log_std".into(),
        vec![net.log_std.len()],
        f32_bytes(&net.log_std),
    ));
    for (name, adam) in [
        ("actor", &net.adam_actor),
        ("log_std", &net.adam_log_std),
        ("critic", &net.adam_critic),
    ] {
        out.push((
            format!("optim.{name}.m"),
            vec![adam.len()],
            f32_bytes(adam.m()),
        ));
        out.push((
            format!("optim.{name}.v"),
            vec![adam.len()],
            f32_bytes(adam.v()),
        ));
    }
    out
}

/// Writes the trainer's state to `path` (atomically). In a run split over
/// several ranks this is collective: every rank's env block is gathered and
/// rank 0 alone writes the file (metadata `ranks` and `env_states`, one
/// snapshot per rank, instead of `env_state`).
pub fn save(trainer: &Trainer, path: &Path) -> Result<(), TrainError> {
    let comm = trainer.comm();
    let env_states = if comm.size() > 1 {
        let mine = serde_json::to_string(&trainer.env().snapshot()).map_err(|e| err(path, e))?;
        let all = crate::dist::gather_all(&**comm, mine.as_bytes())?;
        if comm.rank() != 0 {
            return Ok(());
        }
        let parts: Vec<String> = all
            .into_iter()
            .map(|b| String::from_utf8_lossy(&b).into_owned())
            .collect();
        Some(format!("[{}]", parts.join(",")))
    } else {
        None
    };
    let net = &trainer.net;
    let owned: Vec<_> = tensors(net)
        .into_iter()
        .map(|(n, s, d)| (n, s, d, Dtype::F32))
        .chain(
            norm_tensors(trainer)
                .into_iter()
                .map(|(n, s, d)| (n, s, d, Dtype::F64)),
        )
        .collect();
    let views: Vec<(String, TensorView<'_>)> = owned
        .iter()
        .map(|(n, s, d, t)| {
            TensorView::new(*t, s.clone(), d)
                .map(|v| (n.clone(), v))
                .map_err(|e| err(path, e))
        })
        .collect::<Result<_, _>>()?;
    let json = |v: &dyn erased::Ser| v.to_json().map_err(|e| err(path, e));
    let mut meta = HashMap::new();
    meta.insert("format".to_string(), FORMAT.to_string());
    meta.insert("version".to_string(), VERSION.to_string());
    meta.insert("config".to_string(), json(trainer.config())?);
    meta.insert("iteration".to_string(), trainer.iteration.to_string());
    meta.insert("env_steps".to_string(), trainer.env_steps.to_string());
    meta.insert("records".to_string(), json(&trainer.records)?);
    match env_states {
        Some(states) => {
            meta.insert("ranks".to_string(), comm.size().to_string());
            meta.insert("env_states".to_string(), states);
        }
        None => {
            meta.insert("env_state".to_string(), json(&trainer.env().snapshot())?);
        }
    }
    meta.insert("rng_key".to_string(), json(&trainer.keys.key.0)?);
    meta.insert(
        "adam_steps".to_string(),
        json(&[
            net.adam_actor.step_count(),
            net.adam_log_std.step_count(),
            net.adam_critic.step_count(),
        ])?,
    );
    let dtypes: Vec<String> = owned.iter().map(|o| format!("{:?}", o.3)).collect();
    let sum = checksum(
        &meta,
        owned
            .iter()
            .zip(&dtypes)
            .map(|((n, s, d, _), t)| (n.as_str(), t.as_str(), s.as_slice(), d.as_slice())),
    );
    meta.insert(CHECKSUM_KEY.to_string(), sum);
    let bytes = safetensors::serialize(views, &Some(meta)).map_err(|e| err(path, e))?;
    write_atomic(path, &bytes).map_err(|e| err(path, format!("cannot write checkpoint: {e}")))
}

mod erased {
    /// Object-safe JSON serialisation.
    pub trait Ser {
        fn to_json(&self) -> Result<String, serde_json::Error>;
    }
    impl<T: serde::Serialize> Ser for T {
        fn to_json(&self) -> Result<String, serde_json::Error> {
            serde_json::to_string(self)
        }
    }
}

fn contains(hay: &[u8], needle: &[u8]) -> bool {
    hay.windows(needle.len()).any(|w| w == needle)
}

fn read(path: &Path) -> Result<Vec<u8>, TrainError> {
    std::fs::read(path).map_err(|e| err(path, format!("cannot read checkpoint: {e}")))
}

/// Parses and verifies a checkpoint: the safetensors structure, the format
/// and version, and (version 3) the checksum of tensors and metadata.
fn open<'b>(
    path: &Path,
    bytes: &'b [u8],
) -> Result<(SafeTensors<'b>, HashMap<String, String>), TrainError> {
    // The metadata first: a file that is not a horde checkpoint at all is
    // told apart from a damaged one.
    let looks_like_one = contains(bytes, FORMAT.as_bytes()) || contains(bytes, b"\"env_state\"");
    let unreadable = |what: String| {
        if looks_like_one {
            corrupt(path, what)
        } else {
            err(path, format!("not a horde checkpoint ({what})"))
        }
    };
    let (_, m) = SafeTensors::read_metadata(bytes).map_err(|e| unreadable(e.to_string()))?;
    let meta = m
        .metadata()
        .clone()
        .ok_or_else(|| unreadable("no metadata".into()))?;
    if meta.get("format").map(String::as_str) != Some(FORMAT) {
        return Err(unreadable(format!("format {:?}", meta.get("format"))));
    }
    let version = meta.get("version").map(String::as_str);
    if ![VERSION, V3, OLD_VERSION]
        .iter()
        .any(|v| version == Some(v))
    {
        return Err(err(
            path,
            format!(
                "unsupported checkpoint version {:?} (this horde reads {OLD_VERSION} to {VERSION})",
                meta.get("version")
            ),
        ));
    }
    let st = SafeTensors::deserialize(bytes).map_err(|e| corrupt(path, e))?;
    // Versions 3 and 4 always carry a checksum; whatever carries one is
    // checked (a damaged version field must not switch the check off).
    if version == Some(VERSION) || version == Some(V3) || meta.contains_key(CHECKSUM_KEY) {
        let stored = meta
            .get(CHECKSUM_KEY)
            .ok_or_else(|| corrupt(path, "its checksum is missing"))?;
        let tensors = st.tensors();
        let dtypes: Vec<String> = tensors
            .iter()
            .map(|(_, t)| format!("{:?}", t.dtype()))
            .collect();
        let computed = checksum(
            &meta,
            tensors
                .iter()
                .zip(&dtypes)
                .map(|((n, t), d)| (n.as_str(), d.as_str(), t.shape(), t.data())),
        );
        if &computed != stored {
            return Err(corrupt(
                path,
                "the checksum of its tensors and metadata does not match \
                 (the file was changed or damaged after it was written)",
            ));
        }
    }
    Ok((st, meta))
}

fn field<T: serde::de::DeserializeOwned>(
    path: &Path,
    meta: &HashMap<String, String>,
    key: &str,
) -> Result<T, TrainError> {
    let s = meta
        .get(key)
        .ok_or_else(|| err(path, format!("metadata {key:?} missing")))?;
    serde_json::from_str(s).map_err(|e| corrupt(path, format!("metadata {key:?}: {e}")))
}

/// The config stored in a checkpoint.
pub fn read_config(path: &Path) -> Result<PpoConfig, TrainError> {
    let bytes = read(path)?;
    let (_, meta) = open(path, &bytes)?;
    field(path, &meta, "config")
}

/// The config stored in a checkpoint and its progress: (config, iterations
/// done, env steps done).
pub fn read_progress(path: &Path) -> Result<(PpoConfig, usize, u64), TrainError> {
    let bytes = read(path)?;
    let (_, meta) = open(path, &bytes)?;
    Ok((
        field(path, &meta, "config")?,
        field(path, &meta, "iteration")?,
        field(path, &meta, "env_steps")?,
    ))
}

/// Rebuilds a trainer from a checkpoint. `cfg` replaces the stored config
/// (it must describe the same networks and envs; only the budget may
/// differ); `None` keeps the stored one.
pub fn load(path: &Path, cfg: Option<PpoConfig>) -> Result<Trainer, TrainError> {
    load_with_comm(path, cfg, crate::dist::single())
}

/// [`load`] for one rank of a run split over `comm`'s ranks (collective):
/// rank 0 reads the file and sends it to the others, every rank restores
/// its own env block. The checkpoint must have been written by as many ranks.
pub fn load_with_comm(
    path: &Path,
    cfg: Option<PpoConfig>,
    comm: std::sync::Arc<dyn crate::dist::Comm>,
) -> Result<Trainer, TrainError> {
    let bytes = if comm.size() == 1 {
        read(path)?
    } else {
        // [1, bytes...] from rank 0, or [0, its error message...].
        let mine = if comm.rank() == 0 {
            match read(path) {
                Ok(b) => [&[1u8][..], &b].concat(),
                Err(e) => [&[0u8][..], e.to_string().as_bytes()].concat(),
            }
        } else {
            Vec::new()
        };
        let mut all = crate::dist::gather_all(&*comm, &mine)?;
        let got = std::mem::take(&mut all[0]);
        match got.split_first() {
            Some((1, b)) => b.to_vec(),
            Some((_, msg)) => {
                return Err(err(
                    path,
                    format!("rank 0: {}", String::from_utf8_lossy(msg)),
                ))
            }
            None => return Err(err(path, "rank 0 sent nothing")),
        }
    };
    let (st, meta) = open(path, &bytes)?;
    let stored: PpoConfig = field(path, &meta, "config")?;
    let cfg = cfg.unwrap_or_else(|| stored.clone());
    let same_but_budget = PpoConfig {
        total_steps: stored.total_steps,
        ..cfg.clone()
    };
    if same_but_budget != stored {
        return Err(err(
            path,
            "the checkpoint was written with another config; only total_steps may change on resume",
        ));
    }
    let iteration: usize = field(path, &meta, "iteration")?;
    let env_steps: u64 = field(path, &meta, "env_steps")?;
    let records = field::<Vec<IterationRecord>>(path, &meta, "records")?;
    // Progress must be consistent: env_steps = iteration x batch (so no
    // counter can wrap later), one record per iteration.
    let consistent = (iteration as u64)
        .checked_mul(stored.batch_size() as u64)
        .is_some_and(|s| s == env_steps)
        && records.len() == iteration;
    if !consistent {
        return Err(corrupt(
            path,
            format!(
                "iteration {iteration}, env_steps {env_steps} and {} records do not agree \
                 with the batch of {} env steps",
                records.len(),
                stored.batch_size()
            ),
        ));
    }
    if iteration > cfg.num_iterations() {
        return Err(err(
            path,
            format!(
                "total_steps = {} gives {} iterations, fewer than the {iteration} \
                 ({env_steps} env steps) the checkpoint has done",
                cfg.total_steps,
                cfg.num_iterations()
            ),
        ));
    }
    let ranks: usize = match meta.get("ranks") {
        Some(_) => field(path, &meta, "ranks")?,
        None => 1,
    };
    if ranks != comm.size() {
        let by = |k: usize| match k {
            1 => "one process".to_string(),
            k => format!("{k} ranks"),
        };
        return Err(err(
            path,
            format!(
                "the checkpoint was written by {}, this run has {}: resume it with the same \
                 number of ranks ({})",
                by(ranks),
                by(comm.size()),
                if ranks == 1 {
                    "without mpirun".to_string()
                } else {
                    format!("mpirun -np {ranks}")
                }
            ),
        ));
    }
    let rank = comm.rank();
    let mut trainer = Trainer::with_comm(cfg, comm)?;
    let expected = tensors(&trainer.net);
    let mut loaded: Vec<Vec<f32>> = Vec::with_capacity(expected.len());
    for (name, shape, data) in &expected {
        let t = st
            .tensor(name)
            .map_err(|_| err(path, format!("checkpoint tensor {name:?} missing")))?;
        if t.dtype() != Dtype::F32 || t.shape() != shape.as_slice() || t.data().len() != data.len()
        {
            return Err(err(
                path,
                format!(
                    "checkpoint tensor {name:?} has shape {:?} ({:?}), expected {shape:?} (F32)",
                    t.shape(),
                    t.dtype()
                ),
            ));
        }
        let values: Vec<f32> = t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(corrupt(
                path,
                format!(
                    "tensor {name:?} holds a non-finite value ({}) at index {k}",
                    values[k]
                ),
            ));
        }
        loaded.push(values);
    }
    let net = &mut trainer.net;
    let mut it = loaded.into_iter();
    for mlp in [&mut net.actor, &mut net.critic] {
        for t in mlp.layout() {
            let v = it.next().expect("one tensor per layout entry");
            mlp.params_mut()[t.offset..t.offset + t.len()].copy_from_slice(&v);
        }
    }
    net.log_std = it.next().expect("log_std");
    let steps: [u64; 3] = field(path, &meta, "adam_steps")?;
    for (adam, step) in [
        &mut net.adam_actor,
        &mut net.adam_log_std,
        &mut net.adam_critic,
    ]
    .into_iter()
    .zip(steps)
    {
        let m = it.next().expect("m");
        let v = it.next().expect("v");
        *adam = horde_nn::Adam::from_state(m, v, step)
            .map_err(|e| err(path, format!("checkpoint optimizer state: {e}")))?;
    }
    trainer.iteration = iteration;
    trainer.env_steps = env_steps;
    trainer.records = records;
    trainer.keys.key = horde_rng::Key(field(path, &meta, "rng_key")?);
    let snap: horde_env::EnvSnapshot = if ranks == 1 {
        field(path, &meta, "env_state")?
    } else {
        let mut all: Vec<horde_env::EnvSnapshot> = field(path, &meta, "env_states")?;
        if all.len() != ranks {
            return Err(corrupt(
                path,
                format!("{} env states for {ranks} ranks", all.len()),
            ));
        }
        all.swap_remove(rank)
    };
    trainer
        .env_mut()
        .restore(&snap)
        .map_err(|e| err(path, format!("checkpoint env state: {e}")))?;
    if meta.get("version").map(String::as_str) == Some(VERSION) {
        load_normalizers(path, &st, &mut trainer)?;
    }
    // The policy's view of the restored observations, with the restored
    // statistics (which already hold them).
    trainer.observe_env(false);
    Ok(trainer)
}

/// Reads the normalisers' tensors (version 4) into `trainer`, checking
/// their shapes against the run's sizes.
fn load_normalizers(
    path: &Path,
    st: &SafeTensors<'_>,
    trainer: &mut Trainer,
) -> Result<(), TrainError> {
    let expected = norm_tensors(trainer);
    let mut v: Vec<Vec<f64>> = Vec::with_capacity(expected.len());
    for (name, shape, _) in &expected {
        let t = st
            .tensor(name)
            .map_err(|_| err(path, format!("checkpoint tensor {name:?} missing")))?;
        if t.dtype() != Dtype::F64 || t.shape() != shape.as_slice() {
            return Err(err(
                path,
                format!(
                    "checkpoint tensor {name:?} has shape {:?} ({:?}), expected {shape:?} (F64)",
                    t.shape(),
                    t.dtype()
                ),
            ));
        }
        v.push(
            t.data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect(),
        );
    }
    let mut it = v.into_iter();
    let mut next = || it.next().expect("one vector per tensor");
    let bad = |what: &str| corrupt(path, format!("{what}: a non-finite or negative statistic"));
    let (mean, var, count) = (next(), next(), next()[0]);
    trainer.obs_rms = RunningMeanStd::from_state(mean, var, count).ok_or_else(|| bad("obs_rms"))?;
    let (mean, var, count) = (next(), next(), next()[0]);
    let rms = RunningMeanStd::from_state(mean, var, count).ok_or_else(|| bad("ret_rms"))?;
    trainer.reward_scaler =
        RewardScaler::from_state(rms, next()).ok_or_else(|| bad("ret_rms.returns"))?;
    Ok(())
}
