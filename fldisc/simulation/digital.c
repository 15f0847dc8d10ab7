/* The digital (sampled-data) loop of fldisc.simulation.digital in C: a controller that samples
 * the state xi_k = (x_k, w_k), computes mu_k, runs its compensator as a recursion and holds the
 * plant input u_k over [t_k, t_{k+1}), while the continuous plant flows.
 *
 * Completed by generated functions (digital.py): phi, dphi, factors (of the singular set),
 * feedback (alpha(y) + beta(y) v), plant_input (u from (xi, mu)), plant_rhs (f + g u of the
 * plant) and, when the system has a compensator, comp_rate (gamma + delta mu); by the macros
 * N (states of xi), NX (states of the plant), M (inputs mu), MP (plant inputs u), NF (factors);
 * and by the Runge-Kutta tableau RK_S, RK_A, RK_B of the plant's integrator (explicit, fixed
 * step, `sub` substeps per held step).
 *
 * Status codes (as in runtime.c, shared with kernel.STATUS): 0 done, 1 Newton did not converge,
 * 2 singular Jacobian, 3 non-finite value in Newton, 4 diverged, 5 a factor of the singular set
 * vanished or changed sign, 6 the control is not finite, 7 the base point lies in another
 * component of the regular set (the caller then takes that step in Python).
 */
#include <math.h>
#include <string.h>

#define NEWTON_MAXIT 30
#define NEWTON_TOL 1e-13
#define NB (NF > 0 ? NF : 1)
#define NQ (N - NX)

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

/* Phi(y) = z by Newton's method from the y given (the base point of a feedback, from xi_k). */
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
        if (res <= tol) return 0;
        if (res == INFINITY) return 3;
        if (it == NEWTON_MAXIT) return 1;
        dphi(y, p, J);
        if (lu_solve(J, r)) return 2;
        double step = 0.0, size = 0.0;
        for (int i = 0; i < N; i++) {
            y[i] -= r[i];
            double a = fabs(r[i]), b = fabs(y[i]);
            if (!(a <= step)) step = (a == a) ? a : INFINITY;
            if (b > size) size = b;
        }
        if (step == INFINITY) return 3;
        if (step <= 1e-15 * (1.0 + size) && res <= 1e4 * tol) return 0;
    }
    return 1;
}

/* 0 when every factor of the singular set has, at x, the sign it has at xi_0 (with margin). */
static int same_component(const double *x, const double *p, const double *signs, double stol) {
#if NF > 0
    double s[NB];
    factors(x, p, s);
    double tol = stol * (1.0 + maxabs(x, N));
    for (int j = 0; j < NF; j++) if (!(s[j] * signs[j] > tol)) return 5;
#else
    (void)x; (void)p; (void)signs; (void)stol;
#endif
    return 0;
}

static int check_state(const double *x, const double *p, const double *signs, double bound, double stol) {
    if (!(maxabs(x, N) <= bound)) return 4;
    return same_component(x, p, signs, stol);
}

static void store_x(double *X, const double *x, long k, long ph, long K, long every) {
    if (ph == 0) memcpy(X + (k / every) * N, x, sizeof(double) * N);
    else if (k == K) memcpy(X + ((K + every - 1) / every) * N, x, sizeof(double) * N);
}

static void store_u(double *U, const double *u, long k, long ph, long every) {
    if (ph == 0) memcpy(U + (k / every) * M, u, sizeof(double) * M);
}

/* The plant over one held step of length h: `sub` steps of the explicit Runge-Kutta method
 * RK_S/RK_A/RK_B with u constant. x has NX entries and is updated in place. */
static int flow(double *x, const double *u, double h, long sub, const double *p) {
    double k[RK_S][NX], y[NX];
    const double dt = h / (double)sub;
    for (long s = 0; s < sub; s++) {
        plant_rhs(x, u, p, k[0]);
        for (int i = 1; i < RK_S; i++) {
            for (int j = 0; j < NX; j++) {
                double a = 0.0;
                for (int l = 0; l < i; l++) a += RK_A[i][l] * k[l][j];
                y[j] = x[j] + dt * a;
            }
            plant_rhs(y, u, p, k[i]);
        }
        for (int j = 0; j < NX; j++) {
            double b = 0.0;
            for (int l = 0; l < RK_S; l++) b += RK_B[l] * k[l][j];
            x[j] += dt * b;
        }
    }
    return all_finite(x, NX);
}

/* One held step for tests and for the Python side: x (N) -> xn (N) under mu. */
int digital_step(const double *x, const double *mu, double h, long sub, const double *p, double *xn) {
    double u[MP];
    plant_input(x, mu, p, u);
    memcpy(xn, x, sizeof(double) * N);
    if (!flow(xn, u, h, sub, p)) return 4;
#if NQ > 0
    double r[NQ];
    comp_rate(x, mu, p, r);
    for (int j = 0; j < NQ; j++) xn[NX + j] = x[NX + j] + h * r[j];
#endif
    return all_finite(xn, N) ? 0 : 4;
}

/* The digital loop of one trajectory from step k0 (state xc, updated in place) to step K:
 *   z_k = Phi(xi_k), v_k = K z_k (+ C[k]), mu_k = feedback(xi_k, v_k), or, with `base`,
 *   mu_k = feedback(y_k, v_k) at the base point Phi(y_k) = P z_k + PB v_k (Newton from xi_k);
 *   u_k = plant_input(xi_k, mu_k) held while the plant flows; w_{k+1} = w_k + h comp_rate.
 * Returns the step index of the state left in xc (the last good one, or for status 4/5 the
 * bad one) and sets *status. */
long digital_loop(double *xc, long k0, long K, long every, double h, long sub, const double *kv,
                  const double *C, int base, const double *P, const double *PB, const double *p,
                  const double *signs, double bound, double stol, double *X, double *U, int *status) {
    double x[N], xn[N], z[N], v[M], mu[M], y[N], zeta[N];
    long ph = k0 % every;
    memcpy(x, xc, sizeof x);
    for (long k = k0; k < K; k++) {
        phi(x, p, z);
        for (int i = 0; i < M; i++) {
            double s = C ? C[k * M + i] : 0.0;
            for (int j = 0; j < N; j++) s += kv[i * N + j] * z[j];
            v[i] = s;
        }
        if (base) {
            for (int i = 0; i < N; i++) {
                double s = 0.0;
                for (int j = 0; j < N; j++) s += P[i * N + j] * z[j];
                for (int j = 0; j < M; j++) s += PB[i * M + j] * v[j];
                zeta[i] = s;
            }
            memcpy(y, x, sizeof y);
            int c = newton_phi(zeta, y, p);
            if (c) { memcpy(xc, x, sizeof x); *status = c; return k; }
            if (same_component(y, p, signs, stol)) { memcpy(xc, x, sizeof x); *status = 7; return k; }
            feedback(y, v, p, mu);
        } else {
            feedback(x, v, p, mu);
        }
        if (!all_finite(mu, M)) { memcpy(xc, x, sizeof x); *status = 6; return k; }
        store_u(U, mu, k, ph, every);
        ph = (ph + 1 == every) ? 0 : ph + 1;
        if (digital_step(x, mu, h, sub, p, xn)) {
            memcpy(xc, xn, sizeof xn); *status = 4; return k + 1;
        }
        int s = check_state(xn, p, signs, bound, stol);
        if (s) { memcpy(xc, xn, sizeof xn); *status = s; return k + 1; }
        memcpy(x, xn, sizeof x);
        store_x(X, x, k + 1, ph, K, every);
    }
    memcpy(xc, x, sizeof x);
    *status = 0;
    return K;
}

/* Every row of a batch: XC (R x N) holds the initial states and, on return, each row's last
 * state; X (R x rows x N), U (R x urows x M) the stored states and controls. */
void digital_batch(long R, double *XC, long K, long every, double h, long sub, const double *kv,
                   const double *C, int base, const double *P, const double *PB, const double *p,
                   const double *signs, const double *bounds, double stol, double *X, double *U,
                   int *status, long *kend) {
    long rows = (K + every - 1) / every + 1, urows = rows - 1;
    for (long r = 0; r < R; r++) {
        double *x = XC + r * N;
        memcpy(X + r * rows * N, x, sizeof(double) * N);
        kend[r] = digital_loop(x, 0, K, every, h, sub, kv, C, base, P, PB, p, signs + r * NB, bounds[r],
                               stol, X + r * rows * N, U + r * urows * M, status + r);
    }
}
