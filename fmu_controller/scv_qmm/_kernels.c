/* Compiled per-sample arithmetic of the controller (issue 15), the twin of numpy forms.
 *
 *   scv_rt_values      RealtimeStrategy.shape_values: the sample's terms, the products with
 *                      the stacked shapes, the closed-form 2-D box QP of every shape
 *                      (scv_shape_values, RealtimeStrategy's closed_form_values);
 *   scv_rt_quad        the Schur form of (17) in RealtimeStrategy.certificate;
 *   scv_rt_first       RealtimeStrategy.solve's first candidate (scv_rt_values, the best
 *                      shape, its scale and certificate's tests) in one call;
 *   scv_sets_select    NestedSets.select (with scv_root, augmented_sets._root);
 *   scv_sets_contracts NestedSets.contracts;
 *   scv_sets_refine    NestedSets.select_contracts: both in one call;
 *   scv_vote           the prediction test of LatencyDetector.observe.
 *
 * Each does exactly the IEEE operations of its numpy form in the same order, so the results
 * are the numpy form's bit for bit: element-wise operations one by one, every sum in numpy's
 * pairwise order (pairwise_sum of numpy's loops_utils.h, add.reduce's initial 0.0), products
 * in the deterministic forms of scv_qmm.kernels (mv, dot) rather than BLAS. Built with
 * -ffp-contract=off (no fused multiply-add) and without -ffast-math. The numpy forms stay the
 * reference: scv_qmm.kernels falls back to them when this library is not built, and
 * tests/unit/controller/test_qmm_kernels.py compares both bit for bit.
 */
#include <math.h>

#define NUMPY_MAX(a, b) (isnan(a) ? (a) : ((a) > (b) ? (a) : (b)))
#define NUMPY_MIN(a, b) (isnan(a) ? (a) : ((a) < (b) ? (a) : (b)))

/* the source's hash, given by scv_qmm.kernels.build; its loader ignores a library whose hash is
 * not that of the _kernels.c beside it (a stale build) */
#ifndef SCV_KERNELS_HASH
#define SCV_KERNELS_HASH "unknown"
#endif
const char *scv_kernels_hash(void) { return SCV_KERNELS_HASH; }

/* np.clip(x, lo, hi) for float64 (numpy's _NPY_CLIP: min(max(x, lo), hi), NaN kept). */
static double clip(double x, double lo, double hi)
{
    double t = NUMPY_MAX(x, lo);
    return NUMPY_MIN(t, hi);
}

/* numpy's pairwise_sum for a contiguous float64 run: sequential below 8 terms, eight partial
 * sums up to 128, halves (at a multiple of 8) beyond; reduce_sum adds add.reduce's initial
 * 0.0. The short cases are inline (every product here is shorter than 128 terms). */
static double pairwise_long(const double *a, long n);

static inline double pairwise(const double *a, long n)
{
    if (n < 8) {
        double res = 0.;
        for (long i = 0; i < n; i++)
            res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8], res;
        long i;
        for (int j = 0; j < 8; j++)
            r[j] = a[j];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; j++)
                r[j] += a[i + j];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++)
            res += a[i];
        return res;
    }
    return pairwise_long(a, n);
}

static double pairwise_long(const double *a, long n)
{
    long n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise(a, n2) + pairwise(a + n2, n - n2);
}

static inline double reduce_sum(const double *a, long n) { return 0.0 + pairwise(a, n); }

/* One shape's QP phi(u) = u'Hu + 2 g'u + c0 and its unconstrained minimiser (closed_form_values). */
typedef struct {
    double h00, h11, h01, g0, g1, c0, u0, u1, phi;
    int inbox, feas;
} shape_qp;

static inline shape_qp unconstrained(const double *p, double wis, double wq, double R00,
                                     double R11, double r01, const double *lo,
                                     const double *hi, double cmax)
{
    shape_qp q;
    q.h00 = p[0] + R00;
    q.h11 = p[4] + R11;
    q.h01 = p[1] + r01;
    q.g0 = p[2];
    q.g1 = p[5];
    q.c0 = (p[8] + wis) + wq;
    double det = q.h00 * q.h11 - q.h01 * q.h01;
    q.u0 = (q.h01 * q.g1 - q.h11 * q.g0) / det;
    q.u1 = (q.h01 * q.g0 - q.h00 * q.g1) / det;
    q.phi = (q.c0 + q.g0 * q.u0) + q.g1 * q.u1;
    q.inbox = (q.u0 >= lo[0]) & (q.u0 <= hi[0]) & (q.u1 >= lo[1]) & (q.u1 <= hi[1]);
    q.feas = q.phi <= cmax;
    return q;
}

/* The closed-form box QP of every shape (RealtimeStrategy.shape_values from P on).
 *
 * P (n x 9, row-major): [G | f]' Q0_k^-1 [G | f] per shape (the upper triangle is read);
 * wis (n): W0^-1 . S per shape; wq: x'Q1x; R00, R11, r01: the weight R; lo, hi (2): the box;
 * cmax (n): the tail bound per shape; full: 0 evaluates the boundary only of the shapes that
 * can beat the best in-box one. Out: vals (n) (inf where infeasible), U (n x 2).
 * Returns the number of shapes whose minimiser was outside the box and was re-solved.
 */
int scv_shape_values(int n, const double *P, const double *wis, double wq, double R00,
                     double R11, double r01, const double *lo, const double *hi,
                     const double *cmax, int full, double *vals, double *U)
{
    const double inf = INFINITY;
    double best_in = inf;                        /* vals[vals.argmin()] after the in-box pass */
    int any_todo = 0;
    for (int k = 0; k < n; k++) {
        shape_qp q = unconstrained(P + 9 * k, wis[k], wq, R00, R11, r01, lo, hi, cmax[k]);
        vals[k] = (q.inbox && q.feas) ? q.phi : inf;
        U[2 * k] = q.u0;
        U[2 * k + 1] = q.u1;
        if (vals[k] < best_in)
            best_in = vals[k];
        if (q.feas && !q.inbox)
            any_todo = 1;
    }
    if (!any_todo)
        return 0;
    int solved = 0;
    for (int k = 0; k < n; k++) {
        shape_qp q = unconstrained(P + 9 * k, wis[k], wq, R00, R11, r01, lo, hi, cmax[k]);
        if (!(q.feas && !q.inbox) || (!full && !(q.phi < best_in)))
            continue;
        const double h00 = q.h00, h11 = q.h11, h01 = q.h01, g0 = q.g0, g1 = q.g1, c0 = q.c0;
        /* box_qp: the best of the four edges, each a clipped 1-D minimisation */
        double best = inf, b0 = 0.0, b1 = 0.0;
        for (int j = 0; j < 2; j++) {
            for (int e = 0; e < 2; e++) {
                double b = e ? hi[j] : lo[j], v0, v1;
                if (j == 0) {
                    v0 = b;
                    v1 = clip(-(g1 + h01 * b) / h11, lo[1], hi[1]);
                } else {
                    v1 = b;
                    v0 = clip(-(g0 + h01 * b) / h00, lo[0], hi[0]);
                }
                double v = ((h00 * v0 * v0 + 2.0 * h01 * v0 * v1) + h11 * v1 * v1
                            + 2.0 * (g0 * v0 + g1 * v1)) + c0;
                if (v < best) {
                    best = v;
                    b0 = v0;
                    b1 = v1;
                }
            }
        }
        vals[k] = best <= cmax[k] ? best : inf;
        U[2 * k] = b0;
        U[2 * k + 1] = b1;
        solved++;
    }
    return solved;
}

/* Smallest mu in [0, 1] with sum y2 / (1 + mu lam) <= 1 (augmented_sets._root). */
double scv_root(int n, const double *y2, const double *lam)
{
    double t[128], w[128];
    if (n > 128)
        return NAN;
    double mu = 0.0;
    for (int it = 0; it < 30; it++) {
        for (int i = 0; i < n; i++) {
            double den = 1.0 + mu * lam[i];
            t[i] = y2[i] / den;
            w[i] = t[i] * lam[i] / den;
        }
        double h = reduce_sum(t, n) - 1.0;
        double dh = -reduce_sum(w, n);
        if (dh >= 0.0)
            break;
        double step = -h / dh;
        mu += step;
        double m = 1e-3 > mu ? 1e-3 : mu;       /* Python max(mu, 1e-3) */
        if (step <= 1e-13 * m || mu >= 1.0)
            break;
    }
    double x = mu * (1.0 + 1e-9) + 1e-12;
    mu = x < 1.0 ? x : 1.0;                      /* Python min(1.0, x) */
    for (int i = 0; i < n; i++)
        t[i] = y2[i] / (1.0 + mu * lam[i]);
    if (reduce_sum(t, n) > 1.0)
        mu = 1.0;
    return mu;
}

/* ---------------------------------------------------------------------------------------
 * The deterministic forms (scv_qmm.kernels.mv and friends): every product below is summed in
 * numpy's pairwise order along a contiguous last axis, so the numpy reference and this code
 * agree bit for bit, and neither depends on the BLAS build.
 */

/* y = M x, M (m x n) row-major: (M * x).sum(-1); n <= 1024 (the callers' limits) */
static inline void mv(const double *M, int m, int n, const double *x, double *y)
{
    double t[1024];
    for (int i = 0; i < m; i++) {
        const double *row = M + (long)n * i;
        for (int c = 0; c < n; c++)
            t[c] = row[c] * x[c];
        y[i] = reduce_sum(t, n);
    }
}

/* x . y: (x * y).sum(); n <= 1024 */
static inline double dot(const double *x, const double *y, int n)
{
    double t[1024];
    for (int c = 0; c < n; c++)
        t[c] = x[c] * y[c];
    return reduce_sum(t, n);
}

/* The real-time strategy's per-sample context (RealtimeStrategy, field by field). */
typedef struct {
    int n, d, r;                                  /* shapes, delay samples, delay basis */
    const double *Qi16, *Wi, *Kq, *Kw, *NbT, *Q1; /* n x 16, n x r*r, n x 16, n x r*r, r x 4, 4 x 4 */
    double R00, R11, r01;                         /* QP: diag R, symmetrised R01 */
    double *xs;                                   /* in: (d + 1) x 4 deviations */
    double *Phi, *Gd, *G;                         /* in: 4 x 4, 4 x 4, 4 x 2 */
    double *box;                                  /* in: lo0 lo1 hi0 hi1 */
    const double *cmax;                           /* in: n (tail bound per shape) */
    double *f, *S, *q;                            /* out: 4, r*r, 1: the sample's terms */
    double *P, *wis, *vals, *U;                   /* out: n x 9, n, n, n x 2 */
    /* scv_rt_first: */
    const double *X0d;                            /* n x 2: diag X0 per shape */
    double backoff, gfloor, tol, tol_u;           /* BACKOFF, GAMMA_FLOOR, cert tol, TOL_U */
    double C00, C01, C11;                         /* R, symmetrised */
    double *tail;                                 /* in: 2 */
    double *first;                                /* out: k, c, e17 */
} rt_ctx;

/* The sample's terms f = Phi x0 + Gd xd, S = sum_i r_i r_i' (r_i = Nb' x_i, i < d),
 * q = x0' Q1 x0, then per shape P_k = [G | f]' Q0_k^-1 [G | f] (the upper triangle, all the
 * closed form reads; the lower entries of P are left as they are) and W0_k^-1 . S, then the
 * closed form of every shape (scv_shape_values). Returns its count. */
int scv_rt_values(rt_ctx *c, int full)
{
    const int n = c->n, d = c->d, r = c->r;
    const double *x0 = c->xs, *xd = c->xs + 4 * d;
    double a[4], b[4], R[64 * 16], RT[16 * 64], MT[12], Z[12];
    if (d > 64 || r > 16)
        return -1;
    mv(c->Phi, 4, 4, x0, a);
    mv(c->Gd, 4, 4, xd, b);
    for (int i = 0; i < 4; i++)
        c->f[i] = a[i] + b[i];
    for (int i = 0; i < d; i++)                   /* R (d x r) = X NbT' */
        mv(c->NbT, r, 4, c->xs + 4 * i, R + r * i);
    for (int i = 0; i < d; i++)
        for (int k = 0; k < r; k++)
            RT[d * k + i] = R[r * i + k];
    for (int k = 0; k < r; k++)                   /* S = RT RT' */
        for (int l = 0; l < r; l++)
            c->S[r * k + l] = dot(RT + d * k, RT + d * l, d);
    mv(c->Q1, 4, 4, x0, a);
    c->q[0] = dot(x0, a, 4);
    for (int i = 0; i < 4; i++) {                 /* MT = [G | f]' (3 x 4), row-major */
        MT[i] = c->G[2 * i];
        MT[4 + i] = c->G[2 * i + 1];
        MT[8 + i] = c->f[i];
    }
    for (int k = 0; k < n; k++) {                 /* P_k = MT Qi_k MT' (the 6 entries used) */
        const double *Qi = c->Qi16 + 16 * k;
        double *P = c->P + 9 * k;
        for (int s2 = 0; s2 < 3; s2++)            /* Z[s] = Qi_k MT[s] */
            mv(Qi, 4, 4, MT + 4 * s2, Z + 4 * s2);
        for (int p = 0; p < 3; p++)
            for (int s2 = p; s2 < 3; s2++)
                P[3 * p + s2] = dot(MT + 4 * p, Z + 4 * s2, 4);
        c->wis[k] = dot(c->Wi + (long)r * r * k, c->S, r * r);
    }
    return scv_shape_values(n, c->P, c->wis, c->q[0], c->R00, c->R11, c->r01, c->box,
                            c->box + 2, c->cmax, full, c->vals, c->U);
}

/* The Schur form of (17) for shape k at the move (u0, u1): the quadratic
 * (q + u'Ru) / (1 + tol) + m' Kq m + Kw . S with m = f + G u (RealtimeStrategy.certificate). */
double scv_rt_quad(const rt_ctx *c, int k, double u0, double u1, double C00, double C01,
                   double C11, double tol)
{
    double m[4], g[4], u[2] = {u0, u1};
    const int r = c->r;
    mv(c->G, 4, 2, u, g);
    for (int i = 0; i < 4; i++)
        m[i] = c->f[i] + g[i];
    mv(c->Kq + 16 * k, 4, 4, m, g);
    return ((c->q[0] + C00 * u0 * u0 + 2.0 * C01 * u0 * u1 + C11 * u1 * u1) / (1.0 + tol)
            + dot(m, g, 4)) + dot(c->Kw + (long)r * r * k, c->S, r * r);
}

/* RealtimeStrategy.solve's first candidate in one call: scv_rt_values (full = 0), the shape k
 * of the smallest value (numpy's argmin: the first NaN, else the first minimum), its scale
 * c = min(max(v (1 + backoff), gfloor), cmax_k), at least v (_candidate), and the tests of
 * RealtimeStrategy.certificate on (k, c, U_k): finite, the Schur margin of (17), (19), (20).
 * Returns 1 when all pass (first = k, c, e17), 0 when not (vals, U as scv_rt_values left
 * them: the caller's general path takes over), -1 as scv_rt_values. */
int scv_rt_first(rt_ctx *c)
{
    const int n = c->n;
    if (scv_rt_values(c, 0) < 0)
        return -1;
    if (n < 1)
        return 0;
    int k = 0;
    double v = c->vals[0];
    for (int i = 0; i < n && !isnan(v); i++)
        if (isnan(c->vals[i]) || c->vals[i] < v) {
            k = i;
            v = c->vals[i];
        }
    if (!isfinite(v))
        return 0;
    double t = v * (1.0 + c->backoff);
    double m = c->gfloor > t ? c->gfloor : t;     /* Python's max(t, floor), min(m, cmax) */
    double g = c->cmax[k] < m ? c->cmax[k] : m;
    if (g < v)
        g = v;
    const double u0 = c->U[2 * k], u1 = c->U[2 * k + 1], tol = c->tol;
    if (!(isfinite(g) && g > 0.0 && isfinite(u0) && isfinite(u1)))
        return 0;
    double margin = g * (1.0 + tol) - scv_rt_quad(c, k, u0, u1, c->C00, c->C01, c->C11, tol);
    if (!(margin >= 0.0))
        return 0;
    const double t0 = c->tail[0], t1 = c->tail[1], *X0 = c->X0d + 2 * k, *b = c->box;
    if (g * X0[0] > t0 * t0 * (1.0 + tol) + 1e-300 || g * X0[1] > t1 * t1 * (1.0 + tol) + 1e-300)
        return 0;
    if (u0 < b[0] - c->tol_u || u1 < b[1] - c->tol_u || u0 > b[2] + c->tol_u
            || u1 > b[3] + c->tol_u)
        return 0;
    c->first[0] = (double)k;
    c->first[1] = g;
    c->first[2] = margin / g - tol;
    return 1;
}

/* The augmented sets' per-sample context (NestedSets). Limits: n * n <= 1024, nv * n <= 1024. */
typedef struct {
    int N, n, nv;                 /* members, state size, vertices */
    const double *Pflat;          /* N x n*n: the members' P */
    const double *F;              /* N x 2 x n: the members' gains */
    const double *T, *lam;        /* (N-1) x n x n, (N-1) x n: the interpolation pairs */
    const double *Z0, *Z1;        /* (N-1) x 2 x n each */
    const double *PlastT;         /* n x n: P of the innermost member, transposed */
    const double *A, *B;          /* nv*n x n, nv*n x 2: vertex successors */
    const double *rho;            /* N: guaranteed contraction per member */
    double *xi, *u;               /* in: n, 2 */
    double *g, *out;              /* out: N (xi' P_j xi); level, u0, u1, value */
} sets_ctx;

/* NestedSets.select: 0 outside the (scaled) outermost set, 1 in the innermost, 2 between
 * members; out = (level, u0, u1, value). -1: sizes beyond the limits. */
int scv_sets_select(sets_ctx *c, double a)
{
    const int N = c->N, n = c->n;
    double xx[1024], y[32], y2[32], w[32], Z[64];
    if (n * n > 1024 || n > 32)
        return -1;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++)
            xx[n * i + j] = c->xi[i] * c->xi[j];
    mv(c->Pflat, N, n * n, xx, c->g);
    double a2 = a * a, g0 = c->g[0];
    if (!(a > 0.0) || !(g0 <= a2)) {
        mv(c->F, 2, n, c->xi, c->out + 1);
        c->out[0] = -1.0;
        c->out[3] = a > 0.0 ? g0 / a2 : INFINITY;
        return 0;
    }
    int over = -1;
    for (int j = 0; j < N; j++)
        if (c->g[j] > a2) {
            over = j;
            break;
        }
    if (over < 0) {
        mv(c->F + (long)2 * n * (N - 1), 2, n, c->xi, c->out + 1);
        c->out[0] = (double)(N - 1);
        c->out[3] = g0 / a2;
        return 1;
    }
    int j = over - 1;
    const double *T = c->T + (long)n * n * j, *lam = c->lam + (long)n * j;
    const double *Z0 = c->Z0 + (long)2 * n * j, *Z1 = c->Z1 + (long)2 * n * j;
    mv(T, n, n, c->xi, y);
    for (int i = 0; i < n; i++)
        y2[i] = y[i] * y[i] / a2;
    double mu = scv_root(n, y2, lam);
    for (int i = 0; i < 2 * n; i++)
        Z[i] = Z0[i] + mu * Z1[i];
    for (int i = 0; i < n; i++)
        w[i] = y[i] / (1.0 + mu * lam[i]);
    mv(Z, 2, n, w, c->out + 1);
    c->out[0] = ((double)j + 1.0) - mu;
    c->out[3] = g0 / a2;
    return 2;
}

/* NestedSets.contracts: 1 when u maps xi into rho E(level) (scaled by a) at every vertex,
 * 0 when not, -1: sizes beyond the limits or a non-finite level. */
int scv_sets_contracts(sets_ctx *c, double level, double a)
{
    const int N = c->N, n = c->n, nv = c->nv;
    double sa[1024], sb[1024], yv[32];
    if (nv * n > 1024 || n > 32 || !isfinite(level))
        return -1;
    double fl = floor(level);
    int j = (int)fl;
    double rho = c->rho[j < N - 1 ? j : N - 1];
    mv(c->A, nv * n, n, c->xi, sa);
    mv(c->B, nv * n, 2, c->u, sb);
    for (int i = 0; i < nv * n; i++)
        sa[i] = sa[i] + sb[i];
    double aa = a * a, rr = rho * rho;
    for (int i = 0; i < nv; i++) {
        const double *S = sa + n * i;
        double v;
        if (level >= N - 1) {
            mv(c->PlastT, n, n, S, yv);
            v = dot(yv, S, n);
        } else {
            mv(c->T + (long)n * n * j, n, n, S, yv);
            const double *lam = c->lam + (long)n * j;
            double s = ((double)j + 1.0) - level, t[32];
            for (int k = 0; k < n; k++)
                t[k] = yv[k] * yv[k] / (1.0 + s * lam[k]);
            v = reduce_sum(t, n);
        }
        if (!(v / aa <= rr))
            return 0;
    }
    return 1;
}

/* NestedSets.select_contracts: scv_sets_select, then inside a member scv_sets_contracts of u at
 * the selected level; the selection's code, plus 4 when u contracts (-1: sizes beyond the
 * limits). */
int scv_sets_refine(sets_ctx *c, double a)
{
    int where = scv_sets_select(c, a);
    if (where <= 0)
        return where;
    int ok = scv_sets_contracts(c, c->out[0], a);
    return ok < 0 ? -1 : where + 4 * ok;
}

/* LatencyDetector.observe's prediction test, with the previous sample's model (Phi, Gd, G) and
 * v = (x0, xd, x, u0, u1, u_trim, W) (4, 4, 4, 2, 2, 2, 4 entries): s = W (G (u0 - u1)),
 * p1 = Phi x0 + Gd xd + G (u1 - u_trim), e = W (x - p1), alpha = s.e / s.s, r = e - alpha s;
 * out = (s.s, alpha, r.r). */
void scv_vote(const double *Phi, const double *Gd, const double *G, const double *v,
              double *out)
{
    const double *x0 = v, *xd = v + 4, *x = v + 8, *u0 = v + 12, *u1 = v + 14, *ut = v + 16;
    const double *W = v + 18;
    double du[2] = {u0[0] - u1[0], u0[1] - u1[1]}, dv[2] = {u1[0] - ut[0], u1[1] - ut[1]};
    double g[4], s[4], a[4], b[4], c[4], e[4], r[4];
    mv(G, 4, 2, du, g);
    for (int i = 0; i < 4; i++)
        s[i] = W[i] * g[i];
    double ss = dot(s, s, 4);
    mv(Phi, 4, 4, x0, a);
    mv(Gd, 4, 4, xd, b);
    mv(G, 4, 2, dv, c);
    for (int i = 0; i < 4; i++)
        e[i] = W[i] * (x[i] - ((a[i] + b[i]) + c[i]));
    double alpha = dot(s, e, 4) / ss;
    for (int i = 0; i < 4; i++)
        r[i] = e[i] - alpha * s[i];
    out[0] = ss;
    out[1] = alpha;
    out[2] = dot(r, r, 4);
}
