"""Absorbing Markov chains of sampled maps: expected leaps before failure, escape rates, absorption.

A chain over n transient states (grid cells, or cells times the phase of a control cycle) and
one failure state (index n). Each state's row is estimated from K sampled maps of that state
(a point drawn uniformly in the cell, the noise drawn per sample): Q[i, j] = (samples of i that
land in j) / K (Ulam's method with noise, as Byl and Tedrake 2009 build the metastable walker's
chain).

- **Expected leaps before failure** (mean first-passage time to the failure state): m = 1 + Q m,
  i.e. (I - Q) m = 1, counting the leap that fails. m is infinite where the failure state is not
  reached with probability one: states that cannot reach it, and states that can reach those.
- **Escape rate**: the leading eigenvalue lambda of Q over the states a start reaches (the
  Perron root; its left vector is the quasi-stationary distribution). Per leap a fraction
  1 - lambda of the long-lived runs fails: escape rate -ln(lambda), and 1 / (1 - lambda) leaps
  before failure from the quasi-stationary distribution.
- **Confidence** of m from the finite samples (delta method): with u the expected visits to each
  state from the start ((I - Q)^T u = e_start), Var m_start = sum_i u_i^2 Var_i / K_i, where Var_i
  is the variance of m at the next state of a sample of row i (m = 0 at failure).
- **Absorption**: the probability of failing before reaching a target set (a converged
  neighbourhood of an attractor); survival over a fixed number of leaps from a distribution.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as spla

Z95 = 1.959963984540054


@dataclass
class Chain:
    counts: sparse.csr_matrix    # (n, n + 1): samples of state i that landed in j; column n: failure
    samples: np.ndarray          # (n,) samples per state

    @property
    def n(self):
        return self.counts.shape[0]

    @property
    def Q(self) -> sparse.csr_matrix:
        """Transition probabilities among the transient states."""
        inv = sparse.diags(1.0 / np.maximum(self.samples, 1))
        return (inv @ self.counts[:, :self.n]).tocsr()

    @property
    def fail(self) -> np.ndarray:
        """Probability of failing in one leap from each state."""
        return np.asarray(self.counts[:, self.n].todense()).ravel() / np.maximum(self.samples, 1)


def chain_from_samples(source, target, n) -> Chain:
    """The chain of sampled transitions source[k] -> target[k]; a target outside 0..n-1 is failure."""
    source = np.asarray(source, int)
    target = np.asarray(target, int)
    target = np.where((target >= 0) & (target < n), target, n)
    counts = sparse.coo_matrix((np.ones(len(source)), (source, target)), shape=(n, n + 1)).tocsr()
    counts.sum_duplicates()
    samples = np.bincount(source, minlength=n).astype(float)
    return Chain(counts, samples)


def _reaching(adj, targets):
    """States with a path to any of `targets` in the directed graph adj (sparse, i -> j)."""
    targets = np.asarray(targets, int)
    if len(targets) == 0:
        return np.zeros(adj.shape[0], bool)
    rev = adj.T.tocsr()
    seen = np.zeros(adj.shape[0], bool)
    seen[targets] = True
    frontier = targets
    while len(frontier):
        nxt = np.unique(rev[frontier].indices)
        nxt = nxt[~seen[nxt]]
        seen[nxt] = True
        frontier = nxt
    return seen


def _infinite(chain):
    """States whose expected leaps before failure are infinite (see the module doc)."""
    n = chain.n
    adj = sparse.vstack([(chain.counts > 0).astype(np.int8), sparse.csr_matrix((1, n + 1), dtype=np.int8)]).tocsr()
    can_fail = _reaching(adj, [n])[:n]
    never = np.nonzero(~can_fail)[0]
    return _reaching(adj[:n, :n], never) if len(never) else np.zeros(n, bool)


def expected_leaps(chain: Chain) -> np.ndarray:
    """Mean first-passage time to failure from every state (inf where it is not finite)."""
    n = chain.n
    inf = _infinite(chain)
    m = np.full(n, np.inf)
    live = np.nonzero(~inf)[0]
    if len(live):
        Q = chain.Q[live][:, live]
        A = (sparse.identity(len(live), format="csc") - Q).tocsc()
        m[live] = spla.spsolve(A, np.ones(len(live)))
    return m


def expected_leaps_interval(chain: Chain, start, m=None, level=0.95):
    """(m_start, half-width of its delta-method interval at `level`) for a start state or a start
    distribution (array of n weights)."""
    from scipy.stats import norm
    m = expected_leaps(chain) if m is None else m
    n = chain.n
    p0 = _start_vector(start, n)
    if np.any(p0[~np.isfinite(m)] > 0):
        return float("inf"), 0.0
    live = np.nonzero(np.isfinite(m))[0]
    Q = chain.Q[live][:, live]
    A = (sparse.identity(len(live), format="csc") - Q).T.tocsc()
    u = spla.spsolve(A, p0[live])
    # variance of m at the next state of one sample of each row (m = 0 at failure)
    Qf = chain.Q[live]
    mm = np.where(np.isfinite(m), m, 0.0)
    first = np.asarray(Qf @ mm).ravel()
    second = np.asarray(Qf @ (mm ** 2)).ravel()
    var_row = np.maximum(second - first ** 2, 0.0)
    var = float(np.sum(u ** 2 * var_row / np.maximum(chain.samples[live], 1)))
    return float(p0[live] @ m[live]), float(norm.ppf(0.5 + level / 2) * np.sqrt(var))


def _start_vector(start, n):
    if np.ndim(start) == 0:
        p0 = np.zeros(n)
        p0[int(start)] = 1.0
        return p0
    p0 = np.asarray(start, float).ravel()
    if len(p0) != n:
        raise ValueError(f"a start distribution needs {n} weights, got {len(p0)}")
    return p0 / p0.sum()


def reachable(chain: Chain, start) -> np.ndarray:
    """Transient states reachable from a start state or distribution."""
    n = chain.n
    p0 = _start_vector(start, n)
    adj = (chain.counts[:, :n] > 0).astype(np.int8).tocsr()
    seen = np.zeros(n, bool)
    frontier = np.nonzero(p0 > 0)[0]
    seen[frontier] = True
    while len(frontier):
        nxt = np.unique(adj[frontier].indices)
        nxt = nxt[~seen[nxt]]
        seen[nxt] = True
        frontier = nxt
    return seen


@dataclass
class Escape:
    eigenvalue: float            # leading eigenvalue of Q over the reachable states
    rate: float                  # -ln(eigenvalue) per leap (inf when the eigenvalue is 0)
    leaps_from_qsd: float        # 1 / (1 - eigenvalue): expected leaps from the quasi-stationary distribution
    qsd: np.ndarray              # quasi-stationary distribution over all n states


def escape(chain: Chain, start) -> Escape:
    """Leading eigenvalue of Q restricted to the states `start` reaches, and its left vector."""
    n = chain.n
    idx = np.nonzero(reachable(chain, start))[0]
    Q = chain.Q[idx][:, idx]
    lam, vec = _perron(Q.T.tocsr())
    qsd = np.zeros(n)
    qsd[idx] = vec
    rate = float("inf") if lam <= 0 else float(-np.log(lam)) if lam < 1 else 0.0
    leaps = float("inf") if lam >= 1 - 1e-12 else 1.0 / (1.0 - lam)
    return Escape(float(lam), rate, leaps, qsd)


def _perron(A):
    """Perron root and its (nonnegative, normalised) vector of a nonnegative sparse matrix."""
    k = A.shape[0]
    if k == 0 or A.nnz == 0:
        return 0.0, np.full(k, 1.0 / max(k, 1))
    if k <= 400:
        w, V = np.linalg.eig(A.toarray())
        i = int(np.argmax(w.real))
        lam, v = float(w[i].real), np.abs(V[:, i].real)
    else:
        try:
            w, V = spla.eigs(A, k=1, which="LR", v0=np.ones(k), tol=1e-10, maxiter=20000)
            lam, v = float(w[0].real), np.abs(V[:, 0].real)
        except (spla.ArpackNoConvergence, spla.ArpackError):
            lam, v = _power(A)
    s = v.sum()
    return max(lam, 0.0), (v / s if s > 0 else v)


def _power(A, iterations=20000, tol=1e-12):
    v = np.ones(A.shape[0]) / A.shape[0]
    lam = 0.0
    for _ in range(iterations):
        w = A @ v
        s = w.sum()
        if s <= 0:
            return 0.0, v
        w /= s
        if np.max(np.abs(w - v)) < tol:
            return float(s), w
        v, lam = w, s
    return float(lam), v


def failure_before(chain: Chain, targets, start) -> float:
    """Probability that a run from `start` fails before it enters one of the `targets` (states
    taken as absorbing: converged). Runs that do neither with probability one count as failing."""
    n = chain.n
    p0 = _start_vector(start, n)
    target = np.zeros(n, bool)
    target[np.asarray(targets, int)] = True
    if np.all(target[p0 > 0]):
        return 0.0
    rest = np.nonzero(~target)[0]
    Q = chain.Q
    # probability of reaching a target: h = Q_rest,rest h + Q_rest,target 1
    adj = (chain.counts[:, :n] > 0).astype(np.int8).tocsr()
    reach_t = _reaching(adj, np.nonzero(target)[0])
    h = np.zeros(n)
    live = rest[reach_t[rest]]
    if len(live):
        A = (sparse.identity(len(live), format="csc") - Q[live][:, live]).tocsc()
        b = np.asarray(Q[live][:, np.nonzero(target)[0]].sum(axis=1)).ravel()
        h[live] = spla.spsolve(A, b)
    h[target] = 1.0
    return float(np.clip(1.0 - p0 @ h, 0.0, 1.0))


def propagate(chain: Chain, start, leaps: int) -> np.ndarray:
    """The (sub-probability) distribution over the states after `leaps` leaps from `start` (a state,
    or a vector of weights taken as they are: a sub-probability stays one); its sum is the
    probability of surviving them."""
    p = _start_vector(start, chain.n) if np.ndim(start) == 0 else np.array(start, float).ravel()
    QT = chain.Q.T.tocsr()
    for _ in range(int(leaps)):
        p = QT @ p
    return p


# -- Monte Carlo of the true map -----------------------------------------------------------------
@dataclass
class MonteCarlo:
    leaps: np.ndarray            # leaps of each run up to and including its failing leap
    censored: np.ndarray         # runs still alive at the leap limit (their leaps: the limit)

    @property
    def runs(self):
        return len(self.leaps)

    def mean(self):
        return float(np.mean(self.leaps))

    def interval(self, level=0.95):
        """Half-width of the normal interval of the mean (censored runs count at the limit)."""
        from scipy.stats import norm
        if self.runs < 2:
            return float("inf")
        return float(norm.ppf(0.5 + level / 2) * np.std(self.leaps, ddof=1) / np.sqrt(self.runs))

    def escape_eigenvalue(self, after=0):
        """Survival per leap of the runs alive after `after` leaps (maximum likelihood of a geometric
        tail: 1 - failures / leaps at risk)."""
        alive = self.leaps > after
        at_risk = float(np.sum(self.leaps[alive] - after))
        fails = float(np.sum(alive & ~self.censored))
        return 1.0 - fails / at_risk if at_risk > 0 else float("nan")

    def to_dict(self):
        return {"runs": self.runs, "mean_leaps": self.mean(), "interval95": self.interval(),
                "censored": int(np.sum(self.censored)), "leap_limit": int(np.max(self.leaps)) if self.runs else 0}


def monte_carlo(step, X0, max_leaps, rng):
    """Leaps to failure of runs from the rows of X0 under step(X, rng, k) -> images of leap k
    (1, 2, ...; NaN rows fail); all live runs advance together (one step call per leap)."""
    X = np.array(np.atleast_2d(X0), float)
    n = len(X)
    leaps = np.zeros(n, int)
    alive = np.ones(n, bool)
    for k in range(1, int(max_leaps) + 1):
        idx = np.nonzero(alive)[0]
        if not len(idx):
            break
        Y = step(X[idx], rng, k)
        dead = ~np.all(np.isfinite(Y), axis=1)
        leaps[idx] = k
        alive[idx[dead]] = False
        X[idx[~dead]] = Y[~dead]
    return MonteCarlo(leaps, alive.copy())


def agreement(chain_value, chain_half, mc: MonteCarlo):
    """How the chain's expected leaps compare with Monte Carlo: ratio, difference in combined
    standard errors, and whether the 95 % intervals overlap."""
    mcm, mch = mc.mean(), mc.interval()
    if not np.isfinite(chain_value):
        return {"ratio": None, "z": None, "consistent": bool(np.all(mc.censored))}
    se = np.hypot(chain_half, mch) / Z95
    z = (chain_value - mcm) / se if se > 0 else float("inf")
    return {"ratio": chain_value / mcm if mcm > 0 else None, "z": float(z),
            "consistent": bool(abs(chain_value - mcm) <= chain_half + mch)}
