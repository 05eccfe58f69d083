"""The structures of a run: per-body reference data and the TLSPH rates over the particle store.

Structure particles (ptype SOLID) live in the same store and slabs as the fluid. For each body
the kernels run on compact arrays gathered from the store: the rank's owned particles of the
body first, then its ghosts. At every neighbour-list build the reference neighbourhood (all
j of the same body with |X_i - X_j| < 2h) is rebuilt from the reference positions X of owned
and ghost particles, each row sorted by global id, and L_i, A_i^-1 are recomputed: the same
numbers in the same order on any rank count, so nothing per-reference has to be checkpointed.
The ghosts' own correction data (use2, L, G) arrive from their owners by halo refresh, and the
per-pair table of pairs.py (corrected gradients from both sides, kernel weights) is built from
them; the per-step kernels are the two fused loops of pairs.py.
A particle must see all its reference neighbours (counted at the start, field ``nref``); a
missing one means the body deformed beyond the ghost layer, which stops the run with a message.

Rates of one evaluation (module docstrings of tlsph, materials and stabilisation give the
equations; pairs.py evaluates them in two fused loops):
  pass 1 (owned): F, PK1 P, hourglass error, alpha (constant or DHGC), RS prefactor B and
                  current density rhos; then the ghosts receive F, P, alpha, rsB, rhos
  pass 2 (owned): a = PK1 term + hourglass control + RS + g; clamped particles get a = 0.

Mirror clamps (clamp_nodes: mirror, 2026-12-23). The clamped particles g whose reflection X_m
across the clamp face is a free particle of the body follow it as its odd image,
    x_g = X_g − (x_m − X_m),   v_g = −v_m            (u = 0 on the face, ∇u continuous across it)
(``apply_mirrors``, pairs.mirror_rows, before every evaluation). They are a numerical boundary, not material: the
discrete energy is that of the free particles, U = Σ_{i free} V0_i psi(F_i), whose F_i near the
face see the images. Its forces −∂U/∂x follow from the chain rule with ∂x_g/∂x_m = −I:
    P_g = 0 in pass 2 for every clamped particle (none carries strain energy of its own), and
    m_m a_m −= m_g a_g,  a_g = −(1/rho0) Σ_j P_j ĝ_jg V0_j   (pairs.neighbour_stress_rows)
so the stiffness stays symmetric (variational) and KE + U of the free particles is conserved by
the elastic terms. Their F, alpha, rsB enter their free neighbours' hourglass and RS terms like any
neighbour's; their own hourglass, RS, gravity and fluid forces act on the rigid base and are
dropped, as for any clamped particle. energies() leaves all clamped particles out. Only the clamped particles
within 4h of the face are images (those within 2h are free particles' neighbours, and their F
needs their own neighbours'); deeper ones stay at rest, as fill's: they reach no free particle's
rates, and mirroring them would make the state depend on the rank count (their images may live on
another rank). Config validation makes sure every particle of the band has its image. Measured, the static case-4 plate linearised (cases/reference/
hydrostatic_plate_static.py): the error against the plane-strain continuum at 4 / 6 / 8 / 10
particles across is 9.9 / 4.4 / 2.7 / 1.8 % (about second order) against the face clamp's
12.8 / 6.8 / 4.5 / 3.4 % and fill's 22.9 % at 4. A mirror pair must be owned by one rank (the
slabs cut along one axis: a cut within 4h of a clamp face stops the run with a message).

RS signal speed: VALIDATION.md writes c0 without saying which wave speed. We use the p-wave
speed c_p: the Riemann problem for the normal stress across a bond in a plane-strain solid
travels at the longitudinal speed c_p (acoustic impedance rho c_p), the speed that also sets the
time step. (c_K, the bulk speed, is 3-12 % lower for these materials and would dissipate
proportionally less.) RS uses the pair-symmetrised prefactor (B_i + B_j)/2 of
stabilisation.rs_acceleration, which conserves linear momentum; the literal per-particle form
does not when F varies (see that module).
"""
from __future__ import annotations

import math

import numpy as np

from parsph.particles import generate
from parsph.particles.fields import SOLID
from parsph.solid import materials, pairs, stabilisation, tlsph

SOLID_HALO_FIELDS = ("F", "pk1", "alpha", "rsB", "rhos")


class Body:
    def __init__(self, index: int, spec, h: float, dp: float, dim: int):
        self.index, self.spec, self.h, self.dp, self.dim = index, spec, h, dp, dim
        m = spec.material
        self.lam, self.mu = materials.lame(m.E, m.nu)
        self.E = m.E
        self.rho0 = m.rho0
        self.model = materials.model_id(m.model)
        self.c_p = materials.c_p(m.E, m.nu, m.rho0)
        self.c_K = materials.c_K(m.E, m.nu, m.rho0)
        self.gradient, self.hg_kind, self.hg_alpha, self.riemann = spec.scheme
        self.ref = None
        self.key = None  # (owned count, gids of the compact arrays) the reference data belong to
        self.idx = np.zeros(0, np.int64)
        self.n_own = 0
        self.pairs = None  # pairs.PairTable of the compact arrays
        self.pass1 = None  # the compact arrays of the last first_pass (second_pass reads them)
        self.rho0a = None
        self.mirror = getattr(spec, "clamp_nodes", "fill") == "mirror"
        self.mir_g = np.zeros(0, np.int64)  # compact owned rows of mirror-clamped particles
        self.mir_m = np.zeros(0, np.int64)  # compact owned rows of their images (free particles)
        self.mir_fixed = np.zeros(0, np.int64)  # compact owned rows of all its clamped particles

    def describe(self) -> str:
        hg = {"none": "no hourglass control", "constant": f"hourglass alpha = {self.hg_alpha:g}",
              "dynamic": "DHGC"}[self.hg_kind]
        return (f"structure '{self.spec.name}': {self.spec.material.model}, E = {self.E:g} Pa, nu = "
                f"{self.spec.material.nu:g}, rho0 = {self.rho0:g}, c_p = {self.c_p:.4g} m/s; "
                f"{self.gradient.upper()}, {hg}, RS {'on' if self.riemann else 'off'}"
                + (f"; clamps carried by '{self.spec.clamped_to}'" if getattr(self.spec, "clamped_to", None) else ""))


def gid_sorted_reference(X, gid, h, n_rows):
    """Reference CSR rows of the first n_rows particles, each row in ascending gid."""
    start, nbr = tlsph.reference_neighbours(X, h)
    start = start[: n_rows + 1].copy()
    nbr = nbr[: start[-1]]
    if nbr.size:
        row = np.repeat(np.arange(n_rows), np.diff(start))
        order = np.lexsort((gid[nbr], row))
        nbr = np.ascontiguousarray(nbr[order])
    return start, nbr


class Bodies:
    """All structures of the case; ``rebuild`` after every neighbour-list build."""

    def __init__(self, case, h: float, dp: float):
        self.case = case
        self.dim = case.dim
        self.list = [Body(k, s, h, dp, case.dim) for k, s in enumerate(case.structures)]
        self.h, self.dp = h, dp
        self.gvec = np.asarray(case.gravity, float)
        self.dhgc_k = 0  # steps recorded in the DHGC history (the integrator clock of DHGC)
        self.n_fallback = 0

    def __bool__(self):
        return bool(self.list)

    def rebuild(self, store, comm, halo) -> None:
        """Compact index sets, reference data and pair tables of every body (owned first, then ghosts)."""
        pt, body = store.ptype, store.body
        n_own = store.n_owned
        missing = 0
        lost = 0
        fb = 0
        gid = store.gid
        changed = []
        for b in self.list:
            sel = (pt == SOLID) & (body == b.index)
            own = np.flatnonzero(sel[:n_own])
            gh = n_own + np.flatnonzero(sel[n_own:])
            # compact order: owned by gid, then ghosts by gid; the reference data are a function
            # of these gid lists alone, so an unchanged list (always on one rank) reuses them
            own = own[np.argsort(gid[own], kind="stable")]
            gh = gh[np.argsort(gid[gh], kind="stable")]
            b.idx = np.concatenate([own, gh])
            key = (len(own), gid[b.idx].tobytes())
            if b.ref is None or key != b.key:
                b.n_own = len(own)
                X = np.ascontiguousarray(store.X[b.idx])
                start, nbr = gid_sorted_reference(X, gid[b.idx], self.h, b.n_own)
                counts = np.diff(start)
                missing += int((counts != store.nref[own]).sum())
                b.ref = tlsph.setup_reference(X, store.V0[b.idx], self.h, self.dp, start=start, nbr=nbr,
                                              scheme=b.gradient)
                b.key = key
                b.rho0a = np.full(len(b.idx), b.rho0)  # per-particle parameters of the fused kernels
                b.lama = np.full(len(b.idx), b.lam)
                b.mua = np.full(len(b.idx), b.mu)
                changed.append(b)
            own = b.idx[: b.n_own]
            store.use2[own] = b.ref.use2[: b.n_own]
            store.Lref[own] = b.ref.L[: b.n_own]
            nb = b.ref.G.shape[2]
            if nb:
                store.Gref[own, :, :nb] = b.ref.G[: b.n_own]
            fb += b.ref.n_fallback
            if b.mirror and b in changed:  # a function of the compact gid lists, as the reference data
                lost += self._map_mirrors(b, store)
        # the pair table needs each neighbour's own correction data (use2, L, G): ghosts get their owner's
        halo.refresh(store, ("use2", "Lref", "Gref"), SOLID)
        for b in self.list:
            gh = b.idx[b.n_own:]
            b.ref.use2[b.n_own:] = store.use2[gh] != 0
            b.ref.L[b.n_own:] = store.Lref[gh]
            nb = b.ref.G.shape[2]
            if nb:
                b.ref.G[b.n_own:] = store.Gref[gh, :, :nb]
            if b in changed or len(gh):
                b.pairs = pairs.build_table(b.ref)
        if comm.any(missing > 0):
            raise RuntimeError("a structure particle lost reference neighbours: the body deformed or moved "
                               "beyond the ghost layer (one neighbour-list radius) of its slab; use fewer ranks "
                               "or a larger particles.skin")
        if comm.any(lost > 0):
            from parsph.config.load import ConfigError

            raise ConfigError(["structures[k].clamp_nodes: a mirror clamp's particle and its image are on different "
                               "ranks: a slab boundary lies within two kernel supports of a clamp face (the slabs "
                               "keep clear of it where they can, parallel.decompose.Slabs.keep_together); use fewer "
                               "ranks, parallel.axis along another direction, or clamp_nodes: face"])
        self.n_fallback = comm.allreduce_sum(fb)

    def _map_mirrors(self, b, store) -> int:
        """b.mir_g, b.mir_m: the owned clamped particles within 4h of the face and their owned
        images (compact rows, matched by reference position on the half-lattice). Returns how
        many of the band have their image on another rank."""
        own = b.idx[: b.n_own]
        X = store.X[own]
        fixed = store.fixed[own] != 0
        g = np.flatnonzero(fixed)
        free = np.flatnonzero(~fixed)
        img, depth = generate.mirror_images(b.spec, X[g], self.dp)
        half = 0.5 * self.dp
        where = {tuple(k): r for k, r in zip(np.rint(X[free] / half).astype(np.int64), free)}
        m = np.array([where.get(tuple(k), -1) for k in np.rint(img / half).astype(np.int64)], np.int64)
        exists = generate.in_block(img, b.spec.lo, b.spec.hi) & ~generate.clamped(img, b.spec.clamps)
        band = depth < generate.MIRROR_BAND_H * self.h
        lost = int(np.sum((m < 0) & exists & band))
        use = band & (m >= 0)
        b.mir_g, b.mir_m = g[use], m[use]
        b.mir_fixed = g  # every clamped particle: none carries stress or energy
        return lost

    def apply_mirrors(self, store) -> None:
        """x_g = X_g − (x_m − X_m), v_g = −v_m for every owned mirror-clamped particle (module docstring)."""
        for b in self.list:
            if not b.mir_g.size:
                continue
            pairs.mirror_rows(b.mir_g, b.mir_m, b.idx, b.ref.X, store.x, store.v)

    def first_pass(self, store, push_history: bool) -> None:
        """F, P, hourglass error and alpha, RS prefactor and density of the owned particles (pairs.first_all)."""
        for b in self.list:
            if b.n_own == 0:
                continue
            own = b.idx[: b.n_own]
            n = b.n_own
            t, ref = b.pairs, b.ref
            x = np.ascontiguousarray(store.x[b.idx])
            F = np.empty((n, self.dim, self.dim))
            S = np.empty_like(F)
            P = np.empty_like(F)
            err = np.empty(n)
            B = np.empty_like(F)
            rho = np.empty(n)
            pairs.first_all(x, ref.X, ref.start, ref.nbr, t.gi, t.we, t.den, b.lama, b.mua, b.model, b.rho0a,
                            F, S, P, err, B, rho)
            if b.mir_fixed.size:
                P[b.mir_fixed] = 0.0  # the clamp carries no strain energy (module docstring)
            store.F[own] = F
            store.pk1[own] = P
            store.herr[own] = err
            if b.hg_kind == "dynamic":
                alpha = np.empty(n)
                stabilisation._dhgc_rows(
                    err, store.hghist.T, own, self.dhgc_k, stabilisation.DHGC_ALPHA_MIN,
                    stabilisation.DHGC_ALPHA_MAX, stabilisation.DHGC_E_FLOOR, push_history, alpha)
            else:
                alpha = np.full(n, b.hg_alpha if b.hg_kind == "constant" else 0.0)
            store.alpha[own] = alpha
            store.rsB[own] = B
            store.rhos[own] = rho
            # pass 2 reads these owned rows again (only the ghosts' arrive in between)
            b.pass1 = {"x": x, "F": F, "pk1": P, "alpha": alpha, "rsB": B, "rhos": rho}
        if push_history:
            self.dhgc_k += 1

    def second_pass(self, store) -> None:
        """Accelerations of the owned particles (ghost F, P, alpha, rsB, rhos are current; pairs.second_all)."""
        for b in self.list:
            if b.n_own == 0:
                continue
            own = b.idx[: b.n_own]
            gh = b.idx[b.n_own:]
            t, ref = b.pairs, b.ref
            p1 = b.pass1

            def g(name):
                # pass 1's compact owned rows (x with its ghosts), then the ghosts' refreshed rows
                a = p1[name]
                if name == "x" or not len(gh):
                    return a
                return np.concatenate([a, store.arrays[name][gh]])

            fixed = store.fixed[b.idx].astype(np.bool_)
            a = np.empty((b.n_own, self.dim))
            pairs.second_all(g("x"), np.ascontiguousarray(store.v[b.idx]), ref.X, ref.start, ref.nbr, t.ga, t.gj, t.wh, t.fr, g("pk1"), g("F"),
                             g("alpha"), g("rsB"), g("rhos"), b.rho0, b.E, b.c_p, b.hg_kind != "none", b.riemann,
                             fixed, a)
            if b.mir_g.size:  # the chain rule of the mirror images: m_m a_m −= m_g a_g (equal masses)
                ag = np.empty((b.mir_g.size, self.dim))
                pairs.neighbour_stress_rows(b.mir_g, ref.start, ref.nbr, t.gj, g("pk1"), b.rho0, ag)
                pairs.mirror_transfer(b.mir_m, ag, a)
            a += self.gvec
            a += store.afsi[own]  # the fluid's force (zero without fluid)
            a[fixed[: b.n_own]] = 0.0
            store.a[own] = a

    def time_step(self, store, cfl: float, comm) -> float:
        dt = math.inf
        for b in self.list:
            own = b.idx[: b.n_own]
            vmax = float(np.sqrt((store.v[own] ** 2).sum(axis=1).max())) if len(own) else 0.0
            vmax = comm.allreduce_max(vmax)
            dt = min(dt, cfl * self.h / (b.c_p + vmax))
        return dt

    def energies(self, store) -> dict:
        """Local sums over owned particles: kinetic and strain energy, momenta, hourglass error."""
        out = {"kinetic": 0.0, "strain": 0.0, "momentum": np.zeros(self.dim), "angular": 0.0,
               "herr_max": 0.0, "herr_sum": 0.0, "n": 0}
        for b in self.list:
            own = b.idx[: b.n_own]
            if b.mir_fixed.size:  # a mirror clamp is not material (module docstring)
                own = np.delete(own, b.mir_fixed)
            if not len(own):
                continue
            m, v, x = store.m[own], store.v[own], store.x[own]
            out["kinetic"] += float(0.5 * (m * (v * v).sum(axis=1)).sum())
            out["strain"] += materials.strain_energy(np.ascontiguousarray(store.F[own]), store.V0[own], b.lam, b.mu, b.model)
            out["momentum"] += (m[:, None] * v).sum(axis=0)
            out["angular"] += float((m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])).sum())
            out["herr_max"] = max(out["herr_max"], float(store.herr[own].max()))
            out["herr_sum"] += float(store.herr[own].sum())
            out["n"] += len(own)
        return out
