"""The TV800 link-side rigid-body dynamics and tool kinematics, written once in CasADi SX.

Link-side dynamics of eq. (2) of the specification, without joint friction and gear::

    tau = M_L(q) qdd + c_L(qd, q) + g_L(q)

in the Khalil–Kleinfinger (SYMORO) frames of :mod:`ejcosim.model.geometry`, parameterised at run
time by

* ``pi`` (36,): the link-side base inertial parameters in
  :data:`ejcosim.model.parameters.ALL_BASE_NAMES` order (kg m² for second moments, kg m for first
  moments), each placed in the slot of the standard parameter it is named after, every other
  standard parameter zero (exact for the base parameters, specification section 3.2);
* ``g`` (scalar, m/s²): gravity magnitude, acting along −z0.

Units: q rad, qd rad/s, qdd rad/s², tau N m, M_L kg m², tool centre point and positions m,
velocities m/s, accelerations m/s².

The expressions are built from exact geometry constants (the sines and cosines of the fixed angles
alpha and gamma, all multiples of pi/2, are exact 0/±1, so CasADi's on-the-fly simplification
turns every multiplication by them into a copy, a negation or nothing) and every frame rotation is
applied as ``Rz(theta)`` followed by a signed permutation. This is the "customised" symbolic
Newton–Euler of Khalil & Kleinfinger; common subexpressions are then merged by ``casadi.cse``.

Algorithms (textbook names):

* :func:`rnea`: recursive Newton–Euler (forward velocities/accelerations, backward forces);
* :func:`crba`: composite-rigid-body algorithm for M_L (fewer operations than the
  unit-acceleration method or the Jacobian of :func:`rnea` with respect to qdd: see
  :func:`operation_counts`);
* :func:`tip_kinematics`: tool-centre-point position and velocity ``J qd`` by a backward
  recursion from the tool to the base, acceleration ``J qdd + Jdot qd`` as the time derivative
  of that velocity by forward-mode AD (fewer operations than a forward acceleration recursion).

The :class:`casadi.Function` objects with named inputs and outputs (for identification by
automatic differentiation, and for C code generation by :mod:`ejcosim.model.codegen`) come from
:func:`functions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from ejcosim.model.geometry import BASE_HEIGHT, KK_TABLE, NJ
from ejcosim.model.parameters import ALL_BASE_NAMES, NPI, STANDARD_NAMES, standard_slot

#: Tolerance under which a sine or cosine of a fixed geometry angle is snapped to 0 or ±1.
_SNAP_TOL: float = 1e-12

#: A 3-vector as three CasADi SX scalars (kept as a tuple so that every zero stays an exact,
#: simplifiable constant).
Vec3 = tuple[ca.SX, ca.SX, ca.SX]

#: A symmetric 3×3 matrix stored as its six entries (xx, xy, xz, yy, yz, zz).
Sym3 = tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]

#: A constant 3×3 matrix (rows) with exact entries.
Mat3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

#: A constant 3-vector (m).
Pos3 = tuple[float, float, float]


# ---------------------------------------------------------------------------------------------
# Exact geometry constants
# ---------------------------------------------------------------------------------------------


def exact_cos_sin(angle: float) -> tuple[float, float]:
    """(cos, sin) of a fixed geometry angle (rad), snapped to exact 0/±1 near multiples of pi/2.

    ``math.cos(math.pi / 2)`` is 6.12e-17, not 0: left so, it would keep spurious products alive
    in the expressions and cost operations (and tiny errors) at run time.
    """
    c, s = math.cos(angle), math.sin(angle)
    snapped = []
    for v in (c, s):
        r = round(v)
        snapped.append(float(r) if abs(v - r) < _SNAP_TOL else v)
    return snapped[0], snapped[1]


def _rz_const(c: float, s: float) -> Mat3:
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def _rx_const(c: float, s: float) -> Mat3:
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def _clean(x: float) -> float:
    """Turn -0.0 into 0.0 and values within 1e-15 of an integer into that integer."""
    r = round(x)
    if abs(x - r) < 1e-15:
        return float(r) + 0.0
    return x + 0.0


def _matmul_const(a: Mat3, b: Mat3) -> Mat3:
    r = [[_clean(sum(a[i][k] * b[k][j] for k in range(3))) for j in range(3)] for i in range(3)]
    return ((r[0][0], r[0][1], r[0][2]), (r[1][0], r[1][1], r[1][2]), (r[2][0], r[2][1], r[2][2]))


def _matvec_const(a: Mat3, v: Pos3) -> Pos3:
    r = [_clean(sum(a[i][k] * v[k] for k in range(3))) for i in range(3)]
    return (r[0], r[1], r[2])


def _transpose_const(a: Mat3) -> Mat3:
    return ((a[0][0], a[1][0], a[2][0]), (a[0][1], a[1][1], a[2][1]), (a[0][2], a[1][2], a[2][2]))


@dataclass(frozen=True)
class _Joint:
    """Constant part of ``T(j-1, j) = Rz(gamma) Tz(b) Rx(alpha) Tx(d) Rz(theta) Tz(r)``.

    ``rot``: ``Rz(gamma) Rx(alpha)`` (3×3, exact entries), so that the rotation of frame j in
    frame j-1 is ``rot · Rz(q_j)``. ``pos``: origin of frame j in frame j-1 (3, m), which does not
    depend on ``q_j``.
    """

    rot: Mat3
    pos: Pos3


def _joints() -> tuple[_Joint, ...]:
    joints = []
    for gamma, b, alpha, d, r in KK_TABLE:
        rz_g = _rz_const(*exact_cos_sin(gamma))
        c_al, s_al = exact_cos_sin(alpha)
        rot = _matmul_const(rz_g, _rx_const(c_al, s_al))
        # origin: Rz(gamma) [(0, 0, b) + Rx(alpha) (d, 0, r)]
        pos = _matvec_const(rz_g, (d, -s_al * r, b + c_al * r))
        joints.append(_Joint(rot=rot, pos=pos))
    return tuple(joints)


_JOINTS: tuple[_Joint, ...] = _joints()


# ---------------------------------------------------------------------------------------------
# Small vector algebra on tuples of SX scalars
# ---------------------------------------------------------------------------------------------


def _const_mul(a: Mat3, v: Vec3) -> Vec3:
    """``a v`` for a constant matrix with exact entries (terms with a zero entry vanish)."""
    out = []
    for row in a:
        acc: ca.SX | float = 0.0
        for k in range(3):
            if row[k] == 0.0:
                continue
            term = v[k] if row[k] == 1.0 else (-v[k] if row[k] == -1.0 else row[k] * v[k])
            acc = term if isinstance(acc, float) and acc == 0.0 else acc + term
        out.append(ca.SX(acc) if isinstance(acc, float) else acc)
    return (out[0], out[1], out[2])


def _const_mul_t(a: Mat3, v: Vec3) -> Vec3:
    """``a^T v`` for a constant matrix with exact entries."""
    return _const_mul(_transpose_const(a), v)


def _rz(c: ca.SX, s: ca.SX, v: Vec3) -> Vec3:
    """``Rz(theta) v`` with c = cos(theta), s = sin(theta)."""
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def _rz_t(c: ca.SX, s: ca.SX, v: Vec3) -> Vec3:
    """``Rz(theta)^T v``."""
    return (c * v[0] + s * v[1], c * v[1] - s * v[0], v[2])


def _to_parent(j: int, c: ca.SX, s: ca.SX, v: Vec3) -> Vec3:
    """A vector of frame j (0-based joint index j) expressed in its antecedent's frame."""
    return _const_mul(_JOINTS[j].rot, _rz(c, s, v))


def _to_child(j: int, c: ca.SX, s: ca.SX, v: Vec3) -> Vec3:
    """A vector of the antecedent's frame expressed in frame j."""
    return _rz_t(c, s, _const_mul_t(_JOINTS[j].rot, v))


def _add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def _cross_const(p: Pos3, b: Vec3) -> Vec3:
    """``p × b`` for a constant vector p (terms with a zero component vanish)."""
    return _cross(_vec(p), b)


def _vec(p: Pos3) -> Vec3:
    """A constant vector as SX scalars."""
    return (ca.SX(p[0]), ca.SX(p[1]), ca.SX(p[2]))


def _sym_mul(j: Sym3, v: Vec3) -> Vec3:
    """``J v`` for a symmetric J."""
    xx, xy, xz, yy, yz, zz = j
    return (
        xx * v[0] + xy * v[1] + xz * v[2],
        xy * v[0] + yy * v[1] + yz * v[2],
        xz * v[0] + yz * v[1] + zz * v[2],
    )


def _sym_rz(c2: ca.SX, s2: ca.SX, j: Sym3, c: ca.SX, s: ca.SX) -> Sym3:
    """``Rz(theta) J Rz(theta)^T``; c, s = cos, sin(theta); c2, s2 = cos, sin(2 theta)."""
    xx, xy, xz, yy, yz, zz = j
    half_diff = 0.5 * (xx - yy)
    mean = 0.5 * (xx + yy)
    t = half_diff * c2 - xy * s2
    return (
        mean + t,
        half_diff * s2 + xy * c2,
        c * xz - s * yz,
        mean - t,
        s * xz + c * yz,
        zz,
    )


def _sym_const(a: Mat3, j: Sym3) -> Sym3:
    """``a J a^T`` for a constant matrix a with exact entries (a signed permutation here)."""
    rows = [_sym_mul(j, _vec(a[p])) for p in range(3)]  # row p of a J is (J a_p)^T
    cols = [_const_mul(a, rows[k]) for k in range(3)]  # column k of a J a^T
    return (cols[0][0], cols[1][0], cols[2][0], cols[1][1], cols[2][1], cols[2][2])


def _sym_add(a: Sym3, b: Sym3) -> Sym3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


def _sym_parallel_axis(p: Pos3, h: Vec3, m: ca.SX) -> Sym3:
    """Shift of a second-moment tensor to a point: ``-[p]×[h]× - [h]×[p]× - m [p]×[p]×``.

    ``p``: constant offset (m); ``h``: first moment (kg m); ``m``: mass (kg). Uses
    ``[a]×[b]× = b a^T - (a·b) I``.
    """
    ph = ca.SX(0.0)
    for k in range(3):
        if p[k] != 0.0:
            ph = ph + p[k] * h[k]
    pp = sum(x * x for x in p)

    def entry(a: int, b: int) -> ca.SX:
        e = ca.SX(0.0)
        if p[b] != 0.0:
            e = e - h[a] * p[b]
        if p[a] != 0.0:
            e = e - p[a] * h[b]
        if a == b:
            e = e + 2.0 * ph
        # mass term: -m (p p^T - (p.p) I)
        mterm = -p[a] * p[b] + (pp if a == b else 0.0)
        if mterm != 0.0:
            e = e + mterm * m
        return e

    return (entry(0, 0), entry(0, 1), entry(0, 2), entry(1, 1), entry(1, 2), entry(2, 2))


# ---------------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinkInertia:
    """Standard inertial parameters of one link, about its frame origin, in its frame.

    ``m``: mass (kg); ``ms``: first moments (MX, MY, MZ) (kg m); ``j``: second moments
    (XX, XY, XZ, YY, YZ, ZZ) (kg m², inertia-matrix entries, pinocchio's sign convention).
    """

    m: ca.SX
    ms: Vec3
    j: Sym3


def link_inertias(pi: ca.SX) -> tuple[LinkInertia, ...]:
    """The six links' standard parameters for base parameters ``pi`` (36,).

    Each base parameter goes into the slot of the standard parameter it is named after
    (:func:`ejcosim.model.parameters.standard_slot`); every other slot is an exact zero, which
    CasADi's simplification then removes from the expressions.
    """
    if pi.numel() != NPI:
        raise ValueError(f"pi must have {NPI} elements, got {pi.numel()}")
    slots: list[dict[str, ca.SX]] = [{} for _ in range(NJ)]
    for k, name in enumerate(ALL_BASE_NAMES):
        link, idx = standard_slot(name)
        slots[link][STANDARD_NAMES[idx]] = pi[k]
    zero = ca.SX(0.0)
    links = []
    for s in slots:
        def get(n: str, s: dict[str, ca.SX] = s) -> ca.SX:
            return s.get(n, zero)

        links.append(
            LinkInertia(
                m=get("M"),
                ms=(get("MX"), get("MY"), get("MZ")),
                j=(get("XX"), get("XY"), get("XZ"), get("YY"), get("YZ"), get("ZZ")),
            )
        )
    return tuple(links)


def _cos_sin(q: ca.SX) -> tuple[list[ca.SX], list[ca.SX]]:
    return [ca.cos(q[j]) for j in range(NJ)], [ca.sin(q[j]) for j in range(NJ)]


# ---------------------------------------------------------------------------------------------
# Dynamics
# ---------------------------------------------------------------------------------------------


def _omega_products(w: Vec3) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """The six products (wx², wy², wz², wx wy, wx wz, wy wz) of an angular velocity."""
    return (w[0] * w[0], w[1] * w[1], w[2] * w[2], w[0] * w[1], w[0] * w[2], w[1] * w[2])


def _u_matrix(
    ww: tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX], wd: Vec3
) -> tuple[Vec3, Vec3, Vec3]:
    """Rows of ``U = [wd]× + [w]×[w]×`` (so that ``U p = wd × p + w × (w × p)``).

    ``ww``: the products of :func:`_omega_products`; ``wd``: angular acceleration.
    """
    wxx, wyy, wzz, wxy, wxz, wyz = ww
    return (
        (-(wyy + wzz), wxy - wd[2], wxz + wd[1]),
        (wxy + wd[2], -(wxx + wzz), wyz - wd[0]),
        (wxz - wd[1], wyz + wd[0], -(wxx + wyy)),
    )


def _u_mul(u: tuple[Vec3, Vec3, Vec3], p: Vec3) -> Vec3:
    """``U p`` (terms with an exact zero component of p vanish)."""
    return (
        u[0][0] * p[0] + u[0][1] * p[1] + u[0][2] * p[2],
        u[1][0] * p[0] + u[1][1] * p[1] + u[1][2] * p[2],
        u[2][0] * p[0] + u[2][1] * p[1] + u[2][2] * p[2],
    )


def _gyroscopic(j: Sym3, ww: tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]) -> Vec3:
    """``w × (J w)`` for a symmetric J, from the products ``ww`` of :func:`_omega_products`."""
    xx, xy, xz, yy, yz, zz = j
    wxx, wyy, wzz, wxy, wxz, wyz = ww
    return (
        xz * wxy - xy * wxz + (zz - yy) * wyz + yz * (wyy - wzz),
        xy * wyz - yz * wxy + (xx - zz) * wxz + xz * (wzz - wxx),
        yz * wxz - xz * wyz + (yy - xx) * wxy + xy * (wxx - wyy),
    )


def rnea(
    q: ca.SX,
    qd: ca.SX | None,
    qdd: ca.SX | None,
    pi: ca.SX,
    g: ca.SX | float,
) -> ca.SX:
    """Recursive Newton–Euler: joint torques ``tau = M_L qdd + c_L + g_L`` (6×1 SX, N m).

    ``q`` (6, rad), ``qd`` (6, rad/s) or None for zero, ``qdd`` (6, rad/s²) or None for zero,
    ``pi`` (36, base parameters), ``g`` gravity magnitude (m/s², along −z0; 0 for none).

    Khalil's customised form, in the moving frames: gravity enters as an upward acceleration
    ``g z0`` of the base; the centripetal, Coriolis and tangential terms use the matrix
    ``U = [wd]× + [w]×[w]×`` and the gyroscopic moment the products ``w_i w_j``, so that each
    link needs the six products once.
    """
    cs, sn = _cos_sin(q)
    links = link_inertias(pi)
    zero = ca.SX(0.0)
    w: Vec3 = (zero, zero, zero)
    wd: Vec3 = (zero, zero, zero)
    vd: Vec3 = (zero, zero, ca.SX(g))
    u: tuple[Vec3, Vec3, Vec3] | None = None
    forces: list[Vec3] = []
    moments: list[Vec3] = []
    for j in range(NJ):
        c, s, p = cs[j], sn[j], _JOINTS[j].pos
        qdj = qd[j] if qd is not None else zero
        qddj = qdd[j] if qdd is not None else zero
        # linear acceleration of origin j: jR(j-1) (vd + U P)
        if u is not None:
            vd = _add(vd, _u_mul(u, _vec(p)))
        vd = _to_child(j, c, s, vd)
        wi = _to_child(j, c, s, w)
        wdi = _to_child(j, c, s, wd)
        w = (wi[0], wi[1], wi[2] + qdj)
        # wd = jR(j-1) wd + qdd z + wi × (qd z)
        wd = (wdi[0] + wi[1] * qdj, wdi[1] - wi[0] * qdj, wdi[2] + qddj)
        ww = _omega_products(w)
        u = _u_matrix(ww, wd)
        lk = links[j]
        f = _add(_u_mul(u, lk.ms), (lk.m * vd[0], lk.m * vd[1], lk.m * vd[2]))
        n = _add(_add(_sym_mul(lk.j, wd), _gyroscopic(lk.j, ww)), _cross(lk.ms, vd))
        forces.append(f)
        moments.append(n)
    tau = [zero] * NJ
    f_next: Vec3 | None = None
    n_next: Vec3 | None = None
    for j in reversed(range(NJ)):
        f, n = forces[j], moments[j]
        if f_next is not None and n_next is not None:
            k = j + 1
            fr = _to_parent(k, cs[k], sn[k], f_next)
            nr = _to_parent(k, cs[k], sn[k], n_next)
            f = _add(f, fr)
            n = _add(_add(n, nr), _cross_const(_JOINTS[k].pos, fr))
        tau[j] = n[2]
        f_next, n_next = f, n
    return ca.vertcat(*tau)


def crba(q: ca.SX, pi: ca.SX) -> ca.SX:
    """Composite-rigid-body algorithm: link inertia matrix M_L(q) (6×6 SX, kg m², symmetric).

    ``q`` (6, rad), ``pi`` (36, base parameters). Composite inertias are accumulated from link 6
    inwards (rotation by ``Rz(q)`` in closed form with the double angle, then a signed
    permutation, then the parallel-axis shift); column j is then the moment of the unit
    acceleration of joint j carried down to the base.
    """
    cs, sn = _cos_sin(q)
    c2 = [cs[j] * cs[j] - sn[j] * sn[j] for j in range(NJ)]
    s2 = [2.0 * (cs[j] * sn[j]) for j in range(NJ)]
    links = link_inertias(pi)
    jc = [lk.j for lk in links]
    msc = [lk.ms for lk in links]
    mc = [lk.m for lk in links]
    for j in reversed(range(1, NJ)):
        i = j - 1
        jt = _JOINTS[j]
        ms_r = _to_parent(j, cs[j], sn[j], msc[j])
        j_r = _sym_const(jt.rot, _sym_rz(c2[j], s2[j], jc[j], cs[j], sn[j]))
        j_r = _sym_add(j_r, _sym_parallel_axis(jt.pos, ms_r, mc[j]))
        jc[i] = _sym_add(jc[i], j_r)
        m_p: Vec3 = (mc[j] * jt.pos[0], mc[j] * jt.pos[1], mc[j] * jt.pos[2])
        msc[i] = _add(msc[i], _add(ms_r, m_p))
        mc[i] = mc[i] + mc[j]
    m = [[ca.SX(0.0)] * NJ for _ in range(NJ)]
    for j in range(NJ):
        # spatial force of a unit acceleration of joint j on the composite body j, in frame j
        f: Vec3 = (-msc[j][1], msc[j][0], ca.SX(0.0))
        n: Vec3 = (jc[j][2], jc[j][4], jc[j][5])
        m[j][j] = n[2]
        for k in reversed(range(j)):
            c, s = cs[k + 1], sn[k + 1]
            f = _to_parent(k + 1, c, s, f)
            n = _add(_to_parent(k + 1, c, s, n), _cross_const(_JOINTS[k + 1].pos, f))
            m[k][j] = n[2]
            m[j][k] = n[2]
    return ca.vertcat(*[ca.horzcat(*row) for row in m])


def mass_unit_acceleration(q: ca.SX, pi: ca.SX) -> ca.SX:
    """M_L(q) by the unit-acceleration method (column j = RNEA with qdd = e_j, qd = 0, g = 0).

    For comparison with :func:`crba` only (more operations); 6×6 SX, kg m².
    """
    cols = []
    for j in range(NJ):
        e = ca.SX.zeros(NJ)
        e[j] = 1.0
        cols.append(rnea(q, None, e, pi, 0.0))
    return ca.horzcat(*cols)


# ---------------------------------------------------------------------------------------------
# Kinematics of the tool centre point
# ---------------------------------------------------------------------------------------------


def _tip_position_velocity(
    q: ca.SX, qd: ca.SX | None, tcp: ca.SX
) -> tuple[ca.SX, ca.SX | None]:
    """Tool position (m) and velocity ``J qd`` (m/s) in the floor frame, by a backward recursion.

    From frame 6 down to frame 0: ``p`` is the tool centre point relative to the origin of frame
    j, in frame j, and ``v`` the tool velocity due to joints j…6, in frame j; joint j adds
    ``qd_j z × p``. Each step is one ``Rz(q_j)`` plus a signed permutation per vector.
    """
    cs, sn = _cos_sin(q)
    p: Vec3 = (tcp[0], tcp[1], tcp[2])
    v: Vec3 | None = None
    for j in reversed(range(NJ)):
        if qd is not None:
            vj: Vec3 = (-qd[j] * p[1], qd[j] * p[0], ca.SX(0.0))
            v = vj if v is None else _add(v, vj)
            v = _to_parent(j, cs[j], sn[j], v)
        p = _add(_to_parent(j, cs[j], sn[j], p), _vec(_JOINTS[j].pos))
    pos = ca.vertcat(p[0], p[1], p[2] + BASE_HEIGHT)
    return pos, (ca.vertcat(*v) if v is not None else None)


def tip_position(q: ca.SX, tcp: ca.SX) -> ca.SX:
    """Tool-centre-point position in the floor frame (3×1 SX, m).

    ``q`` (6, rad); ``tcp`` (3, m): the tool centre point in frame 6. The floor frame is frame 0
    raised by ``BASE_HEIGHT`` along z0.
    """
    return _tip_position_velocity(q, None, tcp)[0]


def frame6(q: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Pose of the flange frame 6 in the floor frame: origin ``o`` (3×1 SX, m) and rotation
    ``R`` (3×3 SX, frame 6 → floor), from :func:`tip_position`, which is affine in the point:
    ``p(q, r) = o + R r``, so ``o = p(q, 0)`` and ``R = dp/dr`` (exact, one set of sines and
    cosines for all of it). The pose of a sensor mounted on link 6.
    """
    r = ca.SX.sym("r", 3)
    return tip_position(q, ca.SX.zeros(3)), ca.jacobian(tip_position(q, r), r)


def tip_kinematics(
    q: ca.SX, qd: ca.SX, qdd: ca.SX, tcp: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Tool-centre-point position p (m), velocity v = J qd (m/s), acceleration
    a = J qdd + Jdot qd (m/s²), all 3×1 SX in the floor frame.

    ``q`` (6, rad), ``qd`` (6, rad/s), ``qdd`` (6, rad/s²), ``tcp`` (3, m, in frame 6).
    p and v by the backward recursion of :func:`_tip_position_velocity`; a as the time
    derivative of v by forward-mode AD, ``a = (dv/dq) qd + (dv/dqd) qdd`` (fewer operations
    than a forward acceleration recursion, or than AD of the position twice: see
    :func:`operation_counts`).
    """
    p, v = _tip_position_velocity(q, qd, tcp)
    assert v is not None
    a = ca.jtimes(v, ca.vertcat(q, qd), ca.vertcat(qd, qdd))
    return p, v, a


def tip_kinematics_recursive(
    q: ca.SX, qd: ca.SX, qdd: ca.SX, tcp: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """As :func:`tip_kinematics`, by the forward velocity/acceleration recursion of the frame
    origins in the moving frames, rotated back to frame 0 (comparison only)."""
    cs, sn = _cos_sin(q)
    zero = ca.SX(0.0)
    w: Vec3 = (zero, zero, zero)
    wd: Vec3 = (zero, zero, zero)
    v: Vec3 = (zero, zero, zero)
    a: Vec3 = (zero, zero, zero)
    for j in range(NJ):
        c, s, p = cs[j], sn[j], _vec(_JOINTS[j].pos)
        a = _to_child(j, c, s, _add(a, _add(_cross(wd, p), _cross(w, _cross(w, p)))))
        v = _to_child(j, c, s, _add(v, _cross(w, p)))
        wi = _to_child(j, c, s, w)
        wdi = _to_child(j, c, s, wd)
        w = (wi[0], wi[1], wi[2] + qd[j])
        wd = (wdi[0] + wi[1] * qd[j], wdi[1] - wi[0] * qd[j], wdi[2] + qdd[j])
    t: Vec3 = (tcp[0], tcp[1], tcp[2])
    wt = _cross(w, t)
    vt = _add(v, wt)
    at = _add(a, _add(_cross(wd, t), _cross(w, wt)))
    pt = t
    for j in reversed(range(NJ)):
        pt = _add(_to_parent(j, cs[j], sn[j], pt), _vec(_JOINTS[j].pos))
        vt = _to_parent(j, cs[j], sn[j], vt)
        at = _to_parent(j, cs[j], sn[j], at)
    return (
        ca.vertcat(pt[0], pt[1], pt[2] + BASE_HEIGHT),
        ca.vertcat(*vt),
        ca.vertcat(*at),
    )


def tip_kinematics_ad(
    q: ca.SX, qd: ca.SX, qdd: ca.SX, tcp: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """As :func:`tip_kinematics` but by forward-mode AD of :func:`tip_position` (comparison)."""
    p = tip_position(q, tcp)
    v = ca.jtimes(p, q, qd)
    a = ca.jtimes(v, ca.vertcat(q, qd), ca.vertcat(qd, qdd))
    return p, v, a


# ---------------------------------------------------------------------------------------------
# casadi.Function objects
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Symbols:
    """The symbolic inputs: ``q`` (6, rad), ``qd`` (6, rad/s), ``qdd`` (6, rad/s²), ``pi`` (36,
    base parameters), ``g`` (1, m/s²), ``tcp`` (3, m)."""

    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    pi: ca.SX
    g: ca.SX
    tcp: ca.SX


def symbols() -> Symbols:
    """Fresh symbolic inputs (see :class:`Symbols`)."""
    return Symbols(
        q=ca.SX.sym("q", NJ),
        qd=ca.SX.sym("qd", NJ),
        qdd=ca.SX.sym("qdd", NJ),
        pi=ca.SX.sym("pi", NPI),
        g=ca.SX.sym("g"),
        tcp=ca.SX.sym("tcp", 3),
    )


def _function(
    name: str, inputs: dict[str, ca.SX], outputs: dict[str, ca.SX], prefix: str
) -> ca.Function:
    outs = ca.cse([ca.densify(v) for v in outputs.values()])
    return ca.Function(
        prefix + name,
        list(inputs.values()),
        outs,
        list(inputs.keys()),
        list(outputs.keys()),
        {"cse": True},
    )


@lru_cache(maxsize=4)
def functions(prefix: str = "", c_layout: bool = False) -> dict[str, ca.Function]:
    """The model as :class:`casadi.Function` objects with named inputs and outputs.

    Keys (function name without ``prefix``) and signatures, all outputs dense:

    * ``rnea(q, qd, qdd, pi, g) -> tau``: tau (6, N m) = M_L qdd + c_L + g_L;
    * ``mass(q, pi) -> M``: M_L (6×6, kg m²);
    * ``bias(q, qd, pi, g) -> h``: h = c_L + g_L (6, N m);
    * ``coriolis(q, qd, pi) -> c``: c_L (6, N m);
    * ``gravity(q, pi, g) -> gL``: g_L (6, N m);
    * ``gravity_jacobian(q, pi, g) -> dgdq``: d g_L / d q (6×6, N m/rad), ``dgdq[i, j] =
      d gL_i / d q_j``;
    * ``dynamics(q, qd, pi, g) -> (M, h)``: M_L and c_L + g_L sharing subexpressions;
    * ``tip(q, qd, qdd, tcp) -> (p, v, a)``: tool position (3, m), velocity (3, m/s),
      acceleration (3, m/s²) in the floor frame;
    * ``tip_position(q, tcp) -> p``: tool position only;
    * ``frame6(q) -> (o, R)``: origin (3, m) and rotation (3×3, frame 6 → floor) of the flange
      frame 6 in the floor frame (:func:`frame6`);
    * ``tip_frame(q, qd, qdd, tcp) -> (p, a, R)``: position and acceleration of the point tcp and
      the rotation of frame 6, sharing one set of sines and cosines (the plant's accelerometer).

    ``prefix`` is prepended to every function name (``"tv800_"`` for code generation).
    ``c_layout``: if True, matrix outputs that are not symmetric (``dgdq``) are transposed so
    that CasADi's column-major storage is the C API's row-major order. Cached: the Functions are
    immutable and may be shared.
    """
    x = symbols()
    tau = rnea(x.q, x.qd, x.qdd, x.pi, x.g)
    h = rnea(x.q, x.qd, None, x.pi, x.g)
    gl = rnea(x.q, None, None, x.pi, x.g)
    c = rnea(x.q, x.qd, None, x.pi, 0.0)
    m = crba(x.q, x.pi)
    dgdq = ca.jacobian(gl, x.q)
    if c_layout:
        dgdq = dgdq.T
    p, v, a = tip_kinematics(x.q, x.qd, x.qdd, x.tcp)
    pp = tip_position(x.q, x.tcp)
    o6, r6 = frame6(x.q)
    if c_layout:
        r6 = r6.T
    q, qd, qdd, pi, g, tcp = x.q, x.qd, x.qdd, x.pi, x.g, x.tcp
    specs: dict[str, tuple[dict[str, ca.SX], dict[str, ca.SX]]] = {
        "dynamics": ({"q": q, "qd": qd, "pi": pi, "g": g}, {"M": m, "h": h}),
        "mass": ({"q": q, "pi": pi}, {"M": m}),
        "bias": ({"q": q, "qd": qd, "pi": pi, "g": g}, {"h": h}),
        "coriolis": ({"q": q, "qd": qd, "pi": pi}, {"c": c}),
        "gravity": ({"q": q, "pi": pi, "g": g}, {"gL": gl}),
        "gravity_jacobian": ({"q": q, "pi": pi, "g": g}, {"dgdq": dgdq}),
        "rnea": ({"q": q, "qd": qd, "qdd": qdd, "pi": pi, "g": g}, {"tau": tau}),
        "tip": ({"q": q, "qd": qd, "qdd": qdd, "tcp": tcp}, {"p": p, "v": v, "a": a}),
        "tip_position": ({"q": q, "tcp": tcp}, {"p": pp}),
        "frame6": ({"q": q}, {"o": o6, "R": r6}),
        "tip_frame": ({"q": q, "qd": qd, "qdd": qdd, "tcp": tcp}, {"p": p, "a": a, "R": r6}),
    }
    return {k: _function(k, i, o, prefix) for k, (i, o) in specs.items()}


def operation_counts() -> dict[str, int]:
    """Arithmetic operations (after cse) of the candidate formulations, to justify the choices.

    Keys: ``mass_crba``, ``mass_unit_acceleration``, ``mass_jacobian`` (Jacobian of
    :func:`rnea` with respect to qdd), ``dynamics_crba`` (M by CRBA plus h by RNEA),
    ``tip`` (:func:`tip_kinematics`, the one used), ``tip_recursive``, ``tip_ad``.
    """
    x = symbols()
    h = rnea(x.q, x.qd, None, x.pi, x.g)
    candidates = {
        "mass_crba": ([x.q, x.pi], [crba(x.q, x.pi)]),
        "mass_unit_acceleration": ([x.q, x.pi], [mass_unit_acceleration(x.q, x.pi)]),
        "mass_jacobian": (
            [x.q, x.pi],
            [ca.jacobian(rnea(x.q, None, x.qdd, x.pi, 0.0), x.qdd)],
        ),
        "dynamics_crba": ([x.q, x.qd, x.pi, x.g], [crba(x.q, x.pi), h]),
        "tip": ([x.q, x.qd, x.qdd, x.tcp], list(tip_kinematics(x.q, x.qd, x.qdd, x.tcp))),
        "tip_recursive": (
            [x.q, x.qd, x.qdd, x.tcp],
            list(tip_kinematics_recursive(x.q, x.qd, x.qdd, x.tcp)),
        ),
        "tip_ad": ([x.q, x.qd, x.qdd, x.tcp], list(tip_kinematics_ad(x.q, x.qd, x.qdd, x.tcp))),
    }
    return {
        k: count_operations(ca.Function(k, i, ca.cse([ca.densify(e) for e in o]), {"cse": True}))
        for k, (i, o) in candidates.items()
    }


def count_operations(f: ca.Function) -> int:
    """Number of arithmetic instructions of an SX Function (inputs, outputs, constants excluded)."""
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in skip)


def rnea_time_derivatives(
    q: ca.SX, qd: ca.SX, qdd: ca.SX, qddd: ca.SX, qdddd: ca.SX, pi: ca.SX, g: ca.SX | float
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The link torque along a trajectory and its first two time derivatives (6×1 SX each).

    ``tau = M_L(q) qdd + c_L(q, qd) + g_L(q)`` (N m, :func:`rnea`), ``tau' = d tau/dt`` (N m/s)
    and ``tau'' = d² tau/dt²`` (N m/s²) along q(t) with the derivatives ``q`` (rad) … ``qdddd``
    (rad/s⁴), by forward-mode AD (:func:`casadi.jtimes`): with x = (q, qd, qdd),
    tau' = (∂tau/∂x) x', x' = (qd, qdd, qddd); with y = (x, qddd), tau'' = (∂tau'/∂y) y',
    y' = (qd, qdd, qddd, qdddd). The elastic-joint feedforward inverts the gear through them.
    """
    tau = rnea(q, qd, qdd, pi, g)
    x = ca.vertcat(q, qd, qdd)
    tau1 = ca.jtimes(tau, x, ca.vertcat(qd, qdd, qddd))
    y = ca.vertcat(q, qd, qdd, qddd)
    tau2 = ca.jtimes(tau1, y, ca.vertcat(qd, qdd, qddd, qdddd))
    return tau, tau1, tau2


def derivative_functions(prefix: str = "") -> dict[str, ca.Function]:
    """The time-derivative functions of the model (kept apart from :func:`functions`).

    * ``rnea_derivatives(q, qd, qdd, qddd, qdddd, pi, g) -> (tau, tau1, tau2)``: the link torque
      (N m) and its 1st (N m/s) and 2nd (N m/s²) time derivatives (:func:`rnea_time_derivatives`).
    """
    x = symbols()
    qddd, qdddd = ca.SX.sym("qddd", NJ), ca.SX.sym("qdddd", NJ)
    tau, tau1, tau2 = rnea_time_derivatives(x.q, x.qd, x.qdd, qddd, qdddd, x.pi, x.g)
    inputs = {"q": x.q, "qd": x.qd, "qdd": x.qdd, "qddd": qddd, "qdddd": qdddd, "pi": x.pi, "g": x.g}
    return {"rnea_derivatives": _function("rnea_derivatives", inputs,
                                          {"tau": tau, "tau1": tau1, "tau2": tau2}, prefix)}
