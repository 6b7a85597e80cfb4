#!/usr/bin/env python3
"""Coarse-space study of the pressure matrix (not part of the build or CI).

Which part of the multigrid hierarchy costs the packed elliptic states their iterations? CG to
rtol 1e-8 preconditioned by variants of our cycle (2 x 2 plain aggregation, Galerkin coarse
operators, two forward Gauss-Seidel sweeps before and two backward after, over-correction alpha),
and by pyamg's smoothed aggregation and Ruge-Stueben for comparison.

    cargo run --release -- solvers examples/scenes/elliptic-neutral-standard.toml \
        --at 3900 --export /tmp/mm
    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install numpy scipy pyamg
    /tmp/venv/bin/python examples/coarse_space_study.py /tmp/mm/A_t0.mtx /tmp/mm/b_t0.mtx 301 101

docs/performance.md ("Tried and not adopted") has the iteration counts it prints, measured with
pyamg 5.4.1 and scipy 1.17.1. About 7 s.
"""
import sys

import numpy as np
import pyamg
import scipy.io as sio
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from pyamg.relaxation.relaxation import gauss_seidel

A = sio.mmread(sys.argv[1]).tocsr()
b = np.asarray(sio.mmread(sys.argv[2]), dtype=np.float64).ravel()
NX, NY = int(sys.argv[3]), int(sys.argv[4])
assert A.shape[0] == NX * NY


def aggregates(a, nx, ny, theta=None):
    """2 x 2 cell aggregates (as in src/linsolve/pc/multigrid.rs). With theta, only the largest
    strongly coupled (-a_ij >= theta sqrt(a_ii a_jj)) component of each block stays in it."""
    cx, cy = (nx + 1) // 2, (ny + 1) // 2
    rows, cols = [], []
    d = a.diagonal()
    for jc in range(cy):
        for ic in range(cx):
            cells = [(2 * jc + dj) * nx + 2 * ic + di for dj in (0, 1) for di in (0, 1)
                     if 2 * ic + di < nx and 2 * jc + dj < ny]
            keep = cells
            if theta is not None:
                parent = {c: c for c in cells}

                def find(c):
                    while parent[c] != c:
                        c = parent[c]
                    return c

                for p in cells:
                    for q in cells:
                        if p < q and q - p in (1, nx) and -a[p, q] / np.sqrt(d[p] * d[q]) >= theta:
                            parent[find(p)] = find(q)
                comps = {}
                for c in cells:
                    comps.setdefault(find(c), []).append(c)
                keep = max(comps.values(), key=len)
            rows += keep
            cols += [jc * cx + ic] * len(keep)
    p = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(nx * ny, cx * cy))
    return p, cx, cy


def hierarchy(coarsest=400, smoothed=False, theta=None):
    levels, a, nx, ny = [], A, NX, NY
    while a.shape[0] > coarsest:
        p, cx, cy = aggregates(a, nx, ny, theta)
        if smoothed:
            dinv = sp.diags(1.0 / a.diagonal())
            lam = abs(sla.eigs(dinv @ a, k=1, which="LM", return_eigenvectors=False, tol=1e-3)[0])
            p = (p - (4.0 / 3.0 / lam) * (dinv @ (a @ p))).tocsr()
        levels.append({"A": a, "P": p})
        a, nx, ny = (p.T @ a @ p).tocsr(), cx, cy
    levels.append({"A": a, "lu": sla.splu(a.tocsc())})
    return levels


def cycle(levels, l, r, alpha, gamma):
    lv = levels[l]
    r = np.ascontiguousarray(r, dtype=np.float64).ravel()
    if "lu" in lv:
        return lv["lu"].solve(r)
    a, x = lv["A"], np.zeros(len(r))
    for _ in range(2):
        gauss_seidel(a, x, r, iterations=1, sweep="forward")
    for _ in range(gamma):
        rc = lv["P"].T @ (r - a @ x)
        x += alpha * (lv["P"] @ cycle(levels, l + 1, rc, alpha, gamma))
    for _ in range(2):
        gauss_seidel(a, x, r, iterations=1, sweep="backward")
    return x


def cg_iterations(apply):
    m = sla.LinearOperator(A.shape, matvec=apply)
    count = [0]
    sla.cg(A, b, M=m, rtol=1e-8, maxiter=300, callback=lambda _: count.__setitem__(0, count[0] + 1))
    return count[0]


def ours(name, alpha=1.9, gamma=1, **kw):
    lv = hierarchy(**kw)
    it = cg_iterations(lambda r: cycle(lv, 0, r, alpha, gamma))
    print(f"{name:48s} {it:4d} iterations, {len(lv)} levels")


for alpha in (1.0, 1.5, 1.9):
    ours(f"plain, alpha {alpha}", alpha)
ours("plain, exact solve at level 2 (coarsest 2000)", coarsest=2000)
ours("plain, exact solve at level 1 (coarsest 8000)", coarsest=8000)
ours("plain, W-cycle", gamma=2)
ours("smoothed aggregation, same aggregates, alpha 1", alpha=1.0, smoothed=True)
for theta in (0.02, 0.05, 0.1, 0.2):
    ours(f"plain, weak cells dropped, theta {theta}", theta=theta)
gs = ("gauss_seidel", {"sweep": "symmetric", "iterations": 1})
for name, ml in [
    ("pyamg smoothed aggregation, theta 0.08",
     pyamg.smoothed_aggregation_solver(A, B=np.ones((A.shape[0], 1)), max_coarse=400,
                                       strength=("symmetric", {"theta": 0.08}),
                                       improve_candidates=None, presmoother=gs, postsmoother=gs)),
    ("pyamg Ruge-Stueben", pyamg.ruge_stuben_solver(A, max_coarse=400)),
]:
    res = []
    ml.solve(b, tol=1e-8, accel="cg", residuals=res, maxiter=300)
    print(f"{name:48s} {len(res) - 1:4d} iterations, operator complexity {ml.operator_complexity():.2f}")
