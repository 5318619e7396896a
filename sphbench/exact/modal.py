"""Exact linear acoustics in a rectangular box with rigid and/or periodic walls (1-, 2-, 3-D):
the series in the Laplacian's eigenfunctions, each mode advanced exactly in time, with
closed-form coefficients for Gaussians, quadrature for other smooth data, and an automatic
mode count. Derivation, mode-count criterion and energy: docs/modal-series.md.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.polynomial.legendre import leggauss
from scipy.special import erf, wofz

DEFAULT_TOL = 1e-14
MAX_MODES = {1: 1 << 16, 2: 2048, 3: 160}        # per axis; 2-D/3-D: about 4 million modes
_FIRST_RANGE = 64
_POINT_CHUNK = 4_000_000          # elements of the intermediate array in point evaluation


# --------------------------------------------------------------------------- 1-D bases

class Axis:
    """One axis of the box: [lower, lower + length], rigid (cosines) or periodic (Fourier)."""

    def __init__(self, lower, length, periodic=False):
        self.lower, self.length, self.periodic = float(lower), float(length), bool(periodic)

    def count(self, n):
        """A valid mode count >= n (periodic: odd, so that cos/sin pairs stay complete)."""
        n = max(int(n), 1)
        return n + 1 - n % 2 if self.periodic else n

    def basis(self, m):
        """(k, is_sine, norm) of the first m basis functions; norm = int_0^L phi^2."""
        j = np.arange(m)
        if self.periodic:
            k = 2.0 * np.pi * ((j + 1) // 2) / self.length
            sine = (j % 2 == 0) & (j > 0)
        else:
            k = np.pi * j / self.length
            sine = np.zeros(m, dtype=bool)
        norm = np.where(k == 0.0, self.length, 0.5 * self.length)
        return k, sine, norm

    def values(self, xi, m, derivative=False):
        """phi_n(xi) (or phi_n'(xi)) for the first m modes: (len(xi), m); xi = x - lower."""
        k, sine, _ = self.basis(m)
        arg = np.multiply.outer(np.asarray(xi, dtype=float), k)
        if not sine.any():                                   # rigid: cosines only
            return -k * np.sin(arg) if derivative else np.cos(arg)
        c, s = np.cos(arg), np.sin(arg)
        if derivative:
            out = -k * s
            out[..., sine] = (k * c)[..., sine]
        else:
            out = c
            out[..., sine] = s[..., sine]
        return out


def gaussian_moments(axis, m, center, width):
    """int_lo^hi g phi_n dx and int_lo^hi g phi_n' dx, g = exp(-((x - center)/width)^2), n < m.

    Closed form: int g exp(i k (x - lo)) dx = exp(i k (x0 - lo)) (w sqrt(pi) / 2)
    [F(hi - x0) - F(lo - x0)] with F(u) = exp(-k^2 w^2 / 4) erf(u / w - i k w / 2) written
    through the Faddeeva function w(z) (|w| <= 1 in the upper half plane), so that every term
    is bounded and nothing cancels: F(u) = +-(exp(-k^2 w^2/4) - exp(-u^2/w^2 + i k u)
    w(+-i z)), sign of u. The truncation of the Gaussian at the walls is included exactly.
    """
    k, sine, _ = axis.basis(m)
    w = float(width)
    lo, hi = axis.lower, axis.lower + axis.length

    def F(u):
        z = u / w - 0.5j * k * w
        s = 1.0 if u >= 0 else -1.0
        edge = np.exp(-(u / w) ** 2 + 1j * k * u) * wofz(s * 1j * z)
        return s * (np.exp(-0.25 * (k * w) ** 2) - edge)

    integral = np.exp(1j * k * (center - lo)) * (0.5 * w * math.sqrt(math.pi)) * (
        F(hi - center) - F(lo - center))
    re, im = integral.real, integral.imag
    value = np.where(sine, im, re)                 # int g cos(k xi) | int g sin(k xi)
    deriv = np.where(sine, k * re, -k * im)        # int g (cos)' | int g (sin)'
    return value, deriv


def gaussian_square_integral(axis, center, width):
    """int_lo^hi exp(-2 ((x - center)/width)^2) dx."""
    r = math.sqrt(2.0) / width
    lo, hi = axis.lower, axis.lower + axis.length
    return 0.5 * math.sqrt(math.pi) / r * (erf(r * (hi - center)) - erf(r * (lo - center)))


# --------------------------------------------------------------------------- tensor helpers

def _outer(vectors):
    out = vectors[0]
    for v in vectors[1:]:
        out = np.multiply.outer(out, v)
    return out


def _contract_grid(coef, mats):
    """sum_n coef[n] prod_d mats[d][i_d, n_d] on the tensor grid: shape (N_0, ..., N_{D-1})."""
    out = coef
    for mat in mats:
        out = np.tensordot(out, mat, axes=([0], [1]))   # the new axis goes last
    return out


def _contract_points(coef, mats):
    """sum_n coef[n] prod_d mats[d][i, n_d] at N points: shape (N,)."""
    n_pts = mats[0].shape[0]
    shape = coef.shape
    inner = int(np.prod(shape[:-1])) if len(shape) > 1 else 1
    step = max(1, _POINT_CHUNK // max(inner, 1))
    out = np.empty(n_pts)
    flat_t = np.ascontiguousarray(coef.reshape(inner, shape[-1]).T)
    for s in range(0, n_pts, step):
        sl = slice(s, min(s + step, n_pts))
        r = mats[-1][sl] @ flat_t                        # (n, prod shape[:-1])
        for d in range(len(shape) - 2, -1, -1):
            r = np.einsum("irm,im->ir", r.reshape(r.shape[0], -1, shape[d]), mats[d][sl])
        out[sl] = r.reshape(-1)
    return out


def _time_factors(omega, t, second=True):
    """cos(w t), sin(w t)/w and (1 - cos(w t))/w^2 (None unless `second`), w -> 0 limits."""
    wt = omega * t
    zero = omega == 0
    safe = np.where(zero, 1.0, omega)
    cos = np.cos(wt)
    s1 = np.sin(wt) / safe
    if zero.any():
        s1 = np.where(zero, t, s1)
    if not second:
        return cos, s1, None
    s2 = 2.0 * np.sin(0.5 * wt) ** 2 / safe ** 2
    if zero.any():
        s2 = np.where(zero, 0.5 * t * t, s2)
    return cos, s1, s2


# --------------------------------------------------------------------------- initial data

class _GaussianData:
    """p0 = a_p g (gaussian_pressure) or v0 = a_v g (gaussian_velocity), g separable."""

    def __init__(self, center, width, p_amp=0.0, v_amp=None):
        self.center = tuple(float(c) for c in center)
        self.width = float(width)
        self.p_amp = float(p_amp)
        self.v_amp = None if v_amp is None else tuple(float(a) for a in v_amp)

    def _g(self, x):
        return np.exp(-np.sum(((x - np.asarray(self.center)) / self.width) ** 2, axis=1))

    def v0(self, x):
        if self.v_amp is None:
            return None
        return self._g(x)[:, None] * np.asarray(self.v_amp)[None, :]

    def envelopes(self, axes, m):
        """Per axis: |1-D coefficient| bounds (len m each)."""
        if self.p_amp == 0.0 and (self.v_amp is None or not any(self.v_amp)):
            return [np.zeros(mm) for mm in m]            # gas at rest
        out = []
        for d, ax in enumerate(axes):
            value, deriv = gaussian_moments(ax, m[d], self.center[d], self.width)
            k, _, norm = ax.basis(m[d])
            env = np.abs(value)
            if self.v_amp is not None:
                env = np.maximum(env, np.abs(deriv) / np.where(k > 0, k, 1.0))
            out.append(env / norm)
        return out

    def coefficients(self, axes, m, c, rho0):
        """A (coefficients of p0), B (of p_t(0), weak form), |v0|^2 integral."""
        vals, ders, norms = [], [], []
        for d, ax in enumerate(axes):
            value, deriv = gaussian_moments(ax, m[d], self.center[d], self.width)
            vals.append(value)
            ders.append(deriv)
            norms.append(ax.basis(m[d])[2])
        inv_norm = _outer([1.0 / n for n in norms])
        shape = tuple(m)
        A = np.zeros(shape)
        B = np.zeros(shape)
        v_sq = 0.0
        if self.p_amp != 0.0:
            A = self.p_amp * _outer(vals) * inv_norm
        if self.v_amp is not None:
            for d, a in enumerate(self.v_amp):
                if a != 0.0:
                    B += a * _outer([ders[e] if e == d else vals[e] for e in range(len(axes))])
            B *= rho0 * c ** 2 * inv_norm
            sq = np.prod([gaussian_square_integral(ax, self.center[d], self.width)
                          for d, ax in enumerate(axes)])
            v_sq = float(np.sum(np.asarray(self.v_amp) ** 2) * sq)
        return A, B, v_sq


class _QuadratureData:
    """Arbitrary smooth data given as callables, projected by tensor Gauss-Legendre quadrature.

    p0(x) -> (N,), v0(x) -> (N, dim), pt0(x) -> (N,) with x (N, dim); v0 and pt0 exclusive.
    """

    def __init__(self, p0=None, v0=None, pt0=None, quad=None):
        if v0 is not None and pt0 is not None:
            raise ValueError("give the initial velocity v0 or p_t(0) directly, not both")
        self.p0, self.v0_fn, self.pt0, self.quad = p0, v0, pt0, quad

    def v0(self, x):
        return None if self.v0_fn is None else np.asarray(self.v0_fn(x), dtype=float)

    def _nodes(self, axes, m):
        if self.quad is None:
            q = [2 * mm + 32 for mm in m]
        elif np.isscalar(self.quad):
            q = [int(self.quad)] * len(axes)
        else:
            q = list(self.quad)
        nodes, weights = [], []
        for ax, qq in zip(axes, q):
            s, w = leggauss(int(qq))
            nodes.append(ax.lower + 0.5 * ax.length * (s + 1.0))
            weights.append(0.5 * ax.length * w)
        mesh = np.meshgrid(*nodes, indexing="ij")
        pts = np.stack([g.ravel() for g in mesh], axis=1)
        return nodes, weights, pts, tuple(len(n) for n in nodes)

    def coefficients(self, axes, m, c, rho0):
        nodes, weights, pts, qshape = self._nodes(axes, m)
        dim = len(axes)
        vals = [ax.values(nd - ax.lower, mm) * w[:, None]
                for ax, nd, mm, w in zip(axes, nodes, m, weights)]
        inv_norm = _outer([1.0 / ax.basis(mm)[2] for ax, mm in zip(axes, m)])

        def project(f, mats):
            return _contract_grid(f.reshape(qshape), [mat.T for mat in mats])

        A = np.zeros(tuple(m))
        B = np.zeros(tuple(m))
        v_sq = 0.0
        if self.p0 is not None:
            A = project(np.asarray(self.p0(pts), dtype=float), vals) * inv_norm
        if self.v0_fn is not None:
            v = self.v0(pts).reshape(len(pts), dim)
            for d in range(dim):
                der = [axes[e].values(nodes[e] - axes[e].lower, m[e], derivative=(e == d))
                       * weights[e][:, None] for e in range(dim)]
                B += project(v[:, d], der)
            B *= rho0 * c ** 2 * inv_norm
            wgt = _outer(weights).ravel()
            v_sq = float(np.sum(wgt * np.sum(v ** 2, axis=1)))
        elif self.pt0 is not None:
            B = project(np.asarray(self.pt0(pts), dtype=float), vals) * inv_norm
        return A, B, v_sq

    def envelopes(self, axes, m, c, rho0):
        A, B, _ = self.coefficients(axes, m, c, rho0)
        omega = c * np.sqrt(_ksq(axes, m))
        w_min = c * np.pi / max(ax.length for ax in axes)
        mag = np.abs(A) + np.abs(B) / np.maximum(omega, w_min)
        mag[mag < 1e-14 * mag.max(initial=0.0)] = 0.0         # quadrature round-off floor
        dim = len(axes)
        return [np.max(mag, axis=tuple(e for e in range(dim) if e != d)) if dim > 1 else mag
                for d in range(dim)]


def _ksq(axes, m):
    ks = [ax.basis(mm)[0] ** 2 for ax, mm in zip(axes, m)]
    out = ks[0]
    for k in ks[1:]:
        out = np.add.outer(out, k)
    return out


# --------------------------------------------------------------------------- the solution

class BoxModes:
    """The modal solution in one box; build it with `from_scene` or `from_functions`.

    Attributes: dim, axes (Axis per axis), c, rho0, modes (count per axis), tail (bound on the
    relative truncation error from the coefficient envelopes), converged (False when a count
    hit `max_modes`), A, B (coefficient tensors of p(0) and p_t(0)).
    """

    def __init__(self, axes, c, rho0, data, modes=None, tol=DEFAULT_TOL, max_modes=None):
        self.axes = list(axes)
        self.dim = len(self.axes)
        self.c, self.rho0 = float(c), float(rho0)
        self.data, self.tol = data, float(tol)
        self.max_modes = int(max_modes or MAX_MODES[self.dim])
        if modes is None:
            modes, self.tail, self.converged = self._choose_modes()
        else:
            modes = [modes] * self.dim if np.isscalar(modes) else list(modes)
            modes = [ax.count(mm) for ax, mm in zip(self.axes, modes)]
            self.tail, self.converged = float("nan"), True
        self.modes = tuple(int(mm) for mm in modes)
        self.A, self.B, self._v_sq = data.coefficients(self.axes, self.modes, self.c, self.rho0)
        self._explicit_v0 = data.v0(np.zeros((1, self.dim))) is not None
        self.k = [ax.basis(mm)[0] for ax, mm in zip(self.axes, self.modes)]
        self.norm = _outer([ax.basis(mm)[2] for ax, mm in zip(self.axes, self.modes)])
        self.ksq = _ksq(self.axes, self.modes)
        self.omega = self.c * np.sqrt(self.ksq)
        safe = np.where(self.omega > 0, self.omega, 1.0)
        # potential part of the initial velocity: v0_pot = sum beta_n grad Phi_n
        self.beta = np.where(self.omega > 0, self.B / (self.rho0 * safe ** 2), 0.0)
        self._flat = None

    # ---------------------------------------------------------------- construction helpers
    def _choose_modes(self):
        """Per-axis counts from the spectral decay of the coefficient envelopes."""
        axes, dim, tol = self.axes, self.dim, self.tol
        if isinstance(self.data, _GaussianData):
            w = self.data.width
            # exp(-k^2 w^2 / 4) = tol / 1000; both bases need about k L / pi functions
            k_max = 2.0 * math.sqrt(math.log(1e3 / tol)) / w
            guess = [ax.count(k_max * ax.length / np.pi) for ax in axes]
            m = [max(_FIRST_RANGE, 2 * g) for g in guess]
        else:
            m = [16] * dim
        m = [ax.count(min(mm, self.max_modes)) for ax, mm in zip(axes, m)]
        while True:
            env = (self.data.envelopes(axes, m) if isinstance(self.data, _GaussianData)
                   else self.data.envelopes(axes, m, self.c, self.rho0))
            counts, tails, short = [], [], []
            for d, (ax, e) in enumerate(zip(axes, env)):
                total = float(np.sum(e))
                if total == 0.0:
                    counts.append(1)
                    tails.append(0.0)
                    short.append(False)
                    continue
                tail = np.append(np.cumsum(e[::-1])[::-1] / total, 0.0)   # sum_{j>=n} / total
                n = ax.count(max(int(np.argmax(tail <= tol / dim)), 1))
                n = min(n, m[d])
                counts.append(n)
                # in-range tail, plus the envelope's last value carried over as many modes
                # again: a rough guess at what lies beyond the range (algebraic decay)
                tails.append(float(tail[n]) + (float(e[-1]) * len(e) / total
                                               if n > m[d] // 2 else 0.0))
                # the range must extend well beyond the count for the tail to be trusted
                short.append(n > m[d] // 2)
            grow = [s and mm < self.max_modes for s, mm in zip(short, m)]
            if not any(grow):
                break
            m = [ax.count(min(2 * mm, self.max_modes)) if g else mm
                 for ax, mm, g in zip(axes, m, grow)]
        converged = not any(short)
        if not converged:
            warnings.warn(f"modal series not converged to tol = {tol:g} within max_modes = "
                          f"{self.max_modes} (initial data not smooth/compatible at a wall?); "
                          f"estimated relative tail {sum(tails):.2e}", RuntimeWarning,
                          stacklevel=3)
        return counts, float(sum(tails)), converged

    def with_modes(self, modes):
        """The same solution with other mode counts (for convergence checks)."""
        return BoxModes(self.axes, self.c, self.rho0, self.data, modes=modes, tol=self.tol,
                        max_modes=max(self.max_modes, int(np.max(modes))))

    # ---------------------------------------------------------------- time dependence
    def coefficients(self, t):
        """(p_n(t), Psi_n(t)): p = sum p_n Phi_n and v = v0_explicit + sum Psi_n grad Phi_n."""
        cos, s1, s2 = _time_factors(self.omega, float(t))
        p_n = self.A * cos + self.B * s1
        P_n = self.A * s1 + self.B * s2
        psi = -P_n / self.rho0
        if not self._explicit_v0:
            psi = psi + self.beta
        return p_n, psi

    # ---------------------------------------------------------------- evaluation helpers
    def _xi(self, x):
        x = np.asarray(x, dtype=float)
        if self.dim == 1 and x.ndim <= 1:
            x = x.reshape(-1, 1)
        x = np.atleast_2d(x)
        return x, [x[:, d] - ax.lower for d, ax in enumerate(self.axes)]

    def _mats(self, xi, derivative=None):
        out = []
        for d, (ax, mm) in enumerate(zip(self.axes, self.modes)):
            u, inv = np.unique(xi[d], return_inverse=True)
            if 2 * len(u) < len(xi[d]):          # grid-like points: trig at unique coordinates
                out.append(ax.values(u, mm, derivative=(d == derivative))[inv.reshape(-1)])
            else:
                out.append(ax.values(xi[d], mm, derivative=(d == derivative)))
        return out

    # ---------------------------------------------------------------- point evaluation
    def pressure(self, x, t):
        """Gauge pressure (N,) at points x (N, dim) (1-D: also (N,)) at time t."""
        _, xi = self._xi(x)
        p_n, _ = self.coefficients(t)
        return _contract_points(p_n, self._mats(xi))

    def pressure_gradient(self, x, t):
        """grad p (N, dim), term by term from the series."""
        _, xi = self._xi(x)
        p_n, _ = self.coefficients(t)
        return np.stack([_contract_points(p_n, self._mats(xi, d)) for d in range(self.dim)], 1)

    def velocity(self, x, t, part="total"):
        """Velocity (N, dim). part: 'total', 'potential' (propagating), 'vortical' (steady)."""
        x, xi = self._xi(x)
        _, psi = self.coefficients(t)
        v0 = self.data.v0(x) if self._explicit_v0 else None
        if part == "potential":
            coef = psi + self.beta if self._explicit_v0 else psi
        elif part == "vortical":
            coef = -self.beta
        elif part == "total":
            coef = psi
        else:
            raise ValueError(f"part must be 'total', 'potential' or 'vortical', not {part!r}")
        out = np.stack([_contract_points(coef, self._mats(xi, d)) for d in range(self.dim)], 1)
        if part == "potential":
            return out
        if part == "vortical":
            return out + v0 if v0 is not None else np.zeros_like(out)
        return out + v0 if v0 is not None else out

    # ---------------------------------------------------------------- grid evaluation
    def _axis_coords(self, coords):
        if self.dim == 1 and np.ndim(coords[0]) == 0:
            coords = [coords]
        return [np.asarray(cd, dtype=float) - ax.lower for cd, ax in zip(coords, self.axes)]

    def pressure_grid(self, coords, t):
        """Pressure on the tensor grid coords[0] x coords[1] x ... : shape (N_0, ..., N_D-1)."""
        xi = self._axis_coords(coords)
        p_n, _ = self.coefficients(t)
        return _contract_grid(p_n, [ax.values(x, mm).astype(float)
                                    for ax, x, mm in zip(self.axes, xi, self.modes)])

    def velocity_grid(self, coords, t):
        """Velocity on the tensor grid: shape (N_0, ..., N_D-1, dim)."""
        xi = self._axis_coords(coords)
        _, psi = self.coefficients(t)
        vals = [ax.values(x, mm) for ax, x, mm in zip(self.axes, xi, self.modes)]
        ders = [ax.values(x, mm, derivative=True) for ax, x, mm in zip(self.axes, xi, self.modes)]
        comps = [_contract_grid(psi, [ders[e] if e == d else vals[e] for e in range(self.dim)])
                 for d in range(self.dim)]
        v = np.stack(comps, axis=-1)
        if self._explicit_v0:
            mesh = np.meshgrid(*[x + ax.lower for x, ax in zip(xi, self.axes)], indexing="ij")
            pts = np.stack([g.ravel() for g in mesh], axis=1)
            v = v + self.data.v0(pts).reshape(v.shape)
        return v

    # ---------------------------------------------------------------- histories (probes)
    def _flat_modes(self):
        """Retained modes as a flat list, the smallest dropped while their bound sum stays
        below tol / 10 of the envelope: (multi-index (M, dim), A, B, omega)."""
        if self._flat is None:
            safe = np.where(self.omega > 0, self.omega, 1.0)
            mag = (np.abs(self.A) + np.abs(self.B) / safe).ravel()
            order = np.argsort(mag)
            drop = np.cumsum(mag[order]) <= 0.1 * self.tol * max(mag.sum(), 1e-300)
            keep = np.sort(order[~drop]) if mag.sum() > 0 else np.arange(0)
            idx = np.stack(np.unravel_index(keep, self.modes), axis=1)
            self._flat = (idx, self.A.ravel()[keep], self.B.ravel()[keep],
                          self.omega.ravel()[keep])
        return self._flat

    def pressure_history(self, points, times, chunk=2_000_000):
        """Pressure (T, P) at P points over T times, vectorised over modes and times."""
        _, xi = self._xi(points)
        times = np.asarray(times, dtype=float)
        idx, A, B, omega = self._flat_modes()
        if len(A) == 0:
            return np.zeros((len(times), len(xi[0])))
        W = np.ones((len(xi[0]), len(A)))
        for d, (ax, mm) in enumerate(zip(self.axes, self.modes)):
            W *= ax.values(xi[d], mm)[:, idx[:, d]]
        # modes of one frequency share their time factors: sum them first
        freq, inv = np.unique(omega, return_inverse=True)
        WA = np.zeros((len(freq), W.shape[0]))
        WB = np.zeros((len(freq), W.shape[0]))
        np.add.at(WA, inv.reshape(-1), (W * A).T)
        np.add.at(WB, inv.reshape(-1), (W * B).T)
        out = np.empty((len(times), W.shape[0]))
        step = max(1, chunk // len(freq))
        for s in range(0, len(times), step):
            tt = times[s:s + step, None]
            cos, s1, _ = _time_factors(freq[None, :], tt, second=False)
            out[s:s + step] = cos @ WA + s1 @ WB
        return out

    # ---------------------------------------------------------------- energy
    def energy_parts(self, t):
        """Potential (pressure), kinetic of the propagating part, kinetic of the vortical part."""
        p_n, psi = self.coefficients(t)
        pot_coef = psi + self.beta if self._explicit_v0 else psi
        e_p = float(np.sum(self.norm * p_n ** 2)) / (2 * self.rho0 * self.c ** 2)
        e_k = 0.5 * self.rho0 * float(np.sum(self.norm * self.ksq * pot_coef ** 2))
        e_v = 0.0
        if self._explicit_v0:
            e_v = 0.5 * self.rho0 * max(self._v_sq - float(np.sum(self.norm * self.ksq
                                                                   * self.beta ** 2)), 0.0)
        return {"pressure": e_p, "kinetic_potential": e_k, "kinetic_vortical": e_v}

    def energy(self, t):
        """E(t) = int p^2 / (2 rho0 c^2) + rho0 |v|^2 / 2 dV (Parseval)."""
        return sum(self.energy_parts(t).values())

    def describe(self):
        return {"modes": list(self.modes), "tail": self.tail, "converged": self.converged,
                "tol": self.tol, "periodic": [ax.periodic for ax in self.axes]}


# --------------------------------------------------------------------------- constructors

def _axes_of(lower, upper, periodic):
    dim = len(lower)
    periodic = [periodic] * dim if isinstance(periodic, bool) else list(periodic)
    return [Axis(lo, hi - lo, per) for lo, hi, per in zip(lower, upper, periodic)]


def from_functions(lower, upper, c, rho0, p0=None, v0=None, pt0=None, periodic=False,
                   modes=None, tol=DEFAULT_TOL, max_modes=None, quad=None):
    """Solution for arbitrary smooth initial data given as callables of x (N, dim).

    p0 -> (N,), v0 -> (N, dim); or pt0 -> (N,) (p_t(0) directly) instead of v0. periodic: one
    bool or one per axis. quad: Gauss-Legendre nodes per axis (default 2 * modes + 32).
    """
    axes = _axes_of(lower, upper, periodic)
    return BoxModes(axes, c, rho0, _QuadratureData(p0, v0, pt0, quad), modes, tol, max_modes)


def from_scene(scene, c=None, modes=None, tol=DEFAULT_TOL, max_modes=None):
    """Solution for a scene whose walls are all rigid or periodic (no pistons)."""
    bad = [s for s, w in scene.walls.items() if w not in ("rigid", "periodic")]
    if bad or scene.pistons:
        raise ValueError(f"modal solution needs rigid or periodic walls only; {bad} are not")
    c = scene.medium.c if c is None else float(c)
    rho0 = scene.medium.rho0
    axes = [Axis(scene.lower[a], scene.length[a], scene.wall(a, "lower") == "periodic")
            for a in range(scene.dim)]
    prof, prm = scene.initial.profile, scene.initial.params
    if prof == "gaussian_pressure":
        data = _GaussianData(prm["center"], prm["width"], p_amp=prm["amplitude"])
    elif prof == "gaussian_velocity":
        data = _GaussianData(prm["center"], prm["width"], v_amp=prm["amplitude"])
    elif prof == "standing_mode":
        # generic path (quadrature of the scene's own initial fields): an independent check of
        # the closed form in standing_mode.py
        def p0(x):
            return scene.initial.fields(x, scene)[1]
        data = _QuadratureData(p0=p0, v0=lambda x: scene.initial.fields(x, scene)[0])
    elif prof == "rest":
        data = _GaussianData([0.0] * scene.dim, 1.0)
    else:
        raise ValueError(f"no modal solution for profile {prof!r}")
    return BoxModes(axes, c, rho0, data, modes, tol, max_modes)


def convergence(solution, t, coords=None, factor=2, n=64):
    """Relative change of p and |v| when every mode count is multiplied by `factor`.

    Sampled on the tensor grid coords (default: n cell-centred points per axis); returns
    {'modes', 'modes_ref', 'p', 'v'} with the max-norm changes relative to the max of each
    refined field.
    """
    if coords is None:
        coords = [ax.lower + (np.arange(n) + 0.5) * ax.length / n for ax in solution.axes]
    ref = solution.with_modes([factor * m for m in solution.modes])
    out = {"modes": solution.modes, "modes_ref": ref.modes}
    times = np.atleast_1d(t)
    dp = dv = 0.0
    for tt in times:
        p, pr = solution.pressure_grid(coords, tt), ref.pressure_grid(coords, tt)
        v, vr = solution.velocity_grid(coords, tt), ref.velocity_grid(coords, tt)
        dp = max(dp, np.abs(p - pr).max() / max(np.abs(pr).max(), 1e-300))
        dv = max(dv, np.abs(v - vr).max() / max(np.abs(vr).max(), 1e-300))
    out["p"], out["v"] = float(dp), float(dv)
    return out
