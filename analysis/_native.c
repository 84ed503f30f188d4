/* Native kernels of shearcell.analysis.
 *
 * 1. Fast, correctly rounded parser for whitespace-separated numeric tables (LAMMPS dump bodies).
 *
 * parse_table(data, ncols, out, max_rows) -> (nrows, consumed, bad_line, why)
 *   Parses up to `max_rows` lines of `data` (bytes-like) into `out` (a writable float64 buffer,
 *   row-major). Each line must hold exactly `ncols` numbers. Returns the rows parsed, the bytes
 *   consumed (through the last row's newline), and on the first bad line its 0-based index and a
 *   reason (bad_line is -1 when all is well).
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
    const char *d0 = p;
    /* the integer part is short in dumps (ids, and one digit before the point of %g): scalar */
    while (p < end && (unsigned)(*p - '0') < 10) { m = m * 10 + (uint64_t)(*p - '0'); p++; }
    int ndig = (int)(p - d0), any = ndig > 0;
    if (m == 0) ndig = 0;                       /* leading zeros are not significant */
    if (p < end && *p == '.') {
        p++;
        if (m == 0) {                           /* 0.000ddd: skip zeros into the exponent */
            const char *z0 = p;
            while (p < end && *p == '0') p++;
            dexp -= (int)(p - z0);
            any |= p > z0;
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

static PyObject *parse_table(PyObject *self, PyObject *args) {
    Py_buffer in, outb;
    Py_ssize_t ncols, max_rows;
    if (!PyArg_ParseTuple(args, "y*nw*n", &in, &ncols, &outb, &max_rows)) return NULL;
    const char *p = (const char *)in.buf, *end = p + in.len;
    double *out = (double *)outb.buf;
    Py_ssize_t cap = outb.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t row = 0, bad = -1, k = 0;
    const char *why = "";
    Py_BEGIN_ALLOW_THREADS
    const int extended = extended_precision();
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
    Py_END_ALLOW_THREADS
    Py_ssize_t consumed = (Py_ssize_t)(p - (const char *)in.buf);
    PyBuffer_Release(&in);
    PyBuffer_Release(&outb);
    return Py_BuildValue("nnns", row, consumed, bad, why);
}


/* pair_bins(pos, n_primary, dim, w, dl, nbins, sectors, out_s, out_c[, out_r])
 *   pos: float64 (M, dim) row-major: the n_primary points of the cell first, then their periodic
 *   images; w: float64 (M) weights (an image carries its source's weight). For every primary
 *   point a and every other point b with 0 < |r_b - r_a| < nbins*dl, adds w_a*w_b to
 *   out_s[sector*nbins + bin] and 1 to out_c[...], bin = floor(|r|/dl) and, if sectors > 1,
 *   sector = floor(theta/pi*sectors) with theta the angle of (r_b - r_a) from x, mod pi.
 *   Cell list with cells of side l_max: linear in M at fixed l_max. With out_r, also adds |r| to
 *   out_r[...] (the bins' sums of pair distances, for their pair-weighted mean l).
 */
static PyObject *pair_bins(PyObject *self, PyObject *args) {
    Py_buffer pb, wb, sb, cb, rb_;
    Py_ssize_t np_, dim, nbins, sectors;
    double dl;
    rb_.buf = NULL;
    if (!PyArg_ParseTuple(args, "y*nny*dnnw*w*|w*", &pb, &np_, &dim, &wb, &dl, &nbins, &sectors, &sb, &cb, &rb_))
        return NULL;
    const double *pos = (const double *)pb.buf, *w = (const double *)wb.buf;
    double *os = (double *)sb.buf, *oc = (double *)cb.buf, *orr = (double *)rb_.buf;
    Py_ssize_t M = wb.len / (Py_ssize_t)sizeof(double);
    double lmax = dl * (double)nbins, lmax2 = lmax * lmax;
    int err = 0;
    Py_BEGIN_ALLOW_THREADS
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (int d = 0; d < dim; d++) { lo[d] = 1e300; hi[d] = -1e300; }
    for (Py_ssize_t i = 0; i < M; i++)
        for (int d = 0; d < dim; d++) {
            double v = pos[i * dim + d];
            if (v < lo[d]) lo[d] = v;
            if (v > hi[d]) hi[d] = v;
        }
    Py_ssize_t nc[3] = {1, 1, 1};
    for (int d = 0; d < dim; d++) {
        nc[d] = (Py_ssize_t)((hi[d] - lo[d]) / lmax) + 1;
        if (nc[d] < 1) nc[d] = 1;
    }
    Py_ssize_t ncell = nc[0] * nc[1] * nc[2];
    Py_ssize_t *start = calloc((size_t)ncell + 1, sizeof(Py_ssize_t));
    Py_ssize_t *cell = malloc((size_t)M * sizeof(Py_ssize_t));
    Py_ssize_t *order = malloc((size_t)M * sizeof(Py_ssize_t));
    if (!start || !cell || !order) { err = 1; goto out; }
    for (Py_ssize_t i = 0; i < M; i++) {
        Py_ssize_t c = 0;
        for (int d = dim - 1; d >= 0; d--) {
            Py_ssize_t k = (Py_ssize_t)((pos[i * dim + d] - lo[d]) / lmax);
            if (k >= nc[d]) k = nc[d] - 1;
            c = c * nc[d] + k;
        }
        cell[i] = c;
        start[c + 1]++;
    }
    for (Py_ssize_t c = 0; c < ncell; c++) start[c + 1] += start[c];
    {
        Py_ssize_t *fill = malloc((size_t)ncell * sizeof(Py_ssize_t));
        if (!fill) { err = 1; goto out; }
        memcpy(fill, start, (size_t)ncell * sizeof(Py_ssize_t));
        for (Py_ssize_t i = 0; i < M; i++) order[fill[cell[i]]++] = i;
        free(fill);
    }
    double inv_dl = 1.0 / dl;
    for (Py_ssize_t a = 0; a < np_; a++) {
        const double *ra = pos + a * dim;
        double wa = w[a];
        Py_ssize_t ka[3] = {0, 0, 0};
        for (int d = 0; d < dim; d++) {
            ka[d] = (Py_ssize_t)((ra[d] - lo[d]) / lmax);
            if (ka[d] >= nc[d]) ka[d] = nc[d] - 1;
        }
        int z0 = dim == 3 ? -1 : 0, z1 = dim == 3 ? 1 : 0;
        for (int dz = z0; dz <= z1; dz++) {
            Py_ssize_t kz = ka[2] + dz;
            if (kz < 0 || kz >= nc[2]) continue;
            for (int dy = -1; dy <= 1; dy++) {
                Py_ssize_t ky = ka[1] + dy;
                if (ky < 0 || ky >= nc[1]) continue;
                for (int dx = -1; dx <= 1; dx++) {
                    Py_ssize_t kx = ka[0] + dx;
                    if (kx < 0 || kx >= nc[0]) continue;
                    Py_ssize_t c = (kz * nc[1] + ky) * nc[0] + kx;
                    for (Py_ssize_t q = start[c]; q < start[c + 1]; q++) {
                        Py_ssize_t b = order[q];
                        if (b == a) continue;
                        const double *rb = pos + b * dim;
                        double ex = rb[0] - ra[0], ey = rb[1] - ra[1], ez = dim == 3 ? rb[2] - ra[2] : 0.0;
                        double r2 = ex * ex + ey * ey + ez * ez;
                        if (r2 >= lmax2 || r2 == 0.0) continue;
                        double r = sqrt(r2);
                        Py_ssize_t k = (Py_ssize_t)(r * inv_dl);
                        if (k >= nbins) continue;
                        if (sectors > 1) {
                            double th = atan2(ey, ex);
                            if (th < 0) th += M_PI;
                            if (th >= M_PI) th -= M_PI;
                            Py_ssize_t s = (Py_ssize_t)(th / M_PI * (double)sectors);
                            if (s >= sectors) s = sectors - 1;
                            k += s * nbins;
                        }
                        os[k] += wa * w[b];
                        oc[k] += 1.0;
                        if (orr) orr[k] += r;
                    }
                }
            }
        }
    }
out:
    free(start); free(cell); free(order);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&pb); PyBuffer_Release(&wb); PyBuffer_Release(&sb); PyBuffer_Release(&cb);
    if (orr) PyBuffer_Release(&rb_);
    if (err) return PyErr_NoMemory();
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"parse_table", parse_table, METH_VARARGS, "parse_table(data, ncols, out, max_rows) -> (nrows, consumed, bad_line, why)"},
    {"pair_bins", pair_bins, METH_VARARGS, "pair_bins(pos, n_primary, dim, w, dl, nbins, sectors, out_s, out_c[, out_r])"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, methods};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
