/* What both generated-C loops of fldisc.simulation share (prepended to runtime.c and to
 * digital.c by kernel.py and digital.py): max-norm and finiteness checks, LU with partial
 * pivoting, Newton's method for Phi(y) = z, the state checks (bound, component of the regular
 * set) and the storage of every `every`-th step. Completed by the generated functions phi, dphi
 * and factors, by the macros N (states), M (inputs) and NF (factors of the singular set), and
 * optionally by SPARSE_SOLVE, a generated solver for DPhi that touches only its structural
 * nonzeros. Preceded by fldisc_kernel.h (the argument structs and the status enum fk_status).
 */
#include <math.h>
#include <string.h>

#define NEWTON_MAXIT 30
#define NEWTON_TOL 1e-13
#define NB (NF > 0 ? NF : 1)

/* max |a_i|, or +infinity when an entry is NaN or infinite. */
static double maxabs(const double *a, int n) {
    double m = 0.0;
    for (int i = 0; i < n; i++) { double v = fabs(a[i]); if (!(v <= m)) m = (v == v) ? v : INFINITY; }
    return m;
}

static int all_finite(const double *a, int n) {
    for (int i = 0; i < n; i++) if (!isfinite(a[i])) return 0;
    return 1;
}

/* Solve A y = b in place (b becomes y) by LU with partial pivoting; A is N x N, row-major. */
static int lu_solve(double *A, double *b) {
    for (int k = 0; k < N; k++) {
        int piv = k; double big = fabs(A[k * N + k]);
        for (int i = k + 1; i < N; i++) { double a = fabs(A[i * N + k]); if (a > big) { big = a; piv = i; } }
        if (!(big > 0.0)) return 1;
        if (piv != k) {
            for (int j = 0; j < N; j++) { double t = A[k * N + j]; A[k * N + j] = A[piv * N + j]; A[piv * N + j] = t; }
            double t = b[k]; b[k] = b[piv]; b[piv] = t;
        }
        for (int i = k + 1; i < N; i++) {
            double f = A[i * N + k] / A[k * N + k];
            if (f != 0.0) { for (int j = k + 1; j < N; j++) A[i * N + j] -= f * A[k * N + j]; b[i] -= f * b[k]; }
        }
    }
    for (int i = N - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < N; j++) s -= A[i * N + j] * b[j];
        b[i] = s / A[i * N + i];
    }
    return 0;
}

/* Phi(y) = z by Newton's method from the y given (a prediction of the next state, or the base
 * point of a feedback). */
static int newton_phi(const double *z, double *y, const double *p) {
    double r[N], J[N * N];
    double tol = NEWTON_TOL * (1.0 + maxabs(z, N));
    for (int it = 0; it <= NEWTON_MAXIT; it++) {
        phi(y, p, r);
        double res = 0.0;
        for (int i = 0; i < N; i++) {
            r[i] -= z[i];
            double a = fabs(r[i]);
            if (!(a <= res)) res = (a == a) ? a : INFINITY;
        }
        if (res <= tol) return FK_DONE;
        if (res == INFINITY) return FK_NOT_FINITE;
        if (it == NEWTON_MAXIT) return FK_NO_CONVERGENCE;
#ifdef SPARSE_SOLVE
        if (SPARSE_SOLVE(y, p, r)) { dphi(y, p, J); if (lu_solve(J, r)) return FK_SINGULAR; }
#else
        dphi(y, p, J);
        if (lu_solve(J, r)) return FK_SINGULAR;
#endif
        double step = 0.0, size = 0.0;
        for (int i = 0; i < N; i++) {
            y[i] -= r[i];
            double a = fabs(r[i]), b = fabs(y[i]);
            if (!(a <= step)) step = (a == a) ? a : INFINITY;
            if (b > size) size = b;
        }
        if (step == INFINITY) return FK_NOT_FINITE;
        /* at machine precision the residual stops shrinking: accept a stagnated tiny update */
        if (step <= 1e-15 * (1.0 + size) && res <= 1e4 * tol) return FK_DONE;
    }
    return FK_NO_CONVERGENCE;
}

/* 0 when every factor of the singular set has, at x, the sign it has at xi_0 (with margin). */
static int same_component(const double *x, const double *p, const double *signs, double stol) {
#if NF > 0
    double s[NB];
    factors(x, p, s);
    double tol = stol * (1.0 + maxabs(x, N));
    for (int j = 0; j < NF; j++) if (!(s[j] * signs[j] > tol)) return FK_FACTOR;
#else
    (void)x; (void)p; (void)signs; (void)stol;
#endif
    return FK_DONE;
}

static int check_state(const double *x, const double *p, const double *signs, double bound, double stol) {
    if (!(maxabs(x, N) <= bound)) return FK_DIVERGED;
    return same_component(x, p, signs, stol);
}

/* Storage: with stride `every`, row j of X holds the state of step min(j*every, K), and row j
 * of U the control of step j*every (< K).  `ph` is the phase k mod every of step k, kept
 * incrementally so that no division is done per step. */
static void store_x(double *X, const double *x, long k, long ph, long K, long every) {
    if (ph == 0) memcpy(X + (k / every) * N, x, sizeof(double) * N);
    else if (k == K) memcpy(X + ((K + every - 1) / every) * N, x, sizeof(double) * N);
}

/* The rows L of x_out per trajectory: steps 0, every, 2 every, ..., and the last step K. */
static long kept_states(const fk_loop_args *a) {
    return (a->steps + a->every - 1) / a->every + 1;
}

static void store_u(double *U, const double *u, long k, long ph, long every) {
    if (ph == 0) memcpy(U + (k / every) * M, u, sizeof(double) * M);
}

