import sys, json, time, numpy as np, multiprocessing as mp
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[3] / "python"))
EP = None
class Masked:
    def __init__(s, ctl, idx, default): s._c, s._i, s._d = ctl, idx, default
    def __getattr__(s, k): return getattr(s._c, k)
    def update(s, t, p, st):
        q = np.array(st.q); dq = np.array(st.dq)
        q[s._i] = s._d; dq[s._i] = 0.0
        st.q = q; st.dq = dq
        return s._c.update(t, p, st)
def job(a):
    global EP
    variant, tid, l, r, fixed, mask = a
    from handoff_tools.eval.parallel import EpisodeSpec
    from handoff_tools.eval.workspace import workspace_trial, WorkspaceProtocol
    if EP is None: EP = EpisodeSpec("holosoma-g1-walk", "ik").build()
    ep = EP
    ad = ep.adapter
    cls_reset = type(ep).reset
    if mask:
        default = np.array([0.2,0.2,0,0.6,0,0,0, 0.2,-0.2,0,0.6,0,0,0])
        def reset():
            cls_reset(ep); ep.ctl = Masked(ep.ctl, ad.arm_motor_indices, default)
        ep.reset = reset
    if fixed is not None:
        ad.step = lambda q, f=np.array(fixed): f.copy()
    row = workspace_trial(ep, tid, variant, 0, l, r, WorkspaceProtocol())
    ep.reset = lambda: cls_reset(ep)
    if "step" in ad.__dict__: del ad.step
    return variant, row
if __name__ == "__main__":
    rng = np.random.default_rng(0)
    reach = []
    for i in range(20):
        l = np.array([rng.uniform(0.15,0.4), rng.uniform(0.12,0.35), rng.uniform(-0.3,0.05)])
        reach.append((f"r{i}", l.tolist(), (l*[1,-1,1]).tolist()))
    hold = ([0.097,0.214,-0.024],[0.097,-0.214,-0.024])
    ikq = [-0.8,0.1,1.51,1.45,0.11,0.1,0.,-0.87,-0.18,-1.51,1.38,-0.11,0.07,0.]
    dflt = [0.2,0.2,0,0.6,0,0,0, 0.2,-0.2,0,0.6,0,0,0]
    mild = [-0.3,0.2,0,0.6,0,0,0, -0.3,-0.2,0,0.6,0,0,0]
    jobs = [("fixed_ikq","f",*hold,ikq,False),("fixed_default","f",*hold,dflt,False),("fixed_mild_pitch-0.3","f",*hold,mild,False),
            ("fixed_ikq_masked","f",*hold,ikq,True)]
    jobs += [("reach_masked",*t,None,True) for t in reach[:10]]
    with mp.get_context("spawn").Pool(2) as pool:
        res = pool.map(job, jobs)
    for v,row in res:
        print(f"{v:22s} {row['id']:4s} feas={row['feasible']} fell={row['fell']} drift={row['drift']:.2f} err={max(row['mean_err_l'],row['mean_err_r']):.3f}")
