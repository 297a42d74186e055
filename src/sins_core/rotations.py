"""Quaternions, rotation matrices and Euler-Krylov angles (conventions: docs/conventions.md).

Quaternions are Hamilton, scalar first, ``q = (q0, q1, q2, q3)``. ``q_ab`` (matrix ``C_a^b``)
maps frame-``a`` coordinates into frame-``b`` coordinates, ``x_b = C(q_ab) x_a``; composition is
``C_a^c = C_b^c C_a^b``, i.e. ``q_ac = quat_mul(q_bc, q_ab)``.

Euler-Krylov angles (the paper's psi, theta, gamma) are the sequence of active rotations
``C_b^r = R2(psi) R3(theta) R1(gamma)`` about the reference "up" axis 2, then the new "right"
axis 3, then the body "forward" axis 1. With this definition the paper's eq. (3) holds
literally for the quaternion of ``C_b^r``.

Every function accepts scalars (plain floats) or NumPy arrays with the components on the last
axis, so the same code serves the per-step kernels and the vectorised truth model.
"""
import math

import numpy as np

from .jit import njit


def quat_mul(p, q):
    """Hamilton product p*q (``C(p*q) = C(p) C(q)``); inputs (..., 4)."""
    p0, p1, p2, p3 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack((p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
                     p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
                     p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
                     p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0), axis=-1)


def quat_conj(q):
    """Conjugate (= inverse for unit quaternions)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_axis(axis, angle):
    """Quaternion of an active rotation by ``angle`` [rad] about coordinate axis 1, 2 or 3."""
    angle = np.asarray(angle, dtype=float)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(0.5 * angle)
    q[..., axis] = np.sin(0.5 * angle)
    return q


def quat_to_dcm(q):
    """Rotation matrix C(q), shape (..., 3, 3)."""
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # stacked along a new last axis, then reshaped: contiguous writes (much faster than c[..., i, j])
    c = np.stack((q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
                  2.0 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 - q0 * q1),
                  2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3),
                 axis=-1)
    return c.reshape(np.shape(q0) + (3, 3))


def dcm_to_quat(c):
    """Unit quaternion (q0 >= 0) of a rotation matrix; Shepperd's method, exact to rounding."""
    c = np.asarray(c, dtype=float)
    tr = c[..., 0, 0] + c[..., 1, 1] + c[..., 2, 2]
    cand = np.stack((tr, c[..., 0, 0], c[..., 1, 1], c[..., 2, 2]), axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(c.shape[:-2] + (4,))
    # each branch divides by the largest component, so no precision is lost near 180 deg
    s = np.sqrt(np.maximum(1.0 + 2.0 * cand.max(axis=-1) - tr, 0.0)) * 2.0
    b0, b1, b2, b3 = (k == 0), (k == 1), (k == 2), (k == 3)
    q[..., 0] = np.where(b0, 0.25 * s, 0.0)
    q[..., 1] = np.where(b1, 0.25 * s, 0.0)
    q[..., 2] = np.where(b2, 0.25 * s, 0.0)
    q[..., 3] = np.where(b3, 0.25 * s, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / s
        d21, d02, d10 = c[..., 2, 1] - c[..., 1, 2], c[..., 0, 2] - c[..., 2, 0], c[..., 1, 0] - c[..., 0, 1]
        s01, s02, s12 = c[..., 0, 1] + c[..., 1, 0], c[..., 0, 2] + c[..., 2, 0], c[..., 1, 2] + c[..., 2, 1]
        q[..., 0] += np.where(b1, d21 * inv, 0) + np.where(b2, d02 * inv, 0) + np.where(b3, d10 * inv, 0)
        q[..., 1] += np.where(b0, d21 * inv, 0) + np.where(b2, s01 * inv, 0) + np.where(b3, s02 * inv, 0)
        q[..., 2] += np.where(b0, d02 * inv, 0) + np.where(b1, s01 * inv, 0) + np.where(b3, s12 * inv, 0)
        q[..., 3] += np.where(b0, d10 * inv, 0) + np.where(b1, s02 * inv, 0) + np.where(b2, s12 * inv, 0)
    sign = np.where(q[..., 0] < 0.0, -1.0, 1.0)
    return q * sign[..., None]


def euler_krylov_to_quat(psi, theta, gamma):
    """Quaternion of ``C_b^r = R2(psi) R3(theta) R1(gamma)`` [rad]."""
    return quat_mul(quat_mul(quat_axis(2, psi), quat_axis(3, theta)), quat_axis(1, gamma))


def quat_to_euler_krylov(v):
    """(psi, theta, gamma) from a quaternion: the paper's eq. (3) with two-argument arctangents.

    theta is clipped to [-pi/2, pi/2] against rounding; at theta = +-90 deg psi and gamma are not
    separable and the split returned is the one atan2 gives (finite, never NaN).
    """
    v0, v1, v2, v3 = v[..., 0], v[..., 1], v[..., 2], v[..., 3]
    s = 2.0 * (v1 * v2 + v0 * v3)
    psi = np.arctan2(2.0 * (v0 * v2 - v1 * v3), v0 * v0 + v1 * v1 - v2 * v2 - v3 * v3)
    theta = np.arcsin(np.clip(s, -1.0, 1.0))
    gamma = np.arctan2(2.0 * (v0 * v1 - v2 * v3), v0 * v0 + v2 * v2 - v1 * v1 - v3 * v3)
    return _gimbal_lock(psi, theta, gamma, s, 2.0 * (v1 * v3 + v0 * v2), v0 * v0 - v1 * v1 - v2 * v2 + v3 * v3)


def _gimbal_lock(psi, theta, gamma, s, c02, c22):
    """At |theta| = 90 deg only psi +- gamma is defined: report gamma = 0 and the psi that keeps the
    rotation (from C02 = sin psi, C22 = cos psi), instead of the arbitrary split of atan2(0, 0)."""
    lock = np.abs(s) >= 1.0 - 1e-14
    if not np.any(lock):
        return psi, theta, gamma
    return np.where(lock, np.arctan2(c02, c22), psi), theta, np.where(lock, 0.0, gamma)


def dcm_to_euler_krylov(c):
    """(psi, theta, gamma) of ``C_b^r`` given as a matrix (independent path from the quaternion one)."""
    psi = np.arctan2(-c[..., 2, 0], c[..., 0, 0])
    theta = np.arcsin(np.clip(c[..., 1, 0], -1.0, 1.0))
    gamma = np.arctan2(-c[..., 1, 2], c[..., 1, 1])
    return _gimbal_lock(psi, theta, gamma, c[..., 1, 0], c[..., 0, 2], c[..., 2, 2])


def rot_axis(axis, angle):
    """Matrix of an active rotation by ``angle`` about coordinate axis 1, 2 or 3."""
    c, s = math.cos(angle), math.sin(angle)
    if axis == 1:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == 2:
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_to_rotvec(q):
    """Rotation vector (axis * angle, |angle| <= pi) of a unit quaternion; accurate for tiny angles."""
    w = q[..., 0]
    sign = np.where(w < 0.0, -1.0, 1.0)
    vec = q[..., 1:] * sign[..., None]
    w = w * sign
    n = np.linalg.norm(vec, axis=-1)
    angle = 2.0 * np.arctan2(n, w)
    # angle/n -> 2/w as n -> 0; use the series there to keep full relative precision
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(n > 1e-8, angle / np.where(n > 0, n, 1.0), 2.0 / w * (1.0 + n * n / (3.0 * w * w)))
    return vec * scale[..., None]


def rotvec_to_quat(phi):
    """Unit quaternion of a rotation vector [rad]."""
    phi = np.asarray(phi, dtype=float)
    a = np.linalg.norm(phi, axis=-1)
    half = 0.5 * a
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(a > 1e-8, np.sin(half) / np.where(a > 0, a, 1.0), 0.5 - a * a / 48.0)
    q = np.empty(phi.shape[:-1] + (4,))
    q[..., 0] = np.cos(half)
    q[..., 1:] = phi * k[..., None]
    return q


# ---- scalar versions for the per-step kernels (tuples of floats; no array overhead) ----------
# compiled with numba where available (sins_core.jit), so the INS kernels can call them

@njit
def qmul_s(p, q):
    """Hamilton product of two 4-tuples."""
    p0, p1, p2, p3 = p
    q0, q1, q2, q3 = q
    return (p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3, p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1, p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0)


@njit
def qaxis_s(axis, angle):
    """Quaternion 4-tuple of a rotation about coordinate axis 1, 2 or 3."""
    c, s = math.cos(0.5 * angle), math.sin(0.5 * angle)
    return (c, s, 0.0, 0.0) if axis == 1 else (c, 0.0, s, 0.0) if axis == 2 else (c, 0.0, 0.0, s)


@njit
def qconj_s(q):
    return (q[0], -q[1], -q[2], -q[3])


@njit
def dcm_s(q):
    """Rotation matrix of a 4-tuple as a row-major 9-tuple."""
    q0, q1, q2, q3 = q
    return (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2),
            2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1),
            2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)


@njit
def euler_krylov_s(v):
    """(psi, theta, gamma) of a 4-tuple: eq. (3), same rules as :func:`quat_to_euler_krylov`."""
    v0, v1, v2, v3 = v
    s = 2.0 * (v1 * v2 + v0 * v3)
    theta = math.asin(max(-1.0, min(1.0, s)))
    if abs(s) >= 1.0 - 1e-14:
        return math.atan2(2.0 * (v1 * v3 + v0 * v2), v0 * v0 - v1 * v1 - v2 * v2 + v3 * v3), theta, 0.0
    return (math.atan2(2.0 * (v0 * v2 - v1 * v3), v0 * v0 + v1 * v1 - v2 * v2 - v3 * v3), theta,
            math.atan2(2.0 * (v0 * v1 - v2 * v3), v0 * v0 + v2 * v2 - v1 * v1 - v3 * v3))


@njit
def euler_krylov_to_q_s(psi, theta, gamma):
    return qmul_s(qmul_s(qaxis_s(2, psi), qaxis_s(3, theta)), qaxis_s(1, gamma))
