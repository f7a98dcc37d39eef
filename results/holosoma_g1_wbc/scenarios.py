"""The composite controller's scenarios as docs/composite_controller.md reports them, printed.

Run from the repo root: `PYTHONPATH=python .venv/bin/python results/holosoma_g1_wbc/scenarios.py`
(in-process lockstep episodes, deterministic; output in scenarios.txt beside this file).
"""

import numpy as np

from handoff_tools.eval.episode import Episode, EpisodeConfig

HOLD = np.array([0.0, 0.0, 0.0, 0.76, 0.097, 0.214, -0.024, 0.097, -0.214, -0.024])


def command(vx=0.0, z=0.76, left=None):
    c = HOLD.copy()
    c[0], c[3] = vx, z
    if left is not None:
        c[4:7], c[7:10] = left, (left[0], -left[1], left[2])
    return c


def phase(ep, c, seconds):
    ep.set_command(c)
    return ep.run(seconds)


def second_half(trace, c):
    h = trace.t >= trace.t[0] + 0.5 * (trace.t[-1] - trace.t[0])
    err = [np.linalg.norm(w[h] - c[s], axis=1).mean() for w, s in
           ((trace.wrist_left, slice(4, 7)), (trace.wrist_right, slice(7, 10)))]
    return h, err


def main():
    wbc = Episode(EpisodeConfig(policy="holosoma-g1-wbc"))
    print("standing, 6 s, second half (target left wrist; right mirrored)")
    for left in [(0.097, 0.214, -0.024), (0.30, 0.20, 0.05), (0.35, 0.25, 0.15), (0.20, 0.30, 0.0),
                 (0.25, 0.15, -0.10)]:
        wbc.stand_up()
        c = command(left=left)
        tr = phase(wbc, c, 6.0)
        _, err = second_half(tr, c)
        drift = np.linalg.norm(tr.base_pos[-1, :2] - tr.base_pos[0, :2])
        print(f"  {left}: wrist error {err[0] * 100:.1f} / {err[1] * 100:.1f} cm, drift {drift * 100:.1f} cm, "
              f"fell {tr.fell}")

    print("height: 1 s stand, z 0.60 (3 s down, 5 s hold), back to 0.76 (3 s), walk 0.5 m/s (4 s)")
    wbc.stand_up()
    phase(wbc, command(), 1.0)
    phase(wbc, command(z=0.60), 3.0)
    held = phase(wbc, command(z=0.60), 5.0)
    print(f"  hold: pelvis {held.base_pos[:, 2].min():.4f}-{held.base_pos[:, 2].max():.4f} m, "
          f"mode {wbc.ctl.telemetry.wbc.mode}")
    up = phase(wbc, command(), 3.0)
    walk = phase(wbc, command(vx=0.5), 4.0)
    h, _ = second_half(walk, command(vx=0.5))
    print(f"  up: pelvis {up.base_pos[-1, 2]:.3f} m; walk: vx {walk.twist[h, 0].mean():.2f} m/s, "
          f"fell {held.fell or up.fell or walk.fell}")

    print("walking 0.5 m/s, 6 s, second half")
    walker = Episode(EpisodeConfig(policy="holosoma-g1-walk"))
    walker.stand_up()
    tr = phase(walker, command(vx=0.5), 6.0)
    h, _ = second_half(tr, command(vx=0.5))
    print(f"  holosoma-g1-walk alone: vx {tr.twist[h, 0].mean():.2f} m/s")
    for left in [None, (0.30, 0.15, 0.0)]:
        wbc.stand_up()
        c = command(vx=0.5, left=left)
        tr = phase(wbc, c, 6.0)
        h, err = second_half(tr, c)
        label = "hold wrists" if left is None else f"carry {left}"
        print(f"  holosoma-g1-wbc, {label}: vx {tr.twist[h, 0].mean():.2f} m/s, wrist error "
              f"{err[0] * 100:.1f} / {err[1] * 100:.1f} cm, fell {tr.fell}")


if __name__ == "__main__":
    main()
