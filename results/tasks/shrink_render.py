"""Re-encode NAME/render/rollout.mp4 at half size (keeps each task's render folder < 400 kB).

    .venv/bin/python results/tasks/shrink_render.py results/tasks/NAME/render/rollout.mp4 ...
"""

import sys

import imageio
import numpy as np

for path in sys.argv[1:]:
    reader = imageio.get_reader(path)
    fps = reader.get_meta_data().get("fps", 4)
    frames = [np.ascontiguousarray(f[::2, ::2]) for f in reader]
    reader.close()
    imageio.mimwrite(path, frames, fps=fps, codec="libx264", quality=4, macro_block_size=8)
