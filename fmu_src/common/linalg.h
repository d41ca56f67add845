/*
 * linalg.h — small dense linear algebra for n <= LA_NMAX (row-major arrays, no allocation).
 * Header-only (static inline) so that calls with a constant n are specialised by the compiler.
 */
#ifndef FMU_LINALG_H
#define FMU_LINALG_H

/** Largest matrix dimension supported. */
#define LA_NMAX 8

#include <math.h>
#include <string.h>

/** Cholesky factor A = L L^T in place (lower triangle of a, n×n); 0 on success, -1 if A is not PD. */
static inline int la_cholesky(double *a, int n)
{
    int i, j, k;
    for (j = 0; j < n; j++) {
        double d = a[j * n + j];
        for (k = 0; k < j; k++) d -= a[j * n + k] * a[j * n + k];
        if (!(d > 0.0)) return -1; /* also catches NaN */
        d = sqrt(d);
        a[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = a[i * n + j];
            for (k = 0; k < j; k++) s -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = s / d;
        }
    }
    return 0;
}

/** Solves L L^T x = b with the factor from la_cholesky; b (n) is overwritten by x. */
static inline void la_cholesky_solve(const double *l, int n, double *b)
{
    int i, k;
    for (i = 0; i < n; i++) { /* forward: L y = b */
        double s = b[i];
        for (k = 0; k < i; k++) s -= l[i * n + k] * b[k];
        b[i] = s / l[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) { /* backward: L^T x = y */
        double s = b[i];
        for (k = i + 1; k < n; k++) s -= l[k * n + i] * b[k];
        b[i] = s / l[i * n + i];
    }
}

/** Smallest eigenvalue of the symmetric n×n matrix a (cyclic Jacobi; a is not modified). */
static inline double la_sym_min_eig(const double *a_in, int n)
{
    double a[LA_NMAX * LA_NMAX], m;
    int sweep, p, q, k;
    memcpy(a, a_in, sizeof(double) * (size_t)(n * n));
    for (sweep = 0; sweep < 60; sweep++) {
        double off = 0.0;
        for (p = 0; p < n; p++)
            for (q = p + 1; q < n; q++) off += a[p * n + q] * a[p * n + q];
        if (off < 1e-30) break;
        for (p = 0; p < n; p++)
            for (q = p + 1; q < n; q++) {
                double apq = a[p * n + q], theta, t, c, s;
                if (fabs(apq) < 1e-300) continue;
                theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                c = 1.0 / sqrt(t * t + 1.0);
                s = t * c;
                for (k = 0; k < n; k++) { /* columns p, q */
                    double akp = a[k * n + p], akq = a[k * n + q];
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for (k = 0; k < n; k++) { /* rows p, q */
                    double apk = a[p * n + k], aqk = a[q * n + k];
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
            }
    }
    m = a[0];
    for (k = 1; k < n; k++) m = fmin(m, a[k * n + k]);
    return m;
}

/** Solves A x = b by LU with partial pivoting (a, b overwritten; x in b); -1 if A is singular. */
static inline int la_lu_solve(double *a, int n, double *b)
{
    int i, j, k;
    for (k = 0; k < n; k++) {
        int piv = k;
        for (i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > fabs(a[piv * n + k])) piv = i;
        if (!(fabs(a[piv * n + k]) > 0.0)) return -1;
        if (piv != k) {
            double t;
            for (j = 0; j < n; j++) {
                t = a[k * n + j];
                a[k * n + j] = a[piv * n + j];
                a[piv * n + j] = t;
            }
            t = b[k];
            b[k] = b[piv];
            b[piv] = t;
        }
        for (i = k + 1; i < n; i++) {
            double f = a[i * n + k] / a[k * n + k];
            for (j = k; j < n; j++) a[i * n + j] -= f * a[k * n + j];
            b[i] -= f * b[k];
        }
    }
    for (i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (j = i + 1; j < n; j++) s -= a[i * n + j] * b[j];
        b[i] = s / a[i * n + i];
    }
    return 0;
}





#endif /* FMU_LINALG_H */
