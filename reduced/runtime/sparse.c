#include "model_data.h"
#if CX_SPARSE /* only a model built for the sparse LU (model_data.h) compiles it */
/* The fixed-pattern sparse LU of sparse.h: row by row (IKJ), a row scattered into a dense
 * vector, each L entry (i, k), k < i ascending, subtracting L(i, k) times U's row k; the
 * pattern holds every entry that touches (the symbolic fill, reduced/sheet_codegen.py). */
#include "sparse.h"

#include <math.h>
#include <string.h>

/* Rows are factored in groups of consecutive rows with the same pattern (a node's unknowns: the
 * ordering numbers indistinguishable unknowns together; CX_SP_GROUP, at most CX_SP_GROUP_MAX rows),
 * scattered interleaved into lu->dense (column c of the group's row r at c * CX_SP_GROUP_MAX + r).
 * A group's columns before its own are whole earlier groups (the filled pattern is symmetric, and
 * a group's rows share theirs: reduced/sheet_codegen.py checks it), whose U rows share their
 * columns past that group: each such group updates the rows as one dense product, its L block
 * (rows x its size) times its U block (its size x the shared columns), every U entry read serving
 * every row and every dense entry read once per group, not once per row of it. */
enum { S = CX_SP_GROUP_MAX };
#if defined(__GNUC__) /* GCC and Clang: unroll the fixed-length loops over a group's rows, which -O2 leaves rolled */
#define UNROLLED _Pragma("GCC unroll 8")
#else
#define UNROLLED
#endif

/* dense[columns[p]] -= l u_p over the shared columns p, l the group's L block (column m: l + m S), u_m
 * the U row of the source's row m from its first shared column; k rows in the source. */
static inline void block_update(int k, int count, const int* restrict columns, const double* restrict l,
                                const double* const* u, double* restrict dense) {
    for (int p = 0; p < count; ++p) {
        double* restrict d = dense + columns[p] * S;
        double sum[S];
        UNROLLED for (int r = 0; r < S; ++r) sum[r] = d[r];
        UNROLLED for (int m = 0; m < k; ++m) {
            const double um = u[m][p];
            UNROLLED for (int r = 0; r < S; ++r) sum[r] -= l[m * S + r] * um;
        }
        UNROLLED for (int r = 0; r < S; ++r) d[r] = sum[r];
    }
}

int cx_sparse_factor(cx_sparse_lu* lu, const double* nonzeros, int symmetric, double sigma, const double* weight,
                     int* positive) {
    double* restrict v = lu->value;
    double* restrict dense = lu->dense;
    int all_positive = 1;
    memset(v, 0, sizeof lu->value);
    if (symmetric) { /* the stiffness K alone, and 1 on the viscous states' diagonal: K's definiteness */
        for (int n = 0; n < CX_NNZ; ++n)
            if (CX_SP_STIFFNESS[n]) {
                v[CX_SP_POSITION[n]] += 0.5 * nonzeros[n];
                v[CX_SP_POSITION_T[n]] += 0.5 * nonzeros[n];
            }
        for (int i = 0; i < CX_NQ; ++i) v[CX_SP_Q_DIAG[i]] = 1.0;
        if (sigma != 0.0)
            for (int i = 0; i < CX_NW; ++i) v[CX_SP_DIAG[i]] -= sigma * weight[CX_SP_ORDER[i]];
    } else {
        for (int n = 0; n < CX_NNZ; ++n) v[CX_SP_POSITION[n]] += nonzeros[n];
    }
    memset(dense, 0, sizeof lu->dense);
    for (int g = 0; g < CX_SP_GROUPS; ++g) {
        const int first = CX_SP_GROUP[g], size = CX_SP_GROUP[g + 1] - first;
        const int begin = CX_SP_ROW_PTR[first], end = CX_SP_ROW_PTR[first + 1], diag = CX_SP_DIAG[first];
        const int width = end - begin; /* every row of the group has these columns */
        const int* restrict columns = CX_SP_COLUMN + begin;
        for (int r = 0; r < size; ++r) {
            const double* row = v + CX_SP_ROW_PTR[first + r];
            for (int p = 0; p < width; ++p) dense[columns[p] * S + r] = row[p];
        }
        for (int p = 0; p < diag - begin;) { /* the earlier groups, in order: their U rows are done */
            const int k0 = columns[p], h = CX_SP_GROUP[CX_SP_GROUP_OF[k0] + 1] - k0; /* its first row, its size */
            double l[S * S] = {0.0}; /* the rows past the group's size stay zero: the update's length is fixed */
            const double* u[S];
            for (int m = 0; m < h; ++m) { /* L(r, k0 + m): the source's own triangle first */
                const int k = k0 + m;
                for (int r = 0; r < size; ++r) {
                    double x = dense[k * S + r];
                    for (int j = 0; j < m; ++j) x -= l[j * S + r] * v[CX_SP_DIAG[k0 + j] + m - j];
                    l[m * S + r] = dense[k * S + r] = x * lu->inverse[k];
                }
                u[m] = v + CX_SP_DIAG[k] + h - m; /* row k's first column past the source */
            }
            const int shared = CX_SP_ROW_PTR[k0 + 1] - CX_SP_DIAG[k0] - h;
            const int* after = CX_SP_COLUMN + CX_SP_DIAG[k0] + h;
            switch (h) { /* the row count a constant: the loops unrolled */
            case 1: block_update(1, shared, after, l, u, dense); break;
            case 2: block_update(2, shared, after, l, u, dense); break;
            case 3: block_update(3, shared, after, l, u, dense); break;
            case 4: block_update(4, shared, after, l, u, dense); break;
            default: block_update(h, shared, after, l, u, dense); break;
            }
            p += h;
        }
        for (int j = 0; j < size; ++j) { /* inside the group: row j is U's row first + j */
            const int k = first + j, at = diag - begin + j; /* column k's place in the pattern */
            const double pivot = dense[k * S + j];
            if (!(pivot != 0.0) || !isfinite(pivot)) {
                if (positive) *positive = 0;
                memset(dense, 0, sizeof lu->dense);
                return -1;
            }
            if (!(pivot > 0.0)) all_positive = 0;
            lu->inverse[k] = 1.0 / pivot;
            for (int r = j + 1; r < size; ++r) {
                const double l = dense[k * S + r] *= lu->inverse[k];
                for (int p = at + 1; p < width; ++p) dense[columns[p] * S + r] -= l * dense[columns[p] * S + j];
            }
        }
        for (int r = 0; r < size; ++r) {
            double* row = v + CX_SP_ROW_PTR[first + r];
            for (int p = 0; p < width; ++p) {
                row[p] = dense[columns[p] * S + r];
                dense[columns[p] * S + r] = 0.0;
            }
        }
    }
    if (positive) *positive = all_positive;
    return 0;
}

void cx_sparse_solve(const cx_sparse_lu* lu, double* x) {
    double y[CX_NW];
    const double* restrict v = lu->value;
    for (int i = 0; i < CX_NW; ++i) y[i] = x[CX_SP_ORDER[i]];
    for (int i = 0; i < CX_NW; ++i) {
        double sum = y[i];
        for (int p = CX_SP_ROW_PTR[i]; p < CX_SP_DIAG[i]; ++p) sum -= v[p] * y[CX_SP_COLUMN[p]];
        y[i] = sum;
    }
    for (int i = CX_NW - 1; i >= 0; --i) {
        double sum = y[i];
        for (int p = CX_SP_DIAG[i] + 1; p < CX_SP_ROW_PTR[i + 1]; ++p) sum -= v[p] * y[CX_SP_COLUMN[p]];
        y[i] = sum * lu->inverse[i];
    }
    for (int i = 0; i < CX_NW; ++i) x[CX_SP_ORDER[i]] = y[i];
}
#endif
