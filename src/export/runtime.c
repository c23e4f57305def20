/* The detector's step, the same arithmetic in the same order as the Rust
 * library's `Detector::step` (uio-fdi src/detection, src/observer): the
 * generators (UIOs with or without compensation, the EKF and the momentum
 * observer on the paper's arm), the prewhitening, the test, the thresholds, the
 * hypothesis fit and the accommodation that replays the generators (and,
 * with verification, the test) from a checkpoint. Every constant is above;
 * every running value is in the caller's state. No heap, no global state. */

/* ---- the generators (a UIO: z(k+1) = F z + G y + J u, r = L1 z + L2 y) ---- */

#if NUIO > 0
/* out (+)= A x, A column-major rows x cols: the order nalgebra forms it. */
static void mul_add(double *out, int rows, const double *a, const double *x, int cols,
                    int accumulate)
{
    int i, j;
    for (j = 0; j < cols; j++) {
        const double *col = a + (long)j * rows;
        if (j == 0 && !accumulate) {
            for (i = 0; i < rows; i++) out[i] = col[i] * x[j];
        } else {
            for (i = 0; i < rows; i++) out[i] += col[i] * x[j];
        }
    }
    if (cols == 0 && !accumulate) {
        for (i = 0; i < rows; i++) out[i] = 0.0;
    }
}

#endif

#if HAVE_ARM || NMOM > 0
/* The Coulomb term tanh(v / eps) and its derivative (src/model/mod.rs). */
static inline double coulomb(double v, double eps, double *slope)
{
    double th = tanh(v / eps);
    if (slope) *slope = (1.0 - th * th) / eps;
    return th;
}
#endif

#if HAVE_ARM
/* ---- the paper's arm (src/model/manipulator.rs): x = [q1, q2, dq1, dq2] ---- */

/* f(x, u) from sin q2, cos q2 and the Coulomb terms. */
static inline void arm_rate(const arm_constants *e, const double *x, const double *u, double s,
                     double c, double sg1, double sg2, double *f)
{
    double p1 = e->p[0], p2 = e->p[1], p3 = e->p[2], dq1 = x[2], dq2 = x[3];
    double r1 = u[0] - (-p3 * s * (2.0 * dq1 * dq2 + dq2 * dq2) + e->fd[0] * dq1 + e->fs[0] * sg1);
    double r2 = u[1] - (p3 * s * dq1 * dq1 + e->fd[1] * dq2 + e->fs[1] * sg2);
    double m11 = p1 + 2.0 * p3 * c, m12 = p2 + p3 * c;
    double inv_det = 1.0 / (m11 * p2 - m12 * m12);
    f[0] = dq1;
    f[1] = dq2;
    f[2] = (p2 * r1 - m12 * r2) * inv_det;
    f[3] = (m11 * r2 - m12 * r1) * inv_det;
}

static inline void arm_rate_at(const arm_constants *e, const double *x, const double *u, double *f)
{
    arm_rate(e, x, u, sin(x[1]), cos(x[1]), coulomb(x[2], e->eps, 0), coulomb(x[3], e->eps, 0), f);
}

/* out = x + a k, written out (this runs three times per RK4 step). */
static inline void axpy4(double *out, const double *x, const double *k, double a)
{
    out[0] = x[0] + k[0] * a;
    out[1] = x[1] + k[1] * a;
    out[2] = x[2] + k[2] * a;
    out[3] = x[3] + k[3] * a;
}

/* The rest of one RK4 step of h from x whose first stage k1 is given. */
static inline void arm_rk4_rest(const arm_constants *e, double *x, const double *u, double h,
                                const double *k1)
{
    double k2[4], k3[4], k4[4], xs[4], w = h / 6.0;
    axpy4(xs, x, k1, 0.5 * h);
    arm_rate_at(e, xs, u, k2);
    axpy4(xs, x, k2, 0.5 * h);
    arm_rate_at(e, xs, u, k3);
    axpy4(xs, x, k3, h);
    arm_rate_at(e, xs, u, k4);
    x[0] = x[0] + (k1[0] + k2[0] * 2.0 + k3[0] * 2.0 + k4[0]) * w;
    x[1] = x[1] + (k1[1] + k2[1] * 2.0 + k3[1] * 2.0 + k4[1]) * w;
    x[2] = x[2] + (k1[2] + k2[2] * 2.0 + k3[2] * 2.0 + k4[2]) * w;
    x[3] = x[3] + (k1[3] + k2[3] * 2.0 + k3[3] * 2.0 + k4[3]) * w;
}
#endif

#if NCOMP > 0
/* ---- nonlinear compensation (src/observer/compensation.rs): the
 * one-step prediction of the arm from the measured state less the linear
 * model's, phi = x+(y, u) - (x_e + A (y - x_e) + B u). ---- */
static void compensation_phi(const compensation_constants *c, const double *y, const double *u,
                             double *phi)
{
    double x[4], k1[4], d[4], lin[4];
    int n, i, j;
    for (i = 0; i < 4; i++) x[i] = y[i];
    for (n = 0; n < c->substeps; n++) {
        arm_rate_at(&c->arm, x, u, k1);
        arm_rk4_rest(&c->arm, x, u, c->h, k1);
    }
    for (i = 0; i < 4; i++) d[i] = y[i] - c->x_e[i];
    for (i = 0; i < 4; i++) {
        double a = c->A[i] * d[0], b;
        for (j = 1; j < 4; j++) a += c->A[i + 4 * j] * d[j];
        b = c->B[i] * u[0] + c->B[i + 4] * u[1];
        lin[i] = c->x_e[i] + a + b;
    }
    for (i = 0; i < 4; i++) phi[i] = x[i] - lin[i];
}
#endif

#if NEKF > 0
/* ---- the EKF on the paper's arm (src/observer/ekf.rs, TwoLinkEkf).
 * 4 x 4 matrices column-major. ---- */

/* f(x, u) and the entries of its Jacobian A = df/dx that are neither 0
 * nor 1 (its rows 0 and 1 are [0 0 1 0] and [0 0 0 1], its column 0 is
 * zero): j = A[2][1], A[3][1], A[2][2], A[3][2], A[2][3], A[3][3]. */
static void arm_rate_jacobian(const arm_constants *e, const double *x, const double *u,
                              double *f, double *j)
{
    double p1 = e->p[0], p2 = e->p[1], p3 = e->p[2], dq1 = x[2], dq2 = x[3];
    double s = sin(x[1]), c = cos(x[1]), dsg1, dsg2;
    double sg1 = coulomb(x[2], e->eps, &dsg1), sg2 = coulomb(x[3], e->eps, &dsg2);
    double m11 = p1 + 2.0 * p3 * c, m12 = p2 + p3 * c, m21 = p2 + p3 * c, m22 = p2;
    double det = m11 * m22 - m12 * m21;
    double i11 = m22 / det, i12 = -m12 / det, i21 = -m21 / det, i22 = m11 / det;
    double b1 = -p3 * s * (2.0 * dq1 * dq2 + dq2 * dq2) + e->fd[0] * dq1 + e->fs[0] * sg1;
    double b2 = p3 * s * dq1 * dq1 + e->fd[1] * dq2 + e->fs[1] * sg2;
    double v1 = u[0] - b1, v2 = u[1] - b2;
    double qdd1 = i11 * v1 + i12 * v2, qdd2 = i21 * v1 + i22 * v2;
    /* -dM/dq2 = -[[-2 p3 s, -p3 s], [-p3 s, 0]], dC/dq2, dC/d(dq). */
    double n11 = -(-2.0 * p3 * s), n12 = -(-p3 * s), n21 = -(-p3 * s), n22 = -0.0;
    double w1 = n11 * qdd1 + n12 * qdd2 - (-p3 * c * (2.0 * dq1 * dq2 + dq2 * dq2));
    double w2 = n21 * qdd1 + n22 * qdd2 - p3 * c * dq1 * dq1;
    double c11 = -2.0 * p3 * s * dq2 + e->fd[0] + e->fs[0] * dsg1;
    double c12 = -2.0 * p3 * s * (dq1 + dq2);
    double c21 = 2.0 * p3 * s * dq1;
    double c22 = e->fd[1] + e->fs[1] * dsg2;
    j[0] = i11 * w1 + i12 * w2;
    j[1] = i21 * w1 + i22 * w2;
    j[2] = -i11 * c11 + -i12 * c21;
    j[3] = -i21 * c11 + -i22 * c21;
    j[4] = -i11 * c12 + -i12 * c22;
    j[5] = -i21 * c12 + -i22 * c22;
    arm_rate(e, x, u, s, c, sg1, sg2, f);
}

/* The 4 x 4 identity (column-major, as every matrix here). */
static const double I4[16] = {1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                              0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0};

/* out = a b (4 x 4, column-major; out distinct from a and b): column j of
 * out is the sum over k of a's column k times b[k][j], k in order (each
 * entry's sum in the order nalgebra forms it), four rows at a time. */
static void mul4(const double *a, const double *b, double *out)
{
    int i, j, k;
    for (j = 0; j < 4; j++) {
        double col[4];
        for (i = 0; i < 4; i++) col[i] = a[i] * b[4 * j];
        for (k = 1; k < 4; k++) {
            for (i = 0; i < 4; i++) col[i] += a[i + 4 * k] * b[k + 4 * j];
        }
        for (i = 0; i < 4; i++) out[i + 4 * j] = col[i];
    }
}

/* out = a b^T, in the same way. */
static void mul4_t(const double *a, const double *b, double *out)
{
    int i, j, k;
    for (j = 0; j < 4; j++) {
        double col[4];
        for (i = 0; i < 4; i++) col[i] = a[i] * b[j];
        for (k = 1; k < 4; k++) {
            for (i = 0; i < 4; i++) col[i] += a[i + 4 * k] * b[j + 4 * k];
        }
        for (i = 0; i < 4; i++) out[i + 4 * j] = col[i];
    }
}

/* The library's state length is this layout's (a compile-time check). */
typedef char ekf_layout_check[EKF_STATE == 21 ? 1 : -1];

/* The state: x (4), P (16, column-major), started. */
static void ekf_reset(const ekf_constants *e, double *st)
{
    int i;
    for (i = 0; i < 21; i++) st[i] = 0.0;
    for (i = 0; i < 16; i++) st[4 + i] = I4[i] * e->p0;
}

/* phi <- (I + h A) phi for the arm's A (a its free entries, as
 * arm_rate_jacobian gives them): (I + h A)'s products by its zeros (each
 * adds a signed zero) are left out; the other terms are summed in the
 * order of the dense product. */
static void phi_step(double *phi, const double *a, double h)
{
    double s21 = a[0] * h, s22 = 1.0 + a[2] * h, s23 = a[4] * h;
    double s31 = a[1] * h, s32 = a[3] * h, s33 = 1.0 + a[5] * h;
    int j;
    for (j = 0; j < 4; j++) {
        double *c = phi + 4 * j, p0 = c[0], p1 = c[1], p2 = c[2], p3 = c[3];
        c[0] = p0 + h * p2;
        c[1] = p1 + h * p3;
        c[2] = s21 * p1 + s22 * p2 + s23 * p3;
        c[3] = s31 * p1 + s32 * p2 + s33 * p3;
    }
}

/* x over one period by RK4 substeps, P by Phi = prod (I + h A). */
static void ekf_predict(const ekf_constants *e, double *st, const double *u)
{
    double phi[16], step[16], t[16], a[6], k1[4], x[4];
    double *P = st + 4, h = e->h;
    int n, i;
    memcpy(phi, I4, sizeof phi);
    for (i = 0; i < 4; i++) x[i] = st[i];
    for (n = 0; n < e->substeps; n++) {
        /* The Jacobian and RK4's first stage at the same point. */
        arm_rate_jacobian(&e->arm, x, u, k1, a);
        phi_step(phi, a, h);
        arm_rk4_rest(&e->arm, x, u, h, k1);
    }
    for (i = 0; i < 4; i++) st[i] = x[i];
    mul4(phi, P, t);
    mul4_t(t, phi, step);
    for (i = 0; i < 16; i++) P[i] = step[i] + e->Q[i];
}

/* The Cholesky factor's diagonal entry from what is left of it: 0 where
 * nalgebra's factorisation fails (zero, negative or not a number). */
static inline double chol_root(double d)
{
    return d == 0.0 || !(d >= 0.0) ? 0.0 : sqrt(d);
}

/* Solve L L^T x = b in place, L lower triangular (column-major): the
 * forward and back substitutions in nalgebra's order, written out. */
static void chol_solve4(const double *l, double *b)
{
    double c0, c1, c2, c3;
    c0 = b[0] / l[0];
    b[1] = -c0 * l[1] + b[1];
    b[2] = -c0 * l[2] + b[2];
    b[3] = -c0 * l[3] + b[3];
    c1 = b[1] / l[5];
    b[2] = -c1 * l[6] + b[2];
    b[3] = -c1 * l[7] + b[3];
    c2 = b[2] / l[10];
    b[3] = -c2 * l[11] + b[3];
    c3 = b[3] / l[15];
    b[3] = (c3 - 0.0) / l[15];
    b[2] = (c2 - (0.0 + l[11] * b[3])) / l[10];
    b[1] = (c1 - (0.0 + l[6] * b[2] + l[7] * b[3])) / l[5];
    b[0] = (c0 - (0.0 + l[1] * b[1] + l[2] * b[2] + l[3] * b[3])) / l[0];
}

/* The gain K = P S^-1, S = P + R, by Cholesky (nalgebra's column order,
 * written out); 0 if S is not positive definite. */
static int ekf_gain(const ekf_constants *e, const double *P, double *k)
{
    double l[16], inv[16];
    int i, c;
    for (i = 0; i < 16; i++) l[i] = P[i] + e->R[i];
    if ((l[0] = chol_root(l[0])) == 0.0) return 0;
    l[1] /= l[0];
    l[2] /= l[0];
    l[3] /= l[0];
    l[5] = -l[1] * l[1] + l[5];
    l[6] = -l[1] * l[2] + l[6];
    l[7] = -l[1] * l[3] + l[7];
    if ((l[5] = chol_root(l[5])) == 0.0) return 0;
    l[6] /= l[5];
    l[7] /= l[5];
    l[10] = -l[2] * l[2] + l[10];
    l[11] = -l[2] * l[3] + l[11];
    l[10] = -l[6] * l[6] + l[10];
    l[11] = -l[6] * l[7] + l[11];
    if ((l[10] = chol_root(l[10])) == 0.0) return 0;
    l[11] /= l[10];
    l[15] = -l[3] * l[3] + l[15];
    l[15] = -l[7] * l[7] + l[15];
    l[15] = -l[11] * l[11] + l[15];
    if ((l[15] = chol_root(l[15])) == 0.0) return 0;
    for (c = 0; c < 4; c++) {
        memcpy(inv + 4 * c, I4 + 4 * c, 4 * sizeof(double));
        chol_solve4(l, inv + 4 * c);
    }
    mul4(P, inv, k);
    return 1;
}

static void ekf_step(const ekf_constants *e, double *st, const double *y, const double *u,
                     double *r)
{
    double k[16], step[16], t1[16], t2[16], t3[16], kr[16], innovation[4];
    double *x = st, *P = st + 4;
    int i, j;
    if (st[20] == 0.0) {
        for (i = 0; i < 4; i++) x[i] = y[i];
        st[20] = 1.0;
    }
    for (i = 0; i < 4; i++) innovation[i] = y[i] - x[i];
    if (!ekf_gain(e, P, k)) {
        ekf_reset(e, st);
        for (i = 0; i < 4; i++) x[i] = y[i];
        st[20] = 1.0;
        for (i = 0; i < 16; i++) k[i] = 0.0;
    }
    for (i = 0; i < 4; i++) {
        double g = k[i] * innovation[0];
        for (j = 1; j < 4; j++) g += k[i + 4 * j] * innovation[j];
        x[i] += g;
    }
    /* Joseph: (I - K) P (I - K)^T + K R K^T. */
    for (i = 0; i < 16; i++) step[i] = I4[i] - k[i];
    mul4(step, P, t1);
    mul4_t(t1, step, t2);
    for (j = 0; j < 4; j++) {
        for (i = 0; i < 4; i++) kr[i + 4 * j] = k[i + 4 * j] * e->R[5 * j];
    }
    mul4_t(kr, k, t3);
    for (i = 0; i < 16; i++) P[i] = t2[i] + t3[i];
    for (i = 0; i < 4; i++) r[i] = e->posterior ? y[i] - x[i] : innovation[i];
    ekf_predict(e, st, u);
    for (i = 0; i < 4; i++) {
        if (!(x[i] - x[i] == 0.0)) {
            ekf_reset(e, st);
            break;
        }
    }
}
#endif

#if NMOM > 0
/* ---- the generalized momentum observer on the paper's arm, with its
 * optional online estimate of the 7 base parameters
 * (src/observer/momentum.rs). The state's layout is the library's. ---- */

#define MOM_NP 7
#define MOM_U 1
#define MOM_TF (MOM_U + 2)
#define MOM_S (MOM_TF + 2)
#define MOM_P (MOM_S + 2)
#define MOM_B (MOM_P + 2)
#define MOM_YP (MOM_B + 2)
#define MOM_YB (MOM_YP + 2 * MOM_NP)
#define MOM_W (MOM_YB + 2 * MOM_NP)
#define MOM_THETA (MOM_W + 2 * MOM_NP)
#define MOM_COV (MOM_THETA + MOM_NP)
#define MOM_RATES (MOM_COV + MOM_NP * MOM_NP)
#define MOM_LEN (MOM_RATES + 2)
typedef char momentum_layout_check[MOM_STATE == MOM_LEN ? 1 : -1];

static double dot(const double *a, const double *b, int n)
{
    double acc = -0.0;
    int i;
    for (i = 0; i < n; i++) acc += a[i] * b[i];
    return acc;
}

static void momentum_relearn(const momentum_constants *m, double *st)
{
    int i;
    for (i = 0; i < MOM_NP * MOM_NP; i++) st[MOM_COV + i] = 0.0;
    for (i = 0; i < MOM_NP; i++) st[MOM_COV + i * MOM_NP + i] = m->prior_std[i] * m->prior_std[i];
}

static void momentum_reset(const momentum_constants *m, double *st)
{
    int i;
    for (i = 0; i < MOM_LEN; i++) st[i] = 0.0;
    for (i = 0; i < MOM_NP; i++) st[MOM_THETA + i] = m->theta0[i];
    momentum_relearn(m, st);
}

/* One RLS step per joint's row of W on the filtered torque. */
static void momentum_rls(double *st, double forgetting)
{
    double pw[MOM_NP];
    int i, r, c;
    for (i = 0; i < 2; i++) {
        const double *w = st + MOM_W + i * MOM_NP;
        double *theta = st + MOM_THETA, *cov = st + MOM_COV;
        double y = st[MOM_TF + i], lam = i == 0 ? forgetting : 1.0, denom, err;
        for (r = 0; r < MOM_NP; r++) pw[r] = dot(cov + r * MOM_NP, w, MOM_NP);
        denom = lam + dot(w, pw, MOM_NP);
        if (!(denom - denom == 0.0 && denom > 0.0)) return;
        err = y - dot(w, theta, MOM_NP);
        for (r = 0; r < MOM_NP; r++) theta[r] += pw[r] * err / denom;
        for (r = 0; r < MOM_NP; r++) {
            for (c = 0; c < MOM_NP; c++) {
                cov[r * MOM_NP + c] = (cov[r * MOM_NP + c] - pw[r] * pw[c] / denom) / lam;
            }
        }
    }
}

static void momentum_step(const momentum_constants *m, double *st, const double *y,
                          const double *u, double *r)
{
    double yp[2 * MOM_NP], yb[2 * MOM_NP], p[2], beta[2], before[2];
    double s = sin(y[1]), c = cos(y[1]), d1 = y[2], d2 = y[3];
    double sg1 = coulomb(d1, m->eps, 0), sg2 = coulomb(d2, m->eps, 0);
    double k = st[0], a = m->a, dt = m->dt, acc = 0.0, vel = 0.0;
    int i, j, first;
    /* The regressors: p = Y_p theta, beta = Y_beta theta (2 x 7, row-major). */
    for (i = 0; i < 2 * MOM_NP; i++) yp[i] = yb[i] = 0.0;
    yp[0] = d1;
    yp[1] = d2;
    yp[2] = c * (2.0 * d1 + d2);
    yp[MOM_NP + 1] = d1 + d2;
    yp[MOM_NP + 2] = c * d1;
    yb[3] = d1;
    yb[5] = sg1;
    yb[MOM_NP + 2] = s * d1 * (d1 + d2);
    yb[MOM_NP + 4] = d2;
    yb[MOM_NP + 6] = sg2;
    for (i = 0; i < 2; i++) {
        p[i] = dot(yp + i * MOM_NP, st + MOM_THETA, MOM_NP);
        beta[i] = dot(yb + i * MOM_NP, st + MOM_THETA, MOM_NP);
    }
    if (k > 0.0) {
        for (i = 0; i < 2; i++) {
            double model = (p[i] - st[MOM_P + i]) / dt + 0.5 * (beta[i] + st[MOM_B + i]);
            st[MOM_S + i] = a * st[MOM_S + i] + (1.0 - a) * model;
            st[MOM_TF + i] = a * st[MOM_TF + i] + (1.0 - a) * st[MOM_U + i];
            for (j = 0; j < MOM_NP; j++) {
                int at = i * MOM_NP + j;
                double v = (yp[at] - st[MOM_YP + at]) / dt + 0.5 * (yb[at] + st[MOM_YB + at]);
                st[MOM_W + at] = a * st[MOM_W + at] + (1.0 - a) * v;
            }
        }
        if (m->adapt) {
            for (i = 0; i < 2; i++) {
                r[i] = dot(st + MOM_W + i * MOM_NP, st + MOM_THETA, MOM_NP) - st[MOM_TF + i];
            }
            momentum_rls(st, m->forgetting);
        } else {
            for (i = 0; i < 2; i++) r[i] = st[MOM_S + i] - st[MOM_TF + i];
        }
    } else {
        r[0] = 0.0;
        r[1] = 0.0;
    }
    /* The rates low-passed by the residual's own filter; with a bound,
     * the residuals divided by it at (|q''|, |q'|) of the filtered rates. */
    first = st[0] == 0.0;
    for (i = 0; i < 2; i++) {
        double *f = st + MOM_RATES + i;
        before[i] = *f;
        *f = first ? y[2 + i] : a * *f + (1.0 - a) * y[2 + i];
    }
    if (m->bounded) {
        const double *f = st + MOM_RATES;
        double fa, fv;
        for (i = 0; i < 2; i++) {
            acc += ((f[i] - before[i]) / dt) * ((f[i] - before[i]) / dt);
            vel += f[i] * f[i];
        }
        fa = first ? 0.0 : sqrt(acc);
        fv = sqrt(vel);
        for (i = 0; i < 2; i++) r[i] /= 1.0 + (m->bound_acc[i] * fa + m->bound_vel[i] * fv) / m->bound_c[i];
    }
    for (i = 0; i < 2; i++) {
        st[MOM_P + i] = p[i];
        st[MOM_B + i] = beta[i];
        st[MOM_U + i] = u[i];
    }
    memcpy(st + MOM_YP, yp, sizeof yp);
    memcpy(st + MOM_YB, yb, sizeof yb);
    st[0] = k + 1.0;
}
#endif

#if NUIO > 0
static void uio_step(const uio_constants *g, double *st, double *next, const double *y,
                     const double *u, double *r)
{
    int i;
    double *z = st;
    if (st[g->nz] == 0.0) {
        mul_add(z, g->nz, g->z0, y, NY, 0);
        st[g->nz] = 1.0;
    }
    mul_add(r, g->nr, g->L1, z, g->nz, 0);
    mul_add(r, g->nr, g->L2, y, NY, 1);
    mul_add(next, g->nz, g->F, z, g->nz, 0);
    mul_add(next, g->nz, g->G, y, NY, 1);
    mul_add(next, g->nz, g->J, u, NU, 1);
#if NCOMP > 0
    if (g->comp) {
        double phi[4];
        compensation_phi(g->comp, y, u, phi);
        mul_add(next, g->nz, g->comp->T, phi, 4, 1);
    }
#endif
    for (i = 0; i < g->nz; i++) z[i] = next[i];
}
#endif

static void generators_reset(PFX_state *s)
{
    int g;
    for (g = 0; g < NGEN; g++) {
        double *st = s->gen + GENS[g].at;
        switch (GENS[g].kind) {
#if NUIO > 0
        case GEN_UIO: {
            int i;
            for (i = 0; i <= UIOS[GENS[g].index].nz; i++) st[i] = 0.0;
            break;
        }
#endif
#if NEKF > 0
        case GEN_EKF:
            ekf_reset(&EKFS[GENS[g].index], st);
            break;
#endif
#if NMOM > 0
        case GEN_MOMENTUM:
            momentum_reset(&MOMS[GENS[g].index], st);
            break;
#endif
        default:
            break;
        }
    }
}

#if ACCOMMODATE
/* The detector diagnosed a change of the arm: the momentum observers
 * start their parameter estimate over. */
static void generators_model_changed(PFX_state *s)
{
#if NMOM > 0
    int g;
    for (g = 0; g < NGEN; g++) {
        if (GENS[g].kind == GEN_MOMENTUM) momentum_relearn(&MOMS[GENS[g].index], s->gen + GENS[g].at);
    }
#else
    (void)s;
#endif
}
#endif

static const double *generators_step(PFX_state *s, const double *y, const double *u)
{
    int g, r = 0;
    for (g = 0; g < NGEN; g++) {
        double *st = s->gen + GENS[g].at;
        switch (GENS[g].kind) {
#if NUIO > 0
        case GEN_UIO:
            uio_step(&UIOS[GENS[g].index], st, s->gen_next, y, u, s->r + r);
            break;
#endif
#if NEKF > 0
        case GEN_EKF:
            ekf_step(&EKFS[GENS[g].index], st, y, u, s->r + r);
            break;
#endif
#if NMOM > 0
        case GEN_MOMENTUM:
            momentum_step(&MOMS[GENS[g].index], st, y, u, s->r + r);
            break;
#endif
        default:
            break;
        }
        r += GENS[g].nr;
    }
    return s->r;
}

/* ---- standardisation and prewhitening ---- */

static void whiten(PFX_test *t, const double *r, double *z)
{
    int c, i;
    for (c = 0; c < NR; c++) {
        double x, e;
        int64_t have, at;
        double *past = t->past + (long)c * AR_RING;
        if (STD_ZERO[c] || STD_ISTD[c] <= 0.0) {
            z[c] = 0.0;
            continue;
        }
        x = r[c] - STD_MEAN[c];
        have = t->std_seen < STD_AR_LEN[c] ? t->std_seen : STD_AR_LEN[c];
        e = x;
        at = t->std_head;
        for (i = 0; i < have; i++) {
            e -= STD_AR[c * AR_RING + i] * past[at];
            at = at == 0 ? AR_ORDER - 1 : at - 1;
        }
        z[c] = e * (1.0 / STD_ISTD[c]);
        if (AR_ORDER > 0) {
            int64_t next = t->std_head + 1 == AR_ORDER ? 0 : t->std_head + 1;
            past[t->std_seen == 0 ? 0 : next] = x;
        }
    }
    if (AR_ORDER > 0 && t->std_seen > 0) {
        t->std_head = t->std_head + 1 == AR_ORDER ? 0 : t->std_head + 1;
    }
    t->std_seen += 1;
}

/* ---- the test ---- */

static void test_reset(PFX_state *s)
{
    memset(&s->test, 0, sizeof s->test);
#if TEST_GLR
    memset(s->ring, 0, sizeof s->ring);
    memset(s->tring, 0, sizeof s->tring);
#endif
}

#if TEST_GLR
static double drift_stat(const PFX_state *s, int64_t i, int c, int64_t l, double floor_)
{
    const PFX_test *t = &s->test;
    double cnow = t->total[c], tnow = t->ttotal[c];
    double k = (double)(i - 1);
    int64_t nn = GLR_P + l;
    double n = (double)nn;
    double c0 = s->ring[((i - nn) & GLR_MASK) * NR + c];
    double t0 = s->tring[((i - nn) & GLR_MASK) * NR + c];
    double sx = cnow - c0;
    double stx = (tnow - t0) - k * sx;
    double tbar = -(n - 1.0) / 2.0;
    double stt = n * (n * n - 1.0) / 12.0;
    double xt = stx - tbar * sx;
    double lf = (double)l, cl, s1, st, vv, vx, vt, ux, uu, jump, b, enough, best = 0.0;
    int m_i, stage;
    cl = s->ring[((i - l) & GLR_MASK) * NR + c];
    s1 = lf;
    st = -lf * (lf - 1.0) / 2.0;
    vt = st - tbar * s1;
    ux = (cnow - cl) - s1 * sx / n - vt * xt / stt;
    uu = lf - s1 * s1 / n - vt * vt / stt;
    if (uu <= 1e-12 * lf) return 0.0;
    jump = ux * ux / uu;
    b = GLR_DRIFT[c];
    if (b <= 0.0 || jump <= floor_) return jump;
    enough = jump - floor_ / GLR_WEIGHT;
    for (stage = 0; stage < 2; stage++) {
        int count = stage == 0 ? GLR_NBEFORE : GLR_NAFTER;
        for (m_i = 0; m_i < count; m_i++) {
            int64_t m;
            double cm, tm, mf, h, hh, hx, sv;
            if (stage == 0) {
                m = l - 1 + GLR_BEFORE[m_i];
            } else {
                if (GLR_AFTER[m_i] + 2 > l) break;
                m = l - 1 - GLR_AFTER[m_i];
            }
            cm = s->ring[((i - m) & GLR_MASK) * NR + c];
            tm = s->tring[((i - m) & GLR_MASK) * NR + c];
            mf = (double)m;
            h = mf * (mf + 1.0) / 2.0;
            hh = h * (2.0 * mf + 1.0) / 3.0;
            hx = (tnow - tm) - (k - mf) * (cnow - cm);
            vt = (hh - mf * h) - tbar * h;
            vx = hx - h * sx / n - vt * xt / stt;
            vv = hh - h * h / n - vt * vt / stt;
            if (vv > 1e-12 * hh) {
                double gain;
                sv = vx / vv;
                if (sv < -b) sv = -b;
                if (sv > b) sv = b;
                gain = 2.0 * sv * vx - sv * sv * vv;
                best = gain > best ? gain : best;
                if (best >= enough) goto done;
            }
        }
    }
done:
    {
        double other = GLR_WEIGHT * (jump - best);
        return jump < other ? jump : (other != other ? jump : other);
    }
}

/* The drift statistic of channel c: the largest over the candidates, the
 * one that won at the last sample tried first (the maximum is the same in
 * any order; a high one early lets the others stop sooner). */
static double glr_drift_channel(PFX_state *s, int64_t i, int c, int n)
{
    double st = 0.0;
    int first, best, pass;
    if (n == 0) return 0.0;
    first = s->last_best[c] < n - 1 ? (int)s->last_best[c] : n - 1;
    best = first;
    for (pass = -1; pass < n; pass++) {
        double v;
        int jj = pass < 0 ? first : pass;
        if (pass >= 0 && pass == first) continue;
        v = drift_stat(s, i, c, GLR_CAND[jj].l, st);
        if (v > st) {
            st = v;
            best = jj;
        }
    }
    s->last_best[c] = best;
    return st;
}

/* The statistic of every channel: per candidate, the channels side by
 * side (the rows of the ring are contiguous), the largest delta^2/Var. */
static void glr_all(PFX_state *s, int64_t i, double *stat)
{
    int j, c, n = 0;
    const double *now = s->ring + (i & GLR_MASK) * NR;
    const int64_t h = GLR_P / 2;
    for (j = 0; j < GLR_NCAND && i >= GLR_CAND[j].l + GLR_P; j++) n++;
    for (c = 0; c < NR; c++) stat[c] = 0.0;
    if (GLR_REFERENCE == REF_DRIFT) {
        for (c = 0; c < NR; c++) {
#if HAVE_CUSUM
            if (CH_CUSUM[c]) continue;
#endif
            if (!STD_ZERO[c]) stat[c] = glr_drift_channel(s, i, c, n);
        }
        return;
    }
    for (j = 0; j < n; j++) {
        const glr_candidate *cd = &GLR_CAND[j];
        const int64_t l = cd->l, a = cd->a;
        const double *aj = s->ring + ((i - l) & GLR_MASK) * NR;
        const double *aj0 = s->ring + ((i - l - GLR_P) & GLR_MASK) * NR;
        const double *ajh = s->ring + ((i - l - h) & GLR_MASK) * NR;
        const double *aja = s->ring + ((i - (l - a)) & GLR_MASK) * NR;
        const double *ajb = s->ring + ((i - a) & GLR_MASK) * NR;
        for (c = 0; c < NR; c++) {
            double delta, v;
            if (GLR_REFERENCE == REF_LEVEL) {
                delta = (now[c] - aj[c]) * cd->inv_l - (aj[c] - aj0[c]) * (1.0 / (double)GLR_P);
            } else if (GLR_REFERENCE == REF_EXTRAPOLATED) {
                double post = (now[c] - aj[c]) * cd->inv_l;
                double mb = (aj[c] - ajh[c]) * (1.0 / (double)h);
                double ma = (ajh[c] - aj0[c]) * (1.0 / (double)h);
                delta = post - mb - (mb - ma) * cd->ext;
            } else {
                double ma = (ajh[c] - aj0[c]) * (1.0 / (double)h);
                double mb = (aj[c] - ajh[c]) * (1.0 / (double)h);
                double m1 = (aja[c] - aj[c]) * cd->inv_a;
                double m2 = (now[c] - ajb[c]) * cd->inv_a;
                double post = m1 + (m2 - m1) * cd->u;
                delta = post - (1.5 * mb - 0.5 * ma);
            }
            v = delta * delta * cd->inv_var;
            stat[c] = v > stat[c] ? v : stat[c];
        }
    }
    for (c = 0; c < NR; c++) {
        if (STD_ZERO[c]) stat[c] = 0.0;
    }
}
#endif

static void test_step(PFX_state *s, const double *r, double *stat)
{
    PFX_test *t = &s->test;
    int c;
    whiten(t, r, t->z);
#if TEST_GLR
    {
        double k = (double)t->seen;
        int64_t i;
        for (c = 0; c < NR; c++) t->total[c] += t->z[c];
        if (GLR_REFERENCE == REF_DRIFT) {
            for (c = 0; c < NR; c++) t->ttotal[c] += k * t->z[c];
        }
        t->seen += 1;
        i = t->seen;
        for (c = 0; c < NR; c++) s->ring[(i & GLR_MASK) * NR + c] = t->total[c];
        if (GLR_REFERENCE == REF_DRIFT) {
            for (c = 0; c < NR; c++) s->tring[(i & GLR_MASK) * NR + c] = t->ttotal[c];
        }
        glr_all(s, i, stat);
    }
#endif
#if HAVE_CUSUM
    /* The channels a CUSUM tests (all, or those test.channels gives it). */
    for (c = 0; c < NR; c++) {
        if (!CH_CUSUM[c]) continue;
        if (STD_ZERO[c]) {
            stat[c] = 0.0;
        } else {
            double up = t->up[c] + t->z[c] - CH_DRIFT[c];
            double down = t->down[c] - t->z[c] - CH_DRIFT[c];
            t->up[c] = up > 0.0 ? up : 0.0;
            t->down[c] = down > 0.0 ? down : 0.0;
            stat[c] = t->up[c] > t->down[c] ? t->up[c] : t->down[c];
        }
    }
#endif
}

/* ---- the hypothesis fit's history ---- */

static void history_push(PFX_state *s, const double *v)
{
    memcpy(s->hist + s->hist_head * NR, v, NR * sizeof(double));
    s->hist_head = s->hist_head + 1 == HIST ? 0 : s->hist_head + 1;
    s->hist_len = s->hist_len + 1 < HIST ? s->hist_len + 1 : HIST;
}

#if HAVE_SIGNATURES
static int64_t history_copy(PFX_state *s)
{
    int64_t i, start = (s->hist_head + HIST - s->hist_len) % HIST;
    for (i = 0; i < s->hist_len; i++) {
        memcpy(s->fit + i * NR, s->hist + ((start + i) % HIST) * NR, NR * sizeof(double));
    }
    return s->hist_len;
}
#endif

/* ---- the hypothesis fit ---- */

#if HAVE_SIGNATURES
static void reference_line(double sy, double sxy, double *mean, double *slope)
{
    double pf = (double)ISO_P, sxx = pf * (pf * pf - 1.0) / 12.0;
    *slope = ISO_REFERENCE == REF_LEVEL ? 0.0 : sxy / sxx;
    *mean = sy / pf;
}

static void reference_sums(const double *fit, int64_t first, int c, double *sy, double *sxy)
{
    double xm = ((double)ISO_P - 1.0) / 2.0, a = 0.0, b = 0.0;
    int64_t x;
    for (x = 0; x < ISO_P; x++) {
        double v = fit[(first + x) * NR + c];
        a += v;
        b += ((double)x - xm) * v;
    }
    *sy = a;
    *sxy = b;
}

static PFX_diagnosis fit(PFX_state *s, int64_t have, int64_t alarm_k, int64_t now)
{
    PFX_diagnosis best;
    const double *hist = s->fit;
    double pf = (double)ISO_P, xm = (pf - 1.0) / 2.0;
    int64_t lag, prev_first = -1;
    best.alarm_k = alarm_k;
    best.decided_k = now;
    best.sensor = -1;
    best.ramp = 0;
    best.size = 0.0;
    best.onset_k = alarm_k;
    best.gain = 0.0;
    best.model_change = 0;
    for (lag = 0; lag <= ISO_MAX_LAG; lag++) {
        int64_t t0, len, back_ref, first;
        int c, v;
        const double *post;
        if (lag > alarm_k) break;
        t0 = alarm_k - lag;
        len = now - t0 + 1;
        back_ref = now - t0 + ISO_P;
        if (len > SIG_LEN || back_ref >= have) break;
        first = have - 1 - back_ref;
        if (prev_first == first + 1) {
            for (c = 0; c < NR; c++) {
                double enter = hist[first * NR + c], leave = hist[(first + ISO_P) * NR + c];
                s->sum_y[c] += enter - leave;
                s->sum_xy[c] += (-1.0 - xm) * enter - (pf - 1.0 - xm) * leave + s->sum_y[c];
            }
        } else {
            for (c = 0; c < NR; c++) reference_sums(hist, first, c, &s->sum_y[c], &s->sum_xy[c]);
        }
        prev_first = first;
        post = hist + (first + ISO_P) * NR;
        /* Four responses side by side: four independent sums, each in
         * the order it would run alone. */
        for (v = 0; v + 4 <= NRESP; v += 4) {
            const double *w0 = RESP_V + (long)v * SIG_LEN * NR, *w1 = w0 + SIG_LEN * NR;
            const double *w2 = w1 + SIG_LEN * NR, *w3 = w2 + SIG_LEN * NR;
            double a0 = -0.0, a1 = -0.0, a2 = -0.0, a3 = -0.0;
            int64_t j;
            for (j = 0; j < len * NR; j++) {
                a0 += post[j] * w0[j];
                a1 += post[j] * w1[j];
                a2 += post[j] * w2[j];
                a3 += post[j] * w3[j];
            }
            s->dots[v] = a0;
            s->dots[v + 1] = a1;
            s->dots[v + 2] = a2;
            s->dots[v + 3] = a3;
        }
        for (; v < NRESP; v++) {
            const double *w = RESP_V + (long)v * SIG_LEN * NR;
            double acc = -0.0;
            int64_t j;
            for (j = 0; j < len * NR; j++) acc += post[j] * w[j];
            s->dots[v] = acc;
        }
        for (v = 0; v < NRESP; v++) {
            const double *s0 = RESP_S0 + (long)v * (SIG_LEN + 1) * NR;
            const double *s1 = RESP_S1 + (long)v * (SIG_LEN + 1) * NR;
            double b = RESP_ENERGY[(long)v * (SIG_LEN + 1) + len], a, gain;
            if (b <= 1e-300) continue;
            a = s->dots[v];
            for (c = 0; c < NR; c++) {
                double mean, slope;
                reference_line(s->sum_y[c], s->sum_xy[c], &mean, &slope);
                a -= (mean + slope * (pf - xm)) * s0[len * NR + c] + slope * s1[len * NR + c];
            }
            gain = a * a / b;
            if (gain > best.gain) {
                best.sensor = v / NSHAPES;
                best.ramp = RESP_RAMP[v];
                best.size = a / b;
                best.onset_k = t0;
                best.gain = gain;
            }
        }
    }
    if (best.gain < ISO_MIN_GAIN) best.sensor = -1;
    return best;
}

#if MODEL_CHANGE
/* What diagnosis d's fault leaves of the model-based channels on the
 * fit's history: the sum of squares about their reference line less the
 * fault's response (the responses are stored weighted), and its number
 * of terms; 0 without a sensor or enough history. */
static int model_misfit(const PFX_state *s, int64_t have, const PFX_diagnosis *d, double *rss,
                        int64_t *terms)
{
    const double *hist = s->fit, *v;
    double pf = (double)ISO_P, xm = (pf - 1.0) / 2.0;
    int64_t len, back_ref, first, tau;
    int c;
    if (d->sensor < 0 || d->decided_k < d->onset_k) return 0;
    len = d->decided_k - d->onset_k + 1;
    back_ref = len - 1 + ISO_P;
    if (len > SIG_LEN || back_ref >= have) return 0;
    first = have - 1 - back_ref;
    v = RESP_V + (long)(d->sensor * NSHAPES + d->ramp) * SIG_LEN * NR;
    *rss = 0.0;
    *terms = 0;
    for (c = 0; c < NR; c++) {
        double sy, sxy, mean, slope;
        if (!DISCOUNTED[c]) continue;
        reference_sums(hist, first, c, &sy, &sxy);
        reference_line(sy, sxy, &mean, &slope);
        for (tau = 0; tau < len; tau++) {
            double line = mean + slope * (pf + (double)tau - xm);
            double e = hist[(first + ISO_P + tau) * NR + c] - line
                       - d->size * v[tau * NR + c] / FIT_WEIGHT[c];
            *rss += e * e;
            *terms += 1;
        }
    }
    return 1;
}

/* A model change instead of sensor d->sensor: only model-based channels
 * alarmed and that sensor's fault does not explain them (what it leaves
 * is above n + z sqrt(2 n)). */
static void model_change(const PFX_state *s, int64_t have, PFX_diagnosis *d)
{
    int c, any = 0, model_only = 1;
    double rss;
    int64_t terms;
    for (c = 0; c < NR; c++) {
        any |= s->episode_ch[c];
        if (s->episode_ch[c] && !DISCOUNTED[c]) model_only = 0;
    }
    if (!(any && model_only) || !model_misfit(s, have, d, &rss, &terms)) return;
    if (rss > (double)terms + MODEL_CHANGE_Z * sqrt(2.0 * (double)terms)) {
        d->sensor = -1;
        d->model_change = 1;
    }
}
#endif

#endif

/* ---- the core: test, thresholds, episodes, diagnoses ---- */

static void quiet_alarms(PFX_state *s, int new_episode)
{
    int c;
    for (c = 0; c < NR; c++) {
        s->above[c] = 0;
        s->alarm[c] = 0;
        s->started[c] = 0;
    }
    s->starts = 0;
    s->episode = 0;
    s->pending = -1;
    if (new_episode) s->last_alarm = -1;
}

static void core_restart(PFX_state *s)
{
    test_reset(s);
    quiet_alarms(s, 0);
    s->hist_len = 0;
    s->hist_head = 0;
    s->since_start = 0;
}

static int rule_update(PFX_state *s)
{
    int c, starts = 0;
    for (c = 0; c < NR; c++) {
        double h = RULE_THRESHOLD[c];
        s->started[c] = 0;
        if (s->alarm[c]) {
            if (s->stat[c] <= RULE_RELEASE * h) {
                s->alarm[c] = 0;
                s->above[c] = 0;
            }
        } else if (s->stat[c] > h) {
            s->above[c] += 1;
            if (s->above[c] >= RULE_DEBOUNCE) {
                s->alarm[c] = 1;
                s->started[c] = 1;
                starts += 1;
            }
        } else {
            s->above[c] = 0;
        }
    }
    s->starts = starts;
    return starts > 0;
}

static void core_step(PFX_state *s, const double *r)
{
    int64_t k = s->next_k;
    int live, c, any = 0;
    s->next_k += 1;
    test_step(s, r, s->stat);
    history_push(s, s->test.z);
    live = s->since_start >= SETTLE;
    s->since_start += 1;
    s->out_k = k;
    s->diagnosed = 0;
    if (live) {
        int started = rule_update(s);
        int quiet = s->last_alarm < 0 || k > s->last_alarm + ISO_WINDOW;
        s->episode = started && quiet;
        if (s->episode && s->pending < 0) {
            s->pending = k;
            for (c = 0; c < NR; c++) s->episode_ch[c] = 0;
        }
        for (c = 0; c < NR; c++) {
            s->episode_ch[c] |= s->started[c];
            any |= s->alarm[c];
        }
        if (any) s->last_alarm = k;
    } else {
        for (c = 0; c < NR; c++) s->started[c] = 0;
        s->starts = 0;
        s->episode = 0;
    }
    if (s->pending >= 0 && k >= s->pending + ISO_WINDOW) {
        int64_t alarm_k = s->pending;
        s->pending = -1;
        s->diagnosed = 1;
#if HAVE_SIGNATURES
        {
            int64_t have = history_copy(s);
            s->diagnosis = fit(s, have, alarm_k, k);
#if MODEL_CHANGE
            model_change(s, have, &s->diagnosis);
#endif
        }
#else
        s->diagnosis.alarm_k = alarm_k;
        s->diagnosis.decided_k = k;
        s->diagnosis.sensor = -1;
        s->diagnosis.ramp = 0;
        s->diagnosis.size = 0.0;
        s->diagnosis.onset_k = alarm_k;
        s->diagnosis.gain = 0.0;
        s->diagnosis.model_change = 0;
#endif
    }
}

/* ---- accommodation: checkpoints and replay ---- */

#if ACCOMMODATE
static void replay_checkpoint(PFX_state *s, int64_t k)
{
    int slot;
    int64_t oldest = k;
    if (k % SPAN != 0) return;
    slot = (int)((k / SPAN) % 2);
    memcpy(s->cp_gen + slot * GEN_STATE, s->gen, sizeof(double) * GEN_STATE);
    s->cp_test[slot] = s->test;
    s->cp_test_ok[slot] = REWINDABLE;
    s->cp_k[slot] = k;
    if (s->cp_k[0] >= 0 && s->cp_k[0] < oldest) oldest = s->cp_k[0];
    if (s->cp_k[1] >= 0 && s->cp_k[1] < oldest) oldest = s->cp_k[1];
    if (oldest > s->base) s->base = oldest;
}

static double *replay_row(PFX_state *s, int64_t j)
{
    return s->rows + (j % ROWS_CAP) * (NY + NU);
}

static double correction(const PFX_diagnosis *d, int64_t j)
{
    return d->ramp ? d->size * (double)(j - d->onset_k) * DT : d->size;
}

/* Go back to the last checkpoint at or before the onset and feed the
 * samples up to k again with `sign` x the correction removed from the
 * sensor: -1 if no checkpoint reaches back, else whether the test was
 * replayed too. */
static int replay_rewind(PFX_state *s, int64_t k, const PFX_diagnosis *d, double sign)
{
    int slot = -1, i, test;
    int64_t from, j;
    for (i = 0; i < 2; i++) {
        if (s->cp_k[i] >= 0 && s->cp_k[i] <= d->onset_k && (slot < 0 || s->cp_k[i] > s->cp_k[slot]))
            slot = i;
    }
    if (slot < 0) return -1;
    from = s->cp_k[slot];
    memcpy(s->gen, s->cp_gen + slot * GEN_STATE, sizeof(double) * GEN_STATE);
    test = s->cp_test_ok[slot];
    if (test) {
        s->test = s->cp_test[slot];
        s->hist_len = 0;
        s->hist_head = 0;
    }
    for (j = from; j < k; j++) {
        double *row = replay_row(s, j);
        const double *res;
        if (j > from && j % SPAN == 0) {
            int sl = (int)((j / SPAN) % 2);
            memcpy(s->cp_gen + sl * GEN_STATE, s->gen, sizeof(double) * GEN_STATE);
            s->cp_test_ok[sl] = test && REWINDABLE;
            if (s->cp_test_ok[sl]) s->cp_test[sl] = s->test;
            s->cp_k[sl] = j;
        }
        if (j >= d->onset_k) row[d->sensor] -= sign * correction(d, j);
        res = generators_step(s, row, row + NY);
        if (test) {
            test_step(s, res, s->stat);
            history_push(s, s->test.z);
        }
    }
    return test;
}

static void unexplained(PFX_state *s, PFX_diagnosis d)
{
    int c, any = 0, model = d.model_change;
    if (!REWINDABLE) return;
    for (c = 0; c < NR; c++) any |= s->episode_ch[c];
    if (!model && any) {
        model = 1;
        for (c = 0; c < NR; c++) {
            if (s->episode_ch[c] && !MODEL_CHANNEL[c]) model = 0;
        }
    }
    if (model) generators_model_changed(s);
    d.sensor = -1;
    d.model_change = model;
    s->diagnosis = d;
}

static void accommodate(PFX_state *s, PFX_diagnosis d)
{
    int c, persists = 0, rewound;
    for (c = 0; c < NR; c++) persists |= s->alarm[c];
    if (!(d.sensor >= 0 && d.sensor < NY && (persists || !REWINDABLE))) {
        unexplained(s, d);
        return;
    }
    rewound = replay_rewind(s, s->k, &d, 1.0);
    if (rewound == 1) {
        int quiet = 1;
        for (c = 0; c < NR; c++) {
            if (!DISCOUNTED[c] && !(s->stat[c] <= RULE_THRESHOLD[c])) quiet = 0;
        }
        if (!quiet) {
            replay_rewind(s, s->k, &d, -1.0);
            unexplained(s, d);
            return;
        }
    }
    if (rewound < 0) generators_reset(s);
    if (!d.ramp) {
        s->bias_step[d.sensor] += d.size;
    } else {
        if (s->bias_slope[d.sensor] != 0.0) {
            s->bias_step[d.sensor] += s->bias_slope[d.sensor]
                                      * ((double)d.onset_k - (double)s->bias_from[d.sensor]) * DT;
        }
        s->bias_slope[d.sensor] += d.size;
        s->bias_from[d.sensor] = d.onset_k;
    }
    if (rewound == 1) {
        quiet_alarms(s, 1);
    } else {
        core_restart(s);
    }
}
#endif

/* ---- the interface ---- */

void PFX_reset(PFX_state *s)
{
    int i;
    generators_reset(s);
    core_restart(s);
    s->next_k = 0;
    s->out_k = 0;
    s->diagnosed = 0;
    s->last_alarm = -1;
    for (i = 0; i < NR; i++) s->episode_ch[i] = 0;
#if TEST_GLR
    for (i = 0; i < NR; i++) s->last_best[i] = 0;
#endif
    for (i = 0; i < NY; i++) {
        s->bias_step[i] = 0.0;
        s->bias_slope[i] = 0.0;
        s->bias_from[i] = 0;
    }
    s->k = 0;
    s->base = 0;
    s->cp_k[0] = -1;
    s->cp_k[1] = -1;
}

void PFX_init(PFX_state *s)
{
    memset(s, 0, sizeof *s);
    PFX_reset(s);
}

size_t PFX_state_size(void)
{
    return sizeof(PFX_state);
}

int PFX_step(PFX_state *s, const double y[UPFX_NY], const double u[UPFX_NU], PFX_output *out)
{
    int i;
    const double *r;
    for (i = 0; i < NY; i++) {
        if (!(y[i] - y[i] == 0.0)) return UPFX_BAD_INPUT;
    }
    for (i = 0; i < NU; i++) {
        if (!(u[i] - u[i] == 0.0)) return UPFX_BAD_INPUT;
    }
    for (i = 0; i < NY; i++) {
        double ramp = 0.0;
        if (s->bias_slope[i] != 0.0 && s->k >= s->bias_from[i]) {
            ramp = s->bias_slope[i] * (double)(s->k - s->bias_from[i]) * DT;
        }
        s->y[i] = y[i] - s->bias_step[i] - ramp;
    }
#if ACCOMMODATE
    replay_checkpoint(s, s->k);
    memcpy(replay_row(s, s->k), s->y, NY * sizeof(double));
    memcpy(replay_row(s, s->k) + NY, u, NU * sizeof(double));
#endif
    r = generators_step(s, s->y, u);
    memcpy(out->residual, r, NR * sizeof(double));
    s->k += 1;
    core_step(s, r);
#if ACCOMMODATE
    if (s->diagnosed) accommodate(s, s->diagnosis);
#endif
    out->k = s->out_k;
    out->starts = s->starts;
    out->episode = s->episode;
    out->any_alarm = 0;
    for (i = 0; i < NR; i++) {
        out->alarm[i] = s->alarm[i];
        out->started[i] = s->started[i];
        out->any_alarm |= s->alarm[i];
        out->statistic[i] = s->stat[i];
    }
    out->diagnosed = s->diagnosed;
    out->diagnosis = s->diagnosis;
    return UPFX_OK;
}
