import sys, numpy as np
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[3] / "python"))
import mujoco
from handoff_tools.eval.episode import ensure_scene
from handoff_tools.eval.ik_adapter import DiffIKArms
from handoff_tools import _runtime as rt
robot = rt.RobotConfig.load("config/robots/g1_29dof.yaml")
m = mujoco.MjModel.from_xml_path(str(ensure_scene()))
ik = DiffIKArms(m, robot.joint_names)
dflt = np.array([-0.312,0,0,0.669,-0.363,0]*2+[0,0,0]+[0.2,0.2,0,0.6,0,0,0,0.2,-0.2,0,0.6,0,0,0])
rng = np.random.default_rng(0); errs=[]; jumps=[]
for i in range(20):
    l = np.array([rng.uniform(0.15,0.4), rng.uniform(0.12,0.35), rng.uniform(-0.3,0.05)])
    ik.reset(dflt); ik.set_targets(l, l*[1,-1,1]); prev = ik.output.copy(); J=[]
    for k in range(100):
        o = ik.step(dflt); J.append(np.abs(o-prev).max()); prev=o
    errs.append(ik.errors().max()); jumps.append(J[0])
errs=np.array(errs); print("IK-alone (fixed base) reach-target err: median %.3f max %.3f, <0.15: %d/20; first-call max joint jump median %.2f rad max %.2f"%(np.median(errs),errs.max(),(errs<0.15).sum(),np.median(jumps),np.max(jumps)))
from handoff_tools.eval.ik_adapter import IKConfig
for cfg_name, cfg in (("default", IKConfig()), ("no_stall_exit", IKConfig(stall_tol=-1e9))):
    ik = DiffIKArms(m, robot.joint_names, cfg)
    for l in ([0.3,0.2,0.0],[0.25,0.2,-0.1],[0.35,0.15,0.1],[0.2,0.3,-0.2]):
        l=np.array(l); ik.reset(dflt); ik.set_targets(l,l*[1,-1,1])
        for k in range(100): ik.step(dflt)
        print(cfg_name, l, "err", ik.errors().round(3), "iters", ik.stats["iterations"])
