/*
 * taylor.h — truncated Taylor-series arithmetic (forward-mode automatic differentiation of
 * order TAY_N - 1 = 4), used to differentiate the closed-form inverse kinematics analytically.
 *
 * A Tay holds the normalised Taylor coefficients of a function of time f about the current time t:
 *
 *     f(t + e) = c[0] + c[1] e + c[2] e^2 + c[3] e^3 + c[4] e^4 + O(e^5),   c[k] = f^(k)(t) / k!
 *
 * Each operation below returns the coefficients of the result exactly (up to rounding) from the
 * coefficients of its arguments by the standard recurrences (Griewank & Walther, "Evaluating
 * Derivatives", ch. 13), so a chain of them gives the derivatives up to the 4th of a composite
 * function without any finite difference. The unit of c[k] is the unit of f per s^k.
 * Header-only (static inline) so that the small loops are unrolled; no state.
 */
#ifndef TG_TAYLOR_H
#define TG_TAYLOR_H

#include <math.h>

/** Number of Taylor coefficients kept (orders 0 … TAY_N - 1). */
#define TAY_N 5

/** A truncated Taylor series in time: c[k] = f^(k)(t) / k! (unit of f per s^k). */
typedef struct Tay {
    double c[TAY_N]; /**< normalised Taylor coefficients, order 0 (value) to TAY_N - 1 */
} Tay;

/** The constant a (all derivatives zero). */
static inline Tay tay_const(double a)
{
    Tay r = {{0.0}};
    r.c[0] = a;
    return r;
}

/** a + b. */
static inline Tay tay_add(Tay a, Tay b)
{
    int k;
    for (k = 0; k < TAY_N; k++) a.c[k] += b.c[k];
    return a;
}

/** a - b. */
static inline Tay tay_sub(Tay a, Tay b)
{
    int k;
    for (k = 0; k < TAY_N; k++) a.c[k] -= b.c[k];
    return a;
}

/** s a for a constant s. */
static inline Tay tay_scale(double s, Tay a)
{
    int k;
    for (k = 0; k < TAY_N; k++) a.c[k] *= s;
    return a;
}

/** a + s for a constant s. */
static inline Tay tay_shift(Tay a, double s)
{
    a.c[0] += s;
    return a;
}

/** a b (Cauchy product, truncated). */
static inline Tay tay_mul(Tay a, Tay b)
{
    Tay r;
    int k, j;
    for (k = 0; k < TAY_N; k++) {
        double s = 0.0;
        for (j = 0; j <= k; j++) s += a.c[j] * b.c[k - j];
        r.c[k] = s;
    }
    return r;
}

/** a / b (b.c[0] != 0): r_k = (a_k - sum_{j=1..k} b_j r_{k-j}) / b_0. */
static inline Tay tay_div(Tay a, Tay b)
{
    Tay r;
    int k, j;
    for (k = 0; k < TAY_N; k++) {
        double s = a.c[k];
        for (j = 1; j <= k; j++) s -= b.c[j] * r.c[k - j];
        r.c[k] = s / b.c[0];
    }
    return r;
}

/** sqrt(a) (a.c[0] > 0): r_k = (a_k - sum_{j=1..k-1} r_j r_{k-j}) / (2 r_0). */
static inline Tay tay_sqrt(Tay a)
{
    Tay r;
    int k, j;
    r.c[0] = sqrt(a.c[0]);
    for (k = 1; k < TAY_N; k++) {
        double s = a.c[k];
        for (j = 1; j < k; j++) s -= r.c[j] * r.c[k - j];
        r.c[k] = s / (2.0 * r.c[0]);
    }
    return r;
}

/** sin(a) and cos(a) together: s' = c a', c' = -s a', i.e. k s_k = sum_{j=1..k} j a_j c_{k-j}. */
static inline void tay_sincos(Tay a, Tay *s, Tay *c)
{
    int k, j;
    s->c[0] = sin(a.c[0]);
    c->c[0] = cos(a.c[0]);
    for (k = 1; k < TAY_N; k++) {
        double ss = 0.0, cc = 0.0;
        for (j = 1; j <= k; j++) {
            ss += j * a.c[j] * c->c[k - j];
            cc -= j * a.c[j] * s->c[k - j];
        }
        s->c[k] = ss / k;
        c->c[k] = cc / k;
    }
}

/** Time derivative of a, truncated: (a')_k = (k + 1) a_{k+1}; the top coefficient becomes 0. */
static inline Tay tay_deriv(Tay a)
{
    Tay r;
    int k;
    for (k = 0; k + 1 < TAY_N; k++) r.c[k] = (k + 1) * a.c[k + 1];
    r.c[TAY_N - 1] = 0.0;
    return r;
}

/**
 * atan2(y, x) with the value shifted by a multiple of 2 pi to lie within pi of `near` (rad):
 * the derivative is (x y' - y x') / (x^2 + y^2), integrated term by term (theta_k = g_{k-1} / k).
 * Requires x^2 + y^2 > 0 at the expansion point. Positive scaling of (x, y) does not change it.
 */
static inline Tay tay_atan2(Tay y, Tay x, double near)
{
    const double two_pi = 6.283185307179586476925287;
    Tay g = tay_div(tay_sub(tay_mul(x, tay_deriv(y)), tay_mul(y, tay_deriv(x))),
                    tay_add(tay_mul(x, x), tay_mul(y, y)));
    Tay r;
    int k;
    r.c[0] = atan2(y.c[0], x.c[0]);
    r.c[0] += two_pi * floor((near - r.c[0]) / two_pi + 0.5);
    for (k = 1; k < TAY_N; k++) r.c[k] = g.c[k - 1] / k;
    return r;
}

/** The k-th time derivative of a (unit of a per s^k): k! c[k]. */
static inline double tay_derivative(const Tay *a, int k)
{
    static const double factorial[TAY_N] = {1.0, 1.0, 2.0, 6.0, 24.0};
    return factorial[k] * a->c[k];
}

#endif /* TG_TAYLOR_H */
