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
