#include <stdint.h>
#include <stdlib.h>
#include <string.h>
static const double P10[23] = {1e0,1e1,1e2,1e3,1e4,1e5,1e6,1e7,1e8,1e9,1e10,1e11,1e12,1e13,1e14,1e15,1e16,1e17,1e18,1e19,1e20,1e21,1e22};
static long double P10L[28];
static int init_done = 0;
static void init(void) { long double x = 1.0L; for (int i = 0; i < 28; i++) { P10L[i] = x; x *= 10.0L; } init_done = 1; }
/* parse whitespace-separated rows of ncols numbers; returns rows, or -1 (decline) */
long parse(const char *s, long n, int ncols, double *out, int64_t *ns, long maxrows) {
    if (!init_done) init();
    const char *p = s, *end = s + n;
    long row = 0; int col = 0;
    while (p < end) {
        while (p < end && (*p == ' ' || *p == '\t')) p++;
        if (p >= end) break;
        if (*p == '\n') { if (col != 0 && col != ncols) return -1; if (col) { row++; col = 0; } p++; continue; }
        if (col == ncols || row >= maxrows) return -1;
        const char *tok = p;
        int neg = 0;
        if (*p == '-') { neg = 1; p++; } else if (*p == '+') p++;
        uint64_t m = 0; int nd = 0, frac = 0, dot = 0, lead = 1;
        for (; p < end; p++) {
            unsigned d = (unsigned)(*p - '0');
            if (d < 10) { if (nd < 19) { m = m * 10 + d; if (m) nd++; } else return -1; if (dot) frac++; }
            else if (*p == '.' && !dot) dot = 1;
            else break;
        }
        int e = 0;
        if (p < end && (*p == 'e' || *p == 'E')) {
            p++; int eneg = 0; if (*p == '-') { eneg = 1; p++; } else if (*p == '+') p++;
            int ed = 0; while (p < end && (unsigned)(*p - '0') < 10) { e = e * 10 + (*p - '0'); p++; ed++; if (ed > 4) return -1; }
            if (!ed) return -1; if (eneg) e = -e;
        }
        if (p < end && !(*p == ' ' || *p == '\t' || *p == '\n')) return -1;
        int pw = e - frac; double v;
        if (m < (1ULL << 53) && pw >= -22 && pw <= 22) v = pw < 0 ? (double)m / P10[-pw] : (double)m * P10[pw];
        else if (pw >= -27 && pw <= 27) {
            long double x = pw < 0 ? (long double)m / P10L[-pw] : (long double)m * P10L[pw];
            uint64_t bits; memcpy(&bits, &x, 8);
            if ((bits & 0x7FF) == 0x400) { v = strtod(tok, NULL); if (neg) v = -v; }
            else v = (double)x;
        } else { v = strtod(tok, NULL); if (neg) v = -v; }
        out[row * ncols + col] = neg ? -v : v;
        if (col == 0 && ns) { /* seconds -> ns, no rounding subtleties in the prototype */
            int k = pw + 9; uint64_t q = m;
            if (k >= 0) { for (int i = 0; i < k; i++) q *= 10; } else { for (int i = 0; i < -k - 1; i++) q /= 10; q = q / 10 + (q % 10 >= 5); }
            ns[row] = neg ? -(int64_t)q : (int64_t)q;
        }
        col++;
    }
    if (col) { if (col != ncols) return -1; row++; }
    return row;
}
