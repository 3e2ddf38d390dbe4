"""NumPy/SciPy baseline of the articulation model fitting (thesis ch. 4), for speed comparison.

Usage: fit_baseline.py DIR [--runs N]

DIR holds the JSON tracks written by `cargo run --release -p mantis-articulation --example perf`.
For every track this fits the candidates as a straightforward NumPy/SciPy implementation would:
rigid, prismatic and revolute by MLESAC (minimal samples, gamma by EM, the same adaptive stopping
at 99 % confidence after 20..100 hypotheses, every hypothesis scored on all observations) and
refinement by scipy.optimize.least_squares on the EM-weighted residuals (three EM rounds, each
observation re-projected onto the model inside the residual function); the GP by a 1-D PCA latent
and an SE kernel whose hyper-parameters maximise the marginal likelihood (scipy.optimize.minimize);
selection by BIC with the same likelihood (Gaussian inliers, uniform outliers at the 99.7 % chi2
radius, the outlier prior and the n^-d configuration prior). Structure: every pair of parts, then
scipy's minimum spanning tree over BIC. Prints {"track name": median wall milliseconds,
"track name cpu": median process CPU milliseconds, ...} on stdout
and what each track selected on stderr. Not fitted here (mantis fits them): the helical model and
the LLE latent of the GP.
"""

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import least_squares, minimize
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial.transform import Rotation

CHI2_3, CHI2_6 = 14.16, 20.06
PRIOR_W = math.log(100.0) / 0.05


class Track:
    def __init__(self, obs, sp, so):
        a = np.asarray(obs, dtype=float)
        self.n = len(a)
        self.P = a[:, :3]
        self.rot = a.shape[1] == 7
        self.R = Rotation.from_quat(a[:, 3:7]) if self.rot else None
        self.sp, self.so = sp, so
        self.chi2 = CHI2_6 if self.rot else CHI2_3
        lognorm = -1.5 * math.log(2 * math.pi * sp * sp)
        if self.rot:
            lognorm += -1.5 * math.log(2 * math.pi * so * so)
        self.outlier_ll = lognorm - 0.5 * self.chi2


def log_ratio(tr, ep, er):
    m2 = (ep / tr.sp) ** 2
    if tr.rot:
        m2 = m2 + (er / tr.so) ** 2
    return 0.5 * (tr.chi2 - m2)


def em_gamma(a, iters=50):
    e = np.exp(np.minimum(a, 700.0))
    g = 0.5
    for _ in range(iters):
        g2 = np.mean(g / (g + (1 - g) * e))
        if abs(g2 - g) < 1e-4:
            return g2
        g = g2
    return g


def data_ll(tr, a, gamma):
    return float(np.sum(np.log(gamma + (1 - gamma) * np.exp(a))) + tr.n * tr.outlier_ll
                 - PRIOR_W * gamma * tr.n)


def score(tr, ep, er, iters=50):
    a = log_ratio(tr, ep, er)
    g = em_gamma(a, iters)
    return data_ll(tr, a, g), g, a


# ---- models: residuals (ep, er, q) for parameter tuples --------------------------------------

def rigid_res(tr, t, R):
    ep = np.linalg.norm(tr.P - t, axis=1)
    er = (R.inv() * tr.R).magnitude() if tr.rot else 0.0
    return ep, er, None


def prism_res(tr, o, ax, R0):
    ax = ax / np.linalg.norm(ax)
    q = (tr.P - o) @ ax
    d = tr.P - (o + q[:, None] * ax)
    ep = np.linalg.norm(d, axis=1)
    er = (R0.inv() * tr.R).magnitude() if tr.rot else 0.0
    return ep, er, (q, d, None)


def rev_project(tr, c, u, t0, R0):
    v0 = t0 - c
    v0p = v0 - u * (u @ v0)
    v = tr.P - c
    vp = v - np.outer(v @ u, u)
    qp = np.arctan2(np.cross(v0p, vp) @ u, vp @ v0p)
    wp = (v0p @ v0p) / tr.sp ** 2
    if tr.rot:
        x = (tr.R * R0.inv()).as_quat()
        qr = 2 * np.arctan2(x[:, :3] @ u, x[:, 3])
        qr = qr + 2 * np.pi * np.round((qp - qr) / (2 * np.pi))
        wr = 1.0 / tr.so ** 2
        q = (wp * qp + wr * qr) / (wp + wr)
    else:
        q = qp
    return (q + np.pi) % (2 * np.pi) - np.pi


def rev_res(tr, c, u, t0, R0):
    u = u / np.linalg.norm(u)
    q = rev_project(tr, c, u, t0, R0)
    Rq = Rotation.from_rotvec(q[:, None] * u)
    d = tr.P - (c + Rq.apply(t0 - c))
    ep = np.linalg.norm(d, axis=1)
    if tr.rot:
        dr = (tr.R * (Rq * R0).inv()).as_rotvec()
        er = np.linalg.norm(dr, axis=1)
    else:
        dr, er = None, 0.0
    return ep, er, (q, d, dr)


# ---- MLESAC --------------------------------------------------------------------------------

def mlesac(tr, rng, k, make, res):
    best, needed, it, attempts = None, 100, 0, 0
    while it < min(needed, 100) and attempts < 300:
        attempts += 1
        idx = rng.choice(tr.n, size=k, replace=False)
        h = make(tr, idx)
        if h is None:
            continue
        it += 1
        ep, er, _ = res(tr, *h)
        ll, g, _ = score(tr, ep, er, 10)
        if best is None or ll > best[1]:
            best = (h, ll)
            p_good = min(max(1 - g, 1e-6), 1 - 1e-12) ** k
            needed = 1 if p_good >= 1 - 1e-12 else math.ceil(math.log(0.01) / math.log(1 - p_good))
            needed = max(needed, 20)
    return None if best is None else best[0]


def rot_of(tr, i):
    return tr.R[int(i)] if tr.rot else Rotation.identity()


def make_prism(tr, idx):
    a, b = tr.P[idx[0]], tr.P[idx[1]]
    d = b - a
    if np.linalg.norm(d) < 1e-9:
        return None
    return a, d / np.linalg.norm(d), rot_of(tr, idx[0])


def make_rev(tr, idx):
    p1, p2, p3 = tr.P[idx]
    u, v = p1 - p3, p2 - p3
    w = np.cross(u, v)
    w2 = w @ w
    if w2 < 1e-18:
        return None
    c = p3 + np.cross(v * (u @ u) - u * (v @ v), w) / (2 * w2)
    ax = w / math.sqrt(w2)
    if ax @ np.cross(p1 - c, p2 - c) < 0:
        ax = -ax
    return c, ax, p1, rot_of(tr, idx[0])


# ---- refinement: EM rounds of scipy least squares ------------------------------------------

def refine(tr, h, pack, unpack, res):
    x = pack(h)
    best = h
    ep, er, _ = res(tr, *h)
    best_ll, g, a = score(tr, ep, er)
    for _ in range(3):
        sw = np.sqrt(1 - g / (g + (1 - g) * np.exp(np.minimum(a, 700.0))))

        def fun(x):
            _, _, (q, d, dr) = res(tr, *unpack(x))
            parts = [(d / tr.sp * sw[:, None]).ravel()]
            if tr.rot:
                if dr is None:  # prismatic: constant orientation
                    R0 = unpack(x)[-1]
                    dr = (tr.R * R0.inv()).as_rotvec()
                parts.append((dr / tr.so * sw[:, None]).ravel())
            return np.concatenate(parts)

        sol = least_squares(fun, x, max_nfev=50)
        x = sol.x
        h2 = unpack(x)
        ep, er, _ = res(tr, *h2)
        ll, g, a = score(tr, ep, er)
        if ll <= best_ll + 1e-3:
            if ll > best_ll:
                best = h2
            break
        best, best_ll = h2, ll
    return best


def fit_rigid(tr, rng):
    def make(tr, idx):
        return tr.P[idx[0]], rot_of(tr, idx[0])
    h = mlesac(tr, rng, 1, make, rigid_res)
    for _ in range(5):
        ep, er, _ = rigid_res(tr, *h)
        ll, g, a = score(tr, ep, er)
        w = 1 - g / (g + (1 - g) * np.exp(np.minimum(a, 700.0)))
        if w.sum() < 0.5:
            break
        t = (w[:, None] * tr.P).sum(0) / w.sum()
        R = tr.R.mean(weights=w) if tr.rot else Rotation.identity()
        ep2, er2, _ = rigid_res(tr, t, R)
        if score(tr, ep2, er2)[0] <= ll:
            break
        h = (t, R)
    return h, 6, 0, rigid_res


def fit_prismatic(tr, rng):
    h = mlesac(tr, rng, 2, make_prism, prism_res)
    if h is None:
        return None

    def pack(h):
        return np.concatenate([h[0], h[1], h[2].as_rotvec()])

    def unpack(x):
        return x[:3], x[3:6] / np.linalg.norm(x[3:6]), Rotation.from_rotvec(x[6:9])
    return refine(tr, h, pack, unpack, prism_res), 9, 1, prism_res


def fit_revolute(tr, rng):
    h = mlesac(tr, rng, 3, make_rev, rev_res)
    if h is None:
        return None

    def pack(h):
        return np.concatenate([h[0], h[1], h[2], h[3].as_rotvec()])

    def unpack(x):
        return x[:3], x[3:6] / np.linalg.norm(x[3:6]), x[6:9], Rotation.from_rotvec(x[9:12])
    return refine(tr, h, pack, unpack, rev_res), 12, 1, rev_res


# ---- GP: 1-D PCA latent, SE kernel --------------------------------------------------------

def fit_gp(tr, max_points=50):
    feats = tr.P.copy()
    if tr.rot:
        rv = (tr.R[0].inv() * tr.R).as_rotvec() * (tr.sp / tr.so)
        feats = np.hstack([feats, rv])
    mean = feats.mean(0)
    _, _, vt = np.linalg.svd(feats - mean, full_matrices=False)
    q_all = (feats - mean) @ vt[0]
    idx = np.unique(np.round(np.linspace(0, tr.n - 1, min(tr.n, max_points))).astype(int))
    q = q_all[idx]
    Y = tr.P[idx]
    ym = Y.mean(0)
    Yc = Y - ym
    noise2 = tr.sp ** 2

    def nll(p):
        sf2, ls = math.exp(2 * p[0]), math.exp(p[1])
        K = sf2 * np.exp(-0.5 * ((q[:, None] - q[None, :]) / ls) ** 2) + noise2 * np.eye(len(q))
        try:
            c = cho_factor(K)
        except np.linalg.LinAlgError:
            return 1e300
        alpha = cho_solve(c, Yc)
        return 0.5 * np.sum(Yc * alpha) + 3 * np.sum(np.log(np.diag(c[0])))

    p0 = [0.5 * math.log(max(np.mean(Yc ** 2), noise2)), math.log(max(0.3 * np.ptp(q), 1e-6))]
    p = minimize(nll, p0, method="Nelder-Mead", options={"maxiter": 80, "xatol": 1e-3}).x
    sf2, ls = math.exp(2 * p[0]), math.exp(p[1])
    K = sf2 * np.exp(-0.5 * ((q[:, None] - q[None, :]) / ls) ** 2) + noise2 * np.eye(len(q))
    c = cho_factor(K)
    alpha = cho_solve(c, Yc)
    Ks = sf2 * np.exp(-0.5 * ((q_all[:, None] - q[None, :]) / ls) ** 2)
    pred = ym + Ks @ alpha
    ep = np.linalg.norm(tr.P - pred, axis=1)
    er = 0.0
    if tr.rot:
        Qy = tr.R.as_quat()
        Qy = Qy * np.sign(Qy @ Qy[0])[:, None]
        qm = Qy[idx].mean(0)
        nr2 = (0.5 * tr.so) ** 2
        var_rot = max(np.mean((Qy[idx] - qm) ** 2), 1e-8)
        Kr = var_rot * np.exp(-0.5 * ((q[:, None] - q[None, :]) / ls) ** 2)
        ar = cho_solve(cho_factor(Kr + nr2 * np.eye(len(q))), Qy[idx] - qm)
        qp = qm + (var_rot * np.exp(-0.5 * ((q_all[:, None] - q[None, :]) / ls) ** 2)) @ ar
        qp /= np.linalg.norm(qp, axis=1)[:, None]
        er = (Rotation.from_quat(qp).inv() * tr.R).magnitude()
    ll, g, _ = score(tr, ep, er)
    dims = 6 if tr.rot else 3
    return ll, 1 + 1 + dims * len(idx), 1


# ---- selection ----------------------------------------------------------------------------

def bic_of(tr, ll, k, dofs):
    lik = ll - (tr.n * dofs * math.log(tr.n) if tr.n > 1 else 0.0)
    return -2 * lik + k * math.log(max(tr.n, 1))


def fit_all(tr, seed=0x5EED, gp=True):
    rng = np.random.default_rng(seed)
    out = {}
    for name, f in (("rigid", fit_rigid), ("prismatic", fit_prismatic), ("revolute", fit_revolute)):
        if tr.n < {"rigid": 1, "prismatic": 2, "revolute": 3}[name]:
            continue
        r = f(tr, rng)
        if r is None:
            continue
        h, k, dofs, res = r
        ep, er, _ = res(tr, *h)
        ll, g, _ = score(tr, ep, er)
        out[name] = bic_of(tr, ll, k, dofs)
    if gp and tr.n >= 3:
        ll, k, dofs = fit_gp(tr)
        out["gp"] = bic_of(tr, ll, k, dofs)
    best = min(out, key=out.get)
    return best, out[best]


def relative(frames, i, j):
    rows = [(f[i], f[j]) for f in frames if f[i] is not None and f[j] is not None]
    A = np.array([r[0] for r in rows], dtype=float)
    B = np.array([r[1] for r in rows], dtype=float)
    Ra, Rb = Rotation.from_quat(A[:, 3:7]), Rotation.from_quat(B[:, 3:7])
    p = Ra.inv().apply(B[:, :3] - A[:, :3])
    q = (Ra.inv() * Rb).as_quat()
    return np.hstack([p, q])


def structure(task):
    frames = task["frames"]
    parts = len(frames[0])
    costs = np.zeros((parts, parts))
    kinds = {}
    bics = {}
    for i in range(parts):
        for j in range(i + 1, parts):
            tr = Track(relative(frames, i, j), task["sigma_pos_m"], task["sigma_orient_rad"])
            kinds[(i, j)], bics[(i, j)] = fit_all(tr)
    lo = min(bics.values())
    for (i, j), b in bics.items():
        costs[i, j] = b - lo + 1.0  # spanning trees all have p-1 edges: a shift keeps the MST
    tree = minimum_spanning_tree(csr_matrix(costs)).tocoo()
    return [kinds[(min(i, j), max(i, j))] for i, j in zip(tree.row, tree.col)]


def run(task):
    if task["kind"] == "structure":
        return structure(task)
    tr = Track(task["obs"], task["sigma_pos_m"], task["sigma_orient_rad"])
    if task["kind"] == "gp":
        return fit_gp(tr)[0]
    return fit_all(tr)[0]


def main():
    d = Path(sys.argv[1])
    runs = int(sys.argv[sys.argv.index("--runs") + 1]) if "--runs" in sys.argv else 5
    out = {}
    for f in sorted(d.glob("*.json")):
        task = json.loads(f.read_text())
        r = runs if task["kind"] != "structure" else max(1, runs // 3)
        res = run(task)  # warm-up
        ts, cs = [], []
        for _ in range(r):
            t0, c0 = time.perf_counter(), time.process_time()
            run(task)
            ts.append((time.perf_counter() - t0) * 1e3)
            cs.append((time.process_time() - c0) * 1e3)
        out[task["name"]] = float(np.median(ts))
        out[task["name"] + " cpu"] = float(np.median(cs))
        print(f"baseline {task['name']}: {out[task['name']]:.1f} ms -> {res if not isinstance(res, float) else ''}",
              file=sys.stderr)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
