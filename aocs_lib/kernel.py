"""The compiled, batched RK4 kernel (numba).  The only module written for speed.

Physics: exactly :func:`aocs_lib.simulate.rhs_reference` (plain NumPy), which
``tests/test_kernel.py`` checks this kernel against, term by term.

Layout
------
* ``shared`` (K, 28): one row per half-step ``t_k = k h/2`` with every
  per-scenario quantity the right-hand side reads, so a step reads three
  consecutive rows (sequential access):
  ``r(0:3) v_rel(3:6) B_truth(6:9) B_measured(9:12) A_RI(12:21, row-major)
  w_R(21:24) w_R'(24:27) rho(27)``.
* ``mpar`` (21, M): member parameters, members contiguous:
  ``J~ (0:9) J~^-1 (9:18) drho (18) k_omega (19) k_d (20)``.
* ``const`` (13 + 7 F,): ``J (0:9) eps (9) v/V (10) m_max (11) F (12)`` then per
  face ``n(3) area(1) r_c(3)``.
* Members are integrated in blocks of ``LANES``; inside a block every loop
  runs over the lanes with branch-free bodies, so LLVM can vectorise across
  members.  Blocks run in parallel (``prange``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["LANES", "N_CONST_HEAD", "N_MPAR", "N_SHARED", "integrate", "rhs_block"]

LANES = 8
N_SHARED = 28
N_MPAR = 21
N_CONST_HEAD = 13
N_WORK = 31
MU = 3.986004418e14
DIVERGED_RATE = 1.0  # [rad/s]

FLAG_GRAV, FLAG_AERO, FLAG_DIST, FLAG_RES, FLAG_IDEAL, FLAG_CLIP, FLAG_NONE = (
    1,
    2,
    4,
    8,
    16,
    32,
    64,
)

_FM = {"contract", "nsz", "arcp"}  # no nnan/ninf: NaN detection must keep working


@nb.njit(cache=True, fastmath=_FM, error_model="numpy")
def rhs_block(S, k, const, flags, P, m0, UD, MRES, Q, W, DQ, DW, TQ, WK):
    """Right-hand side for the lanes of one block at half-step ``k``.

    Writes ``DQ`` (4, L), ``DW`` (3, L) and the torques ``TQ`` (9, L):
    wanted control torque, produced torque, body rate relative to R.
    """
    L = Q.shape[1]
    rx, ry, rz = S[k, 0], S[k, 1], S[k, 2]
    vx, vy, vz = S[k, 3], S[k, 4], S[k, 5]
    btx, bty, btz = S[k, 6], S[k, 7], S[k, 8]
    bmx, bmy, bmz = S[k, 9], S[k, 10], S[k, 11]
    R00, R01, R02 = S[k, 12], S[k, 13], S[k, 14]
    R10, R11, R12 = S[k, 15], S[k, 16], S[k, 17]
    R20, R21, R22 = S[k, 18], S[k, 19], S[k, 20]
    wr0, wr1, wr2 = S[k, 21], S[k, 22], S[k, 23]
    dr0, dr1, dr2 = S[k, 24], S[k, 25], S[k, 26]
    rho = S[k, 27]
    r2 = rx * rx + ry * ry + rz * rz
    cgg = 3.0 * MU / (r2 * r2 * math.sqrt(r2)) if flags & FLAG_GRAV else 0.0
    Jn00, Jn01, Jn02 = const[0], const[1], const[2]
    Jn10, Jn11, Jn12 = const[3], const[4], const[5]
    Jn20, Jn21, Jn22 = const[6], const[7], const[8]
    # ---- pass 1: kinematics, body vectors, errors, gravity gradient
    for l in range(L):
        q0, q1, q2, q3 = Q[0, l], Q[1, l], Q[2, l], Q[3, l]
        a00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        a01 = 2.0 * (q1 * q2 + q0 * q3)
        a02 = 2.0 * (q1 * q3 - q0 * q2)
        a10 = 2.0 * (q1 * q2 - q0 * q3)
        a11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
        a12 = 2.0 * (q2 * q3 + q0 * q1)
        a20 = 2.0 * (q1 * q3 + q0 * q2)
        a21 = 2.0 * (q2 * q3 - q0 * q1)
        a22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        rb0 = a00 * rx + a01 * ry + a02 * rz
        rb1 = a10 * rx + a11 * ry + a12 * rz
        rb2 = a20 * rx + a21 * ry + a22 * rz
        WK[0, l] = a00 * btx + a01 * bty + a02 * btz
        WK[1, l] = a10 * btx + a11 * bty + a12 * btz
        WK[2, l] = a20 * btx + a21 * bty + a22 * btz
        WK[3, l] = a00 * bmx + a01 * bmy + a02 * bmz
        WK[4, l] = a10 * bmx + a11 * bmy + a12 * bmz
        WK[5, l] = a20 * bmx + a21 * bmy + a22 * bmz
        vb0 = a00 * vx + a01 * vy + a02 * vz
        vb1 = a10 * vx + a11 * vy + a12 * vz
        vb2 = a20 * vx + a21 * vy + a22 * vz
        V2 = vb0 * vb0 + vb1 * vb1 + vb2 * vb2
        iV = 1.0 / math.sqrt(V2)
        WK[6, l] = vb0 * iV
        WK[7, l] = vb1 * iV
        WK[8, l] = vb2 * iV
        WK[9, l] = V2
        # D = A_BR = A_BI A_RI^T
        d00 = a00 * R00 + a01 * R01 + a02 * R02
        d01 = a00 * R10 + a01 * R11 + a02 * R12
        d02 = a00 * R20 + a01 * R21 + a02 * R22
        d10 = a10 * R00 + a11 * R01 + a12 * R02
        d11 = a10 * R10 + a11 * R11 + a12 * R12
        d12 = a10 * R20 + a11 * R21 + a12 * R22
        d20 = a20 * R00 + a21 * R01 + a22 * R02
        d21 = a20 * R10 + a21 * R11 + a22 * R12
        d22 = a20 * R20 + a21 * R21 + a22 * R22
        Dw0 = d00 * wr0 + d01 * wr1 + d02 * wr2
        Dw1 = d10 * wr0 + d11 * wr1 + d12 * wr2
        Dw2 = d20 * wr0 + d21 * wr1 + d22 * wr2
        WK[10, l] = W[0, l] - Dw0
        WK[11, l] = W[1, l] - Dw1
        WK[12, l] = W[2, l] - Dw2
        WK[13, l] = Dw0
        WK[14, l] = Dw1
        WK[15, l] = Dw2
        WK[16, l] = d00 * dr0 + d01 * dr1 + d02 * dr2
        WK[17, l] = d10 * dr0 + d11 * dr1 + d12 * dr2
        WK[18, l] = d20 * dr0 + d21 * dr1 + d22 * dr2
        WK[19, l] = d12 - d21
        WK[20, l] = d20 - d02
        WK[21, l] = d01 - d10
        m = m0 + l
        j0 = P[0, m] * rb0 + P[1, m] * rb1 + P[2, m] * rb2
        j1 = P[3, m] * rb0 + P[4, m] * rb1 + P[5, m] * rb2
        j2 = P[6, m] * rb0 + P[7, m] * rb1 + P[8, m] * rb2
        WK[22, l] = cgg * (rb1 * j2 - rb2 * j1)
        WK[23, l] = cgg * (rb2 * j0 - rb0 * j2)
        WK[24, l] = cgg * (rb0 * j1 - rb1 * j0)
        j0 = Jn00 * rb0 + Jn01 * rb1 + Jn02 * rb2
        j1 = Jn10 * rb0 + Jn11 * rb1 + Jn12 * rb2
        j2 = Jn20 * rb0 + Jn21 * rb1 + Jn22 * rb2
        WK[25, l] = cgg * (rb1 * j2 - rb2 * j1)
        WK[26, l] = cgg * (rb2 * j0 - rb0 * j2)
        WK[27, l] = cgg * (rb0 * j1 - rb1 * j0)
        WK[28, l] = 0.0
        WK[29, l] = 0.0
        WK[30, l] = 0.0
    # ---- pass 2: aerodynamics at nominal density, face by face (branch-free)
    if flags & FLAG_AERO:
        eps, vratio = const[9], const[10]
        nf = int(const[12])
        for f in range(nf):
            base = N_CONST_HEAD + 7 * f
            n0, n1, n2 = const[base], const[base + 1], const[base + 2]
            area = const[base + 3]
            c0, c1, c2 = const[base + 4], const[base + 5], const[base + 6]
            for l in range(L):
                u0, u1, u2 = WK[6, l], WK[7, l], WK[8, l]
                en = max(u0 * n0 + u1 * n1 + u2 * n2, 0.0)
                cf = -rho * WK[9, l] * area * en
                cn = 2.0 * eps * en + (1.0 - eps) * vratio
                F0 = cf * ((1.0 - eps) * u0 + cn * n0)
                F1 = cf * ((1.0 - eps) * u1 + cn * n1)
                F2 = cf * ((1.0 - eps) * u2 + cn * n2)
                WK[28, l] += c1 * F2 - c2 * F1
                WK[29, l] += c2 * F0 - c0 * F2
                WK[30, l] += c0 * F1 - c1 * F0
    # ---- pass 3: tracking law, actuator, truth dynamics, kinematics
    mmax = const[11]
    ideal = (flags & FLAG_IDEAL) != 0
    passive = (flags & FLAG_NONE) != 0
    clip = (flags & FLAG_CLIP) != 0
    res = 1.0 if flags & FLAG_RES else 0.0
    dist = 1.0 if flags & FLAG_DIST else 0.0
    for l in range(L):
        m = m0 + l
        w0, w1, w2 = W[0, l], W[1, l], W[2, l]
        e0, e1, e2 = WK[10, l], WK[11, l], WK[12, l]
        Dw0, Dw1, Dw2 = WK[13, l], WK[14, l], WK[15, l]
        ma0, ma1, ma2 = WK[28, l], WK[29, l], WK[30, l]
        kw, kd = P[19, m], P[20, m]
        Jw0 = Jn00 * w0 + Jn01 * w1 + Jn02 * w2
        Jw1 = Jn10 * w0 + Jn11 * w1 + Jn12 * w2
        Jw2 = Jn20 * w0 + Jn21 * w1 + Jn22 * w2
        x0 = e1 * Dw2 - e2 * Dw1 - WK[16, l]  # (w_rel x D w_R) - D w_R'
        x1 = e2 * Dw0 - e0 * Dw2 - WK[17, l]
        x2 = e0 * Dw1 - e1 * Dw0 - WK[18, l]
        mc0 = (
            -kw * e0
            - kd * WK[19, l]
            + (w1 * Jw2 - w2 * Jw1)
            - (Jn00 * x0 + Jn01 * x1 + Jn02 * x2)
            - WK[25, l]
            - ma0
        )
        mc1 = (
            -kw * e1
            - kd * WK[20, l]
            + (w2 * Jw0 - w0 * Jw2)
            - (Jn10 * x0 + Jn11 * x1 + Jn12 * x2)
            - WK[26, l]
            - ma1
        )
        mc2 = (
            -kw * e2
            - kd * WK[21, l]
            + (w0 * Jw1 - w1 * Jw0)
            - (Jn20 * x0 + Jn21 * x1 + Jn22 * x2)
            - WK[27, l]
            - ma2
        )
        Bb0, Bb1, Bb2 = WK[0, l], WK[1, l], WK[2, l]
        Bm0, Bm1, Bm2 = WK[3, l], WK[4, l], WK[5, l]
        ibb = 1.0 / (Bm0 * Bm0 + Bm1 * Bm1 + Bm2 * Bm2)
        m_0 = (Bm1 * mc2 - Bm2 * mc1) * ibb
        m_1 = (Bm2 * mc0 - Bm0 * mc2) * ibb
        m_2 = (Bm0 * mc1 - Bm1 * mc0) * ibb
        if clip:
            m_0 = min(max(m_0, -mmax), mmax)
            m_1 = min(max(m_1, -mmax), mmax)
            m_2 = min(max(m_2, -mmax), mmax)
        else:
            peak = max(abs(m_0), max(abs(m_1), abs(m_2)))
            sc = min(1.0, mmax / peak) if peak > 0.0 else 1.0
            m_0 *= sc
            m_1 *= sc
            m_2 *= sc
        if passive:
            mu0 = mu1 = mu2 = 0.0
        elif ideal:
            mu0, mu1, mu2 = mc0, mc1, mc2
        else:
            mu0 = m_1 * Bb2 - m_2 * Bb1
            mu1 = m_2 * Bb0 - m_0 * Bb2
            mu2 = m_0 * Bb1 - m_1 * Bb0
        gg0, gg1, gg2 = WK[22, l], WK[23, l], WK[24, l]
        drho = P[18, m]
        gmag = dist * math.sqrt(gg0 * gg0 + gg1 * gg1 + gg2 * gg2)
        r0, r1, r2_ = res * MRES[0, l], res * MRES[1, l], res * MRES[2, l]
        tq0 = mu0 + gg0 + drho * ma0 + (r1 * Bb2 - r2_ * Bb1) + UD[0, l] * gmag
        tq1 = mu1 + gg1 + drho * ma1 + (r2_ * Bb0 - r0 * Bb2) + UD[1, l] * gmag
        tq2 = mu2 + gg2 + drho * ma2 + (r0 * Bb1 - r1 * Bb0) + UD[2, l] * gmag
        Tw0 = P[0, m] * w0 + P[1, m] * w1 + P[2, m] * w2
        Tw1 = P[3, m] * w0 + P[4, m] * w1 + P[5, m] * w2
        Tw2 = P[6, m] * w0 + P[7, m] * w1 + P[8, m] * w2
        h0 = tq0 - (w1 * Tw2 - w2 * Tw1)
        h1 = tq1 - (w2 * Tw0 - w0 * Tw2)
        h2 = tq2 - (w0 * Tw1 - w1 * Tw0)
        DW[0, l] = P[9, m] * h0 + P[10, m] * h1 + P[11, m] * h2
        DW[1, l] = P[12, m] * h0 + P[13, m] * h1 + P[14, m] * h2
        DW[2, l] = P[15, m] * h0 + P[16, m] * h1 + P[17, m] * h2
        q0, q1, q2, q3 = Q[0, l], Q[1, l], Q[2, l], Q[3, l]
        DQ[0, l] = -0.5 * (q1 * w0 + q2 * w1 + q3 * w2)
        DQ[1, l] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1)
        DQ[2, l] = 0.5 * (q0 * w1 + q3 * w0 - q1 * w2)
        DQ[3, l] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0)
        TQ[0, l], TQ[1, l], TQ[2, l] = mc0, mc1, mc2
        TQ[3, l], TQ[4, l], TQ[5, l] = mu0, mu1, mu2
        TQ[6, l], TQ[7, l], TQ[8, l] = e0, e1, e2


@nb.njit(cache=True, fastmath=_FM, error_model="numpy")
def _angles_231(Q, l, S, k):
    """2-3-1 angles of D = A(q) A_RI^T (B relative to R) for lane l."""
    q0, q1, q2, q3 = Q[0, l], Q[1, l], Q[2, l], Q[3, l]
    a00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    a01 = 2.0 * (q1 * q2 + q0 * q3)
    a02 = 2.0 * (q1 * q3 - q0 * q2)
    a10 = 2.0 * (q1 * q2 - q0 * q3)
    a11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    a12 = 2.0 * (q2 * q3 + q0 * q1)
    a20 = 2.0 * (q1 * q3 + q0 * q2)
    a21 = 2.0 * (q2 * q3 - q0 * q1)
    a22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    d00 = a00 * S[k, 12] + a01 * S[k, 13] + a02 * S[k, 14]
    d01 = a00 * S[k, 15] + a01 * S[k, 16] + a02 * S[k, 17]
    d02 = a00 * S[k, 18] + a01 * S[k, 19] + a02 * S[k, 20]
    d11 = a10 * S[k, 15] + a11 * S[k, 16] + a12 * S[k, 17]
    d21 = a20 * S[k, 15] + a21 * S[k, 16] + a22 * S[k, 17]
    beta = math.asin(min(1.0, max(-1.0, d01)))
    alpha = math.atan2(-d02, d00)
    gamma = math.atan2(-d21, d11)
    return alpha, beta, gamma


@nb.njit(parallel=True, cache=True, fastmath=_FM, error_model="numpy")
def integrate(
    h,
    n_steps,
    settle_step,
    dec,
    hold,
    S,
    const,
    flags,
    P,
    q_init,
    w_init,
    noise_index,
    dist_u,
    m_res,
    out_max,
    out_status,
    out_q,
    out_w,
    out_ts,
):
    """Fixed-step RK4 of every member; members in blocks of LANES, blocks in parallel.

    ``P``, ``q_init`` etc. must hold a multiple of LANES members (pad the tail).
    Outputs: per-axis max |angle| after ``settle_step`` [rad] (up to divergence),
    status (1: |omega_i| > DIVERGED_RATE or non-finite), final q and omega, and
    the decimated time series (angles, wanted torque, produced torque, w_rel).
    """
    M = P.shape[1]
    L = LANES
    n_blocks = M // L
    n_out = out_ts.shape[1]
    n_hold = dist_u.shape[1]
    for b in nb.prange(n_blocks):
        m0 = b * L
        Q = np.empty((4, L))
        W = np.empty((3, L))
        Qs = np.empty((4, L))
        Ws = np.empty((3, L))
        K1q = np.empty((4, L))
        K2q = np.empty((4, L))
        K3q = np.empty((4, L))
        K4q = np.empty((4, L))
        K1w = np.empty((3, L))
        K2w = np.empty((3, L))
        K3w = np.empty((3, L))
        K4w = np.empty((3, L))
        TQ = np.empty((9, L))
        TQd = np.empty((9, L))
        WK = np.empty((N_WORK, L))
        UD = np.empty((3, L))
        MR = np.empty((3, L))
        mx = np.zeros((3, L))
        alive = np.ones(L, dtype=np.bool_)
        for l in range(L):
            for c in range(4):
                Q[c, l] = q_init[m0 + l, c]
            for c in range(3):
                W[c, l] = w_init[m0 + l, c]
                MR[c, l] = m_res[noise_index[m0 + l], c]
        for i in range(n_steps + 1):
            k = 2 * i
            hi = min(i // hold, n_hold - 1)
            for l in range(L):
                ni = noise_index[m0 + l]
                UD[0, l] = dist_u[ni, hi, 0]
                UD[1, l] = dist_u[ni, hi, 1]
                UD[2, l] = dist_u[ni, hi, 2]
            rhs_block(S, k, const, flags, P, m0, UD, MR, Q, W, K1q, K1w, TQ, WK)
            record = n_out > 0 and i % dec == 0 and i // dec < n_out
            n_alive = 0
            for l in range(L):
                if not alive[l]:
                    continue
                al, be, ga = _angles_231(Q, l, S, k)
                if i >= settle_step:
                    mx[0, l] = max(mx[0, l], abs(al))
                    mx[1, l] = max(mx[1, l], abs(be))
                    mx[2, l] = max(mx[2, l], abs(ga))
                if record:
                    j = i // dec
                    out_ts[m0 + l, j, 0] = al
                    out_ts[m0 + l, j, 1] = be
                    out_ts[m0 + l, j, 2] = ga
                    for c in range(9):
                        out_ts[m0 + l, j, 3 + c] = TQ[c, l]
                if not (
                    abs(W[0, l]) < DIVERGED_RATE
                    and abs(W[1, l]) < DIVERGED_RATE
                    and abs(W[2, l]) < DIVERGED_RATE
                    and abs(al) <= 4.0
                ):
                    alive[l] = False
                    out_status[m0 + l] = 1
                else:
                    n_alive += 1
            if i == n_steps or n_alive == 0:
                break
            hh = 0.5 * h
            for c in range(4):
                for l in range(L):
                    Qs[c, l] = Q[c, l] + hh * K1q[c, l]
            for c in range(3):
                for l in range(L):
                    Ws[c, l] = W[c, l] + hh * K1w[c, l]
            rhs_block(S, k + 1, const, flags, P, m0, UD, MR, Qs, Ws, K2q, K2w, TQd, WK)
            for c in range(4):
                for l in range(L):
                    Qs[c, l] = Q[c, l] + hh * K2q[c, l]
            for c in range(3):
                for l in range(L):
                    Ws[c, l] = W[c, l] + hh * K2w[c, l]
            rhs_block(S, k + 1, const, flags, P, m0, UD, MR, Qs, Ws, K3q, K3w, TQd, WK)
            for c in range(4):
                for l in range(L):
                    Qs[c, l] = Q[c, l] + h * K3q[c, l]
            for c in range(3):
                for l in range(L):
                    Ws[c, l] = W[c, l] + h * K3w[c, l]
            rhs_block(S, k + 2, const, flags, P, m0, UD, MR, Qs, Ws, K4q, K4w, TQd, WK)
            h6 = h / 6.0
            for l in range(L):
                n2 = 0.0
                for c in range(4):
                    Q[c, l] += h6 * (K1q[c, l] + 2.0 * K2q[c, l] + 2.0 * K3q[c, l] + K4q[c, l])
                    n2 += Q[c, l] * Q[c, l]
                inv = 1.0 / math.sqrt(n2)
                for c in range(4):
                    Q[c, l] *= inv
                for c in range(3):
                    W[c, l] += h6 * (K1w[c, l] + 2.0 * K2w[c, l] + 2.0 * K3w[c, l] + K4w[c, l])
        for l in range(L):
            m = m0 + l
            for c in range(3):
                out_max[m, c] = mx[c, l]
                out_w[m, c] = W[c, l]
            for c in range(4):
                out_q[m, c] = Q[c, l]
            if not (
                math.isfinite(mx[0, l]) and math.isfinite(mx[1, l]) and math.isfinite(mx[2, l])
            ):
                out_status[m] = 1


def pack_shared(track, measured_field="truth") -> np.ndarray:
    """The (K, 28) shared array of a :class:`~aocs_lib.simulate.Track`."""
    Bm = track.B_truth if measured_field == "truth" else track.B_design
    K = track.t.shape[0]
    return np.ascontiguousarray(
        np.concatenate(
            [
                track.r,
                track.v_rel,
                track.B_truth,
                Bm,
                track.A_RI.reshape(K, 9),
                track.w_R,
                track.w_R_dot,
                track.rho[:, None],
            ],
            axis=1,
        )
    )


def pack_const(J, eps, v_ratio, m_max, normals, areas, centres) -> np.ndarray:
    faces = np.concatenate([normals, np.asarray(areas)[:, None], centres], axis=1)
    head = np.concatenate([np.ravel(J), [eps, v_ratio, m_max, faces.shape[0]]])
    return np.ascontiguousarray(np.concatenate([head, faces.ravel()]))


def pack_members(J, J_inv, drho, k_omega, k_d) -> np.ndarray:
    M = J.shape[0]
    return np.ascontiguousarray(
        np.concatenate(
            [J.reshape(M, 9).T, J_inv.reshape(M, 9).T, np.stack([drho, k_omega, k_d])], axis=0
        )
    )


def pad_members(n: int) -> np.ndarray:
    """Indices 0..n-1 padded (repeating the last) to a multiple of LANES."""
    n_pad = -(-n // LANES) * LANES
    return np.minimum(np.arange(n_pad), n - 1)
