"""GMR pickle interop. `write PATH PROTOCOL`: write a GMR-style pickle with numpy, the way GMR's
scripts do (pickle.dump of a dict of arrays). `check PATH`: load a pickle understudy wrote and
print its fps, shapes and a checksum of each array."""
import pickle
import sys

import numpy as np

if sys.argv[1] == "write":
    frames = 5
    t = np.arange(frames, dtype=np.float64)
    data = {
        "fps": 30,
        "root_pos": np.stack([0.1 * t, np.zeros(frames), 0.75 + 0.01 * t], axis=1),
        "root_rot": np.tile(np.array([0.0, 0.0, np.sin(0.25), np.cos(0.25)]), (frames, 1)),  # xyzw
        "dof_pos": np.outer(t, np.linspace(-0.5, 0.5, 29)),
        "local_body_pos": None,
        "link_body_list": None,
    }
    with open(sys.argv[2], "wb") as f:
        pickle.dump(data, f, protocol=int(sys.argv[3]))
else:
    with open(sys.argv[2], "rb") as f:
        data = pickle.load(f)
    assert set(data) == {"fps", "root_pos", "root_rot", "dof_pos", "local_body_pos", "link_body_list"}, set(data)
    assert isinstance(data["fps"], int)
    for key in ("root_pos", "root_rot", "dof_pos"):
        assert isinstance(data[key], np.ndarray) and data[key].dtype == np.float64, key
    print(data["fps"], data["root_pos"].shape, data["root_rot"].shape, data["dof_pos"].shape,
          repr(float(data["root_rot"][:, 3].sum())), repr(float(data["dof_pos"].sum())))
