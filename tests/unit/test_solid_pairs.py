"""The fused per-pair TLSPH kernels (parsph.solid.pairs) against the separate reference kernels of
tlsph and stabilisation: same F, hourglass error, stress, RS prefactor and acceleration (PK1 +
hourglass + RS) to round-off, for F2nd with F1st fallbacks and for F1st, in 2D and 3D, on a
non-affinely deformed, moving body; and linear momentum conserved by the fused force."""
import numpy as np
import pytest

from parsph.particles.generate import lattice
from parsph.solid import materials, pairs, stabilisation as stab, tlsph

DP = 0.1
H = 2 * DP
E_Y, NU, RHO = 1e6, 0.3, 1000.0
LAM, MU = materials.lame(E_Y, NU)
C0 = materials.c_p(E_Y, NU, RHO)


def body(dim):
    if dim == 2:
        X = lattice([0.0, 0.0], [1.0, 0.8], DP)
        # a separate two-layer strip: its moment matrices are singular, so it falls back to F1st
        strip = lattice([1.5, 0.0], [2.5, 0.2], DP)
        return np.concatenate([X, strip])
    return lattice([0.0] * 3, [0.6, 0.5, 0.4], DP)


def deformed(X, rng):
    dim = X.shape[1]
    A = np.eye(dim) + 0.05 * rng.standard_normal((dim, dim))
    x = X @ A.T + 0.02 * np.sin(3 * X[:, ::-1]) + 0.002 * rng.standard_normal(X.shape)
    v = 0.3 * rng.standard_normal(X.shape)
    return x, v


@pytest.mark.parametrize("dim,scheme", [(2, "f2"), (2, "f1"), (3, "f2")])
def test_fused_kernels_equal_the_separate_ones(dim, scheme):
    rng = np.random.default_rng(4)
    X = body(dim)
    n = len(X)
    V0 = np.full(n, DP ** dim)
    ref = tlsph.setup_reference(X, V0, H, DP, scheme=scheme)
    if dim == 2 and scheme == "f2":
        assert 0 < ref.n_fallback < n  # both branches of the table are exercised
    x, v = deformed(X, rng)
    alpha = rng.uniform(0.1, 10.0, n)
    fixed = np.zeros(n, np.bool_)
    fixed[:3] = True

    F = tlsph.deformation_gradient(x, ref)
    P, S = materials.stress(F, LAM, MU)
    a_ref = tlsph.pk1_acceleration(tlsph.stress_moment(P, ref), ref, RHO, fixed)
    a_ref += stab.hourglass_acceleration(x, F, ref, alpha, E_Y, RHO, fixed)
    a_ref += stab.rs_acceleration(x, v, F, ref, RHO, C0, fixed=fixed)
    e_ref = tlsph.hourglass_error(x, F, ref)
    B_ref, rho_ref = stab.rs_prepare(F, RHO)

    t = pairs.build_table(ref)
    Ff, Sf, Pf, Bf = (np.empty((n, dim, dim)) for _ in range(4))
    ef, rhof = np.empty(n), np.empty(n)
    pairs.first_all(x, ref.X, ref.start, ref.nbr, t.gi, t.we, t.den, np.full(n, LAM), np.full(n, MU), 0,
                    np.full(n, RHO), Ff, Sf, Pf, ef, Bf, rhof)
    a = np.empty((n, dim))
    pairs.second_all(x, v, ref.X, ref.start, ref.nbr, t.ga, t.gj, t.wh, t.fr, Pf, Ff, alpha, Bf, rhof, RHO, E_Y, C0,
                     True, True, fixed, a)

    np.testing.assert_allclose(Ff, F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Pf, P, rtol=0, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(ef, e_ref, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(Bf, B_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rhof, rho_ref, rtol=1e-13)
    scale = np.abs(a_ref).max()
    assert scale > 0
    np.testing.assert_allclose(a, a_ref, rtol=0, atol=1e-11 * scale)
    assert np.all(a[fixed] == 0.0)

    # the fused force conserves linear momentum to round-off (nothing fixed)
    a2 = np.empty((n, dim))
    pairs.second_all(x, v, ref.X, ref.start, ref.nbr, t.ga, t.gj, t.wh, t.fr, Pf, Ff, alpha, Bf, rhof, RHO, E_Y, C0,
                     True, True, np.zeros(n, np.bool_), a2)
    m = RHO * V0
    mom = (m[:, None] * a2).sum(axis=0)
    assert np.abs(mom).max() < 1e-11 * (m[:, None] * np.abs(a2)).sum()


def test_switches_drop_the_terms():
    rng = np.random.default_rng(1)
    X = body(2)
    n = len(X)
    V0 = np.full(n, DP ** 2)
    ref = tlsph.setup_reference(X, V0, H, DP)
    x, v = deformed(X, rng)
    alpha = np.full(n, 5.0)
    fixed = np.zeros(n, np.bool_)
    F = tlsph.deformation_gradient(x, ref)
    P, _ = materials.stress(F, LAM, MU)
    B, rho = stab.rs_prepare(F, RHO)
    t = pairs.build_table(ref)
    out = {}
    for hg in (False, True):
        for rs in (False, True):
            a = np.empty((n, 2))
            pairs.second_all(x, v, ref.X, ref.start, ref.nbr, t.ga, t.gj, t.wh, t.fr, P, F, alpha, B, rho, RHO, E_Y,
                             C0, hg, rs, fixed, a)
            out[hg, rs] = a
    a_pk = tlsph.pk1_acceleration(tlsph.stress_moment(P, ref), ref, RHO, fixed)
    a_hg = stab.hourglass_acceleration(x, F, ref, alpha, E_Y, RHO, fixed)
    a_rs = stab.rs_acceleration(x, v, F, ref, RHO, C0, fixed=fixed)
    s = np.abs(a_pk).max()
    np.testing.assert_allclose(out[False, False], a_pk, atol=1e-11 * s)
    np.testing.assert_allclose(out[True, False], a_pk + a_hg, atol=1e-11 * s)
    np.testing.assert_allclose(out[False, True], a_pk + a_rs, atol=1e-11 * s)
