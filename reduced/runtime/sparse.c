#include "model_data.h"
#if CX_SPARSE /* only a model built for the sparse LU (model_data.h) compiles it */
/* The fixed-pattern sparse LU of sparse.h: row by row (IKJ), row i scattered into a dense
 * vector, each L entry (i, k), k < i ascending, subtracting L(i, k) times U's row k; the
 * pattern holds every entry that touches (the symbolic fill, reduced/sheet_codegen.py). */
#include "sparse.h"

#include <math.h>
#include <string.h>

int cx_sparse_factor(cx_sparse_lu* lu, const double* nonzeros, int symmetric, double sigma, const double* weight,
                     int* positive) {
    double* restrict v = lu->value;
    double dense[CX_NW];
    int all_positive = 1;
    memset(v, 0, sizeof lu->value);
    if (symmetric) {
        for (int n = 0; n < CX_NNZ; ++n) {
            v[CX_SP_POSITION[n]] += 0.5 * nonzeros[n];
            v[CX_SP_POSITION_T[n]] += 0.5 * nonzeros[n];
        }
        if (sigma != 0.0)
            for (int i = 0; i < CX_NW; ++i) v[CX_SP_DIAG[i]] -= sigma * weight[CX_SP_ORDER[i]];
    } else {
        for (int n = 0; n < CX_NNZ; ++n) v[CX_SP_POSITION[n]] += nonzeros[n];
    }
    memset(dense, 0, sizeof dense);
    for (int i = 0; i < CX_NW; ++i) {
        const int begin = CX_SP_ROW_PTR[i], end = CX_SP_ROW_PTR[i + 1], diag = CX_SP_DIAG[i];
        for (int p = begin; p < end; ++p) dense[CX_SP_COLUMN[p]] = v[p];
        for (int p = begin; p < diag; ++p) {
            const int k = CX_SP_COLUMN[p];
            const double l = dense[k] * lu->inverse[k];
            dense[k] = l;
            if (l == 0.0) continue;
            const int last = CX_SP_ROW_PTR[k + 1];
            for (int q = CX_SP_DIAG[k] + 1; q < last; ++q) dense[CX_SP_COLUMN[q]] -= l * v[q];
        }
        for (int p = begin; p < end; ++p) {
            v[p] = dense[CX_SP_COLUMN[p]];
            dense[CX_SP_COLUMN[p]] = 0.0;
        }
        const double pivot = v[diag];
        if (!(pivot != 0.0) || !isfinite(pivot)) {
            if (positive) *positive = 0;
            return -1;
        }
        if (!(pivot > 0.0)) all_positive = 0;
        lu->inverse[i] = 1.0 / pivot;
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
