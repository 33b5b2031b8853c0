"""geomstats 2.8.0: the half-plane G = I / y^2 as a user RiemannianMetric (hand-written
Christoffel symbols), so that log goes to LogShootingSolver (PoincareHalfSpace's own log is its
closed form, whatever log_solver is set to). Same configuration as bench_geomstats.py's torus
log rows: ExpODESolver with GSIVPIntegrator(n_steps=20, rk4), ScipyMinimize(autodiff_jac=False)."""
import os, sys, warnings
warnings.filterwarnings("ignore")
sys.path.insert(0, os.environ.get("PEERS", "../shared/bench/python-geometry"))  # for bench_util
import numpy as np
import geomstats.backend as gs
from geomstats.geometry.euclidean import Euclidean
from geomstats.geometry.riemannian_metric import RiemannianMetric
from geomstats.numerics.geodesic import ExpODESolver, LogShootingSolver
from geomstats.numerics.ivp import GSIVPIntegrator
from geomstats.numerics.optimization import ScipyMinimize
from bench_util import loadavg, row

class HalfPlane(RiemannianMetric):
    def metric_matrix(self, base_point=None):
        y = base_point[..., 1]
        w = 1.0 / y ** 2
        z = gs.zeros_like(w)
        return gs.stack([gs.stack([w, z], -1), gs.stack([z, w], -1)], -2)
    def christoffels(self, base_point=None):
        y = base_point[..., 1]
        z = gs.zeros_like(y)
        i = 1.0 / y
        gx = gs.stack([gs.stack([z, -i], -1), gs.stack([-i, z], -1)], -2)   # Gamma^x_ij
        gy = gs.stack([gs.stack([i, z], -1), gs.stack([z, -i], -1)], -2)    # Gamma^y_ij
        return gs.stack([gx, gy], -3)

print("start", loadavg(), flush=True)
sp = Euclidean(dim=2, equip=False)
sp.equip_with_metric(HalfPlane)
sp.metric.exp_solver = ExpODESolver(sp, integrator=GSIVPIntegrator(n_steps=20, step_type="rk4"))
sp.metric.log_solver = LogShootingSolver(sp, optimizer=ScipyMinimize(autodiff_jac=False))
for name, q, p in [("moderate", [0.3, 1.0], [-0.5, 1.8]), ("issue23", [0.0, 0.2], [1.5, 2.5])]:
    q, p = gs.array(q), gs.array(p)
    d = np.arccosh(1 + np.sum((q - p) ** 2) / (2 * q[1] * p[1]))
    try:
        w = sp.metric.log(p, q)
        err = abs(np.sqrt(w @ sp.metric.metric_matrix(q) @ w) - d)
        print("   %s: |d - arccosh| = %.1e" % (name, err))
        row("user half-plane log LogShootingSolver %s" % name, lambda: sp.metric.log(p, q),
            note="|d - arccosh| %.1e" % err, repeats=5, target=0.3)
    except Exception as e:  # noqa: BLE001
        print("   %s FAILED: %s: %s" % (name, type(e).__name__, e))
print("end", loadavg(), flush=True)
