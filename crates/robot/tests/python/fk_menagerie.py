"""Independent forward kinematics for understudy's cross-check test.

Loads the MuJoCo Menagerie G1 (a different MJCF than the one understudy composes) with the Python
`mujoco` package, reads qpos rows (one configuration per line) from argv[2], and prints for each
configuration one line per body: name x y z (full precision). World body excluded.
"""
import sys

import mujoco
import numpy as np

model = mujoco.MjModel.from_xml_path(sys.argv[1])
data = mujoco.MjData(model)
for qpos in np.atleast_2d(np.loadtxt(sys.argv[2])):
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    for body in range(1, model.nbody):
        x, y, z = data.xpos[body]
        print(f"{model.body(body).name} {float(x)!r} {float(y)!r} {float(z)!r}")
