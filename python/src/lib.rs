//! `horde._horde`: the thin PyO3 layer under the `horde` Python package
//! (`python/horde/__init__.py` builds the Gymnasium-facing classes on it).
//!
//! Everything here converts and checks Python values, releases the GIL and
//! calls the library crates: the envs are `horde_env::make_with_params`, the
//! engine `horde_physics`, the trainer `horde_ppo::Trainer` with
//! `RunMetrics::new` (what `horde train --json` writes), the policy
//! `horde_ppo::Policy`. No parameter has a default here that the library
//! also defines: a config dict is deserialised onto `PpoConfig::default()`.
//!
//! # Zero copy
//! A [`VecEnv`]'s step buffers (`horde_env::BatchEnv::last_step`) are
//! allocated once, when the env is built, and never move; the numpy arrays
//! handed out are views of them (base object: the `VecEnv`, which keeps the
//! memory alive), read-only, rewritten in place by every `step`/`reset`.
//! The step copies the actions into a preallocated buffer (so any float
//! array, and an alias of an output array, is safe), releases the GIL and
//! steps: no allocation per step on either side.
//!
//! # Why this crate is not a workspace member
//! A PyO3 `extension-module` cdylib leaves libpython's symbols to the
//! interpreter that loads it, so it cannot link as a test binary; keeping
//! it out of `[workspace] members` (the root's `exclude`) keeps the default
//! `cargo test --release --workspace` free of Python. maturin builds it
//! (`pip install ./python`), and pytest tests it (`python/tests/`).

use horde_env::{BatchEnv, EnvConfig, EnvError, Key, Precision, TaskParams};
use horde_physics::{Data as PhysData, F32x16, F64x8, Model as PhysModel, Real};
use horde_ppo::{PpoConfig, TrainError, Trainer};
use numpy::ndarray::{ArrayView1, ArrayView2, ShapeBuilder};
use numpy::{Element, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A training error as the Python exception that fits it.
fn train_err(e: TrainError) -> PyErr {
    match &e {
        TrainError::Checkpoint { message, .. } if message.contains("No such file") => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        TrainError::Config(_) | TrainError::Env(_) | TrainError::Checkpoint { .. } => value_err(e),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// A count from Python that must be at least `min` (a ValueError naming
/// `what` otherwise, rather than an OverflowError for a negative int).
fn count(what: &str, v: i64, min: i64) -> PyResult<usize> {
    if v < min {
        return Err(PyValueError::new_err(format!(
            "{what} must be at least {min}, got {v}"
        )));
    }
    usize::try_from(v).map_err(value_err)
}

fn seed_of(v: i64) -> PyResult<u64> {
    u64::try_from(v).map_err(|_| PyValueError::new_err(format!("seed must be >= 0, got {v}")))
}

/// A file path argument that must name an existing file.
fn existing_file(path: &Bound<'_, PyAny>, what: &str) -> PyResult<PathBuf> {
    let p: PathBuf = path.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what} must be a path (str or os.PathLike), got {}",
            path.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    if !p.is_file() {
        return Err(PyFileNotFoundError::new_err(format!(
            "{what} {}: no such file",
            p.display()
        )));
    }
    Ok(p)
}

/// A Python value as JSON for horde's parameter parsers: infinite floats
/// become `"inf"` / `"-inf"` (as in horde's TOML and JSON files), tuples
/// arrays.
fn to_json(v: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    use serde_json::Value;
    if v.is_none() {
        return Ok(Value::Null);
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() || v.hasattr("__index__")? {
        let i = v.call_method0("__index__")?;
        if let Ok(i) = i.extract::<i64>() {
            return Ok(Value::from(i));
        }
        return Ok(Value::from(i.extract::<u64>()?));
    }
    if v.is_instance_of::<PyFloat>() || v.hasattr("__float__")? {
        let x: f64 = v.call_method0("__float__")?.extract()?;
        return Ok(match x {
            f64::INFINITY => Value::String("inf".into()),
            f64::NEG_INFINITY => Value::String("-inf".into()),
            x => serde_json::Number::from_f64(x)
                .map(Value::Number)
                .ok_or_else(|| PyValueError::new_err("NaN is not a parameter value"))?,
        });
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut m = serde_json::Map::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err("dict keys must be str"))?;
            m.insert(k, to_json(&x)?);
        }
        return Ok(Value::Object(m));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() || v.hasattr("tolist")? {
        let items = if v.hasattr("tolist")? {
            v.call_method0("tolist")?
        } else {
            v.clone()
        };
        if !(items.is_instance_of::<PyList>() || items.is_instance_of::<PyTuple>()) {
            return to_json(&items);
        }
        let mut out = Vec::new();
        for x in items.try_iter()? {
            out.push(to_json(&x?)?);
        }
        return Ok(Value::Array(out));
    }
    Err(PyTypeError::new_err(format!(
        "cannot use a {} as a parameter value",
        v.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default()
    )))
}

/// JSON text as Python objects (`json.loads`).
fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

fn pool_for(threads: Option<i64>) -> PyResult<Option<rayon::ThreadPool>> {
    match threads {
        None => Ok(None),
        Some(t) => {
            let t = count("threads", t, 1)?;
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map(Some)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))
        }
    }
}

/// Runs `f` in `pool` where there is one, else on the calling thread (which
/// hands work to rayon's global pool when it splits).
fn in_pool<T: Send>(pool: &Option<rayon::ThreadPool>, f: impl FnOnce() -> T + Send) -> T {
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

/// A numpy view (read-only unless `writeable`) of the elements at `ptr`
/// with `shape` and element strides `strides`, kept alive by `owner`.
///
/// # Safety
/// The memory must stay valid, unmoved, as long as `owner` lives.
unsafe fn view<'py, T: Element>(
    owner: &Bound<'py, PyAny>,
    ptr: *const T,
    shape: &[usize],
    strides: &[usize],
    writeable: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let arr = match shape.len() {
        1 => {
            let v = unsafe { ArrayView1::from_shape_ptr([shape[0]].strides([strides[0]]), ptr) };
            unsafe { PyArray1::borrow_from_array(&v, owner.clone()) }.into_any()
        }
        _ => {
            let v = unsafe {
                ArrayView2::from_shape_ptr(
                    [shape[0], shape[1]].strides([strides[0], strides[1]]),
                    ptr,
                )
            };
            unsafe { PyArray2::borrow_from_array(&v, owner.clone()) }.into_any()
        }
    };
    if !writeable {
        arr.getattr("flags")?.setattr("writeable", false)?;
    }
    Ok(arr)
}

/// Copies a float array (float32 and float64 read directly; anything else
/// numpy can turn into float64) of `shape`, any layout, into `out`; a
/// ValueError naming `what` for a wrong shape.
fn read_floats(
    py: Python<'_>,
    x: &Bound<'_, PyAny>,
    shape: &[usize],
    what: &str,
    out: &mut [f32],
) -> PyResult<()> {
    let check = |got: &[usize]| -> PyResult<()> {
        if got != shape {
            return Err(PyValueError::new_err(format!(
                "{what} must have shape {shape:?}, got {got:?}"
            )));
        }
        Ok(())
    };
    if let Ok(a) = x.cast::<PyArrayDyn<f32>>() {
        check(a.shape())?;
        let r = a.try_readonly().map_err(value_err)?;
        match r.as_slice() {
            Ok(s) => out.copy_from_slice(s),
            Err(_) => out
                .iter_mut()
                .zip(r.as_array().iter())
                .for_each(|(o, &v)| *o = v),
        }
        return Ok(());
    }
    let f64s;
    let a = match x.cast::<PyArrayDyn<f64>>() {
        Ok(a) => a,
        Err(_) => {
            f64s = py
                .import("numpy")?
                .call_method1("asarray", (x, "float64"))?
                .cast_into::<PyArrayDyn<f64>>()?;
            &f64s
        }
    };
    check(a.shape())?;
    let r = a.try_readonly().map_err(value_err)?;
    out.iter_mut()
        .zip(r.as_array().iter())
        .for_each(|(o, &v)| *o = v as f32);
    Ok(())
}

// ---------------------------------------------------------------- envs

/// `num_envs` envs of one registered task stepped as one batch (the Rust
/// `horde_env::BatchEnv`), with zero-copy numpy views of its buffers.
#[pyclass(module = "horde._horde")]
pub struct VecEnv {
    /// (a Mutex only to make the class `Sync`; `&mut self` methods reach
    /// it without locking)
    env: Mutex<Box<dyn BatchEnv>>,
    pool: Option<rayon::ThreadPool>,
    actions: Vec<f32>,
    /// `terminated | truncated` of the last step
    ended: Vec<bool>,
    /// all true (the mask of the infos every env reports)
    all: Vec<bool>,
    seed: u64,
    /// resets without a seed so far (since the last seeded one)
    unseeded: u64,
    closed: bool,
}

impl VecEnv {
    fn env(&mut self) -> &mut dyn BatchEnv {
        &mut **self.env.get_mut().expect("env mutex poisoned")
    }

    fn env_ref(&self) -> std::sync::MutexGuard<'_, Box<dyn BatchEnv>> {
        self.env.lock().expect("env mutex poisoned")
    }

    fn check_open(&self) -> PyResult<()> {
        if self.closed {
            return Err(PyValueError::new_err("the env is closed"));
        }
        Ok(())
    }

    /// The key of the next reset: with `seed`, that seed's own (and later
    /// unseeded resets draw from it); without, a fresh key from the last
    /// seed (the first after `make_vec` repeats its seed's).
    fn draw_key(&mut self, seed: Option<i64>) -> PyResult<Key> {
        Ok(match seed {
            Some(s) => {
                self.seed = seed_of(s)?;
                self.unseeded = 1;
                reset_key(self.seed, 0)
            }
            None => {
                let k = reset_key(self.seed, self.unseeded);
                self.unseeded += 1;
                k
            }
        })
    }

    fn reset_with(&mut self, key: Key) {
        let env = &mut **self.env.get_mut().expect("env mutex poisoned");
        in_pool(&self.pool, || env.reset(key));
        self.ended.fill(false);
    }
}

/// A 1-D float64 numpy array.
type F64Array<'py> = Bound<'py, PyArray1<f64>>;

/// The reset key of the `n`-th reset of seed `seed`: the seed's own key
/// for the first (`Key::from_seed(seed)`, as `horde_env::make` and the
/// CLI's resets use it), then a fresh key per later unseeded reset.
fn reset_key(seed: u64, n: u64) -> Key {
    if n == 0 {
        Key::from_seed(seed)
    } else {
        Key::from_seed(seed).split().1.fold_in(n)
    }
}

#[pymethods]
impl VecEnv {
    /// Builds the envs (`horde.make_vec` wraps this): unknown tasks,
    /// parameters and bad values are ValueErrors with horde's message.
    #[new]
    #[pyo3(signature = (task, num_envs, seed=0, precision="f32", threads=None, task_params=None))]
    fn new(
        py: Python<'_>,
        task: &str,
        num_envs: i64,
        seed: i64,
        precision: &str,
        threads: Option<i64>,
        task_params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<VecEnv> {
        let num_envs = count("num_envs", num_envs, 1)?;
        let seed = seed_of(seed)?;
        let precision: Precision = precision.parse().map_err(value_err)?;
        let params: TaskParams = match task_params {
            Some(d) => match to_json(d.as_any())? {
                serde_json::Value::Object(m) => m,
                _ => unreachable!("a dict is an object"),
            },
            None => TaskParams::new(),
        };
        let pool = pool_for(threads)?;
        let cfg = EnvConfig {
            num_envs,
            precision,
            first_env: 0,
        };
        let task = task.to_string();
        let env = py
            .detach(|| in_pool(&pool, || horde_env::make_with_params(&task, &params, &cfg)))
            .map_err(value_err)?;
        let act_dim = env.act_dim();
        let mut v = VecEnv {
            env: Mutex::new(env),
            pool,
            actions: vec![0.0; num_envs * act_dim],
            ended: vec![false; num_envs],
            all: vec![true; num_envs],
            seed,
            unseeded: 0,
            closed: false,
        };
        v.reset_with(reset_key(seed, 0));
        Ok(v)
    }

    /// Resets every env: with `seed`, from `Key::from_seed(seed)` (env `i`
    /// from its `fold_in(i)`); without, the first reset after `make_vec`
    /// (or after a seeded reset) repeats that seed's, later ones draw fresh
    /// keys from it: the same calls give the same arrays.
    ///
    /// `seeds` (one entry per env, instead of `seed`): env `i` starts from
    /// `seeds[i]` as the one env of a `make_vec(task, 1)` reset with that
    /// seed would (key `Key::from_seed(seeds[i]).fold_in(0)`); a `None`
    /// entry draws a fresh key as an unseeded reset does. `mask` (one bool
    /// per env, Gymnasium's `reset_mask`): only those envs are reset, the
    /// others keep everything; at least one must be set.
    #[pyo3(signature = (seed=None, seeds=None, mask=None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        seed: Option<i64>,
        seeds: Option<Vec<Option<i64>>>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<()> {
        self.check_open()?;
        let n = self.ended.len();
        if seeds.is_none() && mask.is_none() {
            let key = self.draw_key(seed)?;
            py.detach(|| self.reset_with(key));
            return Ok(());
        }
        if seed.is_some() && seeds.is_some() {
            return Err(PyValueError::new_err("give seed or seeds, not both"));
        }
        if let Some(s) = &seeds {
            if s.len() != n {
                return Err(PyValueError::new_err(format!(
                    "a seed list needs one seed per env: expected {n}, got {}",
                    s.len()
                )));
            }
        }
        if let Some(m) = &mask {
            if m.len() != n {
                return Err(PyValueError::new_err(format!(
                    "reset_mask needs one bool per env: expected {n}, got {}",
                    m.len()
                )));
            }
            if !m.iter().any(|&b| b) {
                return Err(PyValueError::new_err("reset_mask resets no env"));
            }
        }
        // the key that an env without a seed of its own draws from (an
        // unseeded one drawn only if some env needs it)
        let mut base = seed.map(|s| self.draw_key(Some(s))).transpose()?;
        let mut keys = vec![None; n];
        for (i, k) in keys.iter_mut().enumerate() {
            if mask.as_ref().is_some_and(|m| !m[i]) {
                continue;
            }
            let own = seeds.as_ref().and_then(|s| s[i]);
            *k = Some(match own {
                Some(s) => Key::from_seed(seed_of(s)?).fold_in(0),
                None => match base {
                    Some(k) => k,
                    None => *base.insert(self.draw_key(None)?),
                }
                .fold_in(i as u64),
            });
        }
        let env: &mut dyn BatchEnv = &mut **self.env.get_mut().expect("env mutex poisoned");
        let pool = &self.pool;
        py.detach(|| in_pool(pool, || env.reset_envs(&keys)))
            .map_err(value_err)?;
        for (e, k) in self.ended.iter_mut().zip(&keys) {
            if k.is_some() {
                *e = false;
            }
        }
        Ok(())
    }

    /// Steps every env with `actions` `(num_envs, act_dim)` (any float
    /// array; copied into a preallocated buffer), GIL released; the results
    /// are in the views (`obs`, `reward`, ...).
    fn step(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        self.check_open()?;
        let shape = [self.ended.len(), self.actions.len() / self.ended.len()];
        read_floats(py, actions, &shape, "actions", &mut self.actions)?;
        let env: &mut dyn BatchEnv = &mut **self.env.get_mut().expect("env mutex poisoned");
        let (acts, pool, ended) = (&self.actions, &self.pool, &mut self.ended);
        py.detach(move || {
            in_pool(pool, || env.try_step(acts).map(|_| ()))?;
            let v = env.last_step();
            for (e, (&t, &u)) in ended.iter_mut().zip(v.terminated.iter().zip(v.truncated)) {
                *e = t || u;
            }
            Ok::<(), EnvError>(())
        })
        .map_err(value_err)
    }

    /// `(qpos, qvel)` of env `env` as float64 arrays (copies).
    fn get_state<'py>(
        &self,
        py: Python<'py>,
        env: i64,
    ) -> PyResult<(F64Array<'py>, F64Array<'py>)> {
        let e = count("env", env, 0)?;
        let (q, v) = self.env_ref().world_state(e).map_err(value_err)?;
        Ok((PyArray1::from_vec(py, q), PyArray1::from_vec(py, v)))
    }

    /// Sets env `env`'s world to (`qpos`, `qvel`) (its episode goes on; its
    /// observation in `obs` is recomputed).
    fn set_state(&mut self, env: i64, qpos: Vec<f64>, qvel: Vec<f64>) -> PyResult<()> {
        self.check_open()?;
        let e = count("env", env, 0)?;
        self.env()
            .set_world_state(e, &qpos, &qvel)
            .map_err(value_err)
    }

    /// Ends the env: later `step`/`reset` calls raise; the buffers stay
    /// until the last view of them is gone.
    fn close(&mut self) {
        self.closed = true;
    }

    #[getter]
    fn closed(&self) -> bool {
        self.closed
    }

    #[getter]
    fn task(&self) -> String {
        self.env_ref().task().to_string()
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.ended.len()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.env_ref().obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.env_ref().act_dim()
    }

    #[getter]
    fn max_episode_steps(&self) -> u32 {
        self.env_ref().max_episode_steps()
    }

    /// Simulated seconds per step (timestep x frame skip).
    #[getter]
    fn control_dt(&self) -> f64 {
        self.env_ref().control_dt()
    }

    /// Worlds that diverged (NaN/inf) and were reset since the last reset.
    #[getter]
    fn diverged(&self) -> u64 {
        self.env_ref().diverged_count()
    }

    #[getter]
    fn action_low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.env_ref().action_low())
    }

    #[getter]
    fn action_high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.env_ref().action_high())
    }

    /// Names of the reward terms (the columns of `reward_terms`).
    #[getter]
    fn reward_term_names(&self) -> Vec<&'static str> {
        self.env_ref().reward_terms().to_vec()
    }

    /// Every task parameter, defaults included, as a dict.
    #[getter]
    fn task_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p = self.env_ref().task_params();
        from_json(py, &serde_json::to_string(&p).map_err(value_err)?)
    }

    /// The zero-copy views, in a dict: `obs` `(N, obs_dim)` float32,
    /// `reward` `(N,)` float32, `terminated`, `truncated`, `ended` `(N,)`
    /// bool, `final_obs` `(N, obs_dim)` (the real last observation of an
    /// ended episode; `obs` elsewhere), `episode_return` float32 and
    /// `episode_length` uint32 `(N,)` (of the episodes that ended this
    /// step; 0 elsewhere), `reward_terms` `(N, terms)` float32, `all`
    /// `(N,)` bool, all true.
    fn views<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let owner = slf.as_any();
        let d = PyDict::new(py);
        let this = slf.borrow();
        let (n, ended, all) = (this.ended.len(), this.ended.as_ptr(), this.all.as_ptr());
        let env = this.env_ref();
        let od = env.obs_dim();
        let nt = env.reward_terms().len();
        let v = env.last_step();
        // SAFETY: the env's step buffers and `ended`/`all` are allocated
        // once and never resized or moved while the VecEnv (the views'
        // base object) lives.
        unsafe {
            d.set_item(
                "obs",
                view(owner, v.obs.as_ptr(), &[n, od], &[od, 1], false)?,
            )?;
            d.set_item(
                "final_obs",
                view(owner, v.final_obs.as_ptr(), &[n, od], &[od, 1], false)?,
            )?;
            d.set_item("reward", view(owner, v.reward.as_ptr(), &[n], &[1], false)?)?;
            d.set_item(
                "terminated",
                view(owner, v.terminated.as_ptr(), &[n], &[1], false)?,
            )?;
            d.set_item(
                "truncated",
                view(owner, v.truncated.as_ptr(), &[n], &[1], false)?,
            )?;
            d.set_item(
                "episode_return",
                view(owner, v.episode_return.as_ptr(), &[n], &[1], false)?,
            )?;
            d.set_item(
                "episode_length",
                view(owner, v.episode_length.as_ptr(), &[n], &[1], false)?,
            )?;
            if nt > 0 {
                d.set_item(
                    "reward_terms",
                    view(owner, v.reward_terms.as_ptr(), &[n, nt], &[nt, 1], false)?,
                )?;
            }
            d.set_item("ended", view(owner, ended, &[n], &[1], false)?)?;
            d.set_item("all", view(owner, all, &[n], &[1], false)?)?;
        }
        Ok(d)
    }
}

// ---------------------------------------------------------------- engine

/// A compiled MJCF model (MuJoCo's names).
#[pyclass(module = "horde._horde", frozen)]
pub struct Model {
    model: PhysModel,
    path: String,
}

#[pymethods]
impl Model {
    /// Compiles the MJCF file `path` (FileNotFoundError if there is none,
    /// ValueError with the compiler's message for a bad file).
    #[new]
    fn new(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<Model> {
        let p = existing_file(path, "model")?;
        let model = py
            .detach(|| horde_mjcf::load_file(&p))
            .map_err(|e| value_err(format!("{}: {e}", p.display())))?;
        Ok(Model {
            model,
            path: p.display().to_string(),
        })
    }

    /// Compiles MJCF text.
    #[staticmethod]
    fn from_xml(xml: &str) -> PyResult<Model> {
        let model = horde_mjcf::load_str(xml, "<string>").map_err(value_err)?;
        Ok(Model {
            model,
            path: "<string>".into(),
        })
    }

    #[getter]
    fn path(&self) -> &str {
        &self.path
    }
    #[getter]
    fn nq(&self) -> usize {
        self.model.nq
    }
    #[getter]
    fn nv(&self) -> usize {
        self.model.nv
    }
    #[getter]
    fn nu(&self) -> usize {
        self.model.nu
    }
    #[getter]
    fn nbody(&self) -> usize {
        self.model.nbody
    }
    #[getter]
    fn njnt(&self) -> usize {
        self.model.njnt
    }
    #[getter]
    fn timestep(&self) -> f64 {
        self.model.opt.timestep
    }
    #[getter]
    fn gravity(&self) -> [f64; 3] {
        self.model.opt.gravity
    }
    #[getter]
    fn integrator(&self) -> &'static str {
        self.model.opt.integrator.as_str()
    }
    #[getter]
    fn qpos0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.model.qpos0)
    }
    #[getter]
    fn body_names(&self) -> Vec<String> {
        self.model.body_name.clone()
    }
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.jnt_name.clone()
    }
    #[getter]
    fn actuator_ctrllimited(&self) -> Vec<bool> {
        self.model.actuator_ctrllimited.clone()
    }
    #[getter]
    fn actuator_ctrlrange<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .model
            .actuator_ctrlrange
            .iter()
            .map(|r| r.to_vec())
            .collect();
        if rows.is_empty() {
            return Ok(PyArray2::zeros(py, [0, 2], false));
        }
        PyArray2::from_vec2(py, &rows).map_err(value_err)
    }
    /// None if the engine simulates every feature of the model, else what
    /// it does not simulate yet.
    #[getter]
    fn unsupported(&self) -> Option<String> {
        self.model.check_supported().err().map(|e| e.to_string())
    }

    fn __repr__(&self) -> String {
        format!(
            "horde.Model({:?}, nq={}, nv={}, nu={}, nbody={})",
            self.path, self.model.nq, self.model.nv, self.model.nu, self.model.nbody
        )
    }
}

enum Lanes {
    F32(PhysData<F32x16>),
    F64(PhysData<F64x8>),
}

/// `nworld` worlds of a model for the raw engine: `qpos` `(nworld, nq)`,
/// `qvel` `(nworld, nv)`, `ctrl` `(nworld, nu)` and `time` `(nworld,)`
/// float64 arrays (writable views of buffers this object owns), which
/// `step(nsteps)` loads into the engine's SIMD blocks, steps `nsteps`
/// times with the GIL released, and reads back.
#[pyclass(module = "horde._horde")]
pub struct Data {
    model: Py<Model>,
    data: Lanes,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    ctrl: Vec<f64>,
    time: Vec<f64>,
    diverged: Vec<bool>,
    pool: Option<rayon::ThreadPool>,
}

/// World-major arrays <-> the engine's blocks (world `w` is lane `w % LANES`
/// of block `w / LANES`).
fn scatter<R: Real>(d: &mut PhysData<R>, qpos: &[f64], qvel: &[f64], ctrl: &[f64], time: &[f64]) {
    let n = d.nworld;
    let (nq, nv, nu) = (qpos.len() / n, qvel.len() / n, ctrl.len() / n);
    for w in 0..n {
        d.set_qpos(w, &qpos[w * nq..(w + 1) * nq]);
        d.set_qvel(w, &qvel[w * nv..(w + 1) * nv]);
        d.set_ctrl(w, &ctrl[w * nu..(w + 1) * nu]);
        let (b, l) = d.locate(w);
        d.blocks[b].time[l] = time[w];
    }
}

fn gather<R: Real>(
    d: &PhysData<R>,
    qpos: &mut [f64],
    qvel: &mut [f64],
    time: &mut [f64],
    diverged: &mut [bool],
) {
    let n = d.nworld;
    let (nq, nv) = (qpos.len() / n, qvel.len() / n);
    for w in 0..n {
        let (b, l) = d.locate(w);
        let blk = &d.blocks[b];
        for (j, x) in blk.qpos.iter().enumerate() {
            qpos[w * nq + j] = x.lane(l).into();
        }
        for (j, x) in blk.qvel.iter().enumerate() {
            qvel[w * nv + j] = x.lane(l).into();
        }
        time[w] = blk.time[l];
        diverged[w] = blk.diverged[l];
    }
}

impl Data {
    fn pull(&mut self) {
        let (q, v, t, dv) = (
            &mut self.qpos,
            &mut self.qvel,
            &mut self.time,
            &mut self.diverged,
        );
        match &self.data {
            Lanes::F32(d) => gather(d, q, v, t, dv),
            Lanes::F64(d) => gather(d, q, v, t, dv),
        }
    }
}

#[pymethods]
impl Data {
    #[new]
    #[pyo3(signature = (model, nworld, precision="f32", threads=None))]
    fn new(
        model: Bound<'_, Model>,
        nworld: i64,
        precision: &str,
        threads: Option<i64>,
    ) -> PyResult<Data> {
        let n = count("nworld", nworld, 1)?;
        let m = &model.get().model;
        let data = match precision.parse::<Precision>().map_err(value_err)? {
            Precision::F32 => Lanes::F32(PhysData::new(m, n).map_err(value_err)?),
            Precision::F64 => Lanes::F64(PhysData::new(m, n).map_err(value_err)?),
        };
        let mut d = Data {
            qpos: vec![0.0; n * m.nq],
            qvel: vec![0.0; n * m.nv],
            ctrl: vec![0.0; n * m.nu],
            time: vec![0.0; n],
            diverged: vec![false; n],
            pool: pool_for(threads)?,
            model: model.unbind(),
            data,
        };
        d.pull();
        Ok(d)
    }

    #[getter]
    fn nworld(&self) -> usize {
        self.time.len()
    }

    #[getter]
    fn model(&self, py: Python<'_>) -> Py<Model> {
        self.model.clone_ref(py)
    }

    /// Steps every world `nsteps` times from the arrays' state with their
    /// `ctrl` (held over the steps); returns how many worlds diverged
    /// (NaN/inf; flagged in `diverged`, not reset).
    #[pyo3(signature = (nsteps=1))]
    fn step(&mut self, py: Python<'_>, nsteps: i64) -> PyResult<usize> {
        let nsteps = count("nsteps", nsteps, 0)?;
        let m = &self.model.get().model;
        let (q, v, c, t) = (&self.qpos, &self.qvel, &self.ctrl, &self.time);
        let pool = &self.pool;
        let data = &mut self.data;
        py.detach(|| {
            in_pool(pool, || match data {
                Lanes::F32(d) => {
                    scatter(d, q, v, c, t);
                    horde_physics::step_batch(m, d, nsteps);
                }
                Lanes::F64(d) => {
                    scatter(d, q, v, c, t);
                    horde_physics::step_batch(m, d, nsteps);
                }
            })
        });
        self.pull();
        Ok(self.diverged.iter().filter(|&&d| d).count())
    }

    /// Every world back to the model's reference state (qpos0, zero qvel,
    /// ctrl and time), as `mj_resetData`.
    fn reset(&mut self) {
        let n = self.time.len();
        match &mut self.data {
            Lanes::F32(d) => (0..n).for_each(|w| d.reset_world(w)),
            Lanes::F64(d) => (0..n).for_each(|w| d.reset_world(w)),
        }
        self.ctrl.fill(0.0);
        self.pull();
    }

    /// `{"qpos", "qvel", "ctrl", "time", "diverged"}`: numpy views of the
    /// world-major buffers (writable but `diverged`).
    fn views<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let owner = slf.as_any();
        let d = PyDict::new(py);
        let this = slf.borrow();
        let m = &this.model.get().model;
        let n = this.time.len();
        // SAFETY: the buffers are allocated once and never resized or moved
        // while the Data (the views' base object) lives.
        unsafe {
            for (name, ptr, w) in [
                ("qpos", this.qpos.as_ptr(), m.nq),
                ("qvel", this.qvel.as_ptr(), m.nv),
                ("ctrl", this.ctrl.as_ptr(), m.nu),
            ] {
                d.set_item(name, view(owner, ptr, &[n, w], &[w, 1], true)?)?;
            }
            d.set_item("time", view(owner, this.time.as_ptr(), &[n], &[1], true)?)?;
            d.set_item(
                "diverged",
                view(owner, this.diverged.as_ptr(), &[n], &[1], false)?,
            )?;
        }
        Ok(d)
    }
}

// ---------------------------------------------------------------- training

/// A `PpoConfig` from a dict (keys as in the TOML files, unknown keys
/// refused, the rest at `PpoConfig::default()`) or a TOML file path.
fn config_from(cfg: &Bound<'_, PyAny>) -> PyResult<PpoConfig> {
    let c = if let Ok(d) = cfg.cast::<PyDict>() {
        serde_json::from_value::<PpoConfig>(to_json(d.as_any())?)
            .map_err(|e| value_err(format!("invalid config: {e}")))?
    } else {
        let p = existing_file(cfg, "config")?;
        PpoConfig::from_toml_file(&p).map_err(value_err)?
    };
    c.validate().map_err(value_err)?;
    Ok(c)
}

/// Trains PPO; returns the JSON text of `horde train --json`'s metrics.
#[pyfunction]
#[pyo3(signature = (config, callback=None, threads=None, save=None))]
fn train(
    py: Python<'_>,
    config: &Bound<'_, PyAny>,
    callback: Option<&Bound<'_, PyAny>>,
    threads: Option<i64>,
    save: Option<PathBuf>,
) -> PyResult<String> {
    let start = Instant::now();
    let cfg = config_from(config)?;
    if let Some(p) = &save {
        let dir = p.parent().filter(|d| !d.as_os_str().is_empty());
        if dir.is_some_and(|d| !d.is_dir()) {
            return Err(PyFileNotFoundError::new_err(format!(
                "save {}: no such directory",
                p.display()
            )));
        }
    }
    let pool = pool_for(threads)?;
    let threads = pool
        .as_ref()
        .map_or_else(rayon::current_num_threads, |p| p.current_num_threads());
    let mut trainer = py
        .detach(|| in_pool(&pool, || Trainer::new(cfg)))
        .map_err(train_err)?;
    let total = trainer.config().num_iterations();
    let batch = trainer.config().batch_size();
    let mut timings = Vec::new();
    let mut stopped = false;
    while !trainer.finished() {
        let (rec, t) = py
            .detach(|| in_pool(&pool, || trainer.iterate(&mut |_, _| {})))
            .map_err(train_err)?;
        timings.push(horde_ppo::IterationTiming::new(rec.iteration, batch, &t));
        py.check_signals()?;
        if let Some(cb) = callback {
            let rec = from_json(py, &serde_json::to_string(&rec).map_err(value_err)?)?;
            let ret = cb.call1((rec,))?;
            if ret.is_instance_of::<PyBool>() && !ret.extract::<bool>()? {
                stopped = true;
                break;
            }
        }
    }
    if let Some(p) = &save {
        horde_ppo::checkpoint::save(&trainer, p).map_err(train_err)?;
    }
    let t_eval = Instant::now();
    let eval = py
        .detach(|| in_pool(&pool, || trainer.evaluate(&mut |_, _| {})))
        .map_err(train_err)?;
    let eval_s = t_eval.elapsed().as_secs_f64();
    let wall_s = start.elapsed().as_secs_f64();
    let timing = horde_ppo::Timing::new(wall_s, eval_s, threads, 1, batch, timings);
    let stopped_after = (stopped && trainer.iteration < total).then_some(trainer.iteration);
    let metrics = horde_ppo::RunMetrics::new(&trainer, &eval, timing, stopped_after);
    serde_json::to_string(&metrics).map_err(value_err)
}

/// A trained policy (`horde.load_policy`).
#[pyclass(module = "horde._horde")]
pub struct Policy {
    policy: Mutex<horde_ppo::Policy>,
    out: Vec<f32>,
    obs: Vec<f32>,
}

#[pymethods]
impl Policy {
    /// Loads the policy of a `horde train --save` checkpoint.
    #[new]
    fn new(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<Policy> {
        let p = existing_file(path, "checkpoint")?;
        let policy = py
            .detach(|| horde_ppo::Policy::load(&p))
            .map_err(train_err)?;
        Ok(Policy {
            policy: Mutex::new(policy),
            out: Vec::new(),
            obs: Vec::new(),
        })
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.lock().expect("poisoned").obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.policy.lock().expect("poisoned").act_dim()
    }

    /// The run's config as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = self.policy.lock().expect("poisoned").config.clone();
        from_json(py, &serde_json::to_string(&c).map_err(value_err)?)
    }

    /// The policy's tensors by their checkpoint names: the actor's
    /// `actor.l{1,2,3}.{weight,bias}` (`weight` is `(in, out)`: `x @ W +
    /// b`, tanh between layers) and `actor.log_std`, and the observation
    /// statistics `obs_rms.mean` / `obs_rms.var` (float64).
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.policy.lock().expect("poisoned");
        let d = PyDict::new(py);
        for t in p.actor.layout() {
            let data = &p.actor.params()[t.offset..t.offset + t.len()];
            let a = PyArray1::from_slice(py, data).reshape(t.shape.clone())?;
            d.set_item(format!("actor.{}", t.name), a)?;
        }
        d.set_item("actor.log_std", PyArray1::from_slice(py, &p.log_std))?;
        d.set_item("obs_rms.mean", PyArray1::from_slice(py, &p.obs_rms.mean))?;
        d.set_item("obs_rms.var", PyArray1::from_slice(py, &p.obs_rms.var))?;
        Ok(d)
    }

    /// The deterministic actions (the policy mean) `(n, act_dim)` float32
    /// for raw observations `(n, obs_dim)` (or one `(obs_dim,)`: then
    /// `(act_dim,)`), normalised by the frozen statistics where the run
    /// used `norm_obs`: exactly what `horde eval` feeds the envs.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (od, ad) = (self.obs_dim(), self.act_dim());
        let arr;
        let obs = if obs.hasattr("ndim")? {
            obs
        } else {
            arr = py
                .import("numpy")?
                .call_method1("asarray", (obs, "float32"))?;
            &arr
        };
        let ndim: usize = obs.getattr("ndim")?.extract()?;
        let rows = if ndim == 1 {
            1
        } else {
            let shape: Vec<usize> = obs
                .getattr("shape")
                .and_then(|s| s.extract())
                .unwrap_or_default();
            shape.first().copied().unwrap_or(0)
        };
        let shape: Vec<usize> = if ndim == 1 { vec![od] } else { vec![rows, od] };
        self.obs.resize(rows * od, 0.0);
        self.out.resize(rows * ad, 0.0);
        read_floats(py, obs, &shape, "obs", &mut self.obs)?;
        let p = self.policy.get_mut().expect("poisoned");
        let (o, out) = (&self.obs, &mut self.out);
        py.detach(|| p.act(o, rows, out)).map_err(value_err)?;
        let a = PyArray1::from_slice(py, &self.out);
        Ok(if ndim == 1 {
            a.into_any()
        } else {
            a.reshape([rows, ad])?.into_any()
        })
    }
}

/// Names of the registered tasks.
#[pyfunction]
fn task_names() -> Vec<&'static str> {
    horde_env::task_names().to_vec()
}

/// Every parameter of `task` (defaults, with `params` set) as JSON text.
#[pyfunction]
#[pyo3(signature = (task, params=None))]
fn task_params(task: &str, params: Option<&Bound<'_, PyDict>>) -> PyResult<String> {
    let given = match params {
        Some(d) => match to_json(d.as_any())? {
            serde_json::Value::Object(m) => m,
            _ => unreachable!("a dict is an object"),
        },
        None => TaskParams::new(),
    };
    let p = horde_env::task_params(task, &given).map_err(value_err)?;
    serde_json::to_string(&p).map_err(value_err)
}

/// `PpoConfig::default()` as JSON text (the one source of the defaults).
#[pyfunction]
fn default_config() -> PyResult<String> {
    serde_json::to_string(&PpoConfig::default()).map_err(value_err)
}

#[pymodule]
fn _horde(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<VecEnv>()?;
    m.add_class::<Model>()?;
    m.add_class::<Data>()?;
    m.add_class::<Policy>()?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(task_names, m)?)?;
    m.add_function(wrap_pyfunction!(task_params, m)?)?;
    m.add_function(wrap_pyfunction!(default_config, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("OBS_EPSILON", horde_ppo::normalize::EPSILON)?;
    Ok(())
}
