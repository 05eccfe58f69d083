"""The computed references in cases/reference (no data, so they can rot): the continuum values the
case headers compare against, and the linearised SPH plates, checked for the physics they rest on."""
import importlib.util
import math

import numpy as np

from conftest import CASES


def script(name):
    spec = importlib.util.spec_from_file_location(name, CASES / "reference" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _modal_period(md, dp, clamp):
    """The bending period of the linearised SPH cantilever, with the physics it rests on checked:
    K symmetric (variational), every eigenvalue positive, the mode found by the case's shape."""
    K = md.stiffness(dp, "f2nd", 0.0, clamp)
    assert np.abs(K - K.T).max() < 1e-6 * np.abs(K).max()  # variational with either clamp
    lam, vec = np.linalg.eigh(0.5 * (K + K.T))
    assert lam.min() > 0.0  # no zero-energy or unstable mode
    k, share = md.bending_mode(vec, md.bending_shape(dp, clamp))
    assert share[k] > 0.9
    return 2 * math.pi / math.sqrt(lam[k])


def test_cantilever_continuum_is_slightly_softer_than_the_thin_plate_and_converges():
    fe = script("cantilever_plane_strain_fe")
    k = 1.875 / fe.L
    thin = 2 * math.pi / math.sqrt(fe.E * fe.H ** 2 * k ** 4 / (12 * fe.RHO * (1 - fe.NU ** 2)))
    coarse, fine = fe.period(20, 2), fe.period(40, 4)
    assert thin < coarse < fine < 1.01 * thin  # shear and rotary inertia at H/L = 0.1: +0.1 .. +1 %
    assert fine - coarse < 0.01 * thin


def test_clamped_plate_continuum_deflects_more_than_the_thin_plate_formula():
    st = script("hydrostatic_plate_static")
    w = st.fe_deflection(20, 1)
    assert 1.01 < w / st.W_THIN < 1.05  # shear at L/h = 20 (+2.5 % measured at 40 x 2)


def test_linearised_sph_cantilever_is_variational_and_longer_than_the_continuum():
    md = script("cantilever_sph_modal")
    T = _modal_period(md, md.H / 5, "fill")
    assert md.T_CONTINUUM < T < 1.15 * md.T_CONTINUUM  # +7.7 % measured (the clamp)


def test_face_clamp_halves_the_cantilever_clamp_error_and_stays_variational():
    """clamp_nodes: face (u = 0 on nodes at x = 0) against the filled root, H/dp = 5. Measured:
    +7.70 % (fill) and +4.20 % (face) vs the plane-strain continuum."""
    md = script("cantilever_sph_modal")
    dp = md.H / 5
    fill, face = (_modal_period(md, dp, c) / md.T_CONTINUUM - 1 for c in ("fill", "face"))
    assert 0.0 < face < 0.65 * fill


def test_face_clamp_brings_the_clamped_plate_closer_to_the_continuum():
    """Case 4's plate, statically, H/dp = 4: thin plate -6.86e-5 m; continuum +2.8 %; measured SPH
    +26.4 % (fill) and +16.0 % (face). Both stay softer than the continuum (first order in dp)."""
    st = script("hydrostatic_plate_static")
    cont = st.fe_deflection(40, 2) / st.W_THIN
    fill, face = (st.sph_deflection(4, c) / st.W_THIN for c in ("fill", "face"))
    assert cont < face < fill
    assert face - cont < 0.7 * (fill - cont)


def test_free_plate_bending_converges_at_second_order():
    """The plate's bulk without a clamp (plate_free_free_modal.py): the first free-free bending
    frequency of the linearised SPH plate approaches the plane-strain continuum from below at second
    order in dp (measured -4.43 % at H/dp = 4, -1.05 % at 8: ratio 4.2), so the slower-converging
    part of the clamped plates' softness is the clamp's."""
    ff = script("plate_free_free_modal")
    w_fe = ff.fe_omega(20, 2)
    errs = []
    for hdp in (4, 8):
        w, share, _ = ff.sph_omega(hdp)
        assert share > 0.95  # the mode found is the bending one
        errs.append(w / w_fe - 1)
    assert errs[1] < 0 and errs[0] < errs[1]  # softer than the continuum, less so when refined
    assert errs[0] / errs[1] > 3.0  # second order gives 4, first order 2


def test_hourglass_control_stiffens_the_clamped_plate_but_not_past_the_continuum():
    """Case 4's plate, statically, face clamp, H/dp = 4 (hydrostatic_plate_static.py --alpha):
    measured +16.0 / +13.2 / +9.2 % against the thin plate at alpha = 0 / 1 / 5, continuum +2.45 %.
    DHGC applies alpha = 1 to a steady hourglass error, which is why its plate is the softer one."""
    st = script("hydrostatic_plate_static")
    cont = st.fe_deflection(40, 2) / st.W_THIN
    w0, w1, w5 = (st.sph_deflection(4, "face", al) / st.W_THIN for al in (0.0, 1.0, 5.0))
    assert w0 > w1 > w5 > cont
