import sys, json, time, numpy as np, multiprocessing as mp
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[3] / "python"))
EPS = {}
def get(adapter, lp):
    key=(adapter,lp)
    if key not in EPS:
        from handoff_tools.eval.parallel import EpisodeSpec
        EPS[key] = EpisodeSpec("holosoma-g1-walk", adapter, lp).build()
    return EPS[key]
def job(a):
    variant, tid, l, r, lp, ramp, fixed = a
    from handoff_tools.eval.workspace import workspace_trial, WorkspaceProtocol
    ep = get("ik", lp)
    if fixed is not None:   # constant arm targets, no IK
        ad = ep.adapter; orig = ad.step
        ad.step = lambda q, f=np.array(fixed): f.copy()
    p = WorkspaceProtocol(target_ramp_s=ramp)
    row = workspace_trial(ep, tid, variant, 0, l, r, p)
    if fixed is not None: ad.step = orig
    return variant, row
if __name__ == "__main__":
    from handoff_tools.eval.workspace import sample_targets, WorkspaceProtocol
    rng = np.random.default_rng(0)
    smoke = [(t[0], t[3].tolist(), t[4].tolist()) for t in sample_targets(WorkspaceProtocol(discovery=20, accuracy=0))]
    reach = []
    for i in range(20):
        l = np.array([rng.uniform(0.15,0.4), rng.uniform(0.12,0.35), rng.uniform(-0.3,0.05)])
        reach.append((f"r{i}", l.tolist(), (l*[1,-1,1]).tolist()))
    hold = [("h", [0.097,0.214,-0.024],[0.097,-0.214,-0.024])]
    jobs = []
    which = sys.argv[1].split(",")
    for v in which:
        if v=="smoke": jobs += [(v,*t,0.0,0.0,None) for t in smoke]
        if v=="smoke_lp": jobs += [(v,*t,0.2,0.0,None) for t in smoke]
        if v=="smoke_ramp": jobs += [(v,*t,0.0,1.0,None) for t in smoke]
        if v=="reach": jobs += [(v,*t,0.0,0.0,None) for t in reach]
        if v=="reach_lp": jobs += [(v,*t,0.2,0.0,None) for t in reach]
        if v=="reach_ramp": jobs += [(v,*t,0.0,1.0,None) for t in reach]
        if v=="hold": jobs += [(v,*t,0.0,0.0,None) for t in hold]
    t0=time.time()
    with mp.get_context("spawn").Pool(2) as pool:
        res = pool.map(job, jobs)
    out = {}
    for v,row in res: out.setdefault(v,[]).append(row)
    for v,rows in out.items():
        n=len(rows); f=sum(r["feasible"] for r in rows); fl=sum(r["fell"] for r in rows)
        dr=np.array([r["drift"] for r in rows]); e=np.array([max(r["mean_err_l"],r["mean_err_r"]) for r in rows])
        print(f"{v:12s} n={n} feasible={f} falls={fl} drift med={np.median(dr):.2f} max={dr.max():.2f} <0.25:{(dr<0.25).sum()} meanerr med={np.median(e):.3f} <0.15:{(e<0.15).sum()}")
    json.dump(out, open(f"/tmp/out_{sys.argv[1]}.json","w"))
    print("wall", time.time()-t0)
