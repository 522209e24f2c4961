"""An independent brute-force reference for needle dynamics, in plain NumPy.

Written from ``docs/collision_rules.md`` without the package's kernels: all pairs are
checked on a fine
time grid for a sign change of ``f = r12 . (u1 x u2)`` while the centres are closer than
``L``; a sign change is bisected to round-off and kept when the lines meet inside both
rods. The earliest such contact in the grid step is processed with the smooth collision
rule written out here again, or, for a tangential restitution ``beta > -1``, with the full
3x3 solve of ``rough_reference``. It is slow (``O(N^2)`` per grid step) and only for small
systems.
"""

import numpy as np

from . import rough_reference


def rotate(u, w, dt):
    """Rodrigues rotation of unit vectors ``u`` about ``w`` (perpendicular) by ``|w| dt``."""
    wn = np.linalg.norm(w, axis=-1, keepdims=True)
    safe = np.where(wn > 0, wn, 1.0)
    k = w / safe
    ang = wn * dt
    return u * np.cos(ang) + np.cross(k, u) * np.sin(ang) + k * np.sum(k * u, -1,
                                                                       keepdims=True) * (
        1 - np.cos(ang))


class BruteForce:
    def __init__(self, pos, vel, axis, omega, length, mass, inertia, box, restitution,
                 beta=-1.0):
        self.r = np.array(pos, float)
        self.v = np.array(vel, float)
        self.u = np.array(axis, float)
        self.w = np.array(omega, float)
        self.L = float(length)
        self.m = float(mass)
        self.I = float(inertia)
        self.box = np.array(box, float)
        self.e = float(restitution)
        self.beta = float(beta)
        self.t = 0.0
        n = len(self.r)
        self.pi, self.pj = np.triu_indices(n, 1)
        self.last = None

    def state_at(self, dt, idx_i, idx_j):
        ri = self.r[idx_i] + self.v[idx_i] * dt
        rj = self.r[idx_j] + self.v[idx_j] * dt
        d = ri - rj
        d -= self.box * np.round(d / self.box)
        ui = rotate(self.u[idx_i], self.w[idx_i], dt)
        uj = rotate(self.u[idx_j], self.w[idx_j], dt)
        return d, ui, uj

    def f(self, dt, idx_i, idx_j):
        d, ui, uj = self.state_at(dt, idx_i, idx_j)
        return np.sum(d * np.cross(ui, uj), -1), d, ui, uj

    @staticmethod
    def s_params(d, ui, uj):
        c = np.sum(ui * uj, -1)
        a = np.sum(d * ui, -1)
        b = np.sum(d * uj, -1)
        den = 1 - c * c
        return (c * b - a) / den, (b - c * a) / den

    def next_contact(self, dt_grid, t_max):
        """Earliest valid contact within ``t_max`` of the current time, scanning a grid."""
        i, j = self.pi, self.pj
        f0, d0, _, _ = self.f(0.0, i, j)
        tau = 0.0
        while tau < t_max:
            tau1 = min(tau + dt_grid, t_max)
            f1, d1, _, _ = self.f(tau1, i, j)
            near = (np.linalg.norm(d0, axis=1) < self.L) | (np.linalg.norm(d1, axis=1) < self.L)
            cand = np.nonzero(near & (np.sign(f0) != np.sign(f1)))[0]
            best = None
            for c in cand:
                if self.last is not None and (i[c], j[c]) == self.last and tau == 0.0:
                    continue  # the sign flip of the collision just processed
                a, b = tau, tau1
                fa = f0[c]
                for _ in range(200):
                    mid = 0.5 * (a + b)
                    if mid in (a, b):
                        break
                    fm = self.f(mid, i[c:c + 1], j[c:c + 1])[0][0]
                    if np.sign(fm) == np.sign(fa):
                        a, fa = mid, fm
                    else:
                        b = mid
                _, d, ui, uj = self.f(a, i[c:c + 1], j[c:c + 1])
                s1, s2 = self.s_params(d, ui, uj)
                if abs(s1[0]) <= self.L / 2 and abs(s2[0]) <= self.L / 2:
                    if best is None or a < best[0]:
                        best = (a, c)
            if best is not None:
                return best[0], int(i[best[1]]), int(j[best[1]])
            tau, f0, d0 = tau1, f1, d1
        return None

    def advance_all(self, dt):
        self.r += self.v * dt
        self.u = rotate(self.u, self.w, dt)
        self.u /= np.linalg.norm(self.u, axis=1, keepdims=True)
        self.t += dt

    def collide(self, a, b):
        d = self.r[a] - self.r[b]
        d -= self.box * np.round(d / self.box)
        u1, u2 = self.u[a], self.u[b]
        c = u1 @ u2
        s1 = (c * (d @ u2) - d @ u1) / (1 - c * c)
        s2 = (d @ u2 - c * (d @ u1)) / (1 - c * c)
        n = np.cross(u1, u2)
        n /= np.linalg.norm(n)
        if self.beta != -1.0:
            c = dict(r1=d, r2=np.zeros(3), u1=u1, u2=u2, v1=self.v[a], v2=self.v[b],
                     w1=self.w[a], w2=self.w[b], m1=self.m, m2=self.m, i1=self.I, i2=self.I)
            self.v[a], self.v[b], self.w[a], self.w[b] = rough_reference.needle_rough(
                c, self.e, self.beta, s=(s1, s2), n=n)
            return
        V = self.v[a] - self.v[b] + s1 * np.cross(self.w[a], u1) - s2 * np.cross(self.w[b], u2)
        imp = -(1 + self.e) * (V @ n) / (2 / self.m + (s1**2 + s2**2) / self.I)
        self.v[a] += imp * n / self.m
        self.v[b] -= imp * n / self.m
        self.w[a] += (s1 / self.I) * np.cross(u1, imp * n)
        self.w[b] -= (s2 / self.I) * np.cross(u2, imp * n)

    def run(self, n_collisions, dt_grid, t_max=np.inf):
        """The sequence of ``(time, i, j)`` of the next ``n_collisions`` collisions."""
        events = []
        while len(events) < n_collisions and self.t < t_max:
            hit = self.next_contact(dt_grid, min(t_max - self.t, 50.0))
            if hit is None:
                self.advance_all(min(t_max - self.t, 50.0))
                self.last = None
                continue
            tau, a, b = hit
            self.advance_all(tau)
            self.collide(a, b)
            self.last = (a, b)
            events.append((self.t, a, b))
        return events
