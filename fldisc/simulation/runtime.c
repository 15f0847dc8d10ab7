/* The closed loops of fldisc.simulation in C.  This file is completed by generated functions
 * (see kernel.py): phi, dphi, factors, law, target, feedback, preceded by fldisc_kernel.h (the
 * argument struct fk_loop_args and the status enum fk_status) and common.c (Newton's method for
 * Phi, LU, the state checks); and by the macros
 * N (states), M (inputs), NF (factors of the singular set), EXPLICIT (1 when the scheme's step
 * is x_{k+1} = target(x_k, u_k); 0 when it is Phi(x_{k+1}) = target(x_k, u_k)), and optionally
 * SPARSE_SOLVE, a generated solver for DPhi that touches only its structural nonzeros.
 *
 * A loop returning FK_OTHER_COMPONENT found Newton's root in another component of the regular
 * set than the state it started from (a branch jump): the caller retries the step by
 * continuation.
 */
/* The start of Newton's method for x_{k+1}: the quadratic extrapolation 3x_k - 3x_{k-1} + x_{k-2}
 * of the last three states once there are three (an O(h^3) prediction), else x_k. */
static void predict(double *y, const double *x, const double *x1, const double *x2, long have) {
    if (have >= 2) for (int i = 0; i < N; i++) y[i] = 3.0 * (x[i] - x1[i]) + x2[i];
    else memcpy(y, x, sizeof(double) * N);
}

static void shift(double *x2, double *x1, const double *x) {
    memcpy(x2, x1, sizeof(double) * N);
    memcpy(x1, x, sizeof(double) * N);
}

/* One trajectory of the closed loop u_k = law(x_k) (mu = alpha + beta K Phi), from x_{k0} = xc
 * to step K.  On return xc holds the last good state (or, for status 4/5, the bad state),
 * and the value is the step index of that state. */
static long closed_loop(double *xc, long k0, long K, long every, double h, const double *kv, const double *C,
                 const double *p, const double *signs, double bound, double stol, double *X, double *U,
                 int *status) {
    double x[N], xn[N], u[M], t[N], x1[N], x2[N], z[N], v[M];
    long have = 0, ph = k0 % every;
    memcpy(x, xc, sizeof x);
    for (long k = k0; k < K; k++, have++) {
        if (C) {  /* v_k = K Phi(x_k) + c_k, mu_k = alpha(x_k) + beta(x_k) v_k */
            phi(x, p, z);
            for (int i = 0; i < M; i++) {
                double s = C[k * M + i];
                for (int j = 0; j < N; j++) s += kv[i * N + j] * z[j];
                v[i] = s;
            }
            feedback(x, v, p, u);
        } else {
            law(x, kv, p, u);
        }
        if (!all_finite(u, M)) { memcpy(xc, x, sizeof x); *status = FK_CONTROL; return k; }
        store_u(U, u, k, ph, every);
        ph = (ph + 1 == every) ? 0 : ph + 1;
        target(x, u, &h, p, t);
#if EXPLICIT
        memcpy(xn, t, sizeof xn);
#else
        predict(xn, x, x1, x2, have);
        int c = newton_phi(t, xn, p);
        if (c && have >= 2) { memcpy(xn, x, sizeof xn); c = newton_phi(t, xn, p); }
        if (c) { memcpy(xc, x, sizeof x); *status = c; return k; }
#endif
        int s = check_state(xn, p, signs, bound, stol);
        if (s == FK_FACTOR && !EXPLICIT) { memcpy(xc, x, sizeof x); *status = FK_OTHER_COMPONENT; return k; }
        if (s) { memcpy(xc, xn, sizeof xn); *status = s; return k + 1; }
        shift(x2, x1, x);
        memcpy(x, xn, sizeof x);
        store_x(X, x, k + 1, ph, K, every);
    }
    memcpy(xc, x, sizeof x);
    *status = FK_DONE;
    return K;
}

/* The loop linear in z: z_{k+1} = Mcl z_k, x_{k+1} = Phi^{-1}(z_{k+1}) continued from x_k; the
 * control is the scheme's feedback alpha(y_k) + beta(y_k) v_k, v_k = K z_k, with the base point
 * y_k = x_k (theta = 0) or Phi^{-1}(P z_k + PB v_k).  zc carries z_k in and out. */
static long linear_loop(double *xc, double *zc, long k0, long K, long every, const double *Mcl, const double *kv,
                 const double *C, const double *Ah, const double *Bh, int with_base, const double *P,
                 const double *PB, const double *p, const double *signs, double bound, double stol, double *X,
                 double *U, int *status) {
    double x[N], xn[N], z[N], zn[N], v[M], u[M], y[N], zeta[N], x1[N], x2[N];
    long have = 0, ph = k0 % every;
    memcpy(x, xc, sizeof x);
    memcpy(z, zc, sizeof z);
    for (long k = k0; k < K; k++, have++) {
        long ph_k = ph;
        ph = (ph + 1 == every) ? 0 : ph + 1;
        if (ph_k != 0 && !with_base && !C) goto advance;  /* the control is not needed to advance z */
        for (int i = 0; i < M; i++) {
            double s = C ? C[k * M + i] : 0.0;
            for (int j = 0; j < N; j++) s += kv[i * N + j] * z[j];
            v[i] = s;
        }
        memcpy(y, x, sizeof y);
        if (with_base) {
            for (int i = 0; i < N; i++) {
                double s = 0.0;
                for (int j = 0; j < N; j++) s += P[i * N + j] * z[j];
                for (int j = 0; j < M; j++) s += PB[i * M + j] * v[j];
                zeta[i] = s;
            }
            int c = newton_phi(zeta, y, p);
            if (!c && check_state(y, p, signs, INFINITY, stol) == FK_FACTOR) c = FK_OTHER_COMPONENT;  /* base point elsewhere */
            if (c) { memcpy(xc, x, sizeof x); memcpy(zc, z, sizeof z); *status = c; return k; }
        }
        feedback(y, v, p, u);
        if (!all_finite(u, M)) { memcpy(xc, x, sizeof x); memcpy(zc, z, sizeof z); *status = FK_CONTROL; return k; }
        store_u(U, u, k, ph_k, every);
    advance:
        if (C) {  /* z_{k+1} = A_h z_k + B_h v_k */
            for (int i = 0; i < N; i++) {
                double s = 0.0;
                for (int j = 0; j < N; j++) s += Ah[i * N + j] * z[j];
                for (int j = 0; j < M; j++) s += Bh[i * M + j] * v[j];
                zn[i] = s;
            }
        } else {  /* z_{k+1} = (A_h + B_h K) z_k */
            for (int i = 0; i < N; i++) { double s = 0.0; for (int j = 0; j < N; j++) s += Mcl[i * N + j] * z[j]; zn[i] = s; }
        }
        predict(xn, x, x1, x2, have);
        int c = newton_phi(zn, xn, p);
        if (c && have >= 2) { memcpy(xn, x, sizeof xn); c = newton_phi(zn, xn, p); }
        if (c) { memcpy(xc, x, sizeof x); memcpy(zc, z, sizeof z); *status = c; return k; }
        int s = check_state(xn, p, signs, bound, stol);
        if (s == FK_FACTOR) { memcpy(xc, x, sizeof x); memcpy(zc, z, sizeof z); *status = FK_OTHER_COMPONENT; return k; }
        if (s) { memcpy(xc, xn, sizeof xn); memcpy(zc, zn, sizeof zn); *status = s; return k + 1; }
        shift(x2, x1, x);
        memcpy(x, xn, sizeof x);
        memcpy(z, zn, sizeof z);
        store_x(X, x, k + 1, ph, K, every);
    }
    memcpy(xc, x, sizeof x);
    memcpy(zc, z, sizeof z);
    *status = FK_DONE;
    return K;
}

/* Rows r = 0..R-1 of a batch, each from its own state xc[r] at step k0 into its block of
 * x_out and u_out (see fk_loop_args). Each returns the number of rows that stopped early. */
long closed_loop_rows(const fk_loop_args *a) {
    long lx = kept_states(a), failed = 0;
    for (long r = 0; r < a->rows; r++) {
        double *x = a->xc + r * N, *X = a->x_out + r * lx * N;
        int st = FK_DONE;
        if (a->k0 == 0) memcpy(X, x, sizeof(double) * N);
        a->kend[r] = closed_loop(x, a->k0, a->steps, a->every, a->h, a->gain, a->offsets, a->params,
                                 a->signs + r * NB, a->bounds[r], a->stol, X, a->u_out + r * (lx - 1) * M, &st);
        failed += ((a->status[r] = st) != FK_DONE);
    }
    return failed;
}

long linear_loop_rows(const fk_loop_args *a) {
    long lx = kept_states(a), failed = 0;
    for (long r = 0; r < a->rows; r++) {
        double *x = a->xc + r * N, *X = a->x_out + r * lx * N;
        int st = FK_DONE;
        if (a->k0 == 0) memcpy(X, x, sizeof(double) * N);
        a->kend[r] = linear_loop(x, a->zc + r * N, a->k0, a->steps, a->every, a->closed, a->gain, a->offsets,
                                 a->ah, a->bh, a->with_base, a->base_p, a->base_pb, a->params, a->signs + r * NB,
                                 a->bounds[r], a->stol, X, a->u_out + r * (lx - 1) * M, &st);
        failed += ((a->status[r] = st) != FK_DONE);
    }
    return failed;
}

/* Phi^{-1} continued along a sequence of points z (L x N) from x0: rows of y (Kernel.inverse_path).
 * Returns the number of rows solved. */
long inverse_path(const fk_path_args *a) {
    double y[N];
    memcpy(y, a->x0, sizeof y);
    for (long l = 0; l < a->length; l++) {
        int c = newton_phi(a->z + l * N, y, a->params);
        if (c) { *a->status = c; return *a->solved = l; }
        memcpy(a->y + l * N, y, sizeof y);
    }
    *a->status = FK_DONE;
    return *a->solved = a->length;
}
