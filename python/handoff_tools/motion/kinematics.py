"""G1 kinematics for the motion tools, through Pinocchio built from mjlab's MJCF.

mjlab ships only `xmls/g1.xml` (no URDF), so the model comes from
`pin.buildModelFromMJCF`; joints are mapped to our motor order by name. Foot contact
corners are read from the MJCF's foot capsules (MuJoCo parses the XML; Pinocchio does
not expose collision capsules' `fromto`), so nothing about the feet is hard-coded.

Conventions: a configuration is (root_pos [3], root_quat wxyz [4], joints [29] motor
order); Pinocchio's q stores xyzw. Velocities: Pinocchio free-flyer twist (local frame)
followed by the 29 joint rates in *Pinocchio* order; `joint_cols` maps motor order to
those columns.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from handoff_tools.config_fields import load_yaml
from handoff_tools.paths import ROBOT_YAML

FOOT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
# Appendix C.1's 7-D correction subspace, motor-order joint names.
SUBSPACE_JOINTS = (
    "left_hip_pitch_joint", "right_hip_pitch_joint",
    "left_ankle_pitch_joint", "right_ankle_pitch_joint",
    "left_ankle_roll_joint", "right_ankle_roll_joint",
    "waist_pitch_joint",
)


def g1_mjcf_path() -> Path:
    """mjlab's raw G1 MJCF (the robot YAML's `mjcf: mjlab:...`)."""
    import mjlab

    return Path(mjlab.__file__).parent / "asset_zoo" / "robots" / "unitree_g1" / "xmls" / "g1.xml"


def foot_corners_local(mjcf: Path | None = None) -> np.ndarray:
    """[4, 3] corners of the sole rectangle in the ankle-roll frame (left foot; the right is
    checked identical up to 1 mm): the bounding rectangle of the foot capsules' segment end
    points, at the capsule bottom (segment z - radius), i.e. where they touch a flat floor."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(mjcf or g1_mjcf_path()))
    per_foot = []
    for body in FOOT_BODIES:
        bid = m.body(body).id
        pts, radius = [], None
        for g in range(m.ngeom):
            if m.geom_bodyid[g] != bid or m.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE:
                continue
            r = np.zeros(9)
            mujoco.mju_quat2Mat(r, m.geom_quat[g])
            axis = r.reshape(3, 3)[:, 2] * m.geom_size[g][1]
            pts += [m.geom_pos[g] + axis, m.geom_pos[g] - axis]
            radius = m.geom_size[g][0]
        pts = np.array(pts)
        lo, hi = pts.min(0), pts.max(0)
        z = lo[2] - radius
        per_foot.append(np.array([[lo[0], lo[1], z], [hi[0], lo[1], z], [hi[0], hi[1], z], [lo[0], hi[1], z]]))
    if not np.allclose(per_foot[0], per_foot[1], atol=1e-3):
        raise ValueError("left and right foot capsules differ; per-foot corners needed")
    return per_foot[0]


@dataclass
class FrameKin:
    """Kinematic quantities of one configuration."""
    com: np.ndarray           # [3] world
    corners: np.ndarray       # [8, 3] world foot-contact corners (4 left, 4 right)
    mid_feet: object          # pin.SE3, world
    J_com: np.ndarray | None = None      # [3, 35]
    J_feet: np.ndarray | None = None     # [12, 35] LOCAL_WORLD_ALIGNED, left then right
    feet_x: tuple = ()                   # feet x-axes (world), for the box heading


class G1Kinematics:
    def __init__(self, mjcf: Path | None = None, robot_yaml: Path = ROBOT_YAML):
        import pinocchio as pin

        self.pin = pin
        self.mjcf = Path(mjcf or g1_mjcf_path())
        self.model = pin.buildModelFromMJCF(str(self.mjcf))  # the MJCF has its own freejoint
        self.data = self.model.createData()
        robot = load_yaml(robot_yaml)
        self.joint_names = [j["name"] for j in robot["joints"]]
        self.pos_limits = np.array([j["pos_limit"] for j in robot["joints"]], dtype=float)
        self.default_pose = np.array([j["default_pos"] for j in robot["joints"]], dtype=float)
        if len(self.joint_names) != 29:
            raise ValueError(f"{robot_yaml}: expected 29 joints, got {len(self.joint_names)}")
        self.q_idx = np.empty(29, dtype=int)
        self.v_idx = np.empty(29, dtype=int)
        for i, name in enumerate(self.joint_names):
            if not self.model.existJointName(name):
                raise ValueError(f"{self.mjcf}: joint {name} (robot YAML) not in the model")
            jm = self.model.joints[self.model.getJointId(name)]
            self.q_idx[i], self.v_idx[i] = jm.idx_q, jm.idx_v
        self.subspace = np.array([self.joint_names.index(n) for n in SUBSPACE_JOINTS])
        self.foot_frames = [self.model.getFrameId(b, pin.BODY) for b in FOOT_BODIES]
        # mjlab body order = MJCF body order without the world body.
        self.body_names = [f.name for f in self.model.frames if f.type == pin.BODY and f.name != "universe"]
        self.body_frames = [self.model.getFrameId(n, pin.BODY) for n in self.body_names]
        self.corners_local = foot_corners_local(self.mjcf)
        self.total_mass = pin.computeTotalMass(self.model)

    # --- configuration packing -------------------------------------------------
    def q_pin(self, root_pos, root_quat_wxyz, joints) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[:3] = root_pos
        w, x, y, z = np.asarray(root_quat_wxyz, dtype=float) / np.linalg.norm(root_quat_wxyz)
        q[3:7] = (x, y, z, w)
        q[self.q_idx] = joints
        return q

    def unpack(self, q):
        x, y, z, w = q[3:7]
        return q[:3].copy(), np.array([w, x, y, z]), q[self.q_idx].copy()

    # --- kinematics ---------------------------------------------------------------
    def frame(self, q, jacobians: bool = False) -> FrameKin:
        pin, m, d = self.pin, self.model, self.data
        if jacobians:
            pin.computeJointJacobians(m, d, q)
            J_com = pin.jacobianCenterOfMass(m, d, q, False).copy()
        else:
            J_com = None
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        com = pin.centerOfMass(m, d, q, False).copy()
        feet = [d.oMf[f].copy() for f in self.foot_frames]
        corners = np.vstack([self.corners_local @ M.rotation.T + M.translation for M in feet])
        mid = feet[0] * pin.exp6(0.5 * pin.log6(feet[0].inverse() * feet[1]))
        J_feet = None
        if jacobians:
            J_feet = np.vstack([pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED) for f in self.foot_frames])
        return FrameKin(com, corners, mid, J_com, J_feet, tuple(M.rotation[:, 0].copy() for M in feet))

    def body_states(self, q):
        """[30, 3] positions and [30, 4] wxyz quaternions in mjlab body order."""
        pin = self.pin
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        pos = np.empty((len(self.body_frames), 3))
        quat = np.empty((len(self.body_frames), 4))
        for i, f in enumerate(self.body_frames):
            M = self.data.oMf[f]
            pos[i] = M.translation
            c = pin.Quaternion(M.rotation).coeffs()  # xyzw
            quat[i] = (c[3], c[0], c[1], c[2])
        return pos, quat

    def integrate(self, q, v):
        return self.pin.integrate(self.model, q, v)

    def contact_consistent_com_jacobian(self, kin: FrameKin) -> np.ndarray:
        """[3, 29] (motor order) CoM velocity per joint rate when the floating base moves so
        that the stacked feet constraint J_feet v = 0 holds (least squares: 12 rows, 6 base
        DoF): v_base = -pinv(J_feet,base) J_feet,joints q_dot. Independent of how the base
        twist is parametrised, so MuJoCo and Pinocchio agree on it."""
        Jb, Jj = kin.J_feet[:, :6], kin.J_feet[:, self.v_idx]
        base_map = -np.linalg.pinv(Jb) @ Jj               # [6, 29]
        return kin.J_com[:, :6] @ base_map + kin.J_com[:, self.v_idx]

    def base_velocity_for(self, kin: FrameKin, qdot_motor) -> np.ndarray:
        """Full Pinocchio v for joint rates qdot (motor order) under the feet constraint."""
        Jb, Jj = kin.J_feet[:, :6], kin.J_feet[:, self.v_idx]
        v = np.zeros(self.model.nv)
        v[self.v_idx] = qdot_motor
        v[:6] = -np.linalg.pinv(Jb) @ (Jj @ qdot_motor)
        return v

    def reanchor(self, q_new, mid_target) -> np.ndarray:
        """Move the floating base of q_new so that its mid-feet pose equals mid_target."""
        pin = self.pin
        kin = self.frame(q_new)
        root = pin.XYZQUATToSE3(q_new[:7])
        base_in_mid = kin.mid_feet.inverse() * root
        new_root = mid_target * base_in_mid
        q = q_new.copy()
        q[:7] = pin.SE3ToXYZQUAT(new_root)
        return q


@lru_cache(maxsize=2)
def default_kinematics() -> G1Kinematics:
    return G1Kinematics()
