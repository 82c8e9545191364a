#!/usr/bin/env python3
"""Writes a format-2 MuJoCo conformance fixture (tests/data/conformance_v2/README.md).

Runs the real MuJoCo C library (the `mujoco` Python bindings, 4.0.1 for the committed
fixtures) on one model and records, in the layout of the committed fixtures: the model's
options and compiled `static` section, six cases (initial state, controls, and after every
`mj_step` qpos, qvel, qacc, ncon, nefc, with the warm start `qacc_warmstart` read before the
step) and the constraint snapshots (what `mj_forward` computes at chosen states).

    python tools/gen_conformance_v2.py assets/models/ball_limits.xml \
        tests/data/conformance_v2/ball_limits.json --seed 3111 --amp 0.5 --rot 0.9

Random numbers: one `numpy.random.default_rng(seed)` stream, drawn case by case as the
committed fixtures draw theirs (per case `nq` uniform values in [-amp, amp] for the
coordinates, `nv` for the velocities, then `nsteps x nu` controls uniform in 1.5 x
ctrlrange), so a hinge/slide coordinate is `qpos0 + noise` and a velocity `noise`, exactly as
in those files. Ball and free joints get a random rotation `qpos0_quat * exp(r)` whose rotation
vector `r` is the first three of the joint's own quaternion draws times `--rot / --amp`
(components uniform in [-rot, rot]), and a free joint's position gets its own three draws.
(How the maintainers' generator turned its draws into rotations is not recorded, so ball and
free joints cannot reproduce their files' initial states; everything after them is checked by
`--replay`.) `home_random_ctrl` ignores the state noise, `random_state_zero_ctrl` the controls.

`--replay FIXTURE.json` takes every case's initial state and controls from an existing fixture
instead of the random stream, and `--compare` prints the largest difference between every
number of the output and that fixture (0 everywhere when the layout and the states are
MuJoCo's).
"""

import argparse
import json
import math
import sys

import mujoco
import numpy as np

CASES = [
    "home_random_ctrl",
    "random_state_zero_ctrl",
    "random_1",
    "random_2",
    "random_3",
    "random_4",
]


# ---- JSON in the committed files' layout (indent 1, numeric lists on one line) ----


def _scalar(x):
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if not math.isfinite(x):
            raise ValueError(f"non-finite value {x}")
        return repr(x)
    if isinstance(x, str):
        return json.dumps(x)
    raise TypeError(type(x))


def dump(x, ind=0):
    pad = " " * (ind + 1)
    if isinstance(x, dict):
        if not x:
            return "{}"
        items = [f"{pad}{json.dumps(k)}: {dump(v, ind + 1)}" for k, v in x.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * ind + "}"
    if isinstance(x, (list, tuple)):
        if not x:
            return "[]"
        if all(not isinstance(v, (list, tuple, dict)) for v in x):
            return "[" + ", ".join(_scalar(v) for v in x) + "]"
        items = [pad + dump(v, ind + 1) for v in x]
        return "[\n" + ",\n".join(items) + "\n" + " " * ind + "]"
    return _scalar(x)


def fl(a):
    return [float(v) for v in np.asarray(a).ravel()]


def rows(a, n):
    a = np.asarray(a, dtype=float).reshape(-1, n) if n else np.zeros((0, 0))
    return [fl(r) for r in a]


# ---- model sections ----


def enum_name(enum, value, prefix):
    return enum(int(value)).name[len(prefix):]


def option(m):
    o = m.opt
    return {
        "timestep": float(o.timestep),
        "gravity": fl(o.gravity),
        "integrator": enum_name(mujoco.mjtIntegrator, o.integrator, "mjINT_"),
        "cone": enum_name(mujoco.mjtCone, o.cone, "mjCONE_"),
        "solver": enum_name(mujoco.mjtSolver, o.solver, "mjSOL_"),
        "iterations": int(o.iterations),
        "tolerance": float(o.tolerance),
        "ls_iterations": int(o.ls_iterations),
        "ls_tolerance": float(o.ls_tolerance),
        "impratio": float(o.impratio),
        "o_margin": float(o.o_margin),
        "disableflags": int(o.disableflags),
        "enableflags": int(o.enableflags),
        "density": float(o.density),
        "viscosity": float(o.viscosity),
    }


def name(m, obj, i):
    return mujoco.mj_id2name(m, obj, i) or ""


def static(m):
    bodies = []
    for i in range(1, m.nbody):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, m.body_iquat[i])
        r = mat.reshape(3, 3)
        tensor = r @ np.diag(m.body_inertia[i]) @ r.T
        bodies.append(
            {
                "id": i,
                "name": name(m, mujoco.mjtObj.mjOBJ_BODY, i),
                "parentid": int(m.body_parentid[i]),
                "mass": float(m.body_mass[i]),
                "inertia": fl(m.body_inertia[i]),
                "ipos": fl(m.body_ipos[i]),
                "iquat": fl(m.body_iquat[i]),
                "pos": fl(m.body_pos[i]),
                "quat": fl(m.body_quat[i]),
                "inertia_tensor": rows(tensor, 3),
            }
        )
    joints = []
    for j in range(m.njnt):
        joints.append(
            {
                "id": j,
                "name": name(m, mujoco.mjtObj.mjOBJ_JOINT, j),
                "type": enum_name(mujoco.mjtJoint, m.jnt_type[j], "mjJNT_").lower(),
                "bodyid": int(m.jnt_bodyid[j]),
                "qposadr": int(m.jnt_qposadr[j]),
                "dofadr": int(m.jnt_dofadr[j]),
                "pos": fl(m.jnt_pos[j]),
                "axis": fl(m.jnt_axis[j]),
                "limited": bool(m.jnt_limited[j]),
                "range": fl(m.jnt_range[j]),
                "margin": float(m.jnt_margin[j]),
                "solref": fl(m.jnt_solref[j]),
                "solimp": fl(m.jnt_solimp[j]),
                "stiffness": float(m.jnt_stiffness[j]),
            }
        )
    geoms = []
    for g in range(m.ngeom):
        geoms.append(
            {
                "id": g,
                "name": name(m, mujoco.mjtObj.mjOBJ_GEOM, g),
                "type": enum_name(mujoco.mjtGeom, m.geom_type[g], "mjGEOM_").lower(),
                "bodyid": int(m.geom_bodyid[g]),
                "size": fl(m.geom_size[g]),
                "pos": fl(m.geom_pos[g]),
                "quat": fl(m.geom_quat[g]),
                "contype": int(m.geom_contype[g]),
                "conaffinity": int(m.geom_conaffinity[g]),
                "condim": int(m.geom_condim[g]),
                "priority": int(m.geom_priority[g]),
                "friction": fl(m.geom_friction[g]),
                "solmix": float(m.geom_solmix[g]),
                "solref": fl(m.geom_solref[g]),
                "solimp": fl(m.geom_solimp[g]),
                "margin": float(m.geom_margin[g]),
                "gap": float(m.geom_gap[g]),
                "rbound": float(m.geom_rbound[g]),
            }
        )
    return {
        "world_body_included": False,
        "bodies": bodies,
        "joints": joints,
        "geoms": geoms,
        "qpos0": fl(m.qpos0),
        "qpos_spring": fl(m.qpos_spring),
        "dof_armature": fl(m.dof_armature),
        "dof_damping": fl(m.dof_damping),
        "dof_frictionloss": fl(m.dof_frictionloss),
        "actuator_gear": [float(g[0]) for g in m.actuator_gear],
        "actuator_ctrlrange": rows(m.actuator_ctrlrange, 2),
        "actuator_ctrllimited": [bool(x) for x in m.actuator_ctrllimited],
        "actuator_trnid": [int(t[0]) for t in m.actuator_trnid],
    }


# ---- initial states and controls ----


def random_inputs(m, seed, amp, rot, nsteps):
    rng = np.random.default_rng(seed)
    lo = 1.5 * m.actuator_ctrlrange[:, 0]
    hi = 1.5 * m.actuator_ctrlrange[:, 1]
    out = []
    for k, cname in enumerate(CASES):
        qn = rng.uniform(-amp, amp, m.nq)
        vn = rng.uniform(-amp, amp, m.nv)
        ctrl = rng.uniform(lo, hi, (nsteps, m.nu))
        qpos = m.qpos0.copy()
        qvel = np.zeros(m.nv)
        if cname != "home_random_ctrl":
            for j in range(m.njnt):
                a = m.jnt_qposadr[j]
                t = int(m.jnt_type[j])
                if t in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                    qpos[a] += qn[a]
                    continue
                if t == int(mujoco.mjtJoint.mjJNT_FREE):
                    qpos[a : a + 3] += qn[a : a + 3]
                    a += 3
                r = qn[a : a + 3] * (rot / amp)
                angle = float(np.linalg.norm(r))
                dq = np.array([1.0, 0.0, 0.0, 0.0])
                if angle > 0:
                    mujoco.mju_axisAngle2Quat(dq, r / angle, angle)
                q = np.zeros(4)
                mujoco.mju_mulQuat(q, qpos[a : a + 4].copy(), dq)
                mujoco.mju_normalize4(q)
                qpos[a : a + 4] = q
            qvel = vn.copy()
        if cname == "random_state_zero_ctrl":
            ctrl = np.zeros((nsteps, m.nu))
        out.append((cname, qpos, qvel, ctrl))
    return out


def replay_inputs(fix):
    return [
        (c["name"], np.array(c["qpos0"]), np.array(c["qvel0"]), np.array(c["ctrl"]).reshape(len(c["ctrl"]), -1))
        for c in fix["cases"]
    ]


# ---- trajectories and snapshots ----


def efc_type_name(t):
    return enum_name(mujoco.mjtConstraint, t, "mjCNSTR_").lower()


def run_case(m, cname, qpos0, qvel0, ctrl):
    d = mujoco.MjData(m)
    d.qpos[:] = qpos0
    d.qvel[:] = qvel0
    rec = {k: [] for k in ["qpos", "qvel", "qacc", "qacc_warmstart", "ncon", "nefc"]}
    for k in range(len(ctrl)):
        d.ctrl[:] = ctrl[k]
        rec["qacc_warmstart"].append(fl(d.qacc_warmstart))
        mujoco.mj_step(m, d)
        rec["qpos"].append(fl(d.qpos))
        rec["qvel"].append(fl(d.qvel))
        rec["qacc"].append(fl(d.qacc))
        rec["ncon"].append(int(d.ncon))
        rec["nefc"].append(int(d.nefc))
    return {
        "name": cname,
        "qpos0": fl(qpos0),
        "qvel0": fl(qvel0),
        "ctrl": [fl(u) for u in ctrl],
        "qpos": rec["qpos"],
        "qvel": rec["qvel"],
        "qacc": rec["qacc"],
        "qacc_warmstart": rec["qacc_warmstart"],
        "ncon": rec["ncon"],
        "nefc": rec["nefc"],
    }


def snapshot_steps(case):
    nefc = case["nefc"]
    steps = [0]
    first = next((k for k, n in enumerate(nefc) if n > 0), None)
    if first is not None:
        steps.append(first + 1)
        steps.append(int(np.argmax(nefc)) + 1)
    return sorted({s for s in steps if s < len(nefc)})


def snapshot(m, ci, case, step):
    if step == 0:
        qpos, qvel = case["qpos0"], case["qvel0"]
    else:
        qpos, qvel = case["qpos"][step - 1], case["qvel"][step - 1]
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    d.qvel[:] = qvel
    d.qacc_warmstart[:] = case["qacc_warmstart"][step]
    d.ctrl[:] = case["ctrl"][step]
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    nefc = int(d.nefc)
    if mujoco.mj_isSparse(m):
        J = np.zeros((nefc, m.nv))
        mujoco.mju_sparse2dense(
            J, d.efc_J, d.efc_J_rownnz[:nefc], d.efc_J_rowadr[:nefc], d.efc_J_colind
        )
    else:
        J = np.asarray(d.efc_J[: nefc * m.nv]).reshape(nefc, m.nv)
    contacts = []
    for i in range(d.ncon):
        c = d.contact[i]
        contacts.append(
            {
                "geom": [int(c.geom[0]), int(c.geom[1])],
                "dist": float(c.dist),
                "pos": fl(c.pos),
                "frame": fl(c.frame),
                "includemargin": float(c.includemargin),
                "dim": int(c.dim),
                "friction": fl(c.friction),
                "solref": fl(c.solref),
                "solimp": fl(c.solimp),
                "mu": float(c.mu),
                "efc_address": int(c.efc_address),
            }
        )
    return {
        "qpos": fl(qpos),
        "qvel": fl(qvel),
        "qacc_warmstart": fl(case["qacc_warmstart"][step]),
        "ctrl": fl(case["ctrl"][step]),
        "M": rows(M, m.nv),
        "qfrc_bias": fl(d.qfrc_bias),
        "qfrc_passive": fl(d.qfrc_passive),
        "qfrc_actuator": fl(d.qfrc_actuator),
        "qacc_smooth": fl(d.qacc_smooth),
        "ncon": int(d.ncon),
        "contacts": contacts,
        "nefc": nefc,
        "efc_type": [efc_type_name(t) for t in d.efc_type[:nefc]],
        "efc_id": [int(x) for x in d.efc_id[:nefc]],
        "efc_J": [fl(r) for r in J],
        "efc_pos": fl(d.efc_pos[:nefc]),
        "efc_margin": fl(d.efc_margin[:nefc]),
        "efc_frictionloss": fl(d.efc_frictionloss[:nefc]),
        "efc_D": fl(d.efc_D[:nefc]),
        "efc_R": fl(d.efc_R[:nefc]),
        "efc_aref": fl(d.efc_aref[:nefc]),
        "efc_force": fl(d.efc_force[:nefc]),
        "efc_state": [int(x) for x in d.efc_state[:nefc]],
        "qfrc_constraint": fl(d.qfrc_constraint),
        "qacc": fl(d.qacc),
        "xpos": rows(d.xpos[1:], 3),
        "xquat": rows(d.xquat[1:], 4),
        "geom_xpos": rows(d.geom_xpos, 3),
        "geom_xmat": rows(d.geom_xmat, 9),
        "case": ci,
        "step": step,
    }


def fixture(m, model_file, seed, inputs):
    cases = [run_case(m, *inp) for inp in inputs]
    snaps = [snapshot(m, ci, c, s) for ci, c in enumerate(cases) for s in snapshot_steps(c)]
    return {
        "format_version": 2,
        "model": model_file,
        "mujoco_version": mujoco.mj_versionString(),
        "nq": int(m.nq),
        "nv": int(m.nv),
        "nu": int(m.nu),
        "nbody": int(m.nbody),
        "ngeom": int(m.ngeom),
        "option": option(m),
        "seed": seed,
        "nsteps": len(inputs[0][3]),
        "static": static(m),
        "cases": cases,
        "snapshots": snaps,
    }


# ---- the README's "converged vs default" figure ----


def quat_addrs(m):
    out = []
    for j in range(m.njnt):
        t = int(m.jnt_type[j])
        if t == int(mujoco.mjtJoint.mjJNT_BALL):
            out.append(int(m.jnt_qposadr[j]))
        elif t == int(mujoco.mjtJoint.mjJNT_FREE):
            out.append(int(m.jnt_qposadr[j]) + 3)
    return out


def converged_vs_default(m, fx):
    """One mj_step from every recorded state (its warm start and control) with
    tolerance 1e-15 and 1000 iterations, against the recorded next state: the
    largest scaled error of qpos / qvel / qacc (scale max(1, max |x|) over the
    case; quaternions up to sign), as the fixtures' README defines it."""
    m.opt.tolerance = 1e-15
    m.opt.iterations = 1000
    qa = quat_addrs(m)
    err = [0.0, 0.0, 0.0]
    for c in fx["cases"]:
        ref = [np.array(c[k]) for k in ("qpos", "qvel", "qacc")]
        scale = [max(1.0, float(np.abs(r).max())) for r in ref]
        d = mujoco.MjData(m)
        for t in range(len(c["ctrl"])):
            q, v = (c["qpos0"], c["qvel0"]) if t == 0 else (c["qpos"][t - 1], c["qvel"][t - 1])
            d.qpos[:] = q
            d.qvel[:] = v
            d.qacc_warmstart[:] = c["qacc_warmstart"][t]
            d.ctrl[:] = c["ctrl"][t]
            mujoco.mj_step(m, d)
            got = [d.qpos.copy(), d.qvel.copy(), d.qacc.copy()]
            for a in qa:
                if np.dot(got[0][a : a + 4], ref[0][t][a : a + 4]) < 0:
                    got[0][a : a + 4] *= -1
            for k in range(3):
                err[k] = max(err[k], float(np.abs(got[k] - ref[k][t]).max()) / scale[k])
    return err


# ---- comparison with an existing fixture ----


def compare(a, b, path="", out=None):
    """Largest |a - b| per top-level key path (numbers), and structural differences."""
    if out is None:
        out = {"max": {}, "diff": []}
    if isinstance(a, dict) and isinstance(b, dict):
        if list(a.keys()) != list(b.keys()):
            out["diff"].append(f"{path}: keys {list(a.keys())} vs {list(b.keys())}")
        for k in a:
            if k in b:
                compare(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out["diff"].append(f"{path}: length {len(a)} vs {len(b)}")
        key = path.split("[")[0]
        for i, (x, y) in enumerate(zip(a, b)):
            compare(x, y, key if not isinstance(x, (dict, list)) else f"{key}[]", out)
    elif isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        if a != b:
            out["diff"].append(f"{path}: {a!r} vs {b!r}")
    else:
        e = abs(float(a) - float(b))
        out["max"][path] = max(out["max"].get(path, 0.0), e)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", help="MJCF file")
    ap.add_argument("out", help="fixture to write (- for stdout)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--amp", type=float, default=0.5, help="hinge/slide/velocity noise amplitude")
    ap.add_argument("--rot", type=float, default=0.5, help="rotation-vector noise per component (rad)")
    ap.add_argument("--nsteps", type=int, default=300)
    ap.add_argument("--replay", help="take the cases' initial states and controls from this fixture")
    ap.add_argument("--compare", action="store_true", help="with --replay: compare with that fixture")
    ap.add_argument(
        "--converged",
        action="store_true",
        help="also print the README's 'converged vs default' figure for the written fixture",
    )
    a = ap.parse_args()

    m = mujoco.MjModel.from_xml_path(a.model)
    model_file = a.model.replace("\\", "/").split("/")[-1]
    if a.replay:
        with open(a.replay) as f:
            ref = json.load(f)
        inputs = replay_inputs(ref)
        seed = ref["seed"]
    else:
        inputs = random_inputs(m, a.seed, a.amp, a.rot, a.nsteps)
        seed = a.seed
    fx = fixture(m, model_file, seed, inputs)
    text = dump(fx) + "\n"
    if a.out == "-":
        sys.stdout.write(text)
    else:
        with open(a.out, "w") as f:
            f.write(text)
    if a.replay and a.compare:
        res = compare(fx, ref)
        worst = max(res["max"].values(), default=0.0)
        for d in res["diff"]:
            print("DIFF", d, file=sys.stderr)
        for k, v in sorted(res["max"].items()):
            if v != 0.0:
                print(f"{k}: {v:.3g}", file=sys.stderr)
        same = text == open(a.replay).read()
        print(
            f"largest difference {worst:.3g} over {len(res['max'])} fields; "
            f"{len(res['diff'])} structural differences; byte-identical: {same}",
            file=sys.stderr,
        )
    if a.converged:
        e = converged_vs_default(mujoco.MjModel.from_xml_path(a.model), fx)
        print(f"converged vs default: {e[0]:.1e} / {e[1]:.1e} / {e[2]:.1e}", file=sys.stderr)
    nefc = [n for c in fx["cases"] for n in c["nefc"]]
    print(
        f"{fx['model']}: {len(fx['cases'])} cases x {fx['nsteps']} steps, steps with rows "
        f"{sum(n > 0 for n in nefc)}/{len(nefc)}, max nefc {max(nefc)}, "
        f"{len(fx['snapshots'])} snapshots",
        file=sys.stderr,
    )


if __name__ == "__main__":
    main()
