/* Native kernels of shearcell.analysis.
 *
 * 1. Fast, correctly rounded parser for whitespace-separated numeric tables (LAMMPS dump bodies).
 *
 * parse_table(data, ncols, out, max_rows[, threads]) -> (nrows, consumed, bad_line, why)
 *   Parses up to `max_rows` lines of `data` (bytes-like) into `out` (a writable float64 buffer,
 *   row-major). Each line must hold exactly `ncols` numbers. Returns the rows parsed, the bytes
 *   consumed (through the last row's newline), and on the first bad line its 0-based index and a
 *   reason (bad_line is -1 when all is well). `threads` (default 1) parse stretches of lines in
 *   parallel: the values and the result are the same for any count.
 *
 * Correct rounding: the decimal mantissa (up to 19 significant digits) is exact in a uint64.
 * With m < 2^53 and |k| <= 22, m * 10^k in double is exact up to one rounding (Clinger).
 * Otherwise, for |k| <= 27, m * 10^k is formed in x87 long double (64-bit significand): exactly
 * rounded once for k >= 0 (10^k exact), within 2 units of the last place for k < 0 (10^-k
 * rounded); the conversion to double is then correctly rounded unless the long double result
 * lies within that error of a double halfway point. Such tokens, and longer mantissas, larger
 * exponents, inf and nan, go to strtod; so do all tokens of the long double paths when the x87
 * unit has lost its 64-bit significand (precision control set to 53 bits by something else).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <pthread.h>

static const long double POW10[28] = {
    1e0L, 1e1L, 1e2L, 1e3L, 1e4L, 1e5L, 1e6L, 1e7L, 1e8L, 1e9L, 1e10L, 1e11L, 1e12L, 1e13L,
    1e14L, 1e15L, 1e16L, 1e17L, 1e18L, 1e19L, 1e20L, 1e21L, 1e22L, 1e23L, 1e24L, 1e25L,
    1e26L, 1e27L};
/* 10^-k rounded to long double: m * 10^-k is then within 2 units of the last long double place */
static const long double NPOW10[28] = {
    1e-0L, 1e-1L, 1e-2L, 1e-3L, 1e-4L, 1e-5L, 1e-6L, 1e-7L, 1e-8L, 1e-9L, 1e-10L, 1e-11L, 1e-12L,
    1e-13L, 1e-14L, 1e-15L, 1e-16L, 1e-17L, 1e-18L, 1e-19L, 1e-20L, 1e-21L, 1e-22L, 1e-23L,
    1e-24L, 1e-25L, 1e-26L, 1e-27L};

static inline int ambiguous(long double v, unsigned window) {
    /* low 11 bits of the 64-bit significand within `window` of the double halfway pattern 0x400 */
    union { long double ld; struct { uint64_t mant; uint16_t sexp; } p; } u;
    u.ld = v;
    unsigned low = (unsigned)(u.p.mant & 0x7FF);
    return low + window >= 0x400 && low <= 0x400 + window;
}

/* eight ASCII digits at once (little-endian SWAR, as in fast_float and simdjson) */
static inline int is_eight_digits(uint64_t v) {
    return (((v & 0xF0F0F0F0F0F0F0F0ULL) | (((v + 0x0606060606060606ULL) & 0xF0F0F0F0F0F0F0F0ULL) >> 4))
            == 0x3333333333333333ULL);
}
static inline uint64_t eight_digits(uint64_t v) {
    v -= 0x3030303030303030ULL;
    v = (v * 10) + (v >> 8);
    return (((v & 0x000000FF000000FFULL) * 0x000F424000000064ULL)
            + (((v >> 16) & 0x000000FF000000FFULL) * 0x0000271000000001ULL)) >> 32;
}
static inline const char *digits(const char *p, const char *end, uint64_t *m) {
    uint64_t v, acc = *m;
    while (p + 8 <= end) {
        memcpy(&v, p, 8);
        if (!is_eight_digits(v)) break;
        acc = acc * 100000000ULL + eight_digits(v);
        p += 8;
    }
    while (p < end && (unsigned)(*p - '0') < 10) { acc = acc * 10 + (uint64_t)(*p - '0'); p++; }
    *m = acc;
    return p;
}

static inline int is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

/* 1 when long double arithmetic has its 64-bit significand here. Something in the process (a
 * library setting the x87 precision control to 53 bits) can take it away; the long double paths
 * below are then not correctly rounded, and strtod takes their tokens. Checked per table. */
static int extended_precision(void) {
    volatile long double one = 1.0L, tiny = 1.0L / 9223372036854775808.0L;   /* 2^-63 */
    volatile long double sum = one + tiny;
    return sum != one;
}

/* Parse one token starting at p (not whitespace). Returns pointer after it, or NULL if invalid.
 * `extended`: whether the long double fast paths may be used (extended_precision()). */
static const char *parse_number(const char *p, const char *end, double *out, int extended) {
    const char *start = p;
    int neg = 0;
    if (p < end && (*p == '-' || *p == '+')) { neg = (*p == '-'); p++; }
    uint64_t m = 0;
    int dexp = 0;
    const char *z0 = p;
    while (p < end && *p == '0') p++;           /* leading zeros are not significant */
    const char *d0 = p;
    /* the integer part is short in dumps (ids, and one digit before the point of %g): scalar */
    while (p < end && (unsigned)(*p - '0') < 10) { m = m * 10 + (uint64_t)(*p - '0'); p++; }
    /* ndig counts from the first nonzero digit: more than 19 goes to strtod (m wrapped) */
    int ndig = (int)(p - d0), any = p > z0;
    if (p < end && *p == '.') {
        p++;
        if (ndig == 0) {                        /* 0.000ddd: skip zeros into the exponent */
            const char *z1 = p;
            while (p < end && *p == '0') p++;
            dexp -= (int)(p - z1);
            any |= p > z1;
        }
        const char *f0 = p;
        p = digits(p, end, &m);
        int nf = (int)(p - f0);
        ndig += nf; dexp -= nf; any |= nf > 0;
    }
    int slow = !any || ndig > 19;               /* inf, nan, garbage, or a mantissa past uint64 */
    if (!slow && p < end && (*p == 'e' || *p == 'E')) {
        const char *q = p + 1;
        int eneg = 0, e = 0, edig = 0;
        if (q < end && (*q == '-' || *q == '+')) { eneg = (*q == '-'); q++; }
        while (q < end && (unsigned)(*q - '0') < 10) { if (e < 100000) e = e * 10 + (*q - '0'); q++; edig++; }
        if (!edig) return NULL;
        dexp += eneg ? -e : e;
        p = q;
    }
    if (!slow && p < end && !is_space(*p)) slow = 1;
    if (!slow) {
        if (m == 0) { *out = neg ? -0.0 : 0.0; return p; }
        if (m < (1ULL << 53) && dexp >= -22 && dexp <= 22) {
            /* Clinger's fast path: both operands exact in double, one rounding */
            double d = dexp >= 0 ? (double)m * (double)POW10[dexp] : (double)m / (double)POW10[-dexp];
            *out = neg ? -d : d;
            return p;
        }
        if (!extended) {
            /* no 64-bit significand: strtod below */
        } else if (dexp >= 0 && dexp <= 27) {
            long double v = (long double)m * POW10[dexp];          /* one rounding */
            if (!ambiguous(v, 1)) { double d = (double)v; *out = neg ? -d : d; return p; }
        } else if (dexp < 0 && dexp >= -27) {
            long double v = (long double)m * NPOW10[-dexp];        /* within 2 units */
            if (!ambiguous(v, 3)) { double d = (double)v; *out = neg ? -d : d; return p; }
        }
    }
    /* slow path: strtod on a NUL-terminated copy of the token */
    const char *t = start;
    while (t < end && !is_space(*t)) t++;
    size_t len = (size_t)(t - start);
    if (len == 0 || len > 400) return NULL;
    char buf[512];
    memcpy(buf, start, len); buf[len] = 0;
    char *stop;
    double d = strtod(buf, &stop);
    if (stop != buf + len) return NULL;
    *out = d;
    return t;
}

/* one stretch of lines: the serial parser, stopping at the first bad line */
typedef struct {
    const char *p, *end, *stop;
    double *out;
    Py_ssize_t ncols, cap, max_rows, rows, bad;
    const char *why;
    int extended;
} parse_part;

static void parse_run(parse_part *P) {
    const char *p = P->p, *end = P->end;
    double *out = P->out;
    const Py_ssize_t ncols = P->ncols, cap = P->cap, max_rows = P->max_rows;
    const int extended = P->extended;
    Py_ssize_t row = 0, bad = -1, k = 0;
    const char *why = "";
    while (p < end && row < max_rows) {
        /* one line */
        Py_ssize_t c = 0;
        for (;;) {
            while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) p++;
            if (p >= end || *p == '\n') break;
            if (c >= ncols) { bad = row; why = "more numbers than columns"; goto done; }
            if (k >= cap) { bad = row; why = "more rows than expected"; goto done; }
            const char *q = parse_number(p, end, &out[k], extended);
            if (!q) { bad = row; why = "not a number"; goto done; }
            p = q; k++; c++;
        }
        if (c != ncols) {
            if (c == 0 && p >= end) break;
            bad = row; why = c == 0 ? "empty line" : "fewer numbers than columns"; goto done;
        }
        row++;
        if (p < end) p++;  /* newline */
    }
done:
    P->rows = row; P->bad = bad; P->why = why; P->stop = p;
}

static void *parse_worker(void *arg) { parse_run((parse_part *)arg); return NULL; }

#define PARSE_MAX_THREADS 16
#define PARSE_MIN_BYTES (1 << 20)   /* the least text worth a thread of its own: below, the wait
                                       * for a second thread on a busy machine costs more */

/* parse_table(data, ncols, out, max_rows[, threads]): see the top of this file. With threads > 1
 * and enough text holding all max_rows lines, those lines are cut into stretches of equal row
 * counts, each parsed by its own thread into its rows of `out`; the result (rows, bytes consumed,
 * the first bad line and why) is the serial parser's. */
static PyObject *parse_table(PyObject *self, PyObject *args) {
    Py_buffer in, outb;
    Py_ssize_t ncols, max_rows, threads = 1;
    if (!PyArg_ParseTuple(args, "y*nw*n|n", &in, &ncols, &outb, &max_rows, &threads)) return NULL;
    const char *base = (const char *)in.buf, *end = base + in.len;
    double *out = (double *)outb.buf;
    Py_ssize_t cap = outb.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t rows = 0, bad = -1, consumed = 0;
    const char *why = "";
    Py_BEGIN_ALLOW_THREADS
    const int extended = extended_precision();
    parse_part parts[PARSE_MAX_THREADS];
    int T = 1;
    if (threads > 1 && ncols > 0 && max_rows > 1 && in.len >= 2 * PARSE_MIN_BYTES) {
        /* the text of max_rows lines, guessed from the first line's length (checked below) */
        const char *nl = memchr(base, '\n', (size_t)in.len);
        double guess = nl ? (double)(nl - base + 1) * (double)max_rows : 0.0;
        if (guess > (double)in.len) guess = (double)in.len;
        T = (int)(guess / PARSE_MIN_BYTES);
        if (T > threads) T = (int)threads;
        if (T > PARSE_MAX_THREADS) T = PARSE_MAX_THREADS;
        if (T > max_rows) T = (int)max_rows;
        if (T < 2) T = 1;
    }
    if (T > 1) {
        /* one pass over the newlines: stretch t holds rows [max_rows t / T, max_rows (t+1) / T);
         * the text must hold all max_rows lines, each with its newline, else one thread parses */
        const char *cut[PARSE_MAX_THREADS + 1];
        cut[0] = base;
        Py_ssize_t n = 0;
        const char *p = base;
        int t = 1;
        Py_ssize_t next = max_rows * t / T;
        while (n < max_rows && p < end && (p = memchr(p, '\n', (size_t)(end - p))) != NULL) {
            n++; p++;
            if (n == next) { cut[t++] = p; next = t <= T ? max_rows * t / T : -1; }
        }
        if (n < max_rows || cut[T] - base < (Py_ssize_t)T * PARSE_MIN_BYTES / 2) T = 1;
        else
            for (int k = 0; k < T; k++) {
                Py_ssize_t row0 = max_rows * k / T, r = max_rows * (k + 1) / T - row0;
                Py_ssize_t room = cap - row0 * ncols;
                if (room < 0) room = 0;
                if (room > r * ncols) room = r * ncols;
                parse_part P = {cut[k], cut[k + 1], NULL, out + (room ? row0 * ncols : 0), ncols, room, r, 0, -1, "", extended};
                parts[k] = P;
            }
    }
    if (T == 1) {
        parse_part P = {base, end, NULL, out, ncols, cap, max_rows, 0, -1, "", extended};
        parse_run(&P);
        rows = P.rows; bad = P.bad; why = P.why; consumed = P.stop - base;
    } else {
        pthread_t tid[PARSE_MAX_THREADS];
        int started[PARSE_MAX_THREADS] = {0};
        for (int t = 1; t < T; t++) started[t] = pthread_create(&tid[t], NULL, parse_worker, &parts[t]) == 0;
        parse_run(&parts[0]);
        for (int t = 1; t < T; t++) {
            if (started[t]) pthread_join(tid[t], NULL);
            else parse_run(&parts[t]);
        }
        Py_ssize_t row0 = 0;
        for (int t = 0; t < T; t++) {      /* the first bad line wins, as in one pass */
            rows = row0 + parts[t].rows;
            consumed = parts[t].stop - base;
            if (parts[t].bad >= 0) { bad = row0 + parts[t].bad; why = parts[t].why; break; }
            row0 += parts[t].max_rows;
        }
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&in);
    PyBuffer_Release(&outb);
    return Py_BuildValue("nnns", rows, consumed, bad, why);
}


/* pair_bins(pos, n_primary, dim, w, dl, nbins, sectors, out_s, out_c, out_r, threads)
 *   pos: float64 (M, dim) row-major: the n_primary points of the cell first, then their periodic
 *   images; w: float64 (M) weights (an image carries its source's weight). For every primary
 *   point a and every other point b with 0 < |r_b - r_a| < nbins*dl, adds w_a*w_b to
 *   out_s[sector*nbins + bin] and 1 to out_c[...], bin = floor(|r|/dl) and, if sectors > 1,
 *   sector = floor(theta/pi*sectors) with theta the angle of (r_b - r_a) from x, mod pi. With
 *   out_r (None: not wanted), also adds |r| to out_r[...] (for each bin's pair-weighted mean l).
 *   Ordered pairs: a pair of two primary points counts twice, a primary and an image once.
 *
 *   Cell list with cells of side l_max/R, points sorted by cell; each unordered pair is visited
 *   once (half stencil), pairs of two images skipped: linear in M at fixed l_max. Work is cut
 *   into a fixed number of blocks of cell rows, each summed into its own accumulator, and the
 *   blocks are added in order at the end: the sums do not depend on `threads` (pthreads, the
 *   calling thread included), bit for bit.
 */
typedef struct {
    const double *x[3], *w;
    const unsigned char *prim;
    const Py_ssize_t *start;
    Py_ssize_t nc[3], nbins, sectors, nbt, nblk, rows, rows_per_blk;
    int dim, R, with_r;
    double lmax2, inv_dl;
    double *acc_s, *acc_r;
    int64_t *acc_c;
    Py_ssize_t next;    /* the next block to take (atomic) */
} pair_job;

#define PAIR_CHUNK 256
#ifndef PAIR_R2D
#define PAIR_R2D 3
#endif
#ifndef PAIR_R3D
#define PAIR_R3D 2
#endif

/* point i against the points [j0, j1): distances first (branch-free, into a short list of the
 * hits), then the binning of the hits */
static inline void pair_range(const pair_job *J, Py_ssize_t i, Py_ssize_t j0, Py_ssize_t j1,
                              double *S, int64_t *C, double *Rs) {
    const double xi = J->x[0][i], yi = J->x[1][i], zi = J->dim == 3 ? J->x[2][i] : 0.0;
    const double *X = J->x[0], *Y = J->x[1], *Z = J->x[2], *w = J->w;
    const unsigned char *prim = J->prim;
    const int pi_ = prim[i];
    const double wi = w[i], lmax2 = J->lmax2, inv_dl = J->inv_dl;
    const Py_ssize_t nbins = J->nbins, sectors = J->sectors;
    Py_ssize_t hit[PAIR_CHUNK];
    double hr2[PAIR_CHUNK];
    for (Py_ssize_t jc = j0; jc < j1; jc += PAIR_CHUNK) {
        Py_ssize_t je = jc + PAIR_CHUNK < j1 ? jc + PAIR_CHUNK : j1;
        int n = 0;
        if (J->dim == 3) {
            for (Py_ssize_t j = jc; j < je; j++) {
                double ex = X[j] - xi, ey = Y[j] - yi, ez = Z[j] - zi;
                double r2 = ex * ex + ey * ey + ez * ez;
                hit[n] = j; hr2[n] = r2;
                n += (r2 < lmax2) & (r2 > 0.0);
            }
        } else {
            for (Py_ssize_t j = jc; j < je; j++) {
                double ex = X[j] - xi, ey = Y[j] - yi;
                double r2 = ex * ex + ey * ey;
                hit[n] = j; hr2[n] = r2;
                n += (r2 < lmax2) & (r2 > 0.0);
            }
        }
        for (int h = 0; h < n; h++) {
            Py_ssize_t j = hit[h];
            int mult = pi_ + prim[j];
            if (!mult) continue;              /* two images: neither end is in the cell */
            double r = sqrt(hr2[h]);
            Py_ssize_t k = (Py_ssize_t)(r * inv_dl);
            if (k >= nbins) continue;
            if (sectors > 1) {
                double ex = X[j] - xi, ey = Y[j] - yi;
                if (ey < 0 || (ey == 0 && ex < 0)) { ex = -ex; ey = -ey; }   /* direction mod pi */
                double th = atan2(ey, ex);
                if (th >= M_PI) th -= M_PI;
                Py_ssize_t sct = (Py_ssize_t)(th / M_PI * (double)sectors);
                if (sct >= sectors) sct = sectors - 1;
                k += sct * nbins;
            }
            double pw = wi * w[j];
            if (mult == 2) { pw += pw; r += r; }
            S[k] += pw;
            C[k] += mult;
            if (Rs) Rs[k] += r;
        }
    }
}

static void pair_block(const pair_job *J, Py_ssize_t blk) {
    double *S = J->acc_s + blk * J->nbt, *Rs = J->with_r ? J->acc_r + blk * J->nbt : NULL;
    int64_t *C = J->acc_c + blk * J->nbt;
    const Py_ssize_t nx = J->nc[0], ny = J->nc[1], nz = J->nc[2];
    const int R = J->R;
    const Py_ssize_t *start = J->start;
    Py_ssize_t r0 = blk * J->rows_per_blk, r1 = r0 + J->rows_per_blk;
    if (r1 > J->rows) r1 = J->rows;
    for (Py_ssize_t row = r0; row < r1; row++) {       /* row = kz * ny + ky */
        Py_ssize_t ky = row % ny, kz = row / ny;
        for (Py_ssize_t kx = 0; kx < nx; kx++) {
            Py_ssize_t c = row * nx + kx;
            Py_ssize_t xa = kx - R < 0 ? 0 : kx - R, xb = kx + R >= nx ? nx - 1 : kx + R;
            for (Py_ssize_t i = start[c]; i < start[c + 1]; i++) {
                /* this row: the rest of this cell and the R cells after it, contiguous */
                pair_range(J, i, i + 1, start[row * nx + xb + 1], S, C, Rs);
                /* rows after this one: (dz = 0, dy = 1..R), (dz = 1..R, dy = -R..R) */
                for (int dz = 0; dz <= (J->dim == 3 ? R : 0); dz++) {
                    Py_ssize_t z = kz + dz;
                    if (z >= nz) break;
                    for (int dy = dz ? -R : 1; dy <= R; dy++) {
                        Py_ssize_t y = ky + dy;
                        if (y < 0 || y >= ny) continue;
                        Py_ssize_t rb = (z * ny + y) * nx;
                        pair_range(J, i, start[rb + xa], start[rb + xb + 1], S, C, Rs);
                    }
                }
            }
        }
    }
}

static void *pair_worker(void *arg) {
    pair_job *J = (pair_job *)arg;
    for (;;) {
        Py_ssize_t b = __atomic_fetch_add(&J->next, 1, __ATOMIC_RELAXED);
        if (b >= J->nblk) break;
        pair_block(J, b);
    }
    return NULL;
}

#define PAIR_BLOCKS 64

static PyObject *pair_bins(PyObject *self, PyObject *args) {
    Py_buffer pb, wb, sb, cb, rb_;
    Py_ssize_t np_, dim, nbins, sectors, threads = 1;
    PyObject *r_obj = Py_None;
    double dl;
    if (!PyArg_ParseTuple(args, "y*nny*dnnw*w*|On", &pb, &np_, &dim, &wb, &dl, &nbins, &sectors, &sb, &cb,
                          &r_obj, &threads))
        return NULL;
    int with_r = r_obj != Py_None;
    if (with_r && PyObject_GetBuffer(r_obj, &rb_, PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&pb); PyBuffer_Release(&wb); PyBuffer_Release(&sb); PyBuffer_Release(&cb);
        return NULL;
    }
    const double *pos = (const double *)pb.buf, *w = (const double *)wb.buf;
    double *os = (double *)sb.buf, *oc = (double *)cb.buf, *orr = with_r ? (double *)rb_.buf : NULL;
    Py_ssize_t M = wb.len / (Py_ssize_t)sizeof(double);
    if (sectors < 1) sectors = 1;
    if (threads < 1) threads = 1;
    const Py_ssize_t nbt = nbins * sectors;
    double lmax = dl * (double)nbins;
    int err = 0;
    pair_job J;
    memset(&J, 0, sizeof J);
    Py_ssize_t *start = NULL, *cell = NULL, *fill = NULL;
    double *xs = NULL, *ws = NULL;
    unsigned char *prim = NULL;
    pthread_t *tid = NULL;
    Py_BEGIN_ALLOW_THREADS
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (int d = 0; d < dim; d++) { lo[d] = 1e300; hi[d] = -1e300; }
    for (Py_ssize_t i = 0; i < M; i++)
        for (int d = 0; d < dim; d++) {
            double v = pos[i * dim + d];
            if (v < lo[d]) lo[d] = v;
            if (v > hi[d]) hi[d] = v;
        }
    /* cells of side l_max/R (a hair wider, so that a pair closer than l_max is never R+1 cells
     * apart by rounding); R smaller when the cells would far outnumber the points */
    int R = dim == 3 ? PAIR_R3D : PAIR_R2D;
    Py_ssize_t nc[3] = {1, 1, 1}, ncell = 1;
    double side = lmax;
    for (; R >= 1; R--) {
        side = lmax / R * (1 + 1e-12);
        ncell = 1;
        for (int d = 0; d < dim; d++) {
            nc[d] = (Py_ssize_t)((hi[d] - lo[d]) / side) + 1;
            if (nc[d] < 1) nc[d] = 1;
            ncell *= nc[d];
        }
        if (ncell <= 4 * M + 4096 || R == 1) break;
    }
    start = calloc((size_t)ncell + 1, sizeof(Py_ssize_t));
    cell = malloc((size_t)(M ? M : 1) * sizeof(Py_ssize_t));
    fill = malloc((size_t)ncell * sizeof(Py_ssize_t));
    xs = malloc((size_t)(M ? M : 1) * 3 * sizeof(double));
    ws = malloc((size_t)(M ? M : 1) * sizeof(double));
    prim = malloc((size_t)(M ? M : 1));
    if (!start || !cell || !fill || !xs || !ws || !prim) { err = 1; goto out; }
    for (Py_ssize_t i = 0; i < M; i++) {
        Py_ssize_t c = 0;
        for (int d = dim - 1; d >= 0; d--) {
            Py_ssize_t k = (Py_ssize_t)((pos[i * dim + d] - lo[d]) / side);
            if (k >= nc[d]) k = nc[d] - 1;
            c = c * nc[d] + k;
        }
        cell[i] = c;
        start[c + 1]++;
    }
    for (Py_ssize_t c = 0; c < ncell; c++) start[c + 1] += start[c];
    memcpy(fill, start, (size_t)ncell * sizeof(Py_ssize_t));
    for (Py_ssize_t i = 0; i < M; i++) {       /* counting sort: structure of arrays by cell */
        Py_ssize_t q = fill[cell[i]]++;
        for (int d = 0; d < dim; d++) xs[d * M + q] = pos[i * dim + d];
        ws[q] = w[i];
        prim[q] = i < np_;
    }
    J.x[0] = xs; J.x[1] = xs + M; J.x[2] = xs + 2 * M;
    J.w = ws; J.prim = prim; J.start = start;
    memcpy(J.nc, nc, sizeof nc);
    J.nbins = nbins; J.sectors = sectors; J.nbt = nbt; J.dim = (int)dim; J.R = R; J.with_r = with_r;
    J.lmax2 = lmax * lmax; J.inv_dl = 1.0 / dl;
    J.rows = nc[1] * nc[2];
    /* a fixed number of blocks (not the thread count), each with its own accumulator */
    Py_ssize_t nblk = PAIR_BLOCKS, cap = (Py_ssize_t)((64 << 20) / (24 * (nbt ? nbt : 1)));
    if (nblk > cap) nblk = cap;
    if (nblk > J.rows) nblk = J.rows;
    if (nblk < 1) nblk = 1;
    J.rows_per_blk = (J.rows + nblk - 1) / nblk;
    J.nblk = (J.rows + J.rows_per_blk - 1) / J.rows_per_blk;
    J.acc_s = calloc((size_t)(J.nblk * nbt), sizeof(double));
    J.acc_c = calloc((size_t)(J.nblk * nbt), sizeof(int64_t));
    J.acc_r = with_r ? calloc((size_t)(J.nblk * nbt), sizeof(double)) : NULL;
    if (!J.acc_s || !J.acc_c || (with_r && !J.acc_r)) { err = 1; goto out; }
    if (threads > J.nblk) threads = J.nblk;
    tid = malloc((size_t)threads * sizeof(pthread_t));
    Py_ssize_t started = 0;
    if (tid)
        for (; started < threads - 1; started++)
            if (pthread_create(&tid[started], NULL, pair_worker, &J)) break;   /* fewer threads: same sums */
    pair_worker(&J);
    for (Py_ssize_t t = 0; t < started; t++) pthread_join(tid[t], NULL);
    for (Py_ssize_t b = 0; b < J.nblk; b++)      /* blocks in order: independent of threads */
        for (Py_ssize_t k = 0; k < nbt; k++) {
            os[k] += J.acc_s[b * nbt + k];
            oc[k] += (double)J.acc_c[b * nbt + k];
            if (with_r) orr[k] += J.acc_r[b * nbt + k];
        }
out:
    free(start); free(cell); free(fill); free(xs); free(ws); free(prim); free(tid);
    free(J.acc_s); free(J.acc_c); free(J.acc_r);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&pb); PyBuffer_Release(&wb); PyBuffer_Release(&sb); PyBuffer_Release(&cb);
    if (with_r) PyBuffer_Release(&rb_);
    if (err) return PyErr_NoMemory();
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"parse_table", parse_table, METH_VARARGS, "parse_table(data, ncols, out, max_rows[, threads]) -> (nrows, consumed, bad_line, why)"},
    {"pair_bins", pair_bins, METH_VARARGS, "pair_bins(pos, n_primary, dim, w, dl, nbins, sectors, out_s, out_c[, out_r, threads])"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, methods};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
