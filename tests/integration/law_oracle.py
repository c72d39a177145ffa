#!/usr/bin/python3
"""law_oracle: an independent check of the grid-forming laws (issue 11), numpy/scipy only.

    law_oracle.py SCENARIO.json TRAJECTORY.csv [--summary summary.json] [--tol 1e-7]

Reads the scenario itself (types, controllers, coupling with phi, disturbances with the mean
removal, an omega_ref given as a number or as steps), writes the equations exactly as the
issue states them,
    vsm    M w' + D w = P - P_e + u
    droop  tau_f w' = -w + mp (P - P_e + u);   tau_f = 0: w = mp (P - P_e + Kp w_ref - Ki z) / (1 + mp Kp)
    dvoc   w = w_ref + g (P - P_e - Ki z) / (1 + g Kp),  g = eta / v_set^2  (without PI: Kp = Ki = 0)
    sg     M w' + D w = p_m - P_e,  T_g p_m' = P + u - p_m - w / R
    u = -Kp (w - w_ref) - Ki z,  z' = (w - w_ref) - z / tau   (none: u = 0, no z)
and integrates them with scipy's DOP853 (rtol 1e-12) from the run's own t = 0 angles, event by
event. It checks that those angles are an equilibrium of the base powers (residual <= 1e-9),
then compares theta and omega of every output row with the trajectory (max abs difference
<= tol). With --summary it also checks synchronous_frequency.final against
    Omega = (sum P + sum gamma_i w_ref) / sum alpha_i
(lossless), alpha = D | 1/mp | 1/g | D + 1/R, gamma = 0 | 0 | 1/g | 0 (the primary laws; the
PI's washout share is left out, as issue 10 defines Omega by D_i Omega = P_i - P_e,i). Delays are not modelled: give undelayed scenarios. Exit 0 when within
tolerance, 1 otherwise, 77 when numpy/scipy are missing.
"""
import csv
import json
import math
import sys

try:
    import numpy as np
    from scipy.integrate import solve_ivp
except ImportError:  # the test skips
    sys.exit(77)


def network(s):
    """The scenario's node ids, their indices, K and phi (dense, zero diagonal)."""
    nodes = s["nodes"]
    n = len(nodes)
    ids = [nd["id"] for nd in nodes]
    pos = {i: k for k, i in enumerate(ids)}
    K = np.zeros((n, n))
    PHI = np.zeros((n, n))
    cp = s["coupling"]
    if "all_to_all" in cp:
        K[:] = cp["all_to_all"]
        PHI[:] = cp.get("phi", 0.0)
        np.fill_diagonal(K, 0.0)
        np.fill_diagonal(PHI, 0.0)
    else:
        for e in cp["edges"]:
            a, b = pos[e["i"]], pos[e["j"]]
            K[a, b] = K[b, a] = e["K"]
            PHI[a, b] = PHI[b, a] = e.get("phi", 0.0)
    return ids, pos, K, PHI


def main():
    args = sys.argv[1:]
    scn, traj = args[0], args[1]
    summary = None
    tol = 1e-7
    if "--summary" in args:
        summary = args[args.index("--summary") + 1]
    if "--tol" in args:
        tol = float(args[args.index("--tol") + 1])
    s = json.load(open(scn))
    nodes = s["nodes"]
    n = len(nodes)
    ids, pos, K, PHI = network(s)
    dt = s["dt"]
    t_end = s["t_end"]
    ref = s.get("omega_ref", 0.0)
    ref_steps = []  # (t, value)
    if isinstance(ref, (int, float)):
        ref0 = float(ref)
    else:
        ref0 = 0.0
        for r in ref if isinstance(ref, list) else [ref]:
            if "value" not in r:
                print("law_oracle: ramps are not modelled")
                return 1
            ref_steps.append((r["t"], r["value"]))
    dists = [(d["t"], pos[d["node"]], d["dP"], d.get("balanced", True)) for d in s.get("disturbances", [])]
    top_ctrl = s["controller"]

    typ, pi = [], []
    for nd in nodes:
        typ.append(nd.get("type", "vsm"))
        pi.append(nd.get("controller", top_ctrl) == "pi_washout")
    Kp = [nd.get("Kp", 0.0) if pi[k] else 0.0 for k, nd in enumerate(nodes)]
    Ki = [nd.get("Ki", 0.0) if pi[k] else 0.0 for k, nd in enumerate(nodes)]
    tau = [nd.get("tau", 1.0) for nd in nodes]

    # state layout: theta[n], then per node its own states
    idx = {}
    m = n
    for k, nd in enumerate(nodes):
        t = typ[k]
        if t in ("vsm", "sg") or (t == "droop" and nd["tau_f"] > 0):
            idx[(k, "w")] = m
            m += 1
        if t == "sg":
            idx[(k, "pm")] = m
            m += 1
        if pi[k]:
            idx[(k, "z")] = m
            m += 1

    def pe(theta):
        d = theta[:, None] - theta[None, :] - PHI
        return (K * np.sin(d)).sum(axis=1)

    def freq(k, y, P, S, wr):
        nd = nodes[k]
        t = typ[k]
        z = y[idx[(k, "z")]] if pi[k] else 0.0
        if (k, "w") in idx:
            return y[idx[(k, "w")]]
        if t == "droop":
            mp = nd["mp"]
            return mp * (P - S + Kp[k] * wr - Ki[k] * z) / (1.0 + mp * Kp[k])
        g = nd["eta"] / nd["v_set"] ** 2
        return wr + g * (P - S - Ki[k] * z) / (1.0 + g * Kp[k])

    def rhs(_t, y, P, wr):
        th = y[:n]
        S = pe(th)
        d = np.zeros_like(y)
        for k, nd in enumerate(nodes):
            w = freq(k, y, P[k], S[k], wr)
            z = y[idx[(k, "z")]] if pi[k] else 0.0
            u = -Kp[k] * (w - wr) - Ki[k] * z
            d[k] = w
            t = typ[k]
            if t == "vsm":
                d[idx[(k, "w")]] = (P[k] - nd["D"] * w - S[k] + u) / nd["M"]
            elif t == "droop" and (k, "w") in idx:
                d[idx[(k, "w")]] = (-w + nd["mp"] * (P[k] - S[k] + u)) / nd["tau_f"]
            elif t == "sg":
                pm = y[idx[(k, "pm")]]
                d[idx[(k, "w")]] = (pm - nd["D"] * w - S[k]) / nd["M"]
                d[idx[(k, "pm")]] = (P[k] + u - pm - w / nd["R"]) / nd["T_g"]
            if pi[k]:
                d[idx[(k, "z")]] = (w - wr) - z / tau[k]
        return d

    # the run's rows
    rows = {}
    with open(traj) as f:
        for r in csv.DictReader(f):
            rows.setdefault(float(r["t"]), {})[int(r["node"])] = (float(r["theta"]), float(r["omega"]))
    times = sorted(rows)
    P = np.array([nd["P"] for nd in nodes], dtype=float)
    th0 = np.array([rows[0.0][i][0] for i in ids])
    res = np.max(np.abs(P - pe(th0)))
    ok = True
    print(f"law_oracle: equilibrium residual of the t = 0 angles {res:.3g} pu")
    if res > 1e-9:
        ok = False
    y = np.zeros(m)
    y[:n] = th0
    for k in range(n):
        if typ[k] == "sg":
            y[idx[(k, "pm")]] = P[k]
    # events: disturbances and reference steps, on the step grid
    evt = sorted(set([d[0] for d in dists] + [r[0] for r in ref_steps]))
    wr = ref0
    t0 = 0.0
    worst_th = worst_w = 0.0
    segs = [t for t in evt if t > 0] + [t_end]

    def apply_events(t):
        nonlocal wr, P
        for (td, k, dP, bal) in dists:
            if abs(td - t) < dt / 2:
                P = P.copy()
                P[k] += dP
                if bal:
                    P -= dP / n
        for (tr, v) in ref_steps:
            if abs(tr - t) < dt / 2:
                wr = v

    apply_events(0.0)

    def compare(t, yy):
        nonlocal worst_th, worst_w
        S = pe(yy[:n])
        for k, i in enumerate(ids):
            th_r, w_r = rows[t][i]
            worst_th = max(worst_th, abs(th_r - yy[k]))
            worst_w = max(worst_w, abs(w_r - freq(k, yy, P[k], S[k], wr)))

    for t1 in segs:
        last = t1 >= t_end - dt / 2
        sel = [t for t in times if t0 - 1e-9 <= t < t1 - dt / 2 or (last and t >= t1 - dt / 2)]
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-13,
                        t_eval=sorted(set([min(max(t, t0), t1) for t in sel] + [t1])), args=(P, wr))
        if not sol.success:
            print("law_oracle: the integration failed:", sol.message)
            return 1
        for j, t in enumerate(sol.t):
            for tr in sel:
                if abs(tr - t) < 1e-12:
                    compare(tr, sol.y[:, j])
        y = sol.y[:, -1]
        t0 = t1
        apply_events(t1)
    print(f"law_oracle: max |theta - oracle| {worst_th:.3g} rad, max |omega - oracle| {worst_w:.3g} rad/s (tol {tol:g})")
    if not (worst_th <= tol and worst_w <= tol):
        ok = False
    if summary:
        sm = json.load(open(summary))
        alpha = gamma = 0.0
        for k, nd in enumerate(nodes):
            t = typ[k]
            kc = 0.0  # the synchronous frequency of the primary laws (issue 10's D_i Omega = P_i - P_e,i)
            if t == "vsm":
                a, g = nd["D"], 0.0
            elif t == "droop":
                a, g = 1.0 / nd["mp"], 0.0
            elif t == "dvoc":
                gg = nd["eta"] / nd["v_set"] ** 2
                a = g = 1.0 / gg
            else:
                a, g = nd["D"] + 1.0 / nd["R"], 0.0
            alpha += a + kc
            gamma += g + kc
        Om = (P.sum() + gamma * wr) / alpha
        got = sm["synchronous_frequency"]["final"]
        print(f"law_oracle: synchronous_frequency.final {got!r}, oracle {Om!r}")
        if abs(got - Om) > 1e-12 * max(1.0, abs(Om)):
            ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
