/* The F-bar hexahedron's stiffness sum  K_e[a i, b k] = sum_q sum_IK G_qaI M_q[iI, kK] G_qbK,
 * M_q = w_q A_q + (s_e w_q / V_e) d2J_q   (fullfield/element.py gives the derivation).
 *
 * numpy needs two batched products and two transposed copies of (e, q, 27, 8) for it;
 * at the paper level those copies are 0.6 GB per tangent. Here each element's 24 x 24
 * block is summed in place, point by point: T = M G^T (27 x 8), then K += G T.
 * Layouts (C order): G (n_el, n_qp, 8, 3), w (n_el, n_qp), A and d2J (n_el, n_qp, 81)
 * with index (i*3 + I)*9 + (k*3 + K), s_over_V (n_el), K (n_el, 24, 24), index (a*3 + i)*24 + (b*3 + k). */

void fbar_element_stiffness(long n_el, long n_qp, const double *G, const double *w, const double *A,
                            const double *d2J, const double *s_over_V, double *K)
{
    for (long e = 0; e < n_el; ++e) {
        double *Ke = K + e * 576;
        for (int n = 0; n < 576; ++n)
            Ke[n] = 0.0;
        for (long q = 0; q < n_qp; ++q) {
            const long p = e * n_qp + q;
            const double *g = G + p * 24, *a = A + p * 81, *d = d2J + p * 81;
            const double c = w[p], c2 = s_over_V[e] * w[p];
            double T[27][8]; /* T[(i,I,k)][b] = sum_K M[iI,kK] G[b,K] */
            for (int m = 0; m < 27; ++m) {
                const int row = (m / 3) * 9 + (m % 3) * 3; /* (i*3 + I)*9 + k*3 */
                const double m0 = c * a[row] + c2 * d[row];
                const double m1 = c * a[row + 1] + c2 * d[row + 1];
                const double m2 = c * a[row + 2] + c2 * d[row + 2];
                for (int b = 0; b < 8; ++b)
                    T[m][b] = m0 * g[b * 3] + m1 * g[b * 3 + 1] + m2 * g[b * 3 + 2];
            }
            for (int aa = 0; aa < 8; ++aa) {
                const double g0 = g[aa * 3], g1 = g[aa * 3 + 1], g2 = g[aa * 3 + 2];
                for (int i = 0; i < 3; ++i) {
                    double *row = Ke + (aa * 3 + i) * 24;
                    for (int k = 0; k < 3; ++k) {
                        const double *t0 = T[(i * 3 + 0) * 3 + k], *t1 = T[(i * 3 + 1) * 3 + k], *t2 = T[(i * 3 + 2) * 3 + k];
                        for (int b = 0; b < 8; ++b)
                            row[b * 3 + k] += g0 * t0[b] + g1 * t1[b] + g2 * t2[b];
                    }
                }
            }
        }
    }
}

/* The whole F-bar element in one pass over its points (fullfield/element.py, module docstring):
 *   R_e = sum_q w_q B_q^T P_q + s jbar,  s = sum_q w_q dPsi/dJbar,  jbar = sum_q (w_q/V) B_q^T dJ_q,
 *   K_e = the point sum above (with s/V) + bJ jbar^T + jbar bF^T + C jbar jbar^T,
 *   bJ = sum_q w_q B_q^T mJ_q,  bF = sum_q w_q B_q^T mF_q,  C = sum_q w_q c_q.
 * B_q^T X for a 3x3 X (index i*3 + I) is the 24-vector [a*3 + i] = sum_I X[i,I] G_q[a,I].
 * Layouts: P, mJ, mF, dJ (n_el, n_qp, 9); pJ, c (n_el, n_qp); the rest as above.
 * R (n_el, 24); K (n_el, 24, 24), or NULL for the residual alone. */
static void add_BtX(const double *g, const double *X, double scale, double *out)
{
    for (int a = 0; a < 8; ++a)
        for (int i = 0; i < 3; ++i)
            out[a * 3 + i] += scale * (X[i * 3] * g[a * 3] + X[i * 3 + 1] * g[a * 3 + 1] + X[i * 3 + 2] * g[a * 3 + 2]);
}

void fbar_element(long n_el, long n_qp, const double *G, const double *w, const double *P, const double *pJ,
                  const double *A, const double *mJ, const double *mF, const double *c, const double *dJ,
                  const double *d2J, double *R, double *K)
{
    for (long e = 0; e < n_el; ++e) {
        double V = 0.0, s = 0.0, C = 0.0, jbar[24] = {0}, bJ[24] = {0}, bF[24] = {0};
        double *Re = R + e * 24;
        for (int n = 0; n < 24; ++n)
            Re[n] = 0.0;
        for (long q = 0; q < n_qp; ++q) {
            const long p = e * n_qp + q;
            V += w[p];
            s += w[p] * pJ[p];
            C += w[p] * c[p];
        }
        for (long q = 0; q < n_qp; ++q) {
            const long p = e * n_qp + q;
            const double *g = G + p * 24;
            add_BtX(g, P + p * 9, w[p], Re);
            add_BtX(g, dJ + p * 9, w[p] / V, jbar);
            if (K) {
                add_BtX(g, mJ + p * 9, w[p], bJ);
                add_BtX(g, mF + p * 9, w[p], bF);
            }
        }
        for (int n = 0; n < 24; ++n)
            Re[n] += s * jbar[n];
        if (!K)
            continue;
        const double s_over_V = s / V;
        double *Ke = K + e * 576;
        fbar_element_stiffness(1, n_qp, G + e * n_qp * 24, w + e * n_qp, A + e * n_qp * 81, d2J + e * n_qp * 81,
                               &s_over_V, Ke);
        for (int m = 0; m < 24; ++m)
            for (int n = 0; n < 24; ++n)
                Ke[m * 24 + n] += bJ[m] * jbar[n] + jbar[m] * bF[n] + C * jbar[m] * jbar[n];
    }
}

/* out[slots[n]] += values[n] for the n with slots[n] >= 0: element blocks summed into the CSR
 * data of the global matrix, through the entry-to-slot map made once per model. */
void scatter_add(long n, const int *slots, const double *values, double *out)
{
    for (long i = 0; i < n; ++i)
        if (slots[i] >= 0)
            out[slots[i]] += values[i];
}
