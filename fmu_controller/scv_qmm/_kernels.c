/* Compiled inner loops of the controller's per-sample arithmetic (issue 15).
 *
 * Each function does, element by element, exactly the IEEE operations of the numpy form it
 * replaces, in the same order, so the results are bit for bit those of numpy:
 *
 *   scv_shape_values   scv_qmm.realtime.RealtimeStrategy.shape_values after the two BLAS
 *                      products (the closed-form 2-D box QP of every shape, with box_qp);
 *   scv_root           scv_qmm.augmented_sets._root (Newton on the member level);
 *   scv_member_values  the per-vertex member values of NestedSets.contracts (inner member);
 *   scv_row_dots       the same for the innermost set (its stored P).
 *
 * Built with -ffp-contract=off (no fused multiply-add) and without -ffast-math; sums are
 * numpy's pairwise summation (pairwise_sum of numpy's loops_utils.h, reduce initial 0.0).
 * The numpy forms stay the reference: scv_qmm.kernels falls back to them when this library is
 * not built, and tests/unit/controller/test_qmm_kernels.py compares both bit for bit.
 */
#include <math.h>

#define NUMPY_MAX(a, b) (isnan(a) ? (a) : ((a) > (b) ? (a) : (b)))
#define NUMPY_MIN(a, b) (isnan(a) ? (a) : ((a) < (b) ? (a) : (b)))

/* raised with every change of the functions below (scv_qmm.kernels.VERSION) */
int scv_kernels_version(void) { return 2; }

/* np.clip(x, lo, hi) for float64 (numpy's _NPY_CLIP: min(max(x, lo), hi), NaN kept). */
static double clip(double x, double lo, double hi)
{
    double t = NUMPY_MAX(x, lo);
    return NUMPY_MIN(t, hi);
}

/* numpy's pairwise_sum for a contiguous float64 run (n <= 128 in every use here, the general
 * recursion kept for completeness), then 0.0 + that as add.reduce does. */
static double pairwise(const double *a, long n)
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
    long n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise(a, n2) + pairwise(a + n2, n - n2);
}

static double reduce_sum(const double *a, long n) { return 0.0 + pairwise(a, n); }

/* The closed-form box QP of every shape (RealtimeStrategy.shape_values from P on).
 *
 * P (n x 9, row-major): the products of the stacked Q0^-1 with the outer products of [G | f];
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
        const double *p = P + 9 * k;
        double h00 = p[0] + R00, h11 = p[4] + R11, h01 = p[1] + r01;
        double g0 = p[2], g1 = p[5];
        double c0 = (p[8] + wis[k]) + wq;
        double det = h00 * h11 - h01 * h01;
        double u0 = (h01 * g1 - h11 * g0) / det;
        double u1 = (h01 * g0 - h00 * g1) / det;
        double phi = (c0 + g0 * u0) + g1 * u1;
        int inbox = (u0 >= lo[0]) & (u0 <= hi[0]) & (u1 >= lo[1]) & (u1 <= hi[1]);
        int feas = phi <= cmax[k];
        vals[k] = (inbox && feas) ? phi : inf;
        U[2 * k] = u0;
        U[2 * k + 1] = u1;
        if (vals[k] < best_in)
            best_in = vals[k];
        if (feas && !inbox)
            any_todo = 1;
    }
    if (!any_todo)
        return 0;
    int solved = 0;
    for (int k = 0; k < n; k++) {
        const double *p = P + 9 * k;
        double h00 = p[0] + R00, h11 = p[4] + R11, h01 = p[1] + r01;
        double g0 = p[2], g1 = p[5];
        double c0 = (p[8] + wis[k]) + wq;
        double det = h00 * h11 - h01 * h01;
        double u0 = (h01 * g1 - h11 * g0) / det;
        double u1 = (h01 * g0 - h00 * g1) / det;
        double phi = (c0 + g0 * u0) + g1 * u1;
        int inbox = (u0 >= lo[0]) & (u0 <= hi[0]) & (u1 >= lo[1]) & (u1 <= hi[1]);
        int feas = phi <= cmax[k];
        if (!(feas && !inbox) || (!full && !(phi < best_in)))
            continue;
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

/* v_i = sum_c Y_ic^2 / (1 + s lam_c) per row of Y (nv x n), as (Y * Y / (1 + s lam)).sum(1). */
void scv_member_values(int nv, int n, const double *Y, const double *lam, double s, double *v)
{
    double t[128];
    for (int i = 0; i < nv; i++) {
        const double *y = Y + (long)n * i;
        for (int c = 0; c < n && c < 128; c++)
            t[c] = y[c] * y[c] / (1.0 + s * lam[c]);
        v[i] = reduce_sum(t, n < 128 ? n : 128);
    }
}

/* v_i = sum_c Z_ic S_ic per row (nv x n), as (Z * S).sum(1). */
void scv_row_dots(int nv, int n, const double *Z, const double *S, double *v)
{
    double t[128];
    int m = n < 128 ? n : 128;
    for (int i = 0; i < nv; i++) {
        const double *z = Z + (long)n * i, *s = S + (long)n * i;
        for (int c = 0; c < m; c++)
            t[c] = z[c] * s[c];
        v[i] = reduce_sum(t, m);
    }
}
