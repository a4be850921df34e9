"""The batched RK4 kernel on a CUDA GPU: one thread per member, only summaries come back.

The same physics as :mod:`aocs_lib.sim.kernel`, composed from the same scalar twins of
:mod:`aocs_lib.physics` in the same order of operations: each twin is compiled a second
time as a CUDA device function from its own Python source (:func:`device_twin`, its
calls to other twins bound to their device versions), so there is still one text of
every formula. What differs is the schedule: a thread integrates one member with its
state in registers (no lane buffer, nothing shared between threads but the read-only
track), and only the per-member summaries -- per-axis maxima, status, final state, the
error histogram -- are copied back; time series are not offered here.

:func:`integrate` takes the packed arguments of :func:`aocs_lib.sim.kernel.integrate`
(``out.series`` must have no time samples) and is what
``simulate(..., engine="cuda")`` calls.

Target: ``numba.cuda`` (built into numba up to at least 0.68, deprecated there in favour
of NVIDIA's ``numba-cuda`` package, which provides the same ``numba.cuda`` module; on a
GPU machine ``pip install numba-cuda`` is the maintained route). Without a GPU it runs
under numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1`` before numba is imported),
thread by thread in Python: ``tests/test_gpu.py`` checks it there against the CPU kernel
on a few members and steps. On a GPU the results agree with the CPU kernel to rounding,
not to the bit (NVVM contracts multiply-adds into FMAs); a member's result still does
not depend on its batch (one thread, one member).
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import cuda  # a module global: the simulator swaps it for its own

from aocs_lib.physics import _jit, control, rotations, torques
from aocs_lib.sim import kernel

__all__ = ["THREADS_PER_BLOCK", "available", "device_twin", "integrate"]

#: threads per CUDA block (the kernel uses no shared memory; 128 keeps registers in budget)
THREADS_PER_BLOCK = 128

#: every twin the kernel composes, callees before callers
_TWINS = (
    (_jit, ("dot", "cross", "mat_vec", "mat_mat_t")),
    (rotations, ("dcm_from_quat_jit", "rotation_from_quat_jit", "angles_231_jit",
                 "angles_231_reach_jit", "quat_rate_jit")),
    (torques, ("gravity_gradient_coefficient_jit", "gravity_gradient_torque_jit",
               "relative_flow_jit", "aerodynamic_face_force_torque_jit", "magnetic_torque_jit",
               "random_torque_jit")),
    (control, ("tracking_errors_jit", "tracking_torque_jit", "allocate_dipole_jit",
               "saturate_dipole_jit")),
)


def available() -> bool:
    """Whether a CUDA device (or the simulator) can run :func:`integrate` here."""
    return bool(cuda.is_available())


def device_twin(twin, bound: dict):
    """A CUDA device function compiled from the Python source of a compiled twin.

    ``twin`` is a ``numba.njit`` dispatcher of :mod:`aocs_lib.physics`; the new function
    has its code and its module's globals, except that the names in ``bound`` (other
    twins) refer to their device versions.
    """
    py = twin.py_func
    glb = dict(py.__globals__)
    glb.update(bound)
    fn = types.FunctionType(py.__code__, glb, py.__name__, py.__defaults__, py.__closure__)
    return cuda.jit(device=True)(fn)


_DEVICE = None


def _device_twins() -> dict:
    """Device versions of every twin in :data:`_TWINS`, by name (built once)."""
    global _DEVICE
    if _DEVICE is None:
        out = {}
        for module, names in _TWINS:
            for name in names:
                out[name] = device_twin(getattr(module, name), out)
        _DEVICE = out
    return _DEVICE


_KERNEL = None


def _build_kernel():  # noqa: C901 - one kernel, written out as the CPU one is
    """Compile (lazily) the CUDA kernel from the device twins."""
    d = _device_twins()
    dot, cross, mat_vec, mat_mat_t = d["dot"], d["cross"], d["mat_vec"], d["mat_mat_t"]
    rotation_from_quat, quat_rate = d["rotation_from_quat_jit"], d["quat_rate_jit"]
    reach = d["angles_231_reach_jit"]
    gg_coefficient, gg_torque = d["gravity_gradient_coefficient_jit"], d[
        "gravity_gradient_torque_jit"
    ]
    relative_flow, face = d["relative_flow_jit"], d["aerodynamic_face_force_torque_jit"]
    magnetic, random_torque = d["magnetic_torque_jit"], d["random_torque_jit"]
    tracking_errors, tracking_torque = d["tracking_errors_jit"], d["tracking_torque_jit"]
    allocate, saturate = d["allocate_dipole_jit"], d["saturate_dipole_jit"]

    SH, MP, FC, SER = kernel.SH, kernel.MP, kernel.FC, kernel.SER
    FLAG_GRAV, FLAG_AERO, FLAG_DIST = kernel.FLAG_GRAV, kernel.FLAG_AERO, kernel.FLAG_DIST
    FLAG_RES, FLAG_IDEAL, FLAG_CLIP = kernel.FLAG_RES, kernel.FLAG_IDEAL, kernel.FLAG_CLIP
    FLAG_NONE, RATE = kernel.FLAG_NONE, kernel.DIVERGED_RATE
    DIVERGED, LOST = kernel.STATUS_DIVERGED, kernel.STATUS_LOST

    @cuda.jit(device=True)
    def row3(S, k, c):
        return S[k, c], S[k, c + 1], S[k, c + 2]

    @cuda.jit(device=True)
    def row9(S, k, c):
        return (S[k, c], S[k, c + 1], S[k, c + 2], S[k, c + 3], S[k, c + 4], S[k, c + 5],
                S[k, c + 6], S[k, c + 7], S[k, c + 8])

    @cuda.jit(device=True)
    def col9(P, r, m):
        return (P[r, m], P[r + 1, m], P[r + 2, m], P[r + 3, m], P[r + 4, m], P[r + 5, m],
                P[r + 6, m], P[r + 7, m], P[r + 8, m])

    @cuda.jit(device=True)
    def rhs(S, k, flags, mu, J_nom, eps, v_ratio, m_max, faces, q, w, J, J_inv, drho, k_w,
            k_d, u, mres):
        """kernel.rhs_block for one member: (dq, dw, D)."""
        r = row3(S, k, SH.r)
        v_rel = row3(S, k, SH.v_rel)
        B_truth = row3(S, k, SH.B_truth)
        B_meas = row3(S, k, SH.B_measured)
        A_RI = row9(S, k, SH.A_RI)
        w_R = row3(S, k, SH.w_R)
        w_R_dot = row3(S, k, SH.w_R_dot)
        rho = S[k, SH.rho]
        cgg = gg_coefficient(dot(r, r), mu) if flags & FLAG_GRAV else 0.0
        A = rotation_from_quat(q)
        r_b = mat_vec(A, r)
        B_b = mat_vec(A, B_truth)
        Bm_b = mat_vec(A, B_meas)
        e, V2 = relative_flow(mat_vec(A, v_rel))
        D = mat_mat_t(A, A_RI)
        w_rel, Dw, Dw_dot, S_d = tracking_errors(D, w, w_R, w_R_dot)
        M_grav = gg_torque(cgg, r_b, J)
        M_grav_model = gg_torque(cgg, r_b, J_nom)
        M_aero = (0.0, 0.0, 0.0)
        if flags & FLAG_AERO:
            for f in range(faces.shape[0]):
                normal = (faces[f, FC.normal], faces[f, FC.normal + 1], faces[f, FC.normal + 2])
                centre = (faces[f, FC.centre], faces[f, FC.centre + 1], faces[f, FC.centre + 2])
                _, Mf = face(e, V2, rho, normal, faces[f, FC.area], centre, eps, v_ratio)
                M_aero = (M_aero[0] + Mf[0], M_aero[1] + Mf[1], M_aero[2] + Mf[2])
        clip = (flags & FLAG_CLIP) != 0
        res = 1.0 if flags & FLAG_RES else 0.0
        dist = 1.0 if flags & FLAG_DIST else 0.0
        M_ctrl = tracking_torque(w, w_rel, Dw, Dw_dot, S_d, J_nom, k_w, k_d, M_grav_model,
                                 M_aero)
        m = saturate(allocate(M_ctrl, Bm_b), m_max, clip)
        if flags & FLAG_NONE:
            M_act = (0.0, 0.0, 0.0)
        elif flags & FLAG_IDEAL:
            M_act = M_ctrl
        else:
            M_act = magnetic(m, B_b)
        M_dist = random_torque(u, M_grav, dist)
        M_res = magnetic((res * mres[0], res * mres[1], res * mres[2]), B_b)
        T = (
            M_act[0] + M_grav[0] + drho * M_aero[0] + M_res[0] + M_dist[0],
            M_act[1] + M_grav[1] + drho * M_aero[1] + M_res[1] + M_dist[1],
            M_act[2] + M_grav[2] + drho * M_aero[2] + M_res[2] + M_dist[2],
        )
        gyro = cross(w, mat_vec(J, w))
        dw = mat_vec(J_inv, (T[0] - gyro[0], T[1] - gyro[1], T[2] - gyro[2]))
        return quat_rate(q, w), dw, D

    @cuda.jit(device=True)
    def stage4(x, c, dx):
        return (x[0] + c * dx[0], x[1] + c * dx[1], x[2] + c * dx[2], x[3] + c * dx[3])

    @cuda.jit(device=True)
    def stage3(x, c, dx):
        return (x[0] + c * dx[0], x[1] + c * dx[1], x[2] + c * dx[2])

    @cuda.jit
    def integrate_kernel(h, n_steps, settle_step, hold, trace_lost, bins, flags, mu, Jn, eps,
                         v_ratio, m_max, faces, S, params, q_init, w_init, noise_index,
                         dist_u, m_res, out_max, out_status, out_q, out_w, out_hist):
        m = cuda.grid(1)
        if m >= params.shape[1]:
            return
        J_nom = (Jn[0], Jn[1], Jn[2], Jn[3], Jn[4], Jn[5], Jn[6], Jn[7], Jn[8])
        J = col9(params, MP.J, m)
        J_inv = col9(params, MP.J_inv, m)
        drho, k_w, k_d = params[MP.drho, m], params[MP.k_omega, m], params[MP.k_d, m]
        ni = noise_index[m]
        mres = (m_res[ni, 0], m_res[ni, 1], m_res[ni, 2])
        q = (q_init[m, 0], q_init[m, 1], q_init[m, 2], q_init[m, 3])
        w = (w_init[m, 0], w_init[m, 1], w_init[m, 2])
        n_hold = dist_u.shape[1]
        n_bins = bins.shape[0]
        u = (0.0, 0.0, 0.0)
        ax, ay, pb, gx, gy = 1.0, 0.0, 0.0, 1.0, 0.0
        status = 0
        counted = False
        cur = 0
        for i in range(n_steps + 1):
            k = 2 * i
            if i % hold == 0:
                hi = min(i // hold, n_hold - 1)
                u = (dist_u[ni, hi, 0], dist_u[ni, hi, 1], dist_u[ni, hi, 2])
            dq1, dw1, D = rhs(S, k, flags, mu, J_nom, eps, v_ratio, m_max, faces, q, w, J,
                              J_inv, drho, k_w, k_d, u, mres)
            # kernel._watch for one member
            ok = abs(w[0]) < RATE and abs(w[1]) < RATE and abs(w[2]) < RATE
            ok = ok and abs(q[0]) <= 2.0 and abs(q[1]) <= 2.0 and abs(q[2]) <= 2.0
            ok = ok and abs(q[3]) <= 2.0
            if not ok:
                status = DIVERGED
                break
            if i >= settle_step:
                counted = True
                xa, ya = D[0], abs(D[2])
                if ya * ax > xa * ay:
                    ax, ay = xa, ya
                b = abs(D[1])
                if b > pb:
                    pb = b
                xg, yg = D[4], abs(D[7])
                if yg * gx > xg * gy:
                    gx, gy = xg, yg
                if n_bins > 0:
                    while cur + 1 < n_bins and reach(D, bins[cur + 1, 0], bins[cur + 1, 1],
                                                     bins[cur + 1, 2]):
                        cur += 1
                    while cur > 0 and not reach(D, bins[cur, 0], bins[cur, 1], bins[cur, 2]):
                        cur -= 1
                    out_hist[m, cur] += 1
            if D[0] + D[4] + D[8] < trace_lost:
                status = LOST
                break
            if i == n_steps:
                break
            dq2, dw2, _ = rhs(S, k + 1, flags, mu, J_nom, eps, v_ratio, m_max, faces,
                              stage4(q, 0.5 * h, dq1), stage3(w, 0.5 * h, dw1), J, J_inv,
                              drho, k_w, k_d, u, mres)
            dq3, dw3, _ = rhs(S, k + 1, flags, mu, J_nom, eps, v_ratio, m_max, faces,
                              stage4(q, 0.5 * h, dq2), stage3(w, 0.5 * h, dw2), J, J_inv,
                              drho, k_w, k_d, u, mres)
            dq4, dw4, _ = rhs(S, k + 2, flags, mu, J_nom, eps, v_ratio, m_max, faces,
                              stage4(q, h, dq3), stage3(w, h, dw3), J, J_inv, drho, k_w,
                              k_d, u, mres)
            h6 = h / 6.0
            q = (
                q[0] + h6 * (dq1[0] + 2.0 * dq2[0] + 2.0 * dq3[0] + dq4[0]),
                q[1] + h6 * (dq1[1] + 2.0 * dq2[1] + 2.0 * dq3[1] + dq4[1]),
                q[2] + h6 * (dq1[2] + 2.0 * dq2[2] + 2.0 * dq3[2] + dq4[2]),
                q[3] + h6 * (dq1[3] + 2.0 * dq2[3] + 2.0 * dq3[3] + dq4[3]),
            )
            w = (
                w[0] + h6 * (dw1[0] + 2.0 * dw2[0] + 2.0 * dw3[0] + dw4[0]),
                w[1] + h6 * (dw1[1] + 2.0 * dw2[1] + 2.0 * dw3[1] + dw4[1]),
                w[2] + h6 * (dw1[2] + 2.0 * dw2[2] + 2.0 * dw3[2] + dw4[2]),
            )
            inv = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            q = (q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv)
        out_status[m] = status
        for c in range(4):
            out_q[m, c] = q[c]
        for c in range(3):
            out_w[m, c] = w[c]
        if counted:
            out_max[m, 0] = math.atan2(ay, ax)
            out_max[m, 1] = math.asin(min(1.0, pb))
            out_max[m, 2] = math.atan2(gy, gx)
        else:
            out_max[m, 0] = math.nan
            out_max[m, 1] = math.nan
            out_max[m, 2] = math.nan

    del SER  # the series stay on the CPU kernel
    return integrate_kernel


def integrate(stepping, model, shared, members, noise, out) -> None:
    """:func:`aocs_lib.sim.kernel.integrate` on the GPU, filling ``out`` in place.

    Copies the track and the member inputs to the device once, runs one thread per
    member, and copies back only ``max_angles``, ``status``, ``q``, ``omega`` and
    ``histogram``. ``out.series`` must have no time samples (``ValueError``).
    """
    global _KERNEL
    if not available():
        raise RuntimeError(
            "engine='cuda': no CUDA device here (numba.cuda.is_available() is False); "
            "without a GPU set NUMBA_ENABLE_CUDASIM=1 before numba is imported to run the "
            "same kernel on numba's CUDA simulator (slow: a few members and steps)"
        )
    if out.series.shape[1] > 0:
        raise ValueError("engine='cuda' returns summaries only; time series need the CPU "
                         "kernel (engine='cpu')")
    if _KERNEL is None:
        _KERNEL = _build_kernel()
    M = members.params.shape[1]
    dev = cuda.to_device
    d_out = [dev(np.ascontiguousarray(a)) for a in (out.max_angles, out.status, out.q,
                                                    out.omega, out.histogram)]
    blocks = max(1, -(-M // THREADS_PER_BLOCK))
    _KERNEL[blocks, THREADS_PER_BLOCK](
        float(stepping.h), int(stepping.n_steps), int(stepping.settle_step),
        int(stepping.hold), float(stepping.trace_lost), dev(np.ascontiguousarray(stepping.bins)),
        int(model.flags), float(model.mu), dev(model.J), float(model.eps),
        float(model.v_ratio), float(model.m_max), dev(model.faces), dev(shared),
        dev(members.params), dev(members.q0), dev(members.w0), dev(members.noise_index),
        dev(noise.u_dist), dev(noise.m_res), *d_out,
    )
    for host, d in zip((out.max_angles, out.status, out.q, out.omega, out.histogram), d_out,
                       strict=True):
        host[...] = d.copy_to_host()
