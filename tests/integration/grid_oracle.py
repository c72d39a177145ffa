#!/usr/bin/python3
"""grid_oracle: an independent check of vsm-grid (numpy/scipy, its own case parser).

    grid_oracle.py CASE.m SCENARIO.json [--solve-pf] [--dyn CSV] [--summary summary.json]
                   [--reduction REDUCTION.csv] [--tol-k 1e-10]

Parses the MATPOWER case with regular expressions, builds Ybus the way MATPOWER's makeYbus
does (incidence matrices Cf, Ct and the branch admittances Yff, Yft, Ytf, Ytt), optionally
solves the AC power flow with scipy.optimize.root (Powell's hybrid method, not Newton), adds
the loads as admittances, computes the EMFs and reduces with
    Y_red = Y_gg - Y_gb @ numpy.linalg.solve(Y_bb, Y_bg),
and compares K, phi, P, M, D with the scenario vsm-grid wrote (and, with --reduction, vsm-grid's
E and Y_red entry by entry, relative to max |Y_red|). Also checks that theta = arg(E)
solves the scenario's equilibrium  P_i = sum_j K_ij sin(theta_i - theta_j - phi_ij)  and, with
--summary, that the run's equilibrium_initial (COI-referenced) equals arg(E) COI-referenced
and that the undisturbed run stays there (|omega_final| <= 1e-5 rad/s).
Prints the largest differences; exit 0 when all are within tolerance, 1 otherwise, 77 when
numpy/scipy are missing.
"""
import json
import math
import re
import sys

try:
    import numpy as np
    from scipy.optimize import root
except ImportError:  # the test skips
    sys.exit(77)


def parse_case(path):
    text = open(path).read()
    text = re.sub(r"\.\.\.[^\n]*\n", " ", text)  # continuations
    text = re.sub(r"%[^\n]*", "", text)  # comments
    out = {}
    for m in re.finditer(r"mpc\.(\w+)\s*=\s*\[(.*?)\]", text, re.S):
        rows = []
        for row in re.split(r"[;\n]", m.group(2)):
            vals = [float(v) for v in re.split(r"[\s,]+", row.strip()) if v]
            if vals:
                rows.append(vals)
        out[m.group(1)] = np.array(rows)
    for m in re.finditer(r"mpc\.(\w+)\s*=\s*([-+0-9.eE]+)\s*;", text):
        out[m.group(1)] = float(m.group(2))
    return out


def ybus(base, bus, branch, idx):
    nb = len(bus)
    br = branch[branch[:, 10] != 0]
    f = np.array([idx[int(b)] for b in br[:, 0]])
    t = np.array([idx[int(b)] for b in br[:, 1]])
    ys = 1.0 / (br[:, 2] + 1j * br[:, 3])
    tap = np.where(br[:, 8] == 0, 1.0, br[:, 8]) * np.exp(1j * np.pi / 180 * br[:, 9])
    ytt = ys + 1j * br[:, 4] / 2
    yff = ytt / (tap * np.conj(tap))
    yft = -ys / np.conj(tap)
    ytf = -ys / tap
    nl = len(br)
    Cf = np.zeros((nl, nb))
    Ct = np.zeros((nl, nb))
    Cf[np.arange(nl), f] = 1
    Ct[np.arange(nl), t] = 1
    Yf = np.diag(yff) @ Cf + np.diag(yft) @ Ct
    Yt = np.diag(ytf) @ Cf + np.diag(ytt) @ Ct
    return Cf.T @ Yf + Ct.T @ Yt + np.diag((bus[:, 4] + 1j * bus[:, 5]) / base)


def solve_pf(base, bus, gen, Y, idx):
    nb = len(bus)
    gbus = np.array([idx[int(b)] for b in gen[:, 0]])
    Sg = np.zeros(nb, complex)
    np.add.at(Sg, gbus, (gen[:, 1] + 1j * gen[:, 2]) / base)
    Sd = (bus[:, 2] + 1j * bus[:, 3]) / base
    Vm = bus[:, 7].copy()
    Va = bus[:, 8] * np.pi / 180
    Vm[gbus] = gen[:, 5]
    ref = [i for i in range(nb) if bus[i, 1] == 3][0]
    pv = [i for i in range(nb) if bus[i, 1] == 2 and i in set(gbus)]
    pq = [i for i in range(nb) if i != ref and i not in pv]
    pvpq = pv + pq

    def volt(x):
        va, vm = Va.copy(), Vm.copy()
        va[pvpq] = x[: len(pvpq)]
        vm[pq] = x[len(pvpq):]
        return vm * np.exp(1j * va)

    def F(x):
        V = volt(x)
        mis = V * np.conj(Y @ V) - (Sg - Sd)
        return np.concatenate([mis.real[pvpq], mis.imag[pq]])

    sol = root(F, np.concatenate([Va[pvpq], Vm[pq]]), method="hybr", tol=1e-14)
    V = volt(sol.x)
    S = V * np.conj(Y @ V) + Sd  # generation per bus
    gen = gen.copy()
    for k, b in enumerate(gbus):
        gen[k, 2] = S[b].imag * base
        if b == ref:
            gen[k, 1] = S[b].real * base
    bus = bus.copy()
    bus[:, 7] = np.abs(V)
    bus[:, 8] = np.angle(V) * 180 / np.pi
    return bus, gen, np.max(np.abs(F(sol.x)))


def main(argv):
    args = argv[1:]
    pf = "--solve-pf" in args
    dyn = args[args.index("--dyn") + 1] if "--dyn" in args else None
    summ = args[args.index("--summary") + 1] if "--summary" in args else None
    red = args[args.index("--reduction") + 1] if "--reduction" in args else None
    tol_k = float(args[args.index("--tol-k") + 1]) if "--tol-k" in args else 1e-10
    case, scen = args[0], args[1]
    c = parse_case(case)
    base = c["baseMVA"]
    fref = c.get("ref_freq", 60.0)
    bus = c["bus"][c["bus"][:, 1] != 4]
    idx = {int(b): i for i, b in enumerate(bus[:, 0])}
    on = c["gen"][:, 7] > 0
    gen = c["gen"][on]
    if dyn:
        rows = {}
        for line in open(dyn):
            p = line.strip().split(",")
            if len(p) == 4 and p[0] != "bus":
                rows[int(float(p[0]))] = [float(v) for v in p[1:]]
        gd = np.array([rows[int(b)] for b in gen[:, 0]])
    else:
        gd = c["gen_dyn"][on]
    Y = ybus(base, bus, c["branch"], idx)
    res = {}
    if pf:
        bus, gen, res["pf_residual"] = solve_pf(base, bus, gen, Y, idx)
    nb, ng = len(bus), len(gen)
    V = bus[:, 7] * np.exp(1j * bus[:, 8] * np.pi / 180)
    gbus = np.array([idx[int(b)] for b in gen[:, 0]])
    Sd = (bus[:, 2] + 1j * bus[:, 3]) / base
    Sg = np.zeros(nb, complex)
    np.add.at(Sg, gbus, (gen[:, 1] + 1j * gen[:, 2]) / base)
    mis = V * np.conj(Y @ V) - (Sg - Sd)
    res["case_mismatch"] = float(np.max(np.maximum(abs(mis.real), abs(mis.imag))))
    xd, H, D = gd[:, 0], gd[:, 1], gd[:, 2]
    Vt = V[gbus]
    E = Vt + 1j * xd * np.conj((gen[:, 1] + 1j * gen[:, 2]) / base / Vt)
    # extended network: internal nodes g, buses b
    Ybb = Y + np.diag(Sd.conj() / np.abs(V) ** 2)
    Ybb[gbus, gbus] += 1 / (1j * xd)
    Ygb = np.zeros((ng, nb), complex)
    Ygb[np.arange(ng), gbus] = -1 / (1j * xd)
    Ygg = np.diag(1 / (1j * xd))
    Yred = Ygg - Ygb @ np.linalg.solve(Ybb, Ygb.T)
    K = np.abs(E)[:, None] * np.abs(E)[None, :] * np.abs(Yred)
    phi = np.angle(Yred) - np.pi / 2
    P = gen[:, 1] / base - np.abs(E) ** 2 * Yred.diagonal().real
    wR = 2 * np.pi * fref
    M, Dn = 2 * H / wR, D / wR

    if red:
        pos0 = {int(b): k for k, b in enumerate(gen[:, 0])}
        dy = de = 0.0
        scale = np.max(np.abs(Yred))
        for line in open(red).read().split("\n")[1:]:
            if not line:
                continue
            kind, bi, bj, re_, im_ = line.split(",")
            v = float(re_) + 1j * float(im_)
            i, j = pos0[int(bi)], pos0[int(bj)]
            if kind == "Y":
                dy = max(dy, abs(v - Yred[i, j]) / scale)
            else:
                de = max(de, abs(v - E[i]))
        res.update(Yred_rel=dy, E_abs=de)

    s = json.load(open(scen))
    ids = [int(b) for b in gen[:, 0]]
    nodes = {n["id"]: n for n in s["nodes"]}
    ok = sorted(nodes) == sorted(ids)
    res["nodes_match"] = ok
    pos = {b: k for k, b in enumerate(ids)}
    dk = dphi = dp = dm = 0.0
    seen = set()
    for e in s["coupling"]["edges"]:
        i, j = pos[e["i"]], pos[e["j"]]
        seen.add((min(i, j), max(i, j)))
        dk = max(dk, abs(e["K"] - K[i, j]) / K[i, j])
        dphi = max(dphi, abs(e["phi"] - phi[i, j]))
    ok = ok and len(seen) == ng * (ng - 1) // 2
    for b, n in nodes.items():
        k = pos[b]
        dp = max(dp, abs(n["P"] - P[k]))
        dm = max(dm, abs(n["M"] - M[k]) / M[k], abs(n["D"] - Dn[k]) / max(Dn[k], 1e-300))
    res.update(K_rel=dk, phi_abs=dphi, P_abs=dp, MD_rel=dm)
    # theta = arg(E) solves the scenario's equilibrium
    th = np.angle(E)
    Ks = np.zeros((ng, ng))
    ph = np.zeros((ng, ng))
    for e in s["coupling"]["edges"]:
        i, j = pos[e["i"]], pos[e["j"]]
        Ks[i, j] = Ks[j, i] = e["K"]
        ph[i, j] = ph[j, i] = e["phi"]
    Pn = np.array([nodes[b]["P"] for b in ids])
    flow = (Ks * np.sin(th[:, None] - th[None, :] - ph)).sum(axis=1)
    res["equilibrium_residual"] = float(np.max(np.abs(Pn - flow)))
    Ms = np.array([nodes[b]["M"] for b in ids])
    coi = th - (Ms @ th) / Ms.sum()
    if summ:
        sm = json.load(open(summ))
        eq = sm["equilibrium_initial"]
        got = {}
        if isinstance(eq, dict):
            got = {int(k): v for k, v in eq.items()}
        else:
            for item in eq:
                if isinstance(item, dict):
                    got[int(item["id"])] = item.get("theta_rel", item.get("theta"))
            if not got:
                got = {n["id"]: v for n, v in zip(s["nodes"], eq)}
        res["equilibrium_vs_argE"] = float(max(abs(got[b] - coi[pos[b]]) for b in ids))
        # started at that equilibrium with no disturbance, the run stays there
        res["omega_final_max"] = float(max(abs(n["omega_final"]) for n in sm["nodes"]))
    for k, v in res.items():
        print(f"{k}: {v}")
    tol = {"Yred_rel": tol_k, "E_abs": tol_k, "K_rel": tol_k, "phi_abs": tol_k, "P_abs": tol_k, "MD_rel": 1e-12,
           "equilibrium_residual": 1e-5, "equilibrium_vs_argE": 1e-6, "pf_residual": 1e-10,
           "omega_final_max": 1e-5}
    bad = [k for k, t in tol.items() if k in res and not res[k] <= t]
    if not ok or bad:
        print("FAIL:", "node/edge sets differ" if not ok else ", ".join(bad))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
