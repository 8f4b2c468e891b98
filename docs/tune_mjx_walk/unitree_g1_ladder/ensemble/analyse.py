# The G1 ensemble check (push times 0.044 / 0.05 / 0.056 s): python docs/tune_mjx_walk/unitree_g1_ladder/ensemble/analyse.py
import json, csv, numpy as np
def area(j): return float(np.pi * np.mean(np.asarray(j, float) ** 2))
b05 = np.array(json.load(open('docs/fig5_mjx_walk_unitree_g1_full/results.json'))['max_push_ns']['ankle+step'])
a05 = np.array([float(r['ankle+step']) for r in csv.DictReader(open('docs/tune_mjx_walk/unitree_g1_ladder/strict_after.csv'))])
rb = json.load(open('docs/tune_mjx_walk/unitree_g1_ladder/ensemble/before/results.json')); ra = json.load(open('docs/tune_mjx_walk/unitree_g1_ladder/ensemble/after/results.json'))
assert rb['push_times_s'] == ra['push_times_s'] == [0.044, 0.056]
B = np.stack([np.array(rb['max_push_ns']['ankle+step'][0]), b05, np.array(rb['max_push_ns']['ankle+step'][1])])
A = np.stack([np.array(ra['max_push_ns']['ankle+step'][0]), a05, np.array(ra['max_push_ns']['ankle+step'][1])])
for i, t in enumerate([0.044, 0.05, 0.056]):
    d = A[i] - B[i]
    print(f"t={t}: area {area(B[i]):.0f} -> {area(A[i]):.0f} ({100*(area(A[i])/area(B[i])-1):+.1f} %), worst {d.min():+.0f} N s at {15*int(d.argmin())} deg")
mb, ma = np.median(B, 0), np.median(A, 0); d = ma - mb
print(f"medians: area {area(mb):.0f} -> {area(ma):.0f} ({100*(area(ma)/area(mb)-1):+.1f} %), worst {d.min():+.0f} N s at {15*int(d.argmin())} deg")
print("before", B.astype(int).tolist()); print("after", A.astype(int).tolist())
import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt
th = np.deg2rad(np.r_[np.arange(24) * 15.0, 0.0])
fig = plt.figure(figsize=(5.5, 5.5)); ax = fig.add_subplot(projection='polar')
ax.set_theta_zero_location('N')
for M, lab, c in ((mb, 'untuned (robot file)', 'C0'), (ma, 'tuned (unitree_g1_ladder)', 'C3')):
    ax.plot(th, np.r_[M, M[0]], color=c, lw=2, label=lab)
ax.set_title('G1, ankle + stepping, Fig. 5 setting: each direction\'s median\nover pushes 0.044 / 0.05 / 0.056 s into the single support [N s]', fontsize=9)
ax.legend(loc='lower center', bbox_to_anchor=(0.5, -0.16), fontsize=8, ncol=2)
fig.tight_layout(); fig.savefig('docs/tune_mjx_walk/unitree_g1_ladder/ensemble/polar_medians.png', dpi=110)
