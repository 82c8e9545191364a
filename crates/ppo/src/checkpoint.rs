//! Checkpoints as safetensors: the policy (actor, log_std), the critic, and
//! the Adam state as tensors; the config, progress, per-iteration records and
//! the env state (so `--resume` continues bit for bit) as metadata. Written
//! atomically (temp file + rename).

use crate::metrics::{write_atomic, IterationRecord};
use crate::net::Net;
use crate::train::{TrainError, Trainer};
use crate::PpoConfig;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::Path;

const FORMAT: &str = "horde-ppo-checkpoint";
const VERSION: &str = "2";

fn err(path: &Path, message: impl ToString) -> TrainError {
    TrainError::Checkpoint {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

fn f32_bytes(x: &[f32]) -> Vec<u8> {
    x.iter().flat_map(|v| v.to_le_bytes()).collect()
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

/// Writes the trainer's state to `path` (atomically).
pub fn save(trainer: &Trainer, path: &Path) -> Result<(), TrainError> {
    let net = &trainer.net;
    let owned = tensors(net);
    let views: Vec<(String, TensorView<'_>)> = owned
        .iter()
        .map(|(n, s, d)| {
            TensorView::new(Dtype::F32, s.clone(), d)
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
    meta.insert("env_state".to_string(), json(&trainer.env().snapshot())?);
    meta.insert("rng_key".to_string(), json(&trainer.keys.key.0)?);
    meta.insert(
        "adam_steps".to_string(),
        json(&[
            net.adam_actor.step_count(),
            net.adam_log_std.step_count(),
            net.adam_critic.step_count(),
        ])?,
    );
    let bytes = safetensors::serialize(views, &Some(meta)).map_err(|e| err(path, e))?;
    write_atomic(path, &bytes).map_err(|e| err(path, e))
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

fn read(path: &Path) -> Result<Vec<u8>, TrainError> {
    std::fs::read(path).map_err(|e| err(path, e))
}

fn metadata(path: &Path, bytes: &[u8]) -> Result<HashMap<String, String>, TrainError> {
    let (_, m) = SafeTensors::read_metadata(bytes).map_err(|e| err(path, e))?;
    let meta = m
        .metadata()
        .clone()
        .ok_or_else(|| err(path, "no metadata: not a horde checkpoint"))?;
    if meta.get("format").map(String::as_str) != Some(FORMAT) {
        return Err(err(path, "not a horde PPO checkpoint"));
    }
    if meta.get("version").map(String::as_str) != Some(VERSION) {
        return Err(err(
            path,
            format!("unsupported checkpoint version {:?}", meta.get("version")),
        ));
    }
    Ok(meta)
}

fn field<T: serde::de::DeserializeOwned>(
    path: &Path,
    meta: &HashMap<String, String>,
    key: &str,
) -> Result<T, TrainError> {
    let s = meta
        .get(key)
        .ok_or_else(|| err(path, format!("metadata {key:?} missing")))?;
    serde_json::from_str(s).map_err(|e| err(path, format!("metadata {key:?}: {e}")))
}

/// The config stored in a checkpoint.
pub fn read_config(path: &Path) -> Result<PpoConfig, TrainError> {
    let bytes = read(path)?;
    field(path, &metadata(path, &bytes)?, "config")
}

/// Rebuilds a trainer from a checkpoint. `cfg` replaces the stored config
/// (it must describe the same networks and envs; only the budget may
/// differ); `None` keeps the stored one.
pub fn load(path: &Path, cfg: Option<PpoConfig>) -> Result<Trainer, TrainError> {
    let bytes = read(path)?;
    let meta = metadata(path, &bytes)?;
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
    let mut trainer = Trainer::new(cfg)?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| err(path, e))?;
    let expected = tensors(&trainer.net);
    let mut loaded: Vec<Vec<f32>> = Vec::with_capacity(expected.len());
    for (name, shape, data) in &expected {
        let t = st
            .tensor(name)
            .map_err(|_| err(path, format!("tensor {name:?} missing")))?;
        if t.dtype() != Dtype::F32 || t.shape() != shape.as_slice() || t.data().len() != data.len()
        {
            return Err(err(
                path,
                format!(
                    "tensor {name:?} has shape {:?}, expected {shape:?}",
                    t.shape()
                ),
            ));
        }
        loaded.push(
            t.data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        );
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
        *adam = horde_nn::Adam::from_state(m, v, step).map_err(|e| err(path, e))?;
    }
    trainer.iteration = field(path, &meta, "iteration")?;
    trainer.env_steps = field(path, &meta, "env_steps")?;
    trainer.records = field::<Vec<IterationRecord>>(path, &meta, "records")?;
    trainer.keys.key = horde_rng::Key(field(path, &meta, "rng_key")?);
    let snap: horde_env::EnvSnapshot = field(path, &meta, "env_state")?;
    trainer.env_mut().restore(&snap).map_err(|e| err(path, e))?;
    Ok(trainer)
}
