/*
 * kinematics.c — TV800 frames, tool-centre-point Jacobian, bias acceleration and the analytic
 * inverse kinematics on Taylor series (see kinematics.h for the equations). No state.
 */
#include "kinematics.h"

#include <math.h>

/** Half pi. */
#define TG_HALF_PI 1.57079632679489661923

/** Khalil–Kleinfinger rows (gamma rad, b m, alpha rad, d m, r m) of joints 1…6 (tv800_geometry.md). */
static const double KK[TG_NJ][5] = {
    {0.0, 0.0, 0.0, 0.0, 0.0},
    {0.0, 0.0, -TG_HALF_PI, TG_D2, 0.0},
    {-TG_HALF_PI, 0.0, 0.0, TG_D3, 0.0},
    {-TG_HALF_PI, 0.0, -TG_HALF_PI, TG_A3, TG_R4},
    {0.0, 0.0, TG_HALF_PI, 0.0, 0.0},
    {0.0, 0.0, -TG_HALF_PI, 0.0, 0.0},
};

/* ---------------------------------------------------------------- small 3-vector helpers */

/** R <- R Rz(a) for a row-major 3x3 rotation R (a in rad). */
static void post_rz(double R[9], double a)
{
    const double c = cos(a), s = sin(a);
    int i;
    for (i = 0; i < 3; i++) {
        const double x = R[3 * i], y = R[3 * i + 1];
        R[3 * i] = c * x + s * y;
        R[3 * i + 1] = -s * x + c * y;
    }
}

/** R <- R Rx(a) for a row-major 3x3 rotation R (a in rad). */
static void post_rx(double R[9], double a)
{
    const double c = cos(a), s = sin(a);
    int i;
    for (i = 0; i < 3; i++) {
        const double y = R[3 * i + 1], z = R[3 * i + 2];
        R[3 * i + 1] = c * y + s * z;
        R[3 * i + 2] = -s * y + c * z;
    }
}

/** o <- o + R (x, y, z): moves point o by a displacement given in the frame of rotation R (m). */
static void move(double o[3], const double R[9], double x, double y, double z)
{
    int i;
    for (i = 0; i < 3; i++) o[i] += R[3 * i] * x + R[3 * i + 1] * y + R[3 * i + 2] * z;
}

/** c = a x b (cross product). */
static void cross(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

void tg_chain(const double q[TG_NJ], const double tcp[3], TGChain *ch)
{
    double Rc[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, oc[3] = {0.0, 0.0, TG_BASE_HEIGHT};
    int j, i;
    for (j = 0; j < TG_NJ; j++) {
        post_rz(Rc, KK[j][0]);
        move(oc, Rc, 0.0, 0.0, KK[j][1]);
        post_rx(Rc, KK[j][2]);
        move(oc, Rc, KK[j][3], 0.0, 0.0);
        post_rz(Rc, q[j]);
        move(oc, Rc, 0.0, 0.0, KK[j][4]);
        for (i = 0; i < 9; i++) ch->R[j][i] = Rc[i];
        for (i = 0; i < 3; i++) ch->o[j][i] = oc[i];
    }
    for (i = 0; i < 3; i++) ch->p[i] = oc[i];
    move(ch->p, Rc, tcp[0], tcp[1], tcp[2]);
}

void tg_jacobian(const TGChain *ch, double J[36])
{
    int j, i;
    for (j = 0; j < TG_NJ; j++) {
        const double z[3] = {ch->R[j][2], ch->R[j][5], ch->R[j][8]}; /* joint axis z_j */
        const double d[3] = {ch->p[0] - ch->o[j][0], ch->p[1] - ch->o[j][1], ch->p[2] - ch->o[j][2]};
        double v[3];
        cross(z, d, v);
        for (i = 0; i < 3; i++) {
            J[i * 6 + j] = v[i];
            J[(i + 3) * 6 + j] = z[i];
        }
    }
}

void tg_bias_acceleration(const TGChain *ch, const double qd[TG_NJ], double bias[6])
{
    double w[3] = {0.0, 0.0, 0.0};   /* angular velocity of the previous body (rad/s) */
    double al[3] = {0.0, 0.0, 0.0};  /* its angular acceleration with qdd = 0 (rad/s^2) */
    double a[3] = {0.0, 0.0, 0.0};   /* acceleration of the previous frame origin (m/s^2) */
    double prev[3] = {0.0, 0.0, TG_BASE_HEIGHT}; /* previous frame origin (m) */
    double t1[3], t2[3], d[3];
    int j, i;
    for (j = 0; j <= TG_NJ; j++) {
        /* origin of frame j+1 (or the tool centre point) is fixed in the previous body */
        const double *x = j < TG_NJ ? ch->o[j] : ch->p;
        for (i = 0; i < 3; i++) d[i] = x[i] - prev[i];
        cross(al, d, t1);
        cross(w, d, t2);
        cross(w, t2, d);
        for (i = 0; i < 3; i++) {
            a[i] += t1[i] + d[i];
            prev[i] = x[i];
        }
        if (j == TG_NJ) break;
        {
            const double zq[3] = {ch->R[j][2] * qd[j], ch->R[j][5] * qd[j], ch->R[j][8] * qd[j]}; /* z_j qd_j */
            cross(w, zq, t1); /* d(z_j)/dt qd_j: the axis is carried by the previous body */
            for (i = 0; i < 3; i++) {
                al[i] += t1[i];
                w[i] += zq[i];
            }
        }
    }
    for (i = 0; i < 3; i++) {
        bias[i] = a[i];
        bias[3 + i] = al[i];
    }
}

/* ---------------------------------------------------------------- inverse kinematics */

/** a shifted by a multiple of 2 pi to lie within pi of near (rad). */
static Tay wrap_near(Tay a, double near)
{
    const double two_pi = 6.283185307179586476925287;
    a.c[0] += two_pi * floor((near - a.c[0]) / two_pi + 0.5);
    return a;
}

TGIKStatus tg_ik(const TGArmConfig *cfg, const Tay p[3], Tay q[TG_NJ], TGIKInfo *info)
{
    const double *R = cfg->R06;
    const double l = hypot(TG_A3, TG_R4), beta = atan2(TG_A3, TG_R4);
    const double side = cfg->back ? -1.0 : 1.0, elbow = cfg->elbow_down ? -1.0 : 1.0;
    const double sigma = cfg->wrist_flip ? -1.0 : 1.0;
    TGIKInfo loc;
    Tay w[3], r, x, z, c, sphi, s1, c1, ss, cs, y23, y33, w13, w31, w32, w33, s5;
    int i;
    if (!info) info = &loc;
    info->r_axis = info->reach = info->cos_phi = info->sin_phi = info->sin_q5 = 0.0;
    /* wrist centre relative to frame 0: w = p - base - R06 tcp (orientation constant) */
    for (i = 0; i < 3; i++)
        w[i] = tay_shift(p[i], -(i == 2 ? TG_BASE_HEIGHT : 0.0) -
                                   (R[3 * i] * cfg->tcp[0] + R[3 * i + 1] * cfg->tcp[1] + R[3 * i + 2] * cfg->tcp[2]));
    r = tay_sqrt(tay_add(tay_mul(w[0], w[0]), tay_mul(w[1], w[1])));
    info->r_axis = r.c[0];
    if (!(r.c[0] > 1e-9)) return TG_IK_SHOULDER;
    q[0] = tay_atan2(tay_scale(side, w[1]), tay_scale(side, w[0]), cfg->near[0]);
    /* planar two-link problem in the x1-z1 plane, from the joint-2 axis */
    x = tay_shift(tay_scale(side, r), -TG_D2);
    z = w[2];
    info->reach = hypot(x.c[0], z.c[0]);
    c = tay_scale(1.0 / (2.0 * TG_D3 * l),
                  tay_shift(tay_add(tay_mul(x, x), tay_mul(z, z)), -(TG_D3 * TG_D3 + l * l)));
    info->cos_phi = c.c[0];
    if (!(fabs(c.c[0]) < 1.0)) return TG_IK_REACH;
    sphi = tay_scale(elbow, tay_sqrt(tay_sub(tay_const(1.0), tay_mul(c, c))));
    info->sin_phi = sphi.c[0];
    q[2] = tay_shift(tay_atan2(sphi, c, 0.0), beta);
    q[1] = wrap_near(tay_sub(tay_atan2(x, z, 0.0),
                             tay_atan2(tay_scale(l, sphi), tay_shift(tay_scale(l, c), TG_D3), 0.0)),
                     cfg->near[1]);
    /* wrist: W = C34^T R03^T R06 with R03 = Rz(q1) Rx(-pi/2) Rz(s), s = q2 + q3 - pi/2:
     *   R03 = [c1 cs, -c1 ss, -s1; s1 cs, -s1 ss, c1; -ss, -cs, 0], C34^T = [0 -1 0; 0 0 -1; 1 0 0]
     *   so W1. = -Y2., W2. = -Y3., W3. = Y1. with Y = R03^T R06. */
    tay_sincos(q[0], &s1, &c1);
    tay_sincos(tay_shift(tay_add(q[1], q[2]), -TG_HALF_PI), &ss, &cs);
    {
        /* columns of R03 as series: first (c1 cs, s1 cs, -ss), second (-c1 ss, -s1 ss, -cs), third (-s1, c1, 0) */
        const Tay c1cs = tay_mul(c1, cs), s1cs = tay_mul(s1, cs), c1ss = tay_mul(c1, ss), s1ss = tay_mul(s1, ss);
        /* Y_ij = sum_k R03_ki R06_kj */
        Tay y11 = tay_add(tay_add(tay_scale(R[0], c1cs), tay_scale(R[3], s1cs)), tay_scale(-R[6], ss));
        Tay y12 = tay_add(tay_add(tay_scale(R[1], c1cs), tay_scale(R[4], s1cs)), tay_scale(-R[7], ss));
        Tay y13 = tay_add(tay_add(tay_scale(R[2], c1cs), tay_scale(R[5], s1cs)), tay_scale(-R[8], ss));
        y23 = tay_add(tay_add(tay_scale(-R[2], c1ss), tay_scale(-R[5], s1ss)), tay_scale(-R[8], cs));
        y33 = tay_add(tay_scale(-R[2], s1), tay_scale(R[5], c1));
        w13 = tay_scale(-1.0, y23);
        w33 = y13;
        w31 = y11;
        w32 = y12;
    }
    {
        const Tay w23 = tay_scale(-1.0, y33);
        s5 = tay_scale(sigma, tay_sqrt(tay_add(tay_mul(w13, w13), tay_mul(w23, w23))));
        info->sin_q5 = s5.c[0];
        if (!(fabs(s5.c[0]) > 1e-9)) return TG_IK_WRIST;
        q[4] = tay_atan2(s5, w33, 0.0);
        q[3] = tay_atan2(tay_scale(-sigma, w23), tay_scale(-sigma, w13), cfg->near[3]);
        q[5] = tay_atan2(tay_scale(-sigma, w32), tay_scale(sigma, w31), cfg->near[5]);
    }
    return TG_IK_OK;
}
