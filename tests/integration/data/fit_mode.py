"""fit_mode.py RUN_DIR ANALYZE.json: the decay rate and frequency of the relative angle
theta_1 - theta_2 of a two-node run (equal M and D, so it obeys its own equation, apart from
the common drift at Omega) after t = 10 s, from the lobe peaks (least-squares fit of their log)
and the zero crossings, against vsm-analyze's least damped mode: exit 0 within 2 % (decay)
and 0.2 % (frequency), 1 otherwise."""
import csv, json, math, sys
run, an = sys.argv[1], sys.argv[2]
s = json.load(open(run + '/summary.json'))
eq = {e['id']: e['theta_rel'] for e in s['equilibrium']}
d_eq = eq[1] - eq[2]
th = {}
for r in csv.DictReader(open(run + '/trajectory.csv')):
    th.setdefault(float(r['t']), {})[int(r['node'])] = float(r['theta'])
ts = sorted(t for t in th if t >= 10.0)
x = [th[t][1] - th[t][2] - d_eq for t in ts]
zc = [ts[k] - x[k] * (ts[k + 1] - ts[k]) / (x[k + 1] - x[k])
      for k in range(len(x) - 1) if x[k] == 0 or x[k] * x[k + 1] < 0]
peaks = []
for a, b in zip(zc, zc[1:]):
    seg = [(abs(v), t) for t, v in zip(ts, x) if a < t < b]
    if seg:
        peaks.append(max(seg))
n = len(peaks)
mt = sum(t for _, t in peaks) / n
my = sum(math.log(p) for p, _ in peaks) / n
slope = sum((t - mt) * (math.log(p) - my) for p, t in peaks) / sum((t - mt) ** 2 for _, t in peaks)
w = math.pi / ((zc[-1] - zc[0]) / (len(zc) - 1))
a = json.load(open(an))['least_damped']
print('simulated %.6f +- %.6fj, vsm-analyze %.6f +- %.6fj' % (slope, w, a['re'], a['im']))
sys.exit(0 if abs(slope - a['re']) <= 0.02 * abs(a['re']) and abs(w - a['im']) <= 0.002 * a['im'] else 1)
