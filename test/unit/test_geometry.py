"""Vehicle assembly (docs/model.md): kinematics, symmetry, static loads, linear eigenfrequencies.

Independent truths: hand moment balances from Table 4, the point table of docs/model.md (geometry), and the
reference eigenfrequencies of docs/model.md (linear analysis), computed by hand independently of this code.
"""

from __future__ import annotations

import numpy as np
import pytest

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.model.geometry import (
    KIND_BEKKER,
    KIND_SOIL,
    KIND_TYRE,
    build_rig,
    build_vehicle,
    eigenfrequencies,
    linear_matrices,
    static_solve,
    support_loads,
)

G = 9.81


#: the reference eigenfrequencies (docs/model.md, linear analysis) assume Table 7's seat spring and damper
T7_PASSIVE = {"seat.passive.k_s": 5800.0, "seat.passive.c_s": 120.0, "soil.wheel.contact": "series"}


@pytest.fixture(scope="module")
def cfg():
    return load_config(overrides=T7_PASSIVE)


def _vm(cfg, model, **ov):
    c = cfg.with_overrides(ov) if ov else cfg
    return static_solve(build_vehicle(c, model))


def _freqs(vm, **kw):
    _, M, K, _ = linear_matrices(vm, **kw)
    return eigenfrequencies(M, K)[0]


@pytest.mark.parametrize("model", ["1d", "2d", "3d"])
def test_matrices_symmetric_and_mass_positive(cfg, model):
    vm = _vm(cfg, model)
    for wheels in ("tread", "series", "rigid"):
        _, M, K, C = linear_matrices(vm, wheels=wheels)
        assert np.allclose(M, M.T, rtol=0, atol=1e-9)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        # K, C are symmetric by construction (Σ k rowᵀ row); check the raw assembly, not a symmetrised copy
        Kraw = sum(el.k * np.outer(el.row, el.row) for el in vm.elements if el.kind not in (KIND_SOIL,
                                                                                              KIND_BEKKER))
        assert np.array_equal(Kraw, Kraw.T)
        assert np.all(np.linalg.eigvalsh(K) > 0)  # stable, no rigid-body mode
        assert np.all(np.linalg.eigvalsh(C) >= -1e-9)


def test_seat_base_kinematics_follow_the_coordinate_table(cfg):
    # docs/model.md (geometry): z_cs = z_c + l1 φ_c + b1 θ_c (seat at (−l1, +b1) on the cab); 2-D drops θ;
    # 1-D uses z_c
    g = cfg.vehicle.geometry
    vm3 = _vm(cfg, "3d")
    expect = np.zeros(vm3.n)
    expect[vm3.index("z_c")] = 1.0
    expect[vm3.index("phi_c")] = g.l1
    expect[vm3.index("theta_c")] = g.b1
    assert np.allclose(vm3.seat_base_row, expect)
    vm2 = _vm(cfg, "2d")
    assert vm2.seat_base_row[vm2.index("phi_c")] == pytest.approx(g.l1)
    vm1 = _vm(cfg, "1d")
    assert list(vm1.seat_base_row) == [0.0, 1.0, 0.0, 0.0]
    # mirrored seat (config item): signs flip
    vmm = _vm(cfg, "3d", **{"vehicle.geometry.seat_x_sign": 1, "vehicle.geometry.seat_y_sign": -1})
    assert vmm.seat_base_row[vmm.index("phi_c")] == pytest.approx(-g.l1)
    assert vmm.seat_base_row[vmm.index("theta_c")] == pytest.approx(-g.b1)


def test_front_frame_slaved_by_pitch_rigid_joint(cfg):
    # z_fb = z_rb − (l6 + l8) φ_rb: the drum isolator's frame end moves with J = [1, −2.26]
    g = cfg.vehicle.geometry
    vm = _vm(cfg, "2d")
    iso = vm.element("isolator").row
    assert iso[vm.index("z_rb")] == pytest.approx(1.0)
    assert iso[vm.index("phi_rb")] == pytest.approx(-(g.l6 + g.l8))
    assert iso[vm.index("z_d")] == pytest.approx(-1.0)


def _hand_loads(cfg):
    """Drum and per-wheel static loads by moments about the wheel axle (Table 4, docs/model.md)."""
    m = cfg.vehicle.mass
    g = cfg.vehicle.geometry
    L = g.l5 + g.l6 + g.l8
    x_cab = g.l3 + g.l4
    # x measured from the wheel axle: rear CG at l5, cab CG at l5 + x_cab, seat at l5 + x_cab − l1,
    # front frame + drum at L
    mom = (m.rear_frame * g.l5 + m.cab * (g.l5 + x_cab) + cfg.seat.mass * (g.l5 + x_cab - g.l1)
           + (m.front_frame + m.drum) * L)
    total = (m.rear_frame + m.cab + cfg.seat.mass + m.front_frame + m.drum) * G
    drum = mom * G / L
    return total, drum, (total - drum) / 2


def test_static_loads_2d_match_moment_balance_and_spec(cfg):
    vm = _vm(cfg, "2d")
    loads = support_loads(vm)
    total, drum, _ = _hand_loads(cfg)
    assert total == pytest.approx(124.0e3, abs=50)  # docs/model.md (static equilibrium): 124.0 kN
    assert loads["soil"] + loads["tyre"] == pytest.approx(total, rel=1e-12)
    assert loads["soil"] == pytest.approx(drum, rel=1e-10)
    assert loads["soil"] == pytest.approx(83.9e3, abs=50)  # docs/model.md (static equilibrium)
    assert loads["tyre"] / 2 == pytest.approx(20.0e3, abs=50)
    # the Bekker soil also carries the tread mass (2 tread nodes lumped)
    assert loads["bekker"] == pytest.approx(loads["tyre"] + 2 * cfg.vehicle.tyre.tread_mass * G, rel=1e-12)
    # static mount deflections (docs/model.md, static equilibrium): 4.1 mm stiff, 8.5 mm soft
    assert loads["mount_stiff"] / vm.element("mount_stiff").k == pytest.approx(4.1e-3, abs=0.05e-3)
    assert loads["mount_soft"] / vm.element("mount_soft").k == pytest.approx(8.5e-3, abs=0.05e-3)


def test_static_loads_1d_and_3d(cfg):
    total, drum, wheel = _hand_loads(cfg)
    assert support_loads(_vm(cfg, "1d"))["soil"] == pytest.approx(total, rel=1e-12)  # whole weight on drum
    vm = _vm(cfg, "3d")
    ld = support_loads(vm)
    assert ld["soil1"] + ld["soil2"] == pytest.approx(drum, rel=1e-10)
    assert ld["tyre1"] + ld["tyre2"] == pytest.approx(2 * wheel, rel=1e-10)
    # lateral balance: Σ y F = weight moment of the laterally offset seat (cab CG on the centre line)
    g = cfg.vehicle.geometry
    my = (-g.b4 * (ld["soil1"] + ld["tyre1"]) + g.b5 * (ld["soil2"] + ld["tyre2"]))
    assert my == pytest.approx(cfg.seat.mass * G * g.b1, rel=1e-9)
    # four mounts carry cab + seat
    cab_seat = (cfg.vehicle.mass.cab + cfg.seat.mass) * G
    assert sum(ld[f"mount{i}"] for i in range(1, 5)) == pytest.approx(cab_seat)
    for el in vm.elements:  # the static solve leaves every support in compression with its sinkage
        if el.kind in (KIND_SOIL, KIND_BEKKER, KIND_TYRE):
            assert el.params["W"] > 0
        if el.kind == KIND_BEKKER:
            assert 0.09 < el.params["s0"] < 0.12  # docs/model.md (wheel-ground): 0.106 m at 20.0 kN, n = 0.7


def test_unloaded_support_is_a_config_error(cfg):
    # a weight moment that puts the CG far ahead of the drum would lift the wheels: reject, naming the key
    vm = build_vehicle(cfg, "2d")
    vm.gravity[vm.index("phi_rb")] = 1e7
    with pytest.raises(ConfigError, match=r"vehicle\.geometry"):
        static_solve(vm)


# ---- reference eigenfrequencies, docs/model.md (linear analysis) ---------------------------------
def test_eigen_1d_matches_spec(cfg):
    assert _freqs(_vm(cfg, "1d")) == pytest.approx([1.31, 2.60, 7.82, 9.74], abs=0.006)
    single = {"vehicle.drum_isolator.lumping_1d": "single"}
    assert _freqs(_vm(cfg, "1d", **single)) == pytest.approx([1.31, 2.35, 7.13, 8.38], abs=0.006)
    # soil k_ps or k_es instead of k_L: the vehicle mode moves to 3.02 / 3.65 (Σk_d), 2.62 / 2.96 (single)
    assert _freqs(_vm(cfg, "1d"), soil="kps")[1] == pytest.approx(3.02, abs=0.006)
    assert _freqs(_vm(cfg, "1d"), soil="kes")[1] == pytest.approx(3.65, abs=0.006)
    assert _freqs(_vm(cfg, "1d", **single), soil="kps")[1] == pytest.approx(2.62, abs=0.006)
    assert _freqs(_vm(cfg, "1d", **single), soil="kes")[1] == pytest.approx(2.96, abs=0.006)


def test_eigen_2d_matches_spec(cfg):
    vm = _vm(cfg, "2d")
    assert _freqs(vm, wheels="rigid") == pytest.approx([1.30, 2.04, 2.71, 3.60, 8.06, 10.96], abs=0.006)
    assert _freqs(vm, wheels="series") == pytest.approx([1.27, 1.54, 2.09, 3.55, 8.02, 10.96], abs=0.006)
    f15 = _freqs(_vm(cfg, "2d", **{"seat.passive.k_s": 15000.0}), wheels="series")
    assert f15[:4] == pytest.approx([1.47, 1.98, 2.26, 3.55], abs=0.006)
    vm800 = _vm(cfg, "2d")
    i = vm800.index("phi_c")
    vm800.M[i, i] += 800.0 - cfg.vehicle.inertia.cab_pitch  # I_cy = 800 (outside the config range)
    assert _freqs(vm800, wheels="rigid")[:3] == pytest.approx([1.29, 1.63, 2.71], abs=0.006)


def test_eigen_cab_alone_and_nss_seat(cfg):
    vm = _vm(cfg, "2d")
    idx = [vm.index("z_c"), vm.index("phi_c")]
    K = sum(el.k * np.outer(el.row[idx], el.row[idx]) for el in vm.elements if el.name.startswith("mount"))
    M = np.diag([cfg.vehicle.mass.cab, cfg.vehicle.inertia.cab_pitch])
    assert eigenfrequencies(M, K)[0] == pytest.approx([2.04, 7.66], abs=0.006)
    from compactor_ros.model.seat import seat_params

    sp = seat_params(cfg, "nss")
    rig = build_rig(cfg, seat_k=sp.k_tan)
    assert _freqs(rig)[0] == pytest.approx(0.24, abs=0.006)


def test_3d_symmetric_contains_the_2d_modes(cfg):
    # with a symmetric cab (b2 = b3) and the seat on the centre line, the 3-D vertical/pitch modes are the 2-D
    # modes exactly (the 2-D lumping sums each pair), the rest are roll modes
    sym = {"vehicle.geometry.b1": 0.0, "vehicle.geometry.b3": cfg.vehicle.geometry.b2}
    f2 = _freqs(_vm(cfg, "2d", **sym))
    f3 = _freqs(_vm(cfg, "3d", **sym))
    for f in f2:
        assert np.min(np.abs(f3 - f)) < 1e-9 * f


def test_penalty_articulation_reproduces_the_constraint(cfg):
    pen = {"vehicle.articulation.mode": "penalty"}
    for model in ("2d", "3d"):
        fc = _freqs(_vm(cfg, model), wheels="rigid")
        fp = _freqs(_vm(cfg, model, **pen), wheels="rigid")
        assert fp[-1] > 100.0  # joint mode far above the 35 Hz excitation (docs/model.md)
        assert fp[:-1] == pytest.approx(fc, rel=2e-3)
        lc, lp = support_loads(_vm(cfg, model)), support_loads(_vm(cfg, model, **pen))
        for k, v in lc.items():
            assert lp[k] == pytest.approx(v, rel=1e-9, abs=1e-6)


# ---- wheel-ground readings (soil.wheel.contact, docs/model.md wheel-ground) ------------------------------
def _hand_bekker(n, k_c, k_phi, b, D):
    """C of F_B = C s^((2n+1)/2) (Bekker 1969; Wong 2001 ch. 2), written out here."""
    return (3.0 - n) / 3.0 * (k_c + b * k_phi) * D**0.5


def _bisect(f, lo, hi):
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def _hand_ground_stiffness(c, vm, contact):
    """The wheel pair's ground stiffness by hand: series = 2k_w ‖ 2k_B (massless tread node), rigid = 2k_w,
    parallel = 2k_w + 2k_B at the common static compression s0 of k_w s0 + F_B(s0) = W/2 per wheel."""
    ty, sw = c.vehicle.tyre, c.soil.wheel
    C = _hand_bekker(sw.n, sw.k_c, sw.k_phi, ty.width, ty.diameter)
    m = (2 * sw.n + 1) / 2
    W = support_loads(vm)["bekker" if contact == "series" else "wheel"] / 2  # per wheel (+ tread weight)
    if contact == "series":
        kb = m * C * ((W / C) ** (1 / m)) ** (m - 1)
        return 2 * ty.k * 2 * kb / (2 * ty.k + 2 * kb)
    if contact == "rigid":
        return 2 * ty.k
    s0 = _bisect(lambda s: ty.k * s + C * s**m - W, 0.0, W / ty.k)
    return 2 * ty.k + 2 * m * C * s0 ** (m - 1)


@pytest.mark.parametrize("contact", ["series", "rigid", "parallel"])
def test_wheel_ground_stiffness_matches_hand_formula(cfg, contact):
    # 2-D: the wheel pair adds k_g r rᵀ to K (r: the axle point's kinematic row); k_g by hand:
    # series = 2k_w ‖ 2k_B (massless tread node), rigid = 2k_w, parallel = 2k_w + 2k_B at the common
    # static compression s0 of k_w s0 + F_B(s0) = W/2 per wheel
    c = cfg.with_overrides({"soil.wheel.contact": contact})
    vm = _vm(c, "2d")
    k_g = _hand_ground_stiffness(c, vm, contact)
    g = c.vehicle.geometry
    dofs, _, K, _ = linear_matrices(vm, wheels="series")
    r = np.zeros(len(dofs))
    r[dofs.index("z_rb")], r[dofs.index("phi_rb")] = 1.0, g.l5  # axle at x = −l5: z − x φ
    # everything but the wheels, assembled here: Σ k rowᵀrow (soil at k_L) + the seat spring
    K_no = np.zeros((vm.n, vm.n))
    for el in vm.elements:
        if el.kind in (KIND_TYRE, KIND_BEKKER) or el.name.startswith("wheel"):
            continue
        p = el.params
        k = p["k_ps"] * p["k_es"] / (p["k_ps"] + p["k_es"]) if el.kind == KIND_SOIL else el.k
        K_no += k * np.outer(el.row, el.row)
    sr = -vm.seat_base_row.copy()
    sr[vm.seat_dof] += 1.0
    K_no += vm.seat_k_lin * np.outer(sr, sr)
    keep = [vm.dofs.index(d) for d in dofs]
    np.testing.assert_allclose(K - K_no[np.ix_(keep, keep)], k_g * np.outer(r, r), rtol=1e-9, atol=1e-3)


def _rear_bounce(vm):
    """Frequency [Hz] of the mode with the largest share of rear-frame bounce kinetic energy."""
    dofs, M, K, _ = linear_matrices(vm, wheels="series")
    f, phi = eigenfrequencies(M, K)
    i = dofs.index("z_rb")
    share = (phi[i, :] ** 2 * M[i, i]) / np.einsum("ij,ik,kj->j", phi, M, phi)
    return float(f[np.argmax(share)])


def test_rear_bounce_rises_from_series_to_rigid_to_parallel(cfg):
    # series puts the soft Bekker soil under the tyre, rigid removes it, parallel adds it: the rear bounce
    # must order series < rigid < parallel in 2-D and 3-D alike
    for model in ("2d", "3d"):
        f = [_rear_bounce(_vm(cfg, model, **{"soil.wheel.contact": c})) for c in ("series", "rigid",
                                                                               "parallel")]
        assert f[0] < f[1] < f[2], (model, f)


@pytest.mark.parametrize("contact", ["series", "rigid", "parallel"])
def test_rigid_vehicle_bounce_and_pitch_match_the_hand_2dof_formula(cfg, contact):
    # With the cab mounts, isolators and seat made 1e4× stiffer the 2-D vehicle moves as one rigid body on
    # two supports: the drum soil (k1 = k_L at x1 = l6 + l8) and the wheel pair (k2 at x2 = −l5, the
    # reading's ground stiffness). Its two lowest modes are the textbook bounce-pitch pair of a rigid body on
    # two springs, ω² = ½[(A + C) ∓ √((A − C)² + 4B²)], A = (k1 + k2)/m, C = (k1 a1² + k2 a2²)/I,
    # B = (k1 a1 + k2 a2)/√(m I), a_i = x_i − x_cg, all written out here from the config numbers
    c = cfg.with_overrides({"soil.wheel.contact": contact})
    vm = _vm(c, "2d")
    for el in vm.elements:
        if el.name.startswith(("mount", "isolator")):
            el.k *= 1e4
    vm.seat_k_lin *= 1e4
    v, g, ty, sd = c.vehicle, c.vehicle.geometry, c.vehicle.tyre, c.soil.drum
    x_front, x_cab = g.l6 + g.l8, g.l3 + g.l4
    bodies = [(c.seat.mass, x_cab - g.l1), (v.mass.cab, x_cab), (v.mass.rear_frame, 0.0),
              (v.mass.front_frame, x_front), (v.mass.drum, x_front)]
    if contact == "series":
        bodies.append((2 * ty.tread_mass, -g.l5))  # massless in the condensed analysis below
    m = sum(b[0] for b in bodies[:5])
    x_cg = sum(b[0] * b[1] for b in bodies[:5]) / m
    inertia = sum(b[0] * (b[1] - x_cg) ** 2 for b in bodies[:5]) + v.inertia.cab_pitch + v.inertia.rear_pitch
    inertia += v.inertia.front_pitch
    k1 = sd.k_ps * sd.k_es / (sd.k_ps + sd.k_es)
    k2 = _hand_ground_stiffness(c, vm, contact)
    a1, a2 = x_front - x_cg, -g.l5 - x_cg
    A, Cc = (k1 + k2) / m, (k1 * a1**2 + k2 * a2**2) / inertia
    B = (k1 * a1 + k2 * a2) / np.sqrt(m * inertia)
    w2 = 0.5 * ((A + Cc) + np.array([-1.0, 1.0]) * np.sqrt((A - Cc) ** 2 + 4 * B**2))
    f_hand = np.sqrt(w2) / (2 * np.pi)
    _, M, K, _ = linear_matrices(vm, wheels="series")
    f = eigenfrequencies(M, K)[0]
    assert f[:2] == pytest.approx(f_hand, rel=2e-3), (contact, f[:2], f_hand)
