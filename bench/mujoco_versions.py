"""Physics rate of one exported hand + object MJCF under whatever MuJoCo is installed (standalone).

Usage (any venv with only ``mujoco`` and ``numpy``)::

    python bench/simulate.py --export-mjcf /tmp/held.xml      # project venv: writes a held grasp
    /tmp/mjX/bin/python bench/mujoco_versions.py /tmp/held.xml

The file's keyframe ``held`` is a grasp at rest after the simulate stage's hold phase. The
script steps it (gravity on, object free) in a tight ``mj_step`` loop and prints the MuJoCo
version, steps/s (best of ``--repeats``), and mean contacts and constraint rows per step.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mjcf", help="MJCF file with a keyframe named 'held'")
    ap.add_argument("--steps", type=int, default=2000, help="steps per repeat")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    model = mujoco.MjModel.from_xml_path(args.mjcf)
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "held")
    best, ncon, nefc = 0.0, [], []
    for _ in range(args.repeats):
        mujoco.mj_resetDataKeyframe(model, data, key)
        t0 = time.perf_counter()
        for _ in range(args.steps // 10):
            mujoco.mj_step(model, data, nstep=10)
            ncon.append(data.ncon)
            nefc.append(data.nefc)
        best = max(best, args.steps / (time.perf_counter() - t0))
    bad = int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
    print(f"mujoco {mujoco.__version__}: {best:,.0f} steps/s; contacts/step {np.mean(ncon):.1f}; "
          f"constraint rows/step {np.mean(nefc):.1f}; BADQACC warnings {bad}")


if __name__ == "__main__":
    main()
