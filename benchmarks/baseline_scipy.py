"""A straightforward reference implementation: the same model, one member at a time,
with ``scipy.integrate.solve_ivp`` and a plain NumPy right-hand side — what a user
would write without the batched kernel.  Used by ``make bench`` for the speed ratio
and to check that both give the same psi (<= 0.01 deg).

The per-scenario quantities are the same Track the kernel uses, interpolated with
cubic splines (``solve_ivp`` asks for arbitrary times); the random torque is
piecewise constant, so each hold interval is integrated separately.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from aocs_lib.physics.control import allocate_dipole, saturate_dipole, tracking_torque
from aocs_lib.physics.rotations import angles_231, dcm_from_quat
from aocs_lib.physics.torques import aerodynamic_torque, gravity_gradient_torque
from aocs_lib.sim.simulate import _params_frame, build_track, member_inputs


def psi_scipy(scn, params, member=0, rtol=1e-10, atol=1e-12):
    """psi [deg] of one member by solve_ivp (RK45), sampled on the kernel's step grid."""
    track = build_track(scn)
    p = _params_frame(params)
    mi = member_inputs(scn, p, track)
    t = track.t
    cols = np.concatenate([track.r, track.v_rel, track.B_truth,
                           track.B_truth if scn.measured_field == "truth" else track.B_design,
                           track.A_RI.reshape(-1, 9), track.w_R, track.w_R_dot,
                           track.rho[:, None]], axis=1)
    spline = CubicSpline(t, cols, axis=0)
    J, Jinv = mi.J[member], np.linalg.inv(mi.J[member])
    Jn = scn.inertia
    ni = mi.noise_index[member]
    m_res = mi.m_res[ni] if scn.residual_dipole else np.zeros(3)
    hold = scn.disturbance_hold_s

    def rhs(tt, y, u):
        c = spline(tt)
        r, vrel, Bt, Bm = c[0:3], c[3:6], c[6:9], c[9:12]
        ARI, wR, dwR, rho = c[12:21].reshape(3, 3), c[21:24], c[24:27], c[27]
        q, w = y[:4] / np.linalg.norm(y[:4]), y[4:]
        A = dcm_from_quat(q)
        rb = A @ r
        Mg_t = gravity_gradient_torque(rb, J) if scn.gravity_gradient else 0 * rb
        Mg_n = gravity_gradient_torque(rb, Jn) if scn.gravity_gradient else 0 * rb
        Ma = (aerodynamic_torque(A @ vrel, rho, track.faces_n, track.faces_area,
                                 track.faces_rc, scn.specular_fraction,
                                 scn.reemission_speed_ratio) if scn.aerodynamic else 0 * rb)
        D = A @ ARI.T
        Mc, _ = tracking_torque(w, D, wR, dwR, Jn, mi.k_omega[member], mi.k_d[member], Mg_n, Ma)
        if scn.actuator == "ideal":
            Mu = Mc
        else:
            m = saturate_dipole(allocate_dipole(Mc, A @ Bm, np.inf), scn.dipole_limit_A_m2,
                                scn.saturation)
            Mu = np.cross(m, A @ Bt)
        T = Mu + Mg_t + mi.drho[member] * Ma + np.cross(m_res, A @ Bt)
        if scn.random_torque:
            T = T + u * np.linalg.norm(Mg_t)
        dw = Jinv @ (T - np.cross(w, J @ w))
        dq = 0.5 * np.concatenate([[-q[1:] @ w], q[0] * w + np.cross(q[1:], w)])
        return np.concatenate([dq, dw])

    y = np.concatenate([mi.q0[member], mi.w0[member]])
    t_step = t[::2]
    psi = 0.0
    n_hold = int(np.ceil(t_step[-1] / hold))
    for j in range(n_hold):
        t0, t1 = j * hold, min((j + 1) * hold, t_step[-1])
        te = t_step[(t_step >= t0 - 1e-9) & (t_step <= t1 + 1e-9)]
        sol = solve_ivp(rhs, (t0, t1), y, t_eval=te, rtol=rtol, atol=atol,
                        args=(mi.dist_u[ni, j],))
        for tt, yy in zip(sol.t, sol.y.T, strict=True):
            if tt >= scn.settle_s:
                k = int(round(tt / (0.5 * scn.step_s)))
                D = dcm_from_quat(yy[:4] / np.linalg.norm(yy[:4])) @ track.A_RI[k].T
                psi = max(psi, np.max(np.abs(angles_231(D))))
        y = sol.y[:, -1]
        y[:4] /= np.linalg.norm(y[:4])
    return float(np.degrees(psi))
