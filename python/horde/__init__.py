"""horde from Python: batched MuJoCo-compatible envs, the raw engine, PPO.

- :func:`make_vec` builds ``num_envs`` envs of a registered task as a
  :class:`gymnasium.vector.VectorEnv` (:class:`HordeVectorEnv`), stepped
  together by Rust with the GIL released; the arrays it returns are numpy
  views of Rust's own buffers, rewritten in place by every ``step``.
- :class:`Model` / :class:`Data`: an MJCF model and batched worlds of it
  for the raw engine (``qpos``, ``qvel``, ``ctrl``; ``step(nsteps)``).
- :func:`train` runs horde's PPO (the config keys of ``horde train``) and
  returns the metrics ``horde train --json`` writes; :func:`load_policy`
  opens a checkpoint's deterministic policy.

Bad input raises ``ValueError`` / ``TypeError`` / ``FileNotFoundError``
with horde's own message.
"""

from __future__ import annotations

import json as _json
import os as _os
from typing import Any, Callable, Optional, Union

import numpy as np
import gymnasium as gym
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _horde

__version__ = _horde.__version__
__all__ = [
    "make_vec",
    "HordeVectorEnv",
    "Model",
    "Data",
    "train",
    "load_policy",
    "Policy",
    "task_names",
    "task_params",
    "default_config",
]

Model = _horde.Model


def task_names() -> list[str]:
    """The registered tasks (``horde env rollout --task NAME``)."""
    return list(_horde.task_names())


def task_params(task: str, **task_kwargs: Any) -> dict:
    """Every parameter of ``task`` (Gymnasium's keyword arguments and
    defaults), with ``task_kwargs`` set on top."""
    return _json.loads(_horde.task_params(task, task_kwargs))


def default_config() -> dict:
    """``PpoConfig::default()``, the defaults of every ``horde train`` key."""
    return _json.loads(_horde.default_config())


class HordeVectorEnv(VectorEnv):
    """``num_envs`` envs of a horde task, a :class:`gymnasium.vector.VectorEnv`.

    Autoreset is ``AutoresetMode.SAME_STEP`` (``metadata["autoreset_mode"]``),
    which is what horde's Rust ``VecEnv`` does: where an episode ends in a
    step, the ``obs`` that step returns is already the next episode's first
    observation, and the real last observation is in
    ``infos["final_obs"]`` (mask ``infos["_final_obs"]``). Unlike
    ``SyncVectorEnv``'s object array, ``infos["final_obs"]`` is one
    ``(num_envs, obs_dim)`` float32 array (equal to ``obs`` where no
    episode ended), so ``infos["final_obs"][infos["_final_obs"]]`` and
    ``infos["final_obs"][i]`` work alike.

    Every step's ``infos`` also holds the task's reward terms
    (Gymnasium's info names, e.g. ``reward_forward``; masks all true), and,
    as Gymnasium's ``RecordEpisodeStatistics`` writes them,
    ``infos["episode"] = {"r": returns, "l": lengths}`` with the mask
    ``infos["_episode"]`` of the envs whose episode ended (0 elsewhere);
    ``infos["final_info"]`` holds the same episode statistics, mask
    ``infos["_final_info"]``.

    Zero copy: ``obs`` (float32), ``rewards`` (float32), ``terminations``,
    ``truncations`` (bool) and every array in ``infos`` are read-only views
    of Rust's buffers, the same objects on every call, overwritten by the
    next ``step``/``reset``: copy what you keep (``obs.copy()``, or
    ``buffer[t] = obs`` as CleanRL stores it).

    Seeding: ``reset(seed=s)`` resets env ``i`` from horde's key
    ``Key::from_seed(s).fold_in(i)``; ``reset()`` after ``make_vec(seed=s)``
    (or after ``reset(seed=s)``) first repeats that seed's states, then
    draws fresh ones from it. ``reset(seed=[s0, s1, ...])`` gives env ``i``
    its own seed (the state a one-env ``make_vec`` reset with ``seed=si``
    starts in), and ``reset(options={"reset_mask": mask})`` resets only
    the masked envs, as Gymnasium 1.1+ does. Episodes started by autoreset
    draw from each env's own key. The same calls give the same arrays, bit
    for bit, for any ``threads``.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        task: str,
        num_envs: int,
        *,
        seed: int = 0,
        precision: str = "f32",
        threads: Optional[int] = None,
        **task_kwargs: Any,
    ):
        self._env = _horde.VecEnv(task, num_envs, seed, precision, threads, task_kwargs)
        env = self._env
        self.num_envs = env.num_envs
        self.task = env.task
        self.precision = precision
        self.max_episode_steps = env.max_episode_steps
        self.render_mode = None
        self.metadata = dict(type(self).metadata)
        self.single_observation_space = gym.spaces.Box(
            -np.inf, np.inf, shape=(env.obs_dim,), dtype=np.float32
        )
        self.single_action_space = gym.spaces.Box(
            env.action_low, env.action_high, shape=(env.act_dim,), dtype=np.float32
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        v = env.views()
        self._views = v
        self._obs = v["obs"]
        self._reward = v["reward"]
        self._terminated = v["terminated"]
        self._truncated = v["truncated"]
        episode = {"r": v["episode_return"], "l": v["episode_length"]}
        infos: dict = {}
        terms = env.reward_term_names
        for k, name in enumerate(terms):
            infos[name] = v["reward_terms"][:, k]
            infos["_" + name] = v["all"]
        infos["final_obs"] = v["final_obs"]
        infos["_final_obs"] = v["ended"]
        infos["final_info"] = {"episode": episode, "_episode": v["ended"]}
        infos["_final_info"] = v["ended"]
        infos["episode"] = episode
        infos["_episode"] = v["ended"]
        self._infos = infos
        self._step_env = env.step

    @property
    def task_params(self) -> dict:
        """Every task parameter of these envs, defaults included."""
        return self._env.task_params

    @property
    def reward_terms(self) -> list[str]:
        """The names of the reward terms in ``infos``."""
        return list(self._env.reward_term_names)

    @property
    def diverged(self) -> int:
        """Worlds that diverged (NaN/inf) and were reset since the last reset."""
        return self._env.diverged

    def get_state(self, env: int):
        """``(qpos, qvel)`` of env ``env``'s world (float64 copies)."""
        return self._env.get_state(env)

    def set_state(self, env: int, qpos, qvel) -> None:
        """Puts env ``env``'s world in state (``qpos``, ``qvel``) (rounded to
        the physics precision, solver warm start zero) without touching its
        episode; its row of the observations is recomputed in place."""
        self._env.set_state(env, np.asarray(qpos, np.float64).ravel().tolist(),
                            np.asarray(qvel, np.float64).ravel().tolist())

    def reset(
        self,
        *,
        seed: Union[int, "list[Optional[int]]", None] = None,
        options: Optional[dict] = None,
    ):
        """Resets the envs (all of them, or those of ``options["reset_mask"]``).

        ``seed``: ``None`` (fresh states, see the class's seeding notes), an
        int ``s`` (env ``i`` from ``Key::from_seed(s).fold_in(i)``), or a
        list of ``num_envs`` ints or ``None`` (env ``i`` starts as the one
        env of ``make_vec(task, 1).reset(seed=seed[i])`` does; ``None``:
        a fresh state). ``options={"reset_mask": mask}`` (Gymnasium 1.1's
        partial reset, a bool array of shape ``(num_envs,)``, at least one
        set): only those envs are reset; the others keep their worlds,
        episodes, ``obs`` rows and last-step results. Returns ``(obs, {})``.
        """
        seeds = None
        if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
            one = None if seed is None else int(seed)
        elif isinstance(seed, (list, tuple, np.ndarray)):
            one = None
            seeds = []
            for s in list(seed):
                if s is None:
                    seeds.append(None)
                elif isinstance(s, (int, np.integer)) and not isinstance(s, bool):
                    seeds.append(int(s))
                else:
                    raise TypeError(f"a seed list holds ints or None, got {type(s).__name__}")
        else:
            raise TypeError(
                f"seed must be an int, a list of ints (or None), or None, got {type(seed).__name__}"
            )
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(
                f"horde envs take no reset options but reset_mask, got {sorted(options)}"
            )
        if mask is not None:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
                raise TypeError("options['reset_mask'] must be a numpy array of dtype bool")
            if mask.shape != (self.num_envs,):
                raise ValueError(
                    f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}"
                )
            mask = mask.tolist()
        super().reset(seed=one)
        self._env.reset(one, seeds, mask)
        return self._obs, {}

    def step(self, actions):
        self._step_env(actions)
        return self._obs, self._reward, self._terminated, self._truncated, self._infos

    def close_extras(self, **kwargs: Any):
        self._env.close()

    def __repr__(self) -> str:
        return f"HordeVectorEnv({self.task!r}, num_envs={self.num_envs}, precision={self.precision!r})"


def make_vec(
    task: str,
    num_envs: int,
    *,
    seed: int = 0,
    precision: str = "f32",
    threads: Optional[int] = None,
    **task_kwargs: Any,
) -> HordeVectorEnv:
    """``num_envs`` envs of the registered ``task`` (:func:`task_names`) as a
    :class:`gymnasium.vector.VectorEnv`.

    ``precision``: the physics' number type, ``"f32"`` (SIMD lanes, the
    default) or ``"f64"``; observations, rewards and actions are float32
    either way. ``threads``: worker threads (default: rayon's global pool,
    all cores); results do not depend on it. ``task_kwargs``: the task's
    parameters, Gymnasium's names (``reset_noise_scale=0.05``,
    ``healthy_z_range=(0.7, float("inf"))``), as ``[task_params]`` in a
    ``horde train`` config.
    """
    return HordeVectorEnv(
        task, num_envs, seed=seed, precision=precision, threads=threads, **task_kwargs
    )


class Data:
    """``nworld`` worlds of a :class:`Model` for the raw engine.

    ``qpos`` ``(nworld, nq)``, ``qvel`` ``(nworld, nv)``, ``ctrl``
    ``(nworld, nu)`` and ``time`` ``(nworld,)`` are float64 numpy views of
    buffers this object owns (assigning to them copies into the buffers);
    :meth:`step` loads them into the engine, takes ``nsteps`` physics steps
    of every world with the GIL released (``ctrl`` held), and writes the
    state back, like ``mujoco.rollout`` over a batch. The engine keeps each
    world's solver warm start between calls, as ``mjData`` does.
    """

    def __init__(self, model: Model, nworld: int = 1, *, precision: str = "f32",
                 threads: Optional[int] = None):
        if not isinstance(model, Model):
            raise TypeError(f"model must be a horde.Model, got {type(model).__name__}")
        self.model = model
        self._data = _horde.Data(model, nworld, precision, threads)
        v = self._data.views()
        self._v = v
        self.nworld = self._data.nworld

    def _set(self, name: str, value) -> None:
        self._v[name][...] = value

    qpos = property(lambda self: self._v["qpos"], lambda self, x: self._set("qpos", x))
    qvel = property(lambda self: self._v["qvel"], lambda self, x: self._set("qvel", x))
    ctrl = property(lambda self: self._v["ctrl"], lambda self, x: self._set("ctrl", x))
    time = property(lambda self: self._v["time"], lambda self, x: self._set("time", x))
    diverged = property(lambda self: self._v["diverged"])

    def step(self, nsteps: int = 1) -> int:
        """``nsteps`` physics steps of every world; returns the number of
        worlds that diverged (flagged in ``diverged``)."""
        return self._data.step(nsteps)

    def reset(self) -> None:
        """Every world to ``qpos0``, zero ``qvel``, ``ctrl`` and ``time``."""
        self._data.reset()


def train(
    config: Union[dict, str, "_os.PathLike[str]"],
    *,
    callback: Optional[Callable[[dict], Any]] = None,
    threads: Optional[int] = None,
    save: Optional[Union[str, "_os.PathLike[str]"]] = None,
) -> dict:
    """Trains horde's PPO and returns the metrics ``horde train --json``
    writes (``config``, ``iterations``, ``eval_return``,
    ``final_params_sha256``, ``timing``, ...).

    ``config``: a dict of ``horde train``'s config keys (CleanRL's names,
    e.g. ``{"task": "cartpole", "num_envs": 64, "task_params": {...}}``;
    the others keep ``PpoConfig``'s defaults, see :func:`default_config`)
    or the path of a TOML file (``configs/hopper.toml``). ``callback``
    gets each iteration's record (a dict, CleanRL's metric names); returning
    ``False`` stops the run after that iteration (the metrics then have
    ``interrupted_after``). ``save``: write a checkpoint (safetensors) there.
    Results are bitwise those of ``horde train`` for the same config,
    whatever ``threads``.
    """
    if not isinstance(config, dict):
        config = _os.fspath(config)
    return _json.loads(
        _horde.train(config, callback, threads, None if save is None else _os.fspath(save))
    )


class Policy:
    """The deterministic policy of a checkpoint (:func:`load_policy`)."""

    def __init__(self, path):
        self._p = _horde.Policy(path)
        self.path = _os.fspath(path)
        self.config = self._p.config
        self.obs_dim = self._p.obs_dim
        self.act_dim = self._p.act_dim
        self.weights = self._p.weights()

    def act(self, obs) -> np.ndarray:
        """The policy mean (float32) for raw observations ``(n, obs_dim)`` or
        ``(obs_dim,)``, normalised first by the checkpoint's frozen
        statistics where the run used ``norm_obs``: what ``horde eval``
        feeds its envs."""
        return self._p.act(obs)

    def act_numpy(self, obs) -> np.ndarray:
        """:meth:`act` computed in numpy from :attr:`weights` (float64), for
        reading the network: ``tanh(tanh(x W1 + b1) W2 + b2) W3 + b3``."""
        w = self.weights
        x = np.asarray(obs, dtype=np.float64)
        if self.config.get("norm_obs"):
            x = (x - w["obs_rms.mean"]) / np.sqrt(w["obs_rms.var"] + _horde.OBS_EPSILON)
            x = np.clip(x, -self.config["clip_obs"], self.config["clip_obs"])
        h = np.tanh(x @ w["actor.l1.weight"] + w["actor.l1.bias"])
        h = np.tanh(h @ w["actor.l2.weight"] + w["actor.l2.bias"])
        return h @ w["actor.l3.weight"] + w["actor.l3.bias"]

    def __repr__(self) -> str:
        return f"horde.Policy({self.path!r}, task={self.config.get('task')!r})"


def load_policy(checkpoint: Union[str, "_os.PathLike[str]"]) -> Policy:
    """The actor of a ``horde train --save`` checkpoint (checked as
    ``--resume`` checks it): numpy ``weights`` and a deterministic
    ``act(obs)``. The file itself is plain safetensors
    (``safetensors.numpy.load_file`` opens it)."""
    return Policy(checkpoint)
