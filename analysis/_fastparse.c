/* Fast, correctly rounded parser for whitespace-separated numeric tables (LAMMPS dump bodies).
 *
 * parse_table(data, ncols, out, max_rows) -> (nrows, consumed, bad_line, why)
 *   Parses up to `max_rows` lines of `data` (bytes-like) into `out` (a writable float64 buffer,
 *   row-major). Each line must hold exactly `ncols` numbers. Returns the rows parsed, the bytes
 *   consumed (through the last row's newline), and on the first bad line its 0-based index and a
 *   reason (bad_line is -1 when all is well).
 *
 * Correct rounding: the decimal mantissa (up to 19 digits) is exact in a uint64; m * 10^k (or
 * m / 10^k) for |k| <= 27 is computed in x87 long double (64-bit mantissa, 10^k exact), which
 * rounds once; the conversion to double is then exact unless the 64-bit result sits within one
 * unit of a double halfway point, in which case (and for longer mantissas, larger exponents,
 * inf/nan) the token goes to strtod.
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

static int ambiguous(long double v) {
    /* low 11 bits of the 64-bit significand near the halfway pattern 0x400 */
    union { long double ld; struct { uint64_t mant; uint16_t sexp; } p; } u;
    u.ld = v;
    unsigned low = (unsigned)(u.p.mant & 0x7FF);
    return low >= 0x3FF && low <= 0x401;
}

/* Parse one token starting at p (not whitespace). Returns pointer after it, or NULL if invalid. */
static const char *parse_number(const char *p, const char *end, double *out) {
    const char *start = p;
    int neg = 0;
    if (p < end && (*p == '-' || *p == '+')) { neg = (*p == '-'); p++; }
    uint64_t m = 0;
    int digits = 0, dexp = 0, any = 0;
    while (p < end && (unsigned)(*p - '0') < 10) {
        if (digits < 19) { m = m * 10 + (uint64_t)(*p - '0'); if (m) digits++; }
        else dexp++;
        any = 1; p++;
    }
    if (p < end && *p == '.') {
        p++;
        while (p < end && (unsigned)(*p - '0') < 10) {
            if (digits < 19) { m = m * 10 + (uint64_t)(*p - '0'); if (m) digits++; dexp--; }
            any = 1; p++;
        }
    }
    int slow = 0;
    if (!any) slow = 1;  /* inf, nan, or garbage: let strtod decide */
    if (!slow && p < end && (*p == 'e' || *p == 'E')) {
        const char *q = p + 1;
        int eneg = 0, e = 0, edig = 0;
        if (q < end && (*q == '-' || *q == '+')) { eneg = (*q == '-'); q++; }
        while (q < end && (unsigned)(*q - '0') < 10) { if (e < 100000) e = e * 10 + (*q - '0'); q++; edig++; }
        if (!edig) return NULL;
        dexp += eneg ? -e : e;
        p = q;
    }
    if (!slow && p < end && !(*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) slow = 1;
    if (!slow && digits >= 19) slow = 1;  /* mantissa may have been truncated */
    if (!slow) {
        if (m == 0) { *out = neg ? -0.0 : 0.0; return p; }
        if (dexp >= -27 && dexp <= 27) {
            long double v = dexp >= 0 ? (long double)m * POW10[dexp] : (long double)m / POW10[-dexp];
            if (!ambiguous(v)) { double d = (double)v; *out = neg ? -d : d; return p; }
        }
    }
    /* slow path: strtod on a NUL-terminated copy of the token */
    const char *t = start;
    while (t < end && !(*t == ' ' || *t == '\t' || *t == '\n' || *t == '\r')) t++;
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
    while (p < end && row < max_rows) {
        /* one line */
        Py_ssize_t c = 0;
        for (;;) {
            while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) p++;
            if (p >= end || *p == '\n') break;
            if (c >= ncols) { bad = row; why = "more numbers than columns"; goto done; }
            if (k >= cap) { bad = row; why = "more rows than expected"; goto done; }
            const char *q = parse_number(p, end, &out[k]);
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

static PyMethodDef methods[] = {
    {"parse_table", parse_table, METH_VARARGS, "parse_table(data, ncols, out, max_rows) -> (nrows, consumed, bad_line, why)"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fastparse", NULL, -1, methods};

PyMODINIT_FUNC PyInit__fastparse(void) { return PyModule_Create(&module); }
