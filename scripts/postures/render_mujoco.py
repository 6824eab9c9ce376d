"""Draws the Humanoid postures (configs/postures/NAME.json) with MuJoCo's own renderer, offscreen
through EGL (Debian's Mesa; MUJOCO_GL=egl), as docs/img/postures/mujoco/NAME.png: side view (from
-y) and front view (from +x), side by side. The geom projection of `devvfs-postures draw` is the
picture the tests check; these are the same states drawn by MuJoCo itself.

usage: MUJOCO_GL=egl .venv/bin/python scripts/postures/render_mujoco.py [--dir DIR] [--out DIR]
"""

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
NAMES = ["prone", "pushup", "crawl", "kneel", "lunge", "stand"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=ROOT / "configs/postures")
    parser.add_argument("--out", type=Path, default=ROOT / "docs/img/postures/mujoco")
    parser.add_argument("--model", type=Path, default=ROOT / ".deps/gymnasium-assets/humanoid.xml")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    model = mujoco.MjModel.from_xml_path(str(args.model))
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, 200, 260)
    try:
        for name in NAMES:
            posture = json.loads((args.dir / f"{name}.json").read_text())
            data.qpos[:] = posture["qpos"]
            data.qvel[:] = posture["qvel"]
            mujoco.mj_forward(model, data)
            panels = []
            for azimuth in (90.0, 180.0):  # side (camera on -y), front (camera on +x)
                camera = mujoco.MjvCamera()
                camera.lookat[:] = [data.qpos[0], data.qpos[1], 0.5]
                camera.distance, camera.azimuth, camera.elevation = 2.6, azimuth, -8.0
                renderer.update_scene(data, camera)
                panels.append(renderer.render())
            path = args.out / f"{name}.png"
            picture = Image.fromarray(np.concatenate(panels, axis=1)).quantize(colors=64)
            picture.save(path, optimize=True)
            print(f"{name}: {path}")
    finally:
        renderer.close()


if __name__ == "__main__":
    main()
