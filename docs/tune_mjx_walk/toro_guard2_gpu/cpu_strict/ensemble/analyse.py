# A run read strictly on the CPU at push times 0.044 / 0.05 / 0.056 s against the untuned walk's readings
# (0.05 s: toro_three_walks; 0.044 / 0.056 s: this folder's before/):
# python docs/tune_mjx_walk/toro_guard2_gpu/cpu_strict/ensemble/analyse.py [RUN_DIR (default toro_guard2_gpu)]
import json
import sys
import numpy as np
def area(j): return float(np.pi * np.mean(np.asarray(j, float) ** 2))
D = (sys.argv[1] if len(sys.argv) > 1 else 'docs/tune_mjx_walk/toro_guard2_gpu').rstrip('/') + '/cpu_strict/'
b05 = np.array(json.load(open('docs/tune_mjx_walk/toro_three_walks/result.json'))['validation']['before']['ankle+step'])
a05 = np.array(json.load(open(D + 'sweep_after/results.json'))['max_push_ns']['ankle+step'])
rb = json.load(open('docs/tune_mjx_walk/toro_guard2_gpu/cpu_strict/ensemble/before/results.json')); ra = json.load(open(D + 'ensemble/after/results.json'))
assert rb['push_times_s'] == ra['push_times_s'] == [0.044, 0.056]
B = np.stack([np.array(rb['max_push_ns']['ankle+step'][0]), b05, np.array(rb['max_push_ns']['ankle+step'][1])])
A = np.stack([np.array(ra['max_push_ns']['ankle+step'][0]), a05, np.array(ra['max_push_ns']['ankle+step'][1])])
for i, t in enumerate([0.044, 0.05, 0.056]):
    d = A[i] - B[i]
    print(f"t={t}: area {area(B[i]):.0f} -> {area(A[i]):.0f} ({100*(area(A[i])/area(B[i])-1):+.1f} %), worst {d.min():+.0f} N s at {15*int(d.argmin())} deg")
mb, ma = np.median(B, 0), np.median(A, 0); d = ma - mb
print(f"medians: area {area(mb):.0f} -> {area(ma):.0f} ({100*(area(ma)/area(mb)-1):+.1f} %), worst {d.min():+.0f} N s at {15*int(d.argmin())} deg")
print("before", B.astype(int).tolist()); print("after", A.astype(int).tolist())
