#!/usr/bin/python3
"""analysis_oracle: an independent check of vsm-analyze for every node type (issue 11), numpy/scipy.

    analysis_oracle.py SCENARIO.json ANALYZE.json [--fit RUN_DIR A B T0]

Reads the scenario itself (types, controllers, coupling with phi, the disturbances with the mean
removal, omega_ref at t_end) and vsm-analyze's --json output, and checks:
  - the equilibrium angles it reports: P_i - P_e,i(theta) = alpha_i Omega - gamma_i w_ref
    (alpha = D | 1/mp | 1/g | D + 1/R, gamma = 0 | 0 | 1/g | 0), residual <= 1e-9;
  - its states (state_labels, nodes[].states): theta of every node, omega where it is a state,
    z under pi_washout, p_m for sg;
  - its modes against scipy.linalg.eig of a Jacobian written here from the issue's equations,
        vsm    M w' + D w = P - P_e + u
        droop  tau_f w' = -w + mp (P - P_e + u);  tau_f = 0: w = mp (P - P_e + Kp w_ref - Ki z) / (1 + mp Kp)
        dvoc   w = w_ref + g (P - P_e - Ki z) / (1 + g Kp),  g = eta / v_set^2
        sg     M w' + D w = p_m - P_e,  T_g p_m' = P + u - p_m - w / R
        u = -Kp (w - w_ref) - Ki z,  z' = (w - w_ref) - z / tau   (none: u = 0, no z)
    linearised with dP_e,i = sum_j K_ij cos(theta_i - theta_j - phi_ij) (dtheta_i - dtheta_j(t - tau));
    every mode within 1e-9 (1 + |lambda|), the rotational zero left out;
  - the dominant states' participation factors (left and right eigenvectors of scipy), 1e-6;
  - with delay.coupling > 0: every delayed root s makes Delta(s) = sI - A0 - A1 e^{-s tau}
    singular (smallest singular value <= 1e-8 of the largest);
  - the critical delay by another method: the imaginary-axis crossings s = i w are where the
    pencil (i w I - A0, A1) has an eigenvalue z = e^{-i w tau} on the unit circle; counting the
    eigenvalues inside the circle on a grid of w and bisecting where the count changes gives
    every crossing, the smallest tau = (-arg z mod 2 pi) / w the critical delay (1e-6 s, the
    crossing frequency 1e-5 rad/s), or none up to max_delay;
  - with --fit: a vsm-reference run after a small disturbance: the relative angle
    theta_A - theta_B (node ids) from T0 on decays at the slowest mode's rate (0.3 %) and, if
    that mode oscillates, at its frequency (0.05 %).
Exit 0 when everything holds, 1 otherwise, 77 when numpy/scipy are missing.
"""
import csv
import json
import math
import sys

try:
    import numpy as np
    import scipy.linalg as sl
except ImportError:  # the test skips
    sys.exit(77)

from law_oracle import network  # the scenario's network, as law_oracle reads it

OK = True


def check(cond, msg):
    global OK
    print(("ok: " if cond else "FAIL: ") + msg)
    if not cond:
        OK = False


def ref_at(s, t):
    """omega_ref at t: a number, or the schedule's steps and ramps (0 before the first item)."""
    r = s.get("omega_ref", 0.0)
    if isinstance(r, (int, float)):
        return float(r)
    w = 0.0
    for it in r if isinstance(r, list) else [r]:
        if it["t"] > t:
            break
        if "value" in it:
            w = it["value"]
        else:
            w0, w1, over = w, it["ramp_to"], it["over"]
            w = w1 if t >= it["t"] + over else w0 + (w1 - w0) * (t - it["t"]) / over
    return w


def main():
    args = sys.argv[1:]
    scn, an = json.load(open(args[0])), json.load(open(args[1]))
    nodes = scn["nodes"]
    n = len(nodes)
    ids, pos, K, PHI = network(scn)
    P = np.array([float(nd["P"]) for nd in nodes])
    for d in scn.get("disturbances", []):
        P[pos[d["node"]]] += d["dP"]
        if d.get("balanced", True):
            P -= d["dP"] / n
    wr = ref_at(scn, scn["t_end"])
    typ = [nd.get("type", "vsm") for nd in nodes]
    pi = [nd.get("controller", scn["controller"]) == "pi_washout" for nd in nodes]
    Kp = [nd["Kp"] if pi[k] else 0.0 for k, nd in enumerate(nodes)]
    Ki = [nd["Ki"] if pi[k] else 0.0 for k, nd in enumerate(nodes)]

    # the equilibrium
    th = np.array(an["equilibrium"], dtype=float)
    Om = an["synchronous_frequency"]
    pe = (K * np.sin(th[:, None] - th[None, :] - PHI)).sum(axis=1)
    res = 0.0
    for k, nd in enumerate(nodes):
        t = typ[k]
        if t == "vsm":
            al, ga = nd["D"], 0.0
        elif t == "droop":
            al, ga = 1.0 / nd["mp"], 0.0
        elif t == "dvoc":
            al = ga = nd["v_set"] ** 2 / nd["eta"]
        else:
            al, ga = nd["D"] + 1.0 / nd["R"], 0.0
        res = max(res, abs(P[k] - pe[k] - al * Om + ga * wr))
    check(res <= 1e-9, f"the reported angles are the synchronous state (residual {res:.3g} pu, Omega {Om:.9g})")

    # the states: theta of all, then omega, z, p_m where they are states
    has = {"theta": [True] * n,
           "omega": [t in ("vsm", "sg") or (t == "droop" and nodes[k]["tau_f"] > 0) for k, t in enumerate(typ)],
           "z": pi,
           "p_m": [t == "sg" for t in typ]}
    labels, idx = [], {}
    for kind in ("theta", "omega", "z", "p_m"):
        for k in range(n):
            if has[kind][k]:
                idx[(kind, k)] = len(labels)
                labels.append(f"{kind}{ids[k]}")
    m = len(labels)
    check(an["states"] == m and an["state_labels"] == labels, f"{m} states: {' '.join(labels)}")
    for k, e in enumerate(an["nodes"]):
        mine = [lb for lb in labels if lb[len(lb.rstrip('0123456789')):] == str(ids[k])]
        check(e["id"] == ids[k] and e["type"] == typ[k] and e["states"] == mine
              and e["algebraic"] == (not has["omega"][k]), f"node {ids[k]}: {e['type']} {e['states']}")

    # the Jacobian, from the equations above
    A0 = np.zeros((m, m))
    A1 = np.zeros((m, m))
    Kc = K * np.cos(th[:, None] - th[None, :] - PHI)
    for k, nd in enumerate(nodes):
        t = typ[k]
        dS0 = np.zeros(m)  # dP_e,k: own angle (undelayed), neighbours' angles (delayed)
        dS1 = np.zeros(m)
        for j in range(n):
            if j != k and K[k, j] != 0.0:
                dS0[idx[("theta", k)]] += Kc[k, j]
                dS1[idx[("theta", j)]] -= Kc[k, j]
        ez = np.zeros(m)
        if pi[k]:
            ez[idx[("z", k)]] = 1.0
        if has["omega"][k]:
            ew = np.zeros(m)
            ew[idx[("omega", k)]] = 1.0
            f0, f1 = ew, np.zeros(m)  # the frequency is the state
            du = -Kp[k] * ew - Ki[k] * ez
            r = idx[("omega", k)]
            if t == "vsm":
                A0[r] = (-nd["D"] * ew - dS0 + du) / nd["M"]
                A1[r] = -dS1 / nd["M"]
            elif t == "droop":
                A0[r] = (-ew + nd["mp"] * (-dS0 + du)) / nd["tau_f"]
                A1[r] = nd["mp"] * -dS1 / nd["tau_f"]
            else:
                pm = np.zeros(m)
                pm[idx[("p_m", k)]] = 1.0
                A0[r] = (pm - nd["D"] * ew - dS0) / nd["M"]
                A1[r] = -dS1 / nd["M"]
                A0[idx[("p_m", k)]] = (du - pm - ew / nd["R"]) / nd["T_g"]
        else:
            c = nd["mp"] / (1 + nd["mp"] * Kp[k]) if t == "droop" else \
                (nd["eta"] / nd["v_set"] ** 2) / (1 + nd["eta"] / nd["v_set"] ** 2 * Kp[k])
            f0, f1 = c * (-dS0 - Ki[k] * ez), c * -dS1
        A0[idx[("theta", k)]] = f0
        A1[idx[("theta", k)]] = f1
        if pi[k]:
            A0[idx[("z", k)]] = f0 - ez / nd["tau"]
            A1[idx[("z", k)]] = f1
    A = A0 + A1
    lam, vl, vr = sl.eig(A, left=True, right=True)
    z0 = int(np.argmin(np.abs(lam)))
    check(abs(lam[z0]) < 1e-8 * max(1.0, np.abs(A).sum(axis=1).max()), f"one rotational zero ({abs(lam[z0]):.2g})")
    keep = [k for k in range(m) if k != z0]
    modes = an["modes"]
    check(len(modes) == m - 1, f"{len(modes)} modes")
    worst = 0.0
    worst_pf = 0.0
    used = set()
    for md in modes:
        s = complex(md["re"], md["im"])
        k = min((k for k in keep if k not in used), key=lambda k: abs(lam[k] - s))
        used.add(k)
        worst = max(worst, abs(lam[k] - s) / (1 + abs(s)))
        p = np.abs(np.conj(vl[:, k]) * vr[:, k])
        p /= p.sum()
        for dmn in md.get("dominant", []):
            worst_pf = max(worst_pf, abs(p[labels.index(dmn["state"])] - dmn["participation"]))
    check(worst <= 1e-9, f"modes vs scipy.linalg.eig of the issue's Jacobian: worst {worst:.3g} relative")
    check(all("dominant" in md for md in modes) and worst_pf <= 1e-6,
          f"participation of the dominant states vs scipy's eigenvectors: worst {worst_pf:.3g}")
    alpha = max(lam[k].real for k in keep)
    check(abs(an["spectral_abscissa"] - alpha) <= 1e-9 * (1 + abs(alpha)) and an["stable"] == (alpha < 0),
          f"spectral abscissa {alpha:.9g}, stable {alpha < 0}")

    def delta(s, tau):
        return s * np.eye(m) - A0 - A1 * np.exp(-s * tau)

    tau = an["coupling_delay"]
    if tau > 0:
        worst = 0.0
        for r in an["delayed_roots"]:
            sv = np.linalg.svd(delta(complex(r["re"], r["im"]), tau), compute_uv=False)
            worst = max(worst, sv[-1] / sv[0])
        check(len(an["delayed_roots"]) > 0 and worst <= 1e-8,
              f"{len(an['delayed_roots'])} delayed roots at tau {tau} make Delta(s) singular (worst {worst:.3g})")

    # the critical delay: crossings of the unit circle by the pencil's eigenvalues
    wmax = np.abs(A0).sum(axis=1).max() + np.abs(A1).sum(axis=1).max()
    I = np.eye(m)

    def inside(w):
        z = sl.eigvals(1j * w * I - A0, A1)
        z = z[np.isfinite(z) & (np.abs(z) < 1e8)]
        return int(np.sum(np.abs(z) < 1.0)), z

    grid = np.linspace(1e-2, wmax, 6000)
    cnt = [inside(w)[0] for w in grid]
    best = None
    for a, b, ca, cb in zip(grid, grid[1:], cnt, cnt[1:]):
        if ca == cb:
            continue
        for _ in range(60):
            mid = 0.5 * (a + b)
            if inside(mid)[0] == ca:
                a = mid
            else:
                b = mid
        w = 0.5 * (a + b)
        z = inside(w)[1]
        zc = z[np.argmin(np.abs(np.abs(z) - 1.0))]
        t = ((-np.angle(zc)) % (2 * math.pi)) / w
        if best is None or t < best[0]:
            best = (t, w)
    cd = an["critical_delay"]
    maxd = an["max_delay"]
    if alpha >= 0:
        check(cd["coupling"] == 0, "unstable without delay: critical delay 0")
    elif best is None or best[0] > maxd:
        check(cd["coupling"] is None, f"no crossing up to {maxd} s (oracle: {best})")
    else:
        check(cd["coupling"] is not None and abs(cd["coupling"] - best[0]) <= 1e-6
              and abs(cd["omega"] - best[1]) <= 1e-5,
              f"critical delay {cd['coupling']} s at {cd['omega']} rad/s; oracle {best[0]:.9f} s at {best[1]:.9f} rad/s")

    if "--fit" in args:
        k = args.index("--fit")
        run, na, nb, t0 = args[k + 1], int(args[k + 2]), int(args[k + 3]), float(args[k + 4])
        d_eq = th[pos[na]] - th[pos[nb]]
        rows = {}
        for r in csv.DictReader(open(run + "/trajectory.csv")):
            rows.setdefault(float(r["t"]), {})[int(r["node"])] = float(r["theta"])
        ts = sorted(t for t in rows if t >= t0)
        x = np.array([rows[t][na] - rows[t][nb] - d_eq for t in ts])
        ts = np.array(ts)
        slow = max(modes, key=lambda md: (md["re"], md["im"]))
        if slow["im"] == 0:
            rate = np.polyfit(ts, np.log(np.abs(x)), 1)[0]
            check(abs(rate - slow["re"]) <= 0.003 * abs(slow["re"]),
                  f"simulated decay {rate:.6f} vs the slowest mode {slow['re']:.6f}")
        else:
            zc = [ts[k] - x[k] * (ts[k + 1] - ts[k]) / (x[k + 1] - x[k])
                  for k in range(len(x) - 1) if x[k] == 0 or x[k] * x[k + 1] < 0]
            peaks = []
            for a, b in zip(zc, zc[1:]):
                sel = (ts > a) & (ts < b)
                if sel.any():
                    j = np.argmax(np.abs(x[sel]))
                    peaks.append((ts[sel][j], abs(x[sel][j])))
            pk = np.array(peaks)
            rate = np.polyfit(pk[:, 0], np.log(pk[:, 1]), 1)[0]
            w = math.pi / ((zc[-1] - zc[0]) / (len(zc) - 1))
            check(abs(rate - slow["re"]) <= 0.003 * abs(slow["re"]) and abs(w - slow["im"]) <= 0.0005 * slow["im"],
                  f"simulated {rate:.6f} +- {w:.6f}j vs the slowest mode {slow['re']:.6f} +- {slow['im']:.6f}j "
                  f"({len(peaks)} lobes)")
    return 0 if OK else 1


if __name__ == "__main__":
    sys.exit(main())
