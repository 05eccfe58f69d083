"""Hourglass control (constant and DHGC) and Riemann stabilisation: vanishing for affine and
rigid motions, restoring / dissipative signs, momentum conservation with everything on, the DHGC
coefficient's behaviour and state, and the time-step headroom of the hourglass stiffness."""
import numpy as np
import pytest

from parsph.particles.generate import lattice
from parsph.solid import linearise, materials, stabilisation as stab, tlsph

DP = 0.1
H = 2 * DP
E_Y, NU, RHO = 1e6, 0.3, 1000.0
LAM, MU = materials.lame(E_Y, NU)


def block(dim, n=None):
    n = n or (12 if dim == 2 else 7)
    return lattice([0.0] * dim, [n * DP] * dim, DP)


def ref_of(X, **kw):
    return tlsph.setup_reference(X, DP ** X.shape[1], H, DP, **kw)


def interior(X, layers=2 * H):
    lo = X.min(axis=0) + layers - 1e-9
    hi = X.max(axis=0) - layers + 1e-9
    return np.all((X > lo) & (X < hi), axis=1)


def zigzag(X, direction):
    """Checkerboard (hourglass) mode: unit displacement ±direction alternating per lattice site."""
    idx = np.rint(X / DP - 0.5).astype(int)
    return ((-1.0) ** idx.sum(axis=1))[:, None] * np.asarray(direction, float)


def rotation(rng, dim):
    if dim == 2:
        t = 0.9
        return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R[:, 0] *= np.sign(np.linalg.det(R))
    return R


def hg(x, ref, alpha=1.0):
    F = tlsph.deformation_gradient(x, ref)
    return stab.hourglass_acceleration(x, F, ref, alpha, E_Y, RHO)


# --------------------------------------------------------------------------- hourglass force

@pytest.mark.parametrize("scheme", ["f1", "f2"])
@pytest.mark.parametrize("dim", [2, 3])
def test_hourglass_force_vanishes_for_affine_deformation(dim, scheme):
    rng = np.random.default_rng(dim)
    X = block(dim)
    ref = ref_of(X, scheme=scheme)
    A = np.eye(dim) + 0.3 * rng.uniform(-1, 1, (dim, dim))
    x = X @ A.T + 1.0
    a_aff = hg(x, ref, alpha=5.0)
    d = zigzag(X, np.eye(dim)[0])
    a_zig = hg(X + 0.01 * DP * d, ref, alpha=5.0)
    assert np.abs(a_zig).max() > 0
    # round-off relative to the response to a 1 % zig-zag
    assert np.abs(a_aff).max() < 1e-10 * np.abs(a_zig).max()


@pytest.mark.parametrize("dim", [2, 3])
def test_with_f2nd_the_hourglass_force_vanishes_for_quadratic_maps(dim):
    rng = np.random.default_rng(10 + dim)
    X = block(dim)
    Hq = 0.5 * rng.uniform(-1, 1, (dim, dim, dim))
    Hq = 0.5 * (Hq + Hq.transpose(0, 2, 1))
    x = X + 0.5 * np.einsum("abc,nb,nc->na", Hq, X, X)
    a_zig = hg(X + 0.01 * DP * zigzag(X, np.eye(dim)[0]), ref_of(X))
    a2 = hg(x, ref_of(X))
    assert np.abs(a2).max() < 1e-10 * np.abs(a_zig).max()
    a1 = hg(x, ref_of(X, scheme="f1"))                 # F1st is not exact at the free surface
    assert np.abs(a1).max() > 1e-3 * np.abs(a_zig).max()


@pytest.mark.parametrize("dim", [2, 3])
def test_hourglass_force_restores_a_zigzag_mode(dim):
    X = block(dim)
    ref = ref_of(X)
    inner = interior(X, layers=H)
    for direction in np.eye(dim).tolist() + [[1.0] * dim]:
        d = 0.01 * DP * zigzag(X, direction)
        a = hg(X + d, ref)
        power = (a * d).sum(axis=1)
        assert power.sum() < 0
        assert np.all(power[inner] < 0)        # every particle is pushed back towards the lattice
        # and the force scales linearly with alpha (per-particle alpha = constant alpha)
        a5 = hg(X + d, ref, alpha=np.full(len(X), 5.0))
        np.testing.assert_allclose(a5, 5.0 * a, rtol=1e-12, atol=1e-12 * np.abs(a5).max())


def test_hourglass_stiffness_leaves_the_default_time_step_stable():
    """Largest frequency of the linearised structure (F2nd + hourglass control at the DHGC cap)
    against the default dt = 0.2 h / c_p: leapfrog-type schemes need omega_max dt < 2."""
    X = block(2, n=8)
    ref = ref_of(X)
    n = len(X)
    cp = materials.c_p(E_Y, NU, RHO)
    dt = tlsph.time_step(H, cp)

    def acc(x):
        a, F, _ = tlsph.elastic_acceleration(x, ref, LAM, MU, RHO)
        return a + stab.hourglass_acceleration(x, F, ref, stab.DHGC_ALPHA_MAX, E_Y, RHO)

    K = linearise.stiffness(acc, X, np.arange(n), 1e-7 * DP)
    wmax = np.sqrt(np.abs(np.linalg.eigvals(K)).max())
    assert wmax * dt < 2.0 / 1.5     # a 1.5x margin


def clamped_plate_stiffness(alpha):
    """Linearised stiffness K (a = -K u) of a clamped 5-layer plate (F2nd, optionally with the
    hourglass force at a constant alpha) about its reference state, by central differences."""
    X = lattice([-0.4, 0.0], [2.0, 0.5], DP)  # H/dp = 5, the first 4 columns in the clamp
    fixed = X[:, 0] < 0.0
    ref = ref_of(X)
    free = np.flatnonzero(~fixed)

    def acc(x):
        a, F, _ = tlsph.elastic_acceleration(x, ref, LAM, MU, RHO, fixed=fixed)
        if alpha:
            a = a + stab.hourglass_acceleration(x, F, ref, alpha, E_Y, RHO, fixed=fixed)
        return a[free]

    return linearise.stiffness(acc, X, free, 1e-7 * DP)


def test_elastic_stiffness_is_symmetric_but_hourglass_control_makes_it_flutter():
    """The F2nd momentum equation is the gradient of the discrete strain energy, so its stiffness
    is symmetric with real positive eigenvalues (a clamped plate: no zero modes). Ganzenmueller's
    hourglass force is not: its stiffness is non-symmetric and has complex eigenvalue pairs, modes
    that grow at the rate Im sqrt(lambda) whatever the time step (flutter). Here the fastest one
    grows by more than exp(0.25 * 2 pi) ~ 4.8x per period of the plate's first bending mode
    (measured 0.67 omega_1); on case 2's cantilever the runs with hourglass control and no RS blow
    up (Case.advisories says so at check time)."""
    K0 = clamped_plate_stiffness(0.0)
    assert np.abs(K0 - K0.T).max() < 1e-5 * np.abs(K0).max()
    lam0 = np.linalg.eigvals(K0)
    assert np.abs(lam0.imag).max() < 1e-6 * np.abs(lam0).max() and lam0.real.min() > 0
    w1 = np.sqrt(lam0.real.min())              # first bending mode
    K5 = clamped_plate_stiffness(5.0)
    assert np.abs(K5 - K5.T).max() > 1e-2 * np.abs(K5).max()
    growth = np.sqrt(np.linalg.eigvals(K5).astype(complex)).imag
    assert np.abs(growth).max() > 0.25 * w1


# --------------------------------------------------------------------------- DHGC

def test_dhgc_alpha_grows_for_a_growing_zigzag_mode():
    X = block(2)
    ref = ref_of(X)
    d = DP * zigzag(X, [1.0, 0.0])
    dh = stab.DHGC(len(X))
    inner = interior(X)
    alphas = []
    for k in range(3 * stab.DHGC_N):
        amp = 1e-3 * 1.05 ** k                       # exponentially growing mode
        x = X + amp * d
        err = stab.hourglass_error(x, tlsph.deformation_gradient(x, ref), ref)
        alphas.append(dh.update(err)[inner].mean())
    alphas = np.array(alphas)
    N = stab.DHGC_N
    assert alphas[0] == pytest.approx(1.0)                      # start-up: e^0 / e^0
    assert np.all(np.diff(alphas[:N + 1]) > 0)                  # grows while the window fills
    np.testing.assert_allclose(alphas[N:], 1.05 ** N, rtol=1e-9)  # then the growth over N steps
    assert dh.k == 3 * N


def test_dhgc_alpha_from_zero_to_cap_and_decay_to_floor():
    X = block(2)
    ref = ref_of(X)
    d = DP * zigzag(X, [1.0, 0.0])
    dh = stab.DHGC(len(X))
    inner = interior(X)
    out = []
    amps = [0.0] * 3 + [1e-3] * 12 + [1e-3 * 0.5 ** k for k in range(1, 15)]
    for amp in amps:
        x = X + amp * d
        err = stab.hourglass_error(x, tlsph.deformation_gradient(x, ref), ref)
        out.append(dh.update(err)[inner])
    out = np.array(out)
    assert np.all(out[:3] == stab.DHGC_ALPHA_MIN)              # undeformed start: floor
    assert np.all(out[3] == stab.DHGC_ALPHA_MAX)               # error appears from zero: cap
    assert np.allclose(out[3 + stab.DHGC_N + 1], 1.0)          # steady error: ratio 1
    assert np.all(out[-1] == stab.DHGC_ALPHA_MIN)              # decaying error: back to the floor
    assert np.all(np.diff(out[15:].mean(axis=1)) <= 1e-15)


@pytest.mark.parametrize("dim", [2, 3])
def test_dhgc_stays_at_its_floor_for_affine_deformation_and_guards_zero(dim):
    rng = np.random.default_rng(3)
    X = block(dim)
    ref = ref_of(X)
    dh = stab.DHGC(len(X))
    for k in range(2 * stab.DHGC_N):
        A = np.eye(dim) + 0.05 * k * rng.uniform(-1, 1, (dim, dim))
        x = X @ A.T + rng.normal(size=dim)
        err = stab.hourglass_error(x, tlsph.deformation_gradient(x, ref), ref)
        alpha = dh.update(err)
        assert np.all(alpha == stab.DHGC_ALPHA_MIN)
        # and the hourglass force is zero whatever alpha is
        assert np.abs(stab.hourglass_acceleration(x, tlsph.deformation_gradient(x, ref), ref,
                                                  alpha, E_Y, RHO)).max() < 1e-6
    z = stab.DHGC(5)
    for _ in range(3):
        a = z.update(np.zeros(5))                              # 0/0
        assert np.all(np.isfinite(a)) and np.all(a == stab.DHGC_ALPHA_MIN)


def test_dhgc_state_round_trip_and_peek():
    rng = np.random.default_rng(4)
    dh = stab.DHGC(20, n_hist=4)
    errs = [rng.uniform(1e-4, 1e-2, 20) for _ in range(11)]
    for e in errs[:6]:
        dh.update(e)
    st = dh.state()
    before = dh.hist.copy()
    p = dh.peek(errs[6])
    assert np.array_equal(dh.hist, before) and dh.k == 6
    twin = stab.DHGC.from_state(st)
    for e in errs[6:]:
        a1 = dh.update(e)
        a2 = twin.update(e)
        assert np.array_equal(a1, a2)
    assert np.array_equal(p, stab.DHGC.from_state(st).update(errs[6]))
    # the ratio really is to the error n_hist updates earlier
    np.testing.assert_allclose(a1, np.clip(errs[10] / np.maximum(errs[6], 1e-6), 0.1, 10.0))



def test_dhgc_on_store_rows_equals_the_compact_history():
    """The run's DHGC (bodies.first_pass) reads and writes the store's history rows in place
    (_dhgc_rows on store.hghist.T): the same alphas and histories, bit for bit, as the compact
    (n_hist, n) ring buffer of DHGC, through the k = 0 start-up and the evaluations that do not
    push (the predictor's)."""
    rng = np.random.default_rng(7)
    n, n_store, nh = 30, 50, stab.DHGC_N
    rows = rng.permutation(n_store)[:n]                      # the body's store rows, any order
    store_hist = rng.uniform(0, 1, (n_store, nh))            # other rows' histories: must stay
    untouched = np.setdiff1d(np.arange(n_store), rows)
    other = store_hist[untouched].copy()
    dh = stab.DHGC(n)
    fn = stab._dhgc_rows
    for step in range(2 * nh + 3):
        err = rng.uniform(1e-7, 1e-2, n)
        for push in (False, True):                           # predictor (no push), then corrector
            a_store = np.empty(n)
            fn(err, store_hist.T, rows, dh.k, stab.DHGC_ALPHA_MIN, stab.DHGC_ALPHA_MAX, stab.DHGC_E_FLOOR, push,
               a_store)
            a_ref = dh.update(err) if push else dh.peek(err)
            assert np.array_equal(a_store, a_ref)
        assert np.array_equal(store_hist[rows].T, dh.hist)
    assert np.array_equal(store_hist[untouched], other)


# --------------------------------------------------------------------------- RS

@pytest.mark.parametrize("symmetric", [True, False])
@pytest.mark.parametrize("dim", [2, 3])
def test_rs_vanishes_for_rigid_translation_and_rotation(dim, symmetric):
    rng = np.random.default_rng(5)
    X = block(dim)
    ref = ref_of(X)
    R = rotation(rng, dim)
    x = X @ R.T + 0.3
    F = tlsph.deformation_gradient(x, ref)
    c0 = materials.c_K(E_Y, NU, RHO)
    xc = x - x.mean(axis=0)
    if dim == 2:
        v_rot = 50.0 * np.c_[-xc[:, 1], xc[:, 0]]
    else:
        v_rot = np.cross(np.array([10.0, -30.0, 20.0]), xc)
    v_tr = np.tile(rng.normal(size=dim) * 10, (len(X), 1))
    v_cmp = -5.0 * xc                                 # compression, same speed scale
    a_cmp = stab.rs_acceleration(x, v_cmp, F, ref, RHO, c0, symmetric)
    scale = np.abs(a_cmp).max()
    assert scale > 0
    for v in (v_tr, v_rot, v_rot + v_tr):
        a = stab.rs_acceleration(x, v, F, ref, RHO, c0, symmetric)
        assert np.abs(a).max() < 1e-11 * scale


def test_rs_acts_only_on_approaching_pairs_and_decelerates_them():
    X = block(2)
    ref = ref_of(X)
    F = tlsph.deformation_gradient(X, ref)
    c0 = materials.c_K(E_Y, NU, RHO)
    xc = X - X.mean(axis=0)
    a_exp = stab.rs_acceleration(X, 5.0 * xc, F, ref, RHO, c0)       # every pair separates
    assert np.all(a_exp == 0.0)
    a_cmp = stab.rs_acceleration(X, -5.0 * xc, F, ref, RHO, c0)      # every pair approaches
    inner = interior(X, layers=2 * H)
    boundary = ~interior(X, layers=DP)
    # interior: symmetric support, no net force; boundary: pushed back outwards
    assert np.abs(a_cmp[inner]).max() < 1e-9 * np.abs(a_cmp).max()
    assert np.all((a_cmp[boundary] * xc[boundary]).sum(axis=1) > 0)


@pytest.mark.parametrize("symmetric", [True, False])
@pytest.mark.parametrize("deformed", [False, True])
@pytest.mark.parametrize("dim", [2, 3])
def test_rs_never_adds_kinetic_energy(dim, deformed, symmetric):
    rng = np.random.default_rng(6 + dim)
    X = block(dim)
    ref = ref_of(X)
    x = X
    if deformed:
        x = X @ (rotation(rng, dim) @ (np.eye(dim) + 0.03 * rng.uniform(-1, 1, (dim, dim)))).T
        x = x + 0.01 * DP * rng.normal(size=X.shape)
    F = tlsph.deformation_gradient(x, ref)
    m = RHO * ref.V0
    c0 = materials.c_K(E_Y, NU, RHO)
    for _ in range(10):
        v = rng.normal(size=X.shape)
        a = stab.rs_acceleration(x, v, F, ref, RHO, c0, symmetric)
        dke = (m[:, None] * v * a).sum()                  # d(KE)/dt of the RS term alone
        assert dke < 0


def test_rs_symmetric_form_equals_literal_form_for_uniform_F():
    rng = np.random.default_rng(7)
    X = block(2)
    ref = ref_of(X)
    A = rotation(rng, 2) @ np.array([[1.1, 0.05], [0.0, 0.93]])
    x = X @ A.T
    F = tlsph.deformation_gradient(x, ref)
    v = rng.normal(size=X.shape)
    c0 = materials.c_K(E_Y, NU, RHO)
    a_s = stab.rs_acceleration(x, v, F, ref, RHO, c0, symmetric=True)
    a_l = stab.rs_acceleration(x, v, F, ref, RHO, c0, symmetric=False)
    np.testing.assert_allclose(a_s, a_l, rtol=0, atol=1e-11 * np.abs(a_l).max())
    # literal form, term by term: Pi_ij = beta (c0/rho_i) ((rho_i + rho_j)/2) u_ij.x_ij/|x_ij|,
    # P_ij = det(F_i) Pi_ij F_i^-T, Pi_i = sum_j P_ij grad0 W_ij V0_j, for one particle
    from parsph.sph import smoothing
    i = 40
    J = np.linalg.det(F[i])
    rho = RHO / np.linalg.det(F)
    acc = np.zeros(2)
    for j in ref.nbr[ref.start[i]:ref.start[i + 1]]:
        xij = x[i] - x[j]
        uij = v[i] - v[j]
        e_r = -xij / np.linalg.norm(xij)         # Riemann direction i -> j
        uL, uR = v[i] @ e_r, v[j] @ e_r
        beta = max(0.0, (uL - uR) / abs(uL - uR)) if uL != uR else 0.0
        Pi = beta * c0 / rho[i] * 0.5 * (rho[i] + rho[j]) * (uij @ xij) / np.linalg.norm(xij)
        Xij = X[i] - X[j]
        gW = smoothing.f(np.linalg.norm(Xij), H, ref.a_d) * Xij
        acc += J * Pi * np.linalg.inv(F[i]).T @ gW * ref.V0[j]
    np.testing.assert_allclose(a_l[i], acc, rtol=1e-12, atol=1e-12 * np.abs(acc).max())


# --------------------------------------------------------------------------- all together

@pytest.mark.parametrize("scheme", ["f1", "f2"])
@pytest.mark.parametrize("dim", [2, 3])
def test_linear_momentum_with_hourglass_control_and_rs(dim, scheme):
    rng = np.random.default_rng(8 + dim)
    X = block(dim)
    ref = ref_of(X, scheme=scheme)
    A = np.eye(dim) + 0.2 * rng.uniform(-1, 1, (dim, dim))
    x = X @ A.T + 0.05 * DP * rng.normal(size=X.shape)
    v = rng.normal(size=X.shape)
    rho0 = RHO * (1 + 0.2 * rng.uniform(size=len(X)))
    Ey = E_Y * (1 + 0.5 * rng.uniform(size=len(X)))
    a_el, F, _ = tlsph.elastic_acceleration(x, ref, LAM, MU, rho0)
    err = stab.hourglass_error(x, F, ref)
    dh = stab.DHGC(len(X))
    dh.update(err * rng.uniform(0.2, 5.0, len(X)))
    alpha = dh.update(err)                                  # varies per particle
    assert alpha.std() > 0
    m = (rho0 * ref.V0)[:, None]
    c0 = materials.c_K(E_Y, NU, RHO)
    a_hg = stab.hourglass_acceleration(x, F, ref, alpha, Ey, rho0)
    a_rs = stab.rs_acceleration(x, v, F, ref, rho0, c0)
    for a in (a_hg, a_rs, a_el + a_hg + a_rs):
        f = m * a
        assert np.abs(f).sum() > 0
        assert np.abs(f.sum(axis=0)).max() < 1e-12 * np.abs(f).sum()
    # the literal RS form does not conserve momentum where F varies: why it is not the default
    f_lit = m * stab.rs_acceleration(x, v, F, ref, rho0, c0, symmetric=False)
    assert np.abs(f_lit.sum(axis=0)).max() > 1e-6 * np.abs(f_lit).sum()


def test_short_rotating_square_run_is_stable_and_conservative():
    """Case-1 material, 10 x 10 particles, omega = 50 rad/s, 0.03 s of kick-drift-kick with the
    full model (F2nd + DHGC + RS): linear momentum at round-off, angular momentum and energy
    kept, hourglass error small."""
    L, n = 1.0, 10
    dp = L / n
    h = 2 * dp
    E, nu, rho = 17e6, 0.45, 1100.0
    lam, mu = materials.lame(E, nu)
    X = lattice([-L / 2, -L / 2], [L / 2, L / 2], dp)
    ref = tlsph.setup_reference(X, dp * dp, h, dp)
    m = rho * ref.V0
    x = X.copy()
    v = 50.0 * np.c_[-X[:, 1], X[:, 0]]
    cK = materials.c_K(E, nu, rho)
    dh = stab.DHGC(len(X))

    def accel(x, v, push):
        F = tlsph.deformation_gradient(x, ref)
        P, _ = materials.stress(F, lam, mu)
        a = tlsph.pk1_acceleration(tlsph.stress_moment(P, ref), ref, rho)
        err = stab.hourglass_error(x, F, ref)
        alpha = dh.update(err) if push else dh.peek(err)
        a += stab.hourglass_acceleration(x, F, ref, alpha, E, rho)
        a += stab.rs_acceleration(x, v, F, ref, rho, cK)
        return a, F, err

    def energy(x, v, F):
        return 0.5 * (m * (v ** 2).sum(1)).sum() + materials.strain_energy(F, ref.V0, lam, mu)

    H0 = (m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])).sum()
    a, F, _ = accel(x, v, True)
    E0 = energy(x, v, F)
    dt = tlsph.time_step(h, materials.c_p(E, nu, rho), v)
    t, emax = 0.0, 0.0
    while t < 0.03:
        vh = v + 0.5 * dt * a
        x = x + dt * vh
        a, F, err = accel(x, vh, True)
        v = vh + 0.5 * dt * a
        t += dt
        emax = max(emax, err.max())
    p = (m[:, None] * v).sum(0)
    Hn = (m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])).sum()
    assert np.abs(p).max() < 1e-10 * np.abs(m[:, None] * v).sum()
    assert abs(Hn - H0) / H0 < 5e-3
    En = energy(x, v, F)
    assert 0.97 * E0 < En < E0 * 1.001
    assert emax < 0.05
    # the square stretched under the centrifugal load
    assert np.sqrt((x ** 2).sum(1)).max() > np.sqrt((X ** 2).sum(1)).max()
