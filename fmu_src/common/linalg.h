/*
 * linalg.h — small dense linear algebra for n <= LA_NMAX (row-major arrays, no allocation).
 */
#ifndef FMU_LINALG_H
#define FMU_LINALG_H

/** Largest matrix dimension supported. */
#define LA_NMAX 8

/** Cholesky factor A = L L^T in place (lower triangle of a, n×n); 0 on success, -1 if A is not PD. */
int la_cholesky(double *a, int n);

/** Solves L L^T x = b with the factor from la_cholesky; b (n) is overwritten by x. */
void la_cholesky_solve(const double *l, int n, double *b);

/** Smallest eigenvalue of the symmetric n×n matrix a (cyclic Jacobi; a is not modified). */
double la_sym_min_eig(const double *a, int n);

/** Solves A x = b by LU with partial pivoting (a, b overwritten; x in b); -1 if A is singular. */
int la_lu_solve(double *a, int n, double *b);

#endif /* FMU_LINALG_H */
