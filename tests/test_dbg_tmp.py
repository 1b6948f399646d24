import numpy as np, dataclasses
from test_optimize import *
def test_dbg(arm, problem):
    x_true = np.array([1.5, -0.8, 0.4, -0.3, 0.6, 0.2])
    res = optimize_shaping(problem, arm=arm, workers=0, max_evaluations=15, progress=lambda e: print(e))
    print(res.status, res.cost)
