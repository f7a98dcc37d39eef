"""Per-call latency of the deploy-time CoP filter (C++, via the bindings; the loop runs in C++).

    PYTHONPATH=python python -m handoff_tools.motion.bench_cop
"""

from __future__ import annotations

import sys

import numpy as np


def main() -> int:
    from handoff_tools import _runtime as rt
    from handoff_tools.motion.kinematics import default_kinematics

    kin = default_kinematics()
    f = rt.CopFilter()
    f.configure(str(kin.mjcf), kin.joint_names, rt.CopFilterConfig())
    q = kin.default_pose.copy()
    quat, gyro, dq = np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(29)
    f.evaluate(q, quat)
    g = f.grad_h @ f.contact_consistent_jacobian[:2]
    cases = {"safe (identity)": q + 0.001, "correcting": q - 0.2 * g / np.linalg.norm(g)}
    worst = 0.0
    for name, target in cases.items():
        f.apply_inplace_bench(q, dq, quat, gyro, target.copy(), 1000)  # warm up
        runs = [f.apply_inplace_bench(q, dq, quat, gyro, target.copy(), 2000) / 1e3 for _ in range(5)]
        _, r = f.apply(q, dq, quat, gyro, target)
        print(f"{name:<16} corrected={r.corrected!s:<5} median {np.median(runs):6.2f} us/call, "
              f"max of 5 runs {max(runs):6.2f} us")
        worst = max(worst, float(np.median(runs)))
    print(f"budget 50 us: {'ok' if worst <= 50 else 'OVER'}")
    return 0 if worst <= 50 else 1


if __name__ == "__main__":
    sys.exit(main())
