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
 * scattered interleaved into lu->dense (column c of the group's row r at c * CX_SP_GROUP_MAX + r),
 * so that each U entry read serves every row of the group. */
int cx_sparse_factor(cx_sparse_lu* lu, const double* nonzeros, int symmetric, double sigma, const double* weight,
                     int* positive) {
    enum { S = CX_SP_GROUP_MAX };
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
        for (int p = 0; p < diag - begin; ++p) { /* the columns k before the group: U's row k, done */
            const int k = columns[p];
            double l[S] = {0.0}; /* the rows past the group's size stay zero: the update's length is fixed */
            for (int r = 0; r < size; ++r) l[r] = dense[k * S + r] *= lu->inverse[k];
            const int last = CX_SP_ROW_PTR[k + 1];
            for (int q = CX_SP_DIAG[k] + 1; q < last; ++q) {
                double* restrict d = dense + CX_SP_COLUMN[q] * S;
                const double u = v[q];
                for (int r = 0; r < S; ++r) d[r] -= l[r] * u;
            }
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
