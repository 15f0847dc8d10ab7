/* The digital (sampled-data) loop of fldisc.simulation.digital in C: a controller that samples
 * the state xi_k = (x_k, w_k), computes mu_k, runs its compensator as a recursion and holds the
 * plant input u_k over [t_k, t_{k+1}), while the continuous plant flows.
 *
 * Preceded by common.c (Newton's method for Phi, LU, the state checks) and completed by
 * generated functions (digital.py): phi, dphi, factors (of the singular set),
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
#define NQ (N - NX)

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
