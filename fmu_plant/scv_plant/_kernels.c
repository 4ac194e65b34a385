/* Compiled contact-free chunk of the plant's step (issue 15), the twin of a numpy form.
 *
 *   scv_linear_chunk   scv_plant.compiled.linear_chunk_numpy: the chunk's linear map
 *                      (LinearChunk.G), its wall screening, and the knots it writes into the
 *                      delay buffer, in one call instead of about twenty numpy calls.
 *
 * It does exactly the IEEE operations of the numpy form in the same order, so the results are
 * the numpy form's bit for bit: products in the deterministic column form of
 * scv_plant.compiled.mv (element-wise products added one column at a time from 0.0) rather
 * than BLAS, the screening with numpy's fmax.reduce semantics (NaN never counts as a touch).
 * Built with -ffp-contract=off (no fused multiply-add) and without -ffast-math. The numpy form
 * stays the reference: scv_plant.compiled falls back to it when this library is not built, and
 * tests/unit/plant/test_plant_compiled.py compares both bit for bit.
 */
#include <math.h>

/* the source's hash, given by scv_plant.compiled.build; its loader ignores a library whose hash
 * is not that of the _kernels.c beside it (a stale build) */
#ifndef SCV_KERNELS_HASH
#define SCV_KERNELS_HASH "unknown"
#endif
const char *scv_plant_kernels_hash(void) { return SCV_KERNELS_HASH; }

/* y = M x in the column order of scv_plant.compiled.mv: y[r] = ((0.0 + M[r,0] x[0]) + M[r,1] x[1])
 * + ..., from MT = M' (K, R) C-contiguous (numpy's add.reduce over the first axis of the
 * products: the output starts at 0.0 and adds one row of products at a time). */
static void col_mv(const double *MT, const double *x, long K, long R, double *y)
{
    for (long r = 0; r < R; r++)
        y[r] = 0.0;
    for (long k = 0; k < K; k++) {
        const double xk = x[k], *row = MT + k * R;
        for (long r = 0; r < R; r++) {
            double p = row[r] * xk;
            y[r] += p;
        }
    }
}

/* One LinearChunk's constants and work arrays (scv_plant.compiled.ChunkContext). */
typedef struct {
    long m;             /* substeps */
    const double *GT;   /* (6, 4 + 14m) LinearChunk.GT */
    const double *Wz;   /* (4, 4m+1) LinearChunk.Wz */
    const long long *Iz; /* (4, 4m+1) LinearChunk.Iz (int64) */
    double limit;       /* gap - CONTACT_MARGIN [m] */
    double *out;        /* (4 + 14m,) work: G v */
    double *zd;         /* (4m+1,) work: the delayed z of the screening rows */
} chunk_ctx;

/* The linear map of a chunk from io[0:6] = (z, w, theta, q, cw, cq), screened; writes the knots
 * before the first substep that comes within the margin of the wall (all m when none does).
 *
 *   io       in: [z, w, theta, q, cw, cq, t_s, t_end]; out: io[8:12] the state at the last
 *            knot written (the input state when none), io[12] 1.0 when every value written
 *            is finite (its q is not written: the step checks the state itself), else 0.0
 *   offsets  the chunk's knot offsets from the step's start t_s (dts * (i+1..))
 *   n_rest   knots left in the step from this chunk's first (the step's last gets t_end)
 *   zd       delayed z at the 4m+1 screening rows, or NULL: from the uniform window at i0
 *   T, H     the delay buffer (times, rows of 9); e its end, i0 the window's first knot
 *   inner    the chunk starts inside the step: the newest knot's left derivative is set too
 *
 * Returns ks, the substeps written (m: the whole chunk is contact-free).
 */
long scv_linear_chunk(const chunk_ctx *c, double *io, const double *offsets, long n_rest,
                      const double *zd, double *T, double *H, long e, long i0, int inner)
{
    const long m = c->m, qs = 3 + 9 * m, sc = 3 + 10 * m, ns = 4 * m + 1;
    const long nrow = 4 + 14 * m;
    double *out = c->out;
    col_mv(c->GT, io, 6, nrow, out);
    if (!zd) {  /* (Wz * Hf.take(Iz)).sum(0): the four weights of each row, in order */
        const double *Hf = H + 9 * i0;
        double *z = c->zd;
        for (long j = 0; j < ns; j++)
            z[j] = 0.0;
        for (int k = 0; k < 4; k++)
            for (long j = 0; j < ns; j++) {
                double p = c->Wz[k * ns + j] * Hf[c->Iz[k * ns + j]];
                z[j] += p;
            }
        zd = z;
    }
    long ks = m;
    for (long j = 0; j < ns; j++) {
        double s = out[sc + j] - zd[j];
        if (fabs(s) >= c->limit) {
            ks = j / 4;
            break;
        }
    }
    int finite = 1;
    if (ks > 0) {
        double *last = H + 9 * (e - 1);
        for (int k = 0; k < 3; k++) {
            last[3 + k] = out[k];
            if (inner)
                last[6 + k] = out[k];
            finite &= isfinite(out[k]) != 0;
        }
        for (long j = 0; j < ks; j++) {
            T[e + j] = j == n_rest - 1 ? io[7] : io[6] + offsets[j];
            for (int k = 0; k < 9; k++) {
                H[9 * (e + j) + k] = out[3 + 9 * j + k];
                finite &= isfinite(out[3 + 9 * j + k]) != 0;
            }
        }
        for (int k = 0; k < 3; k++)
            io[8 + k] = out[3 + 9 * (ks - 1) + k];
        io[11] = out[qs + ks - 1];
    } else {
        for (int k = 0; k < 4; k++)
            io[8 + k] = io[k];
    }
    io[12] = finite ? 1.0 : 0.0;
    return ks;
}
