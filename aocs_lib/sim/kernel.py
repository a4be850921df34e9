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
* Members are integrated in blocks of ``LANES``.  A block's whole state lives
  in one flat buffer of ``N_ROWS`` rows x ``LANES`` values, addressed with
  compile-time row offsets (``buf[ROW_X * LANES + lane]``), and every loop runs
  over the lanes with a branch-free body.  Measured: 2.1x the throughput of the
  same code on separate 2-D arrays (runtime strides, aliasing checks).  Blocks
  run in parallel (``prange``); nothing is allocated inside the time loop.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from aocs_lib.physics.orbit import MU_EARTH

__all__ = ["LANES", "N_CONST_HEAD", "N_MPAR", "N_SHARED", "integrate", "rhs_block", "rhs_lanes"]

LANES = 8
N_SHARED = 28
N_MPAR = 21
N_CONST_HEAD = 13
N_WORK = 31
# rows of the per-block lane buffer (each row holds LANES values); q (4 rows) is
# followed by omega (3 rows) in every state / derivative block
ROW_Q, ROW_IN, ROW_OUT, ROW_K1, ROW_K2, ROW_K3, ROW_K4 = 0, 7, 14, 21, 28, 35, 42
ROW_TQ, ROW_WK = 49, 58
ROW_UD = ROW_WK + N_WORK  # held random-torque factors (3 rows)
ROW_MR = ROW_UD + 3  # residual dipole (3 rows)
ROW_P = ROW_MR + 3  # member parameters (N_MPAR rows)
N_ROWS = ROW_P + N_MPAR
MU = MU_EARTH
DIVERGED_RATE = 1.0  # [rad/s]; far beyond anything a 1 A m^2 torquer can spin up

FLAG_GRAV, FLAG_AERO, FLAG_DIST, FLAG_RES, FLAG_IDEAL, FLAG_CLIP, FLAG_NONE = (
    1,
    2,
    4,
    8,
    16,
    32,
    64,
)

_FM = {"nsz"}  # no contract/arcp: every lane rounds alike; no nnan/ninf: NaN checks work


@nb.njit(cache=True, fastmath=_FM, error_model="numpy")
def rhs_block(S, k, const, flags, buf):
    """Right-hand side for the lanes of one block at half-step ``k``.

    Reads the state (q: 4 rows, then omega: 3 rows) from rows ``ROW_IN`` of the
    lane buffer ``buf``, member parameters from ``ROW_P``, the held random-torque
    factors from ``ROW_UD`` and the residual dipole from ``ROW_MR``; writes the
    derivative to rows ``ROW_OUT`` and the torques (wanted control torque,
    produced torque, body rate relative to R) to rows ``ROW_TQ``.
    """
    L = LANES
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
        q0, q1, q2, q3 = (
            buf[ROW_IN * L + 0 * L + l],
            buf[ROW_IN * L + 1 * L + l],
            buf[ROW_IN * L + 2 * L + l],
            buf[ROW_IN * L + 3 * L + l],
        )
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
        buf[ROW_WK * L + 0 * L + l] = a00 * btx + a01 * bty + a02 * btz
        buf[ROW_WK * L + 1 * L + l] = a10 * btx + a11 * bty + a12 * btz
        buf[ROW_WK * L + 2 * L + l] = a20 * btx + a21 * bty + a22 * btz
        buf[ROW_WK * L + 3 * L + l] = a00 * bmx + a01 * bmy + a02 * bmz
        buf[ROW_WK * L + 4 * L + l] = a10 * bmx + a11 * bmy + a12 * bmz
        buf[ROW_WK * L + 5 * L + l] = a20 * bmx + a21 * bmy + a22 * bmz
        vb0 = a00 * vx + a01 * vy + a02 * vz
        vb1 = a10 * vx + a11 * vy + a12 * vz
        vb2 = a20 * vx + a21 * vy + a22 * vz
        V2 = vb0 * vb0 + vb1 * vb1 + vb2 * vb2
        iV = 1.0 / math.sqrt(V2)
        buf[ROW_WK * L + 6 * L + l] = vb0 * iV
        buf[ROW_WK * L + 7 * L + l] = vb1 * iV
        buf[ROW_WK * L + 8 * L + l] = vb2 * iV
        buf[ROW_WK * L + 9 * L + l] = V2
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
        buf[ROW_WK * L + 10 * L + l] = buf[(ROW_IN + 4) * L + 0 * L + l] - Dw0
        buf[ROW_WK * L + 11 * L + l] = buf[(ROW_IN + 4) * L + 1 * L + l] - Dw1
        buf[ROW_WK * L + 12 * L + l] = buf[(ROW_IN + 4) * L + 2 * L + l] - Dw2
        buf[ROW_WK * L + 13 * L + l] = Dw0
        buf[ROW_WK * L + 14 * L + l] = Dw1
        buf[ROW_WK * L + 15 * L + l] = Dw2
        buf[ROW_WK * L + 16 * L + l] = d00 * dr0 + d01 * dr1 + d02 * dr2
        buf[ROW_WK * L + 17 * L + l] = d10 * dr0 + d11 * dr1 + d12 * dr2
        buf[ROW_WK * L + 18 * L + l] = d20 * dr0 + d21 * dr1 + d22 * dr2
        buf[ROW_WK * L + 19 * L + l] = d12 - d21
        buf[ROW_WK * L + 20 * L + l] = d20 - d02
        buf[ROW_WK * L + 21 * L + l] = d01 - d10
        j0 = (
            buf[ROW_P * L + 0 * L + l] * rb0
            + buf[ROW_P * L + 1 * L + l] * rb1
            + buf[ROW_P * L + 2 * L + l] * rb2
        )
        j1 = (
            buf[ROW_P * L + 3 * L + l] * rb0
            + buf[ROW_P * L + 4 * L + l] * rb1
            + buf[ROW_P * L + 5 * L + l] * rb2
        )
        j2 = (
            buf[ROW_P * L + 6 * L + l] * rb0
            + buf[ROW_P * L + 7 * L + l] * rb1
            + buf[ROW_P * L + 8 * L + l] * rb2
        )
        buf[ROW_WK * L + 22 * L + l] = cgg * (rb1 * j2 - rb2 * j1)
        buf[ROW_WK * L + 23 * L + l] = cgg * (rb2 * j0 - rb0 * j2)
        buf[ROW_WK * L + 24 * L + l] = cgg * (rb0 * j1 - rb1 * j0)
        j0 = Jn00 * rb0 + Jn01 * rb1 + Jn02 * rb2
        j1 = Jn10 * rb0 + Jn11 * rb1 + Jn12 * rb2
        j2 = Jn20 * rb0 + Jn21 * rb1 + Jn22 * rb2
        buf[ROW_WK * L + 25 * L + l] = cgg * (rb1 * j2 - rb2 * j1)
        buf[ROW_WK * L + 26 * L + l] = cgg * (rb2 * j0 - rb0 * j2)
        buf[ROW_WK * L + 27 * L + l] = cgg * (rb0 * j1 - rb1 * j0)
        buf[ROW_WK * L + 28 * L + l] = 0.0
        buf[ROW_WK * L + 29 * L + l] = 0.0
        buf[ROW_WK * L + 30 * L + l] = 0.0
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
                u0, u1, u2 = (
                    buf[ROW_WK * L + 6 * L + l],
                    buf[ROW_WK * L + 7 * L + l],
                    buf[ROW_WK * L + 8 * L + l],
                )
                en = max(u0 * n0 + u1 * n1 + u2 * n2, 0.0)
                cf = -rho * buf[ROW_WK * L + 9 * L + l] * area * en
                cn = 2.0 * eps * en + (1.0 - eps) * vratio
                F0 = cf * ((1.0 - eps) * u0 + cn * n0)
                F1 = cf * ((1.0 - eps) * u1 + cn * n1)
                F2 = cf * ((1.0 - eps) * u2 + cn * n2)
                buf[ROW_WK * L + 28 * L + l] += c1 * F2 - c2 * F1
                buf[ROW_WK * L + 29 * L + l] += c2 * F0 - c0 * F2
                buf[ROW_WK * L + 30 * L + l] += c0 * F1 - c1 * F0
    # ---- pass 3: tracking law, actuator, truth dynamics, kinematics
    mmax = const[11]
    ideal = (flags & FLAG_IDEAL) != 0
    passive = (flags & FLAG_NONE) != 0
    clip = (flags & FLAG_CLIP) != 0
    res = 1.0 if flags & FLAG_RES else 0.0
    dist = 1.0 if flags & FLAG_DIST else 0.0
    for l in range(L):
        w0, w1, w2 = (
            buf[(ROW_IN + 4) * L + 0 * L + l],
            buf[(ROW_IN + 4) * L + 1 * L + l],
            buf[(ROW_IN + 4) * L + 2 * L + l],
        )
        e0, e1, e2 = (
            buf[ROW_WK * L + 10 * L + l],
            buf[ROW_WK * L + 11 * L + l],
            buf[ROW_WK * L + 12 * L + l],
        )
        Dw0, Dw1, Dw2 = (
            buf[ROW_WK * L + 13 * L + l],
            buf[ROW_WK * L + 14 * L + l],
            buf[ROW_WK * L + 15 * L + l],
        )
        ma0, ma1, ma2 = (
            buf[ROW_WK * L + 28 * L + l],
            buf[ROW_WK * L + 29 * L + l],
            buf[ROW_WK * L + 30 * L + l],
        )
        kw, kd = buf[ROW_P * L + 19 * L + l], buf[ROW_P * L + 20 * L + l]
        Jw0 = Jn00 * w0 + Jn01 * w1 + Jn02 * w2
        Jw1 = Jn10 * w0 + Jn11 * w1 + Jn12 * w2
        Jw2 = Jn20 * w0 + Jn21 * w1 + Jn22 * w2
        x0 = e1 * Dw2 - e2 * Dw1 - buf[ROW_WK * L + 16 * L + l]  # (w_rel x D w_R) - D w_R'
        x1 = e2 * Dw0 - e0 * Dw2 - buf[ROW_WK * L + 17 * L + l]
        x2 = e0 * Dw1 - e1 * Dw0 - buf[ROW_WK * L + 18 * L + l]
        mc0 = (
            -kw * e0
            - kd * buf[ROW_WK * L + 19 * L + l]
            + (w1 * Jw2 - w2 * Jw1)
            - (Jn00 * x0 + Jn01 * x1 + Jn02 * x2)
            - buf[ROW_WK * L + 25 * L + l]
            - ma0
        )
        mc1 = (
            -kw * e1
            - kd * buf[ROW_WK * L + 20 * L + l]
            + (w2 * Jw0 - w0 * Jw2)
            - (Jn10 * x0 + Jn11 * x1 + Jn12 * x2)
            - buf[ROW_WK * L + 26 * L + l]
            - ma1
        )
        mc2 = (
            -kw * e2
            - kd * buf[ROW_WK * L + 21 * L + l]
            + (w0 * Jw1 - w1 * Jw0)
            - (Jn20 * x0 + Jn21 * x1 + Jn22 * x2)
            - buf[ROW_WK * L + 27 * L + l]
            - ma2
        )
        Bb0, Bb1, Bb2 = (
            buf[ROW_WK * L + 0 * L + l],
            buf[ROW_WK * L + 1 * L + l],
            buf[ROW_WK * L + 2 * L + l],
        )
        Bm0, Bm1, Bm2 = (
            buf[ROW_WK * L + 3 * L + l],
            buf[ROW_WK * L + 4 * L + l],
            buf[ROW_WK * L + 5 * L + l],
        )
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
        gg0, gg1, gg2 = (
            buf[ROW_WK * L + 22 * L + l],
            buf[ROW_WK * L + 23 * L + l],
            buf[ROW_WK * L + 24 * L + l],
        )
        drho = buf[ROW_P * L + 18 * L + l]
        gmag = dist * math.sqrt(gg0 * gg0 + gg1 * gg1 + gg2 * gg2)
        r0, r1, r2_ = (
            res * buf[ROW_MR * L + 0 * L + l],
            res * buf[ROW_MR * L + 1 * L + l],
            res * buf[ROW_MR * L + 2 * L + l],
        )
        tq0 = mu0 + gg0 + drho * ma0 + (r1 * Bb2 - r2_ * Bb1) + buf[ROW_UD * L + 0 * L + l] * gmag
        tq1 = mu1 + gg1 + drho * ma1 + (r2_ * Bb0 - r0 * Bb2) + buf[ROW_UD * L + 1 * L + l] * gmag
        tq2 = mu2 + gg2 + drho * ma2 + (r0 * Bb1 - r1 * Bb0) + buf[ROW_UD * L + 2 * L + l] * gmag
        Tw0 = (
            buf[ROW_P * L + 0 * L + l] * w0
            + buf[ROW_P * L + 1 * L + l] * w1
            + buf[ROW_P * L + 2 * L + l] * w2
        )
        Tw1 = (
            buf[ROW_P * L + 3 * L + l] * w0
            + buf[ROW_P * L + 4 * L + l] * w1
            + buf[ROW_P * L + 5 * L + l] * w2
        )
        Tw2 = (
            buf[ROW_P * L + 6 * L + l] * w0
            + buf[ROW_P * L + 7 * L + l] * w1
            + buf[ROW_P * L + 8 * L + l] * w2
        )
        h0 = tq0 - (w1 * Tw2 - w2 * Tw1)
        h1 = tq1 - (w2 * Tw0 - w0 * Tw2)
        h2 = tq2 - (w0 * Tw1 - w1 * Tw0)
        buf[(ROW_OUT + 4) * L + 0 * L + l] = (
            buf[ROW_P * L + 9 * L + l] * h0
            + buf[ROW_P * L + 10 * L + l] * h1
            + buf[ROW_P * L + 11 * L + l] * h2
        )
        buf[(ROW_OUT + 4) * L + 1 * L + l] = (
            buf[ROW_P * L + 12 * L + l] * h0
            + buf[ROW_P * L + 13 * L + l] * h1
            + buf[ROW_P * L + 14 * L + l] * h2
        )
        buf[(ROW_OUT + 4) * L + 2 * L + l] = (
            buf[ROW_P * L + 15 * L + l] * h0
            + buf[ROW_P * L + 16 * L + l] * h1
            + buf[ROW_P * L + 17 * L + l] * h2
        )
        q0, q1, q2, q3 = (
            buf[ROW_IN * L + 0 * L + l],
            buf[ROW_IN * L + 1 * L + l],
            buf[ROW_IN * L + 2 * L + l],
            buf[ROW_IN * L + 3 * L + l],
        )
        buf[ROW_OUT * L + 0 * L + l] = -0.5 * (q1 * w0 + q2 * w1 + q3 * w2)
        buf[ROW_OUT * L + 1 * L + l] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1)
        buf[ROW_OUT * L + 2 * L + l] = 0.5 * (q0 * w1 + q3 * w0 - q1 * w2)
        buf[ROW_OUT * L + 3 * L + l] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0)
        buf[ROW_TQ * L + 0 * L + l], buf[ROW_TQ * L + 1 * L + l], buf[ROW_TQ * L + 2 * L + l] = (
            mc0,
            mc1,
            mc2,
        )
        buf[ROW_TQ * L + 3 * L + l], buf[ROW_TQ * L + 4 * L + l], buf[ROW_TQ * L + 5 * L + l] = (
            mu0,
            mu1,
            mu2,
        )
        buf[ROW_TQ * L + 6 * L + l], buf[ROW_TQ * L + 7 * L + l], buf[ROW_TQ * L + 8 * L + l] = (
            e0,
            e1,
            e2,
        )


@nb.njit(cache=True, fastmath=_FM, error_model="numpy")
def _angles_231(buf, l, S, k):
    """2-3-1 angles of D = A(q) A_RI^T (B relative to R) for lane l."""
    L = LANES
    q0, q1 = buf[ROW_Q * L + l], buf[(ROW_Q + 1) * L + l]
    q2, q3 = buf[(ROW_Q + 2) * L + l], buf[(ROW_Q + 3) * L + l]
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


@nb.njit(cache=True, fastmath=_FM, error_model="numpy")
def _copy7(buf, src, dst):
    for i in range(7 * LANES):
        buf[dst + i] = buf[src + i]


@nb.njit(cache=True, fastmath=_FM, error_model="numpy")
def _stage(buf, der, c):
    """State rows ROW_IN = ROW_Q + c * (derivative rows starting at ``der``)."""
    for i in range(7 * LANES):
        buf[ROW_IN * LANES + i] = buf[ROW_Q * LANES + i] + c * buf[der + i]


@nb.njit(cache=True, fastmath=_FM, error_model="numpy")
def _rk4_update(buf, h6):
    L = LANES
    for i in range(7 * L):
        buf[ROW_Q * L + i] += h6 * (
            buf[ROW_K1 * L + i]
            + 2.0 * buf[ROW_K2 * L + i]
            + 2.0 * buf[ROW_K3 * L + i]
            + buf[ROW_K4 * L + i]
        )
    for l in range(L):
        n2 = 0.0
        for c in range(4):
            n2 += buf[(ROW_Q + c) * L + l] ** 2
        inv = 1.0 / math.sqrt(n2)
        for c in range(4):
            buf[(ROW_Q + c) * L + l] *= inv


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
        buf = np.zeros(N_ROWS * L)
        mx = np.zeros((3, L))
        alive = np.ones(L, dtype=np.bool_)
        for l in range(L):
            m = m0 + l
            for c in range(4):
                buf[(ROW_Q + c) * L + l] = q_init[m, c]
            for c in range(3):
                buf[(ROW_Q + 4 + c) * L + l] = w_init[m, c]
                buf[(ROW_MR + c) * L + l] = m_res[noise_index[m], c]
            for c in range(N_MPAR):
                buf[(ROW_P + c) * L + l] = P[c, m]
        for i in range(n_steps + 1):
            k = 2 * i
            hi = min(i // hold, n_hold - 1)
            for l in range(L):
                ni = noise_index[m0 + l]
                for c in range(3):
                    buf[(ROW_UD + c) * L + l] = dist_u[ni, hi, c]
            _copy7(buf, ROW_Q * L, ROW_IN * L)
            rhs_block(S, k, const, flags, buf)
            _copy7(buf, ROW_OUT * L, ROW_K1 * L)
            record = n_out > 0 and i % dec == 0 and i // dec < n_out
            n_alive = 0
            for l in range(L):
                if not alive[l]:
                    continue
                al, be, ga = _angles_231(buf, l, S, k)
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
                        out_ts[m0 + l, j, 3 + c] = buf[(ROW_TQ + c) * L + l]
                w0 = buf[(ROW_Q + 4) * L + l]
                w1 = buf[(ROW_Q + 5) * L + l]
                w2 = buf[(ROW_Q + 6) * L + l]
                if not (
                    abs(w0) < DIVERGED_RATE
                    and abs(w1) < DIVERGED_RATE
                    and abs(w2) < DIVERGED_RATE
                    and abs(al) <= 4.0
                ):
                    alive[l] = False
                    out_status[m0 + l] = 1
                else:
                    n_alive += 1
            if i == n_steps or n_alive == 0:
                break
            _stage(buf, ROW_K1 * L, 0.5 * h)
            rhs_block(S, k + 1, const, flags, buf)
            _copy7(buf, ROW_OUT * L, ROW_K2 * L)
            _stage(buf, ROW_K2 * L, 0.5 * h)
            rhs_block(S, k + 1, const, flags, buf)
            _copy7(buf, ROW_OUT * L, ROW_K3 * L)
            _stage(buf, ROW_K3 * L, h)
            rhs_block(S, k + 2, const, flags, buf)
            _copy7(buf, ROW_OUT * L, ROW_K4 * L)
            _rk4_update(buf, h / 6.0)
        for l in range(L):
            m = m0 + l
            for c in range(3):
                out_max[m, c] = mx[c, l]
                out_w[m, c] = buf[(ROW_Q + 4 + c) * L + l]
            for c in range(4):
                out_q[m, c] = buf[(ROW_Q + c) * L + l]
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


def rhs_lanes(S, k, const, flags, P, UD, MR, Q, W):
    """Evaluate :func:`rhs_block` for up to LANES members given as (rows, n) arrays.

    Returns ``dq (4, n), dw (3, n), torques (9, n)``; used to test the kernel
    against the NumPy reference.
    """
    n = Q.shape[1]
    L = LANES
    rows = np.zeros((N_ROWS, L))
    rows[ROW_IN, :] = 1.0  # unit quaternions and identity inertia in unused lanes
    rows[ROW_P : ROW_P + 9, :] = np.eye(3).ravel()[:, None]
    rows[ROW_P + 9 : ROW_P + 18, :] = np.eye(3).ravel()[:, None]
    rows[ROW_IN : ROW_IN + 4, :n] = Q
    rows[ROW_IN + 4 : ROW_IN + 7, :n] = W
    rows[ROW_UD : ROW_UD + 3, :n] = UD
    rows[ROW_MR : ROW_MR + 3, :n] = MR
    rows[ROW_P : ROW_P + N_MPAR, :n] = P[:, :n]
    buf = rows.ravel()
    rhs_block(S, k, const, flags, buf)
    rows = buf.reshape(N_ROWS, L)
    return (
        rows[ROW_OUT : ROW_OUT + 4, :n].copy(),
        rows[ROW_OUT + 4 : ROW_OUT + 7, :n].copy(),
        rows[ROW_TQ : ROW_TQ + 9, :n].copy(),
    )
