"""Writes tests/data/rne_post/ant.json: MuJoCo 4.0.1's cfrc_ext
(mj_rnePostConstraint) after mj_forward at Ant states with contacts.

Run with MuJoCo 4.0.1's Python bindings from the repository root:
    python tools/gen_rne_post.py
States: qpos0 dropped from a height and pushed, stepped with random
controls; every 10th state with at least one contact row is recorded.
"""
import json

import mujoco
import numpy as np

m = mujoco.MjModel.from_xml_path("assets/models/ant.xml")
d = mujoco.MjData(m)
rng = np.random.default_rng(7)
states = []
for case in range(4):
    mujoco.mj_resetData(m, d)
    d.qpos[:] = m.qpos0 + rng.uniform(-0.1, 0.1, m.nq)
    d.qvel[:] = rng.normal(0, 0.5, m.nv)
    for step in range(400):
        d.ctrl[:] = rng.uniform(-1, 1, m.nu)
        if step % 10 == 9 and d.nefc > 0:
            e = mujoco.MjData(m)
            e.qpos[:] = d.qpos
            e.qvel[:] = d.qvel
            e.qacc_warmstart[:] = d.qacc_warmstart
            e.ctrl[:] = d.ctrl
            mujoco.mj_forward(m, e)
            mujoco.mj_rnePostConstraint(m, e)
            states.append(
                {
                    "qpos": e.qpos.tolist(),
                    "qvel": e.qvel.tolist(),
                    "qacc_warmstart": e.qacc_warmstart.tolist(),
                    "ctrl": e.ctrl.tolist(),
                    "ncon": int(e.ncon),
                    "nefc": int(e.nefc),
                    "cfrc_ext": e.cfrc_ext[1:].tolist(),
                }
            )
        mujoco.mj_step(m, d)
out = {
    "format": "horde-rne-post",
    "mujoco_version": mujoco.__version__,
    "model_file": "ant.xml",
    "note": "cfrc_ext per body (world omitted), torque:force, after mj_forward then mj_rnePostConstraint",
    "states": states[:40],
}
with open("tests/data/rne_post/ant.json", "w") as f:
    json.dump(out, f)
print(len(states), "states,", len(out["states"]), "written")
