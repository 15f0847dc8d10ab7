/* The digital (sampled-data) loop of fldisc.simulation.digital in C: a controller that samples
 * the state xi_k = (x_k, w_k), computes mu_k, runs its compensator as a recursion and holds the
 * plant input u_k over [t_k, t_{k+1}), while the continuous plant flows.
 *
 * Preceded by fldisc_kernel.h (the argument structs, the status enum fk_status) and common.c
 * (Newton's method for Phi, LU, the state checks) and completed by
 * generated functions (digital.py): phi, dphi, factors (of the singular set),
 * feedback (alpha(y) + beta(y) v), plant_input (u from (xi, mu)), plant_rhs (f + g u of the
 * plant) and, when the system has a compensator, comp_rate (gamma + delta mu); by the macros
 * N (states of xi), NX (states of the plant), M (inputs mu), MP (plant inputs u), NF (factors);
 * and by the Runge-Kutta tableau RK_S, RK_A, RK_B of the plant's integrator (explicit, fixed
 * step, `sub` substeps per held step).
 *
 * A loop returning FK_OTHER_COMPONENT found the base point in another component of the regular
 * set: the caller then takes that step in Python.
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

/* One held step x (N) -> xn (N) under mu: FK_DONE, or FK_DIVERGED when it is not finite. */
static int held_step(const double *x, const double *mu, double h, long sub, const double *p, double *xn) {
    double u[MP];
    plant_input(x, mu, p, u);
    memcpy(xn, x, sizeof(double) * N);
    if (!flow(xn, u, h, sub, p)) return FK_DIVERGED;
#if NQ > 0
    double r[NQ];
    comp_rate(x, mu, p, r);
    for (int j = 0; j < NQ; j++) xn[NX + j] = x[NX + j] + h * r[j];
#endif
    return all_finite(xn, N) ? FK_DONE : FK_DIVERGED;
}

/* One held step for tests and for the Python side. */
long digital_step(const fk_step_args *a) {
    return *a->status = held_step(a->x, a->mu, a->h, a->substeps, a->params, a->x_next);
}

/* The digital loop of one trajectory from step k0 (state xc, updated in place) to step K:
 *   z_k = Phi(xi_k), v_k = K z_k (+ C[k]), mu_k = feedback(xi_k, v_k), or, with `base`,
 *   mu_k = feedback(y_k, v_k) at the base point Phi(y_k) = P z_k + PB v_k (Newton from xi_k);
 *   u_k = plant_input(xi_k, mu_k) held while the plant flows; w_{k+1} = w_k + h comp_rate.
 * Returns the step index of the state left in xc (the last good one, or for status 4/5 the
 * bad one) and sets *status. */
static long digital_loop(double *xc, long k0, long K, long every, double h, long sub, const double *kv,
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
            if (same_component(y, p, signs, stol)) { memcpy(xc, x, sizeof x); *status = FK_OTHER_COMPONENT; return k; }
            feedback(y, v, p, mu);
        } else {
            feedback(x, v, p, mu);
        }
        if (!all_finite(mu, M)) { memcpy(xc, x, sizeof x); *status = FK_CONTROL; return k; }
        store_u(U, mu, k, ph, every);
        ph = (ph + 1 == every) ? 0 : ph + 1;
        if (held_step(x, mu, h, sub, p, xn)) { memcpy(xc, xn, sizeof xn); *status = FK_DIVERGED; return k + 1; }
        int s = check_state(xn, p, signs, bound, stol);
        if (s) { memcpy(xc, xn, sizeof xn); *status = s; return k + 1; }
        memcpy(x, xn, sizeof x);
        store_x(X, x, k + 1, ph, K, every);
    }
    memcpy(xc, x, sizeof x);
    *status = FK_DONE;
    return K;
}

/* Rows r = 0..R-1, each from its own state xc[r] at step k0 into its block of x_out and u_out
 * (see fk_loop_args). Returns the number of rows that stopped early. */
long digital_loop_rows(const fk_loop_args *a) {
    long lx = kept_states(a), failed = 0;
    for (long r = 0; r < a->rows; r++) {
        double *x = a->xc + r * N, *X = a->x_out + r * lx * N;
        int st = FK_DONE;
        if (a->k0 == 0) memcpy(X, x, sizeof(double) * N);
        a->kend[r] = digital_loop(x, a->k0, a->steps, a->every, a->h, a->substeps, a->gain, a->offsets,
                                  a->with_base, a->base_p, a->base_pb, a->params, a->signs + r * NB, a->bounds[r],
                                  a->stol, X, a->u_out + r * (lx - 1) * M, &st);
        failed += ((a->status[r] = st) != FK_DONE);
    }
    return failed;
}
