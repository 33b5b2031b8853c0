"""geomstats 2.8.0 on the hyperbolic half-plane log: PoincareHalfSpace(dim=2)'s closed form and
its LogShootingSolver (the generic shooting solver), on the pairs of covariant's
`log/half_plane_*` benches: (0.3, 1.0) -> (-0.5, 1.8) and issue 23's (0, 0.2) -> (1.5, 2.5).
Run with the venv of ../shared/bench/python-geometry/run.sh, next to that file's bench_util."""
import os, sys, warnings
warnings.filterwarnings("ignore")
sys.path.insert(0, os.environ.get("PEERS", "../shared/bench/python-geometry"))  # for bench_util
import numpy as np
import geomstats
import geomstats.backend as gs
from geomstats.geometry.poincare_half_space import PoincareHalfSpace
from geomstats.numerics.geodesic import LogShootingSolver
from geomstats.numerics.optimization import ScipyMinimize
from bench_util import loadavg, row

print("geomstats", geomstats.__version__, "numpy", np.__version__, "backend", os.environ.get("GEOMSTATS_BACKEND"))
print("start", loadavg(), flush=True)

def arccosh_d(q, p):
    return np.arccosh(1 + np.sum((q - p) ** 2) / (2 * q[1] * p[1]))

for name, q, p in [("moderate", [0.3, 1.0], [-0.5, 1.8]), ("issue23", [0.0, 0.2], [1.5, 2.5])]:
    q, p = gs.array(q), gs.array(p)
    P = PoincareHalfSpace(dim=2)
    m = P.metric
    v = m.log(p, q)
    print("   %s closed form: |d - arccosh| = %.1e" % (name, abs(m.norm(v, q) - arccosh_d(q, p))))
    row("H2(half-space) log closed form %s" % name, lambda: m.log(p, q))
    S = PoincareHalfSpace(dim=2)
    S.metric.log_solver = LogShootingSolver(S, optimizer=ScipyMinimize(autodiff_jac=False))
    try:
        w = S.metric.log(p, q)
        err = abs(S.metric.norm(w, q) - arccosh_d(q, p))
        errv = np.abs(w - v).max()
        print("   %s LogShootingSolver: |d - arccosh| = %.1e, max|v - closed| = %.1e" % (name, err, errv))
        row("H2(half-space) log LogShootingSolver %s" % name, lambda: S.metric.log(p, q),
            note="err %.1e" % errv, repeats=5, target=0.3)
    except Exception as e:  # noqa: BLE001
        print("   %s LogShootingSolver FAILED: %s: %s" % (name, type(e).__name__, e))
print("end", loadavg(), flush=True)
