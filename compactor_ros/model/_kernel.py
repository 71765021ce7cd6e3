"""Numba kernel of the plant: right-hand side, fixed-step classic RK4, one exchange, whole run.

Everything here is ``@njit(cache=True)`` on packed arrays built by :mod:`compactor_ros.model.plant`; the
layout is documented there (``_pack``). The state is ``y = [q (n), q̇ (n), δ_e (n_soil)]``: mechanical DOF
deviations from static equilibrium, their rates, and the elastic-layer compression of each drum-soil element
(total value, static value δ_e0). Forces are computed as totals (static preload + dynamic part) with explicit
gravity, so every unilateral contact is tested on its total force (model.md §1).
"""

from __future__ import annotations

import math

from numba import njit

from compactor_ros.model.seat import seat_force
from compactor_ros.model.soil import bekker_force, drum_soil
from compactor_ros.model.terrain import interp_track

# ---- layout of the packed scalar arrays (shared with plant.py) --------------------------------------------
# fp (float64)
FP_H = 0  # substep [s]
FP_V0 = 1  # forward speed [m/s]
FP_X0 = 2  # terrain grid origin [m]
FP_DX = 3  # terrain grid step [m]
FP_F0 = 4  # eccentric force amplitude m_e e ω² [N]
FP_OMEGA = 5  # excitation angular frequency [rad/s]
FP_DT_NS = 6  # exchange period [ns] (as float, exact integer)
FP_LEN = 8
# ip (int64)
IP_N = 0  # mechanical DOFs
IP_NE = 1  # elements
IP_SEAT = 2  # seat DOF index
IP_SUB = 3  # substeps per exchange
IP_RIG = 4  # 1: floor prescribed (seat rig)
IP_CSNNZ = 5  # nonzeros of the seat-base row
IP_NSOIL = 6  # soil states
IP_DT_NS = 7  # exchange period [ns]
IP_LEN = 8
# sp (float64): seat
(SP_KS, SP_CS, SP_NSS, SP_ALPHA, SP_B1, SP_B2, SP_B, SP_UEQ, SP_P0MG, SP_CLR, SP_SK, SP_SC, SP_MS,
 SP_G) = range(14)
SP_LEN = 14
# element kinds (geometry.KIND_*) and parameter columns
K_LIN, K_TYRE, K_SOIL, K_BEKKER = 0, 1, 2, 3
EP_LEN = 10
# stats (float64)
ST_STEPS = 0  # substeps counted
ST_DRUM_LOST = 1  # substeps with at least one drum-soil element out of contact
ST_WHEEL_LOST = 2  # substeps with a tyre or Bekker element unloaded
ST_STOP = 3  # substeps with an end-stop engaged
ST_STOP_HITS = 4  # number of end-stop engagements
ST_STOP_FLAG = 5  # internal: engaged at the previous substep
ST_MAX_E = 6  # max |e| [m]
ST_MIN_FG = 7  # min total drum-soil force of one element [N]
ST_LEN = 8
# meas (float64): t, seat_acc, floor_acc, e, ec, seat_vel, force, u
M_LEN = 8
# aux (float64): e, ec, seat force (gravity incl., u_c excl.)
AUX_LEN = 4


@njit(cache=True)
def rhs(t, y, u, fi, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
        cs_idx, cs_val, sp, fp, ip, tracks, floor, dy, qbuf, aux, stats, rec):
    """Time derivative of the state ``y`` at time ``t`` with the command ``u`` held (writes ``dy``).

    ``fi`` is the index of ``t`` on the floor-motion grid (seat rig), ``rec`` = 1 accumulates ``stats``.
    """
    n = ip[IP_N]
    ne = ip[IP_NE]
    sd = ip[IP_SEAT]
    x_path = fp[FP_V0] * t
    x0 = fp[FP_X0]
    dxg = fp[FP_DX]
    Q = qbuf  # generalized forces
    fe = fp[FP_F0] * math.sin(fp[FP_OMEGA] * t)  # F_e = m_e e ω² sin ωt (section 2.3, model.md §4)
    for i in range(n):
        Q[i] = grav[i] + exc[i] * fe
    drum_lost = 0
    wheel_lost = 0
    for j in range(ne):
        d = 0.0
        dd = 0.0
        for m in range(el_nnz[j]):
            c = el_idx[j, m]
            d += el_val[j, m] * y[c]
            dd += el_val[j, m] * y[n + c]
        kind = el_kind[j]
        p = el_par[j]
        if kind == K_LIN:
            # hydraulic mount (eqs 4-6) / isolator (eq 7): f = f0 + k d + c ḋ + c_h ḋ|ḋ|, tension positive
            f = p[3] + p[0] * d + p[1] * dd + p[2] * dd * abs(dd)
            gf = -f
        elif kind == K_TYRE:
            # tyre: compression force F_t = −(f0 + k d) − c ḋ, only while compressed and pushing (model.md §5)
            fs = -(p[2] + p[0] * d)
            if fs > 0.0:
                ft = fs - p[1] * dd
                if ft < 0.0:
                    ft = 0.0
            else:
                ft = 0.0
            if ft == 0.0:
                wheel_lost = 1
            gf = ft
        elif kind == K_SOIL:
            # drum soil (model.md §3): δ = s0 + q_d − z_point, series k_ps + Kelvin-Voigt layer
            qd = interp_track(tracks[int(p[4])], x0, dxg, x_path + p[5])
            s = el_soil[j]
            fg, dde = drum_soil(p[3] + qd - d, y[2 * n + s], p[0], p[1], p[2])
            dy[2 * n + s] = dde
            if fg == 0.0:
                drum_lost = 1
            if rec and fg < stats[ST_MIN_FG]:
                stats[ST_MIN_FG] = fg
            gf = fg
        else:
            # Bekker soil under a tread node (model.md §5): s = s0 + q_w − z_t, F_B ≥ 0
            qw = interp_track(tracks[int(p[6])], x0, dxg, x_path + p[7])
            fb = p[8] * bekker_force(p[5] + qw - d, p[0], p[1], p[2], p[3], p[4])
            if fb == 0.0:
                wheel_lost = 1
            gf = fb
        # generalized force of an upward force gf on the row's A point (and −gf on B)
        for m in range(el_nnz[j]):
            Q[el_idx[j, m]] += el_val[j, m] * gf
    # seat suspension (eq 18 sign-corrected, model.md §7): e = z_s − z_cs (deviation), m_s z̈_s = F − u_c
    zcs = 0.0
    vcs = 0.0
    for m in range(ip[IP_CSNNZ]):
        c = cs_idx[m]
        zcs += cs_val[m] * y[c]
        vcs += cs_val[m] * y[n + c]
    if ip[IP_RIG] == 1:
        zcs += floor[0, fi]
        vcs += floor[1, fi]
    e = y[sd] - zcs
    ec = y[n + sd] - vcs
    fseat = seat_force(e, ec, sp[SP_KS], sp[SP_CS], sp[SP_NSS] != 0.0, sp[SP_ALPHA], sp[SP_B1], sp[SP_B2],
                       sp[SP_B], sp[SP_UEQ], sp[SP_P0MG], sp[SP_CLR], sp[SP_SK], sp[SP_SC])
    aux[0] = e
    aux[1] = ec
    aux[2] = fseat
    Q[sd] = fseat - u  # seat gravity is inside fseat
    react = fseat + sp[SP_MS] * sp[SP_G] - u  # total upward suspension force on the seat
    for m in range(ip[IP_CSNNZ]):
        Q[cs_idx[m]] -= cs_val[m] * react
    if rec:
        stats[ST_STEPS] += 1.0
        stats[ST_DRUM_LOST] += drum_lost
        stats[ST_WHEEL_LOST] += wheel_lost
        ae = abs(e)
        if ae > stats[ST_MAX_E]:
            stats[ST_MAX_E] = ae
        if ae > sp[SP_CLR]:
            stats[ST_STOP] += 1.0
            if stats[ST_STOP_FLAG] == 0.0:
                stats[ST_STOP_HITS] += 1.0
            stats[ST_STOP_FLAG] = 1.0
        else:
            stats[ST_STOP_FLAG] = 0.0
    # accelerations: q̈ = M⁻¹ Q
    for i in range(n):
        s = 0.0
        for m in range(n):
            s += minv[i, m] * Q[m]
        dy[n + i] = s
    for i in range(n):
        dy[i] = y[n + i]


@njit(cache=True)
def exchange(k, u, y, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
             cs_idx, cs_val, sp, fp, ip, tracks, floor, work, aux, stats, meas):
    """Advance ``y`` from t_k to t_{k+1} (``ip[IP_SUB]`` RK4 substeps, ``u`` held) and measure at t_{k+1}.

    Returns 0, or 1 if the state became non-finite (NaN from an element law).
    """
    ns = ip[IP_SUB]
    h = fp[FP_H]
    dt_ns = ip[IP_DT_NS]
    t0 = (k * dt_ns) / 1e9
    ny = y.shape[0]
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    yt = work[4]
    for i in range(ns):
        t = t0 + i * h
        fi = 2 * (k * ns + i)
        rhs(t, y, u, fi, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
            cs_idx, cs_val, sp, fp, ip, tracks, floor, k1, work[6], aux, stats, 1)
        for m in range(ny):
            yt[m] = y[m] + 0.5 * h * k1[m]
        rhs(t + 0.5 * h, yt, u, fi + 1, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
            cs_idx, cs_val, sp, fp, ip, tracks, floor, k2, work[6], aux, stats, 0)
        for m in range(ny):
            yt[m] = y[m] + 0.5 * h * k2[m]
        rhs(t + 0.5 * h, yt, u, fi + 1, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
            cs_idx, cs_val, sp, fp, ip, tracks, floor, k3, work[6], aux, stats, 0)
        for m in range(ny):
            yt[m] = y[m] + h * k3[m]
        rhs(t + h, yt, u, fi + 2, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
            cs_idx, cs_val, sp, fp, ip, tracks, floor, k4, work[6], aux, stats, 0)
        for m in range(ny):
            y[m] = y[m] + (h / 6.0) * (k1[m] + 2.0 * k2[m] + 2.0 * k3[m] + k4[m])
    bad = 0
    for m in range(ny):
        if not math.isfinite(y[m]):
            bad = 1
    measure(k + 1, u, y, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
            cs_idx, cs_val, sp, fp, ip, tracks, floor, work, aux, stats, meas)
    if not math.isfinite(meas[1]):
        bad = 1
    return bad


@njit(cache=True)
def measure(k, u, y, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
            cs_idx, cs_val, sp, fp, ip, tracks, floor, work, aux, stats, meas):
    """Sensor values at t_k = k·dt with the command ``u`` (applied over the interval ending at t_k)."""
    n = ip[IP_N]
    sd = ip[IP_SEAT]
    t = (k * ip[IP_DT_NS]) / 1e9
    fi = 2 * k * ip[IP_SUB]
    dy = work[5]
    rhs(t, y, u, fi, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
        cs_idx, cs_val, sp, fp, ip, tracks, floor, dy, work[6], aux, stats, 0)
    afl = 0.0
    for m in range(ip[IP_CSNNZ]):
        afl += cs_val[m] * dy[n + cs_idx[m]]
    if ip[IP_RIG] == 1:
        afl += floor[2, fi]
    meas[0] = t
    meas[1] = dy[n + sd]  # z̈_s, gravity excluded (deviation coordinates)
    meas[2] = afl  # z̈_cs
    meas[3] = aux[0]  # e
    meas[4] = aux[1]  # ė
    meas[5] = y[n + sd]  # ż_s (absolute: the static state is at rest)
    meas[6] = aux[2] + sp[SP_MS] * sp[SP_G] - u  # total upward suspension force on the seat
    meas[7] = u


@njit(cache=True)
def run_open(k_start, k_end, n_warm, y, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
             cs_idx, cs_val, sp, fp, ip, tracks, floor, work, aux, stats, meas, out):
    """Whole-run loop without a controller (u = 0): exchanges k_start … k_end − 1.

    After exchange k the measurement at t_{k+1} goes to ``out[:, k + 1 − n_warm]`` when that index is inside
    ``out``. Returns −1, or the exchange index at which the state became non-finite.
    """
    n_rec = out.shape[1]
    for k in range(k_start, k_end):
        bad = exchange(k, 0.0, y, minv, grav, exc, el_kind, el_nnz, el_idx, el_val, el_par, el_soil,
                       cs_idx, cs_val, sp, fp, ip, tracks, floor, work, aux, stats, meas)
        if bad:
            return k
        r = k + 1 - n_warm
        if 0 <= r < n_rec:
            for m in range(M_LEN):
                out[m, r] = meas[m]
    return -1
