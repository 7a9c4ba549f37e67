# choix ILSR (tol 1e-10, choix's own convergence test) on a {items, rankings} file of rankings
# without ties: time, peak RSS, iterations; writes the centred log-worths for comparison.
# Run: python ranker/benches/choix_pl.py <input.json> <theta-out.json>  (PyPI: choix numpy scipy)
import json, sys, time, resource
import numpy as np, choix
from choix.lsr import lsr_rankings
from choix.convergence import NormOfDifferenceTest
t0 = time.perf_counter()
with open(sys.argv[1]) as f:
    inp = json.load(f)
index = {s: i for i, s in enumerate(inp["items"])}
data = [[index[g[0]] for g in r] for r in inp["rankings"]]
del inp
t1 = time.perf_counter()
n = len(index)
# choix's own _ilsr loop (lsr.py), counting iterations.
conv = NormOfDifferenceTest(1e-10, order=1)
params, it = None, 0
while True:
    params = lsr_rankings(n, data, alpha=0.0, initial_params=params)
    it += 1
    if conv(params) or it >= 1000:
        break
t2 = time.perf_counter()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
theta = params - params.mean()
print(json.dumps({"parse_s": t1 - t0, "fit_s": t2 - t1, "total_s": t2 - t0, "iterations": it,
                  "peak_rss_mb": rss, "choix": choix.__version__ if hasattr(choix, "__version__") else "0.4.1"}))
json.dump({"items": sorted(index, key=index.get), "log_worth_centred": theta.tolist()}, open(sys.argv[2], "w"))
