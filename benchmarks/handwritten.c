/* Hand-written C RHS of the true closed loop of law (24) on a ring (or any graph given by
 * head/tail arrays), the baseline (d) of benchmarks/run.py: the same state layout as phsym's
 * templated network (5 states per robot, then 4 per edge), scalar code, no library calls
 * besides cos/sin/tanh. Also a fixed-step RK4 driver. */
#include <math.h>

typedef struct {
    double I_cm, d, d_f, d_phi, df_x, df_y, k_phi, kc_x, kc_y, kd_x, kd_y, kf_x, kf_y, m, phi_star, v_star;
} hw_params; /* alphabetical, as phsym orders them */

/* work: 4 * n_nodes doubles (front-end velocity and aggregated edge force per robot) */
void hw_rhs(long N, long M, const int *head, const int *tail, const double *x, const double *pp,
            double *xdot, double *work) {
    const hw_params *p = (const hw_params *)pp;
    double *yv = work, *a = work + 2 * N;
    long i, j;
    for (i = 0; i < N; ++i) {
        const double *xi = x + 5 * i;
        double phi = xi[2] + p->phi_star, c = cos(phi), s = sin(phi);
        double vf = xi[3] / p->m + p->v_star, vp = xi[4] / p->I_cm;
        yv[2 * i] = c * vf - p->d * s * vp;
        yv[2 * i + 1] = s * vf + p->d * c * vp;
        a[2 * i] = 0.0;
        a[2 * i + 1] = 0.0;
    }
    for (j = 0; j < M; ++j) {
        const double *xe = x + 5 * N + 4 * j;
        double *fe = xdot + 5 * N + 4 * j;
        long h = head[j], t = tail[j];
        double ex = xe[0] - p->kd_x * xe[2], ey = xe[1] - p->kd_y * xe[3];
        double wx = p->kf_x * xe[0] + p->df_x * p->kc_x * ex, wy = p->kf_y * xe[1] + p->df_y * p->kc_y * ey;
        fe[0] = yv[2 * h] - yv[2 * t];
        fe[1] = yv[2 * h + 1] - yv[2 * t + 1];
        fe[2] = p->kc_x * ex;
        fe[3] = p->kc_y * ey;
        a[2 * h] += wx;
        a[2 * h + 1] += wy;
        a[2 * t] -= wx;
        a[2 * t + 1] -= wy;
    }
    for (i = 0; i < N; ++i) {
        const double *xi = x + 5 * i;
        double *fi = xdot + 5 * i;
        double phi = xi[2] + p->phi_star, c = cos(phi), s = sin(phi);
        double ax = a[2 * i], ay = a[2 * i + 1];
        fi[0] = c * xi[3] / p->m;
        fi[1] = s * xi[3] / p->m;
        fi[2] = xi[4] / p->I_cm;
        fi[3] = -p->d_f * xi[3] / p->m - (c * xi[0] + s * xi[1]) - (c * ax + s * ay);
        fi[4] = -p->k_phi * tanh(xi[2]) - p->d_phi * xi[4] / p->I_cm - p->d * (-s * ax + c * ay);
    }
}

/* nsteps of RK4 in place; work: 5 * n + 4 * N doubles */
void hw_rk4(long N, long M, const int *head, const int *tail, double *x, const double *p, double dt,
            long nsteps, double *work) {
    long n = 5 * N + 4 * M, k, i;
    double *k1 = work, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n, *y = k4 + n, *w = y + n;
    for (k = 0; k < nsteps; ++k) {
        hw_rhs(N, M, head, tail, x, p, k1, w);
        for (i = 0; i < n; ++i) y[i] = x[i] + 0.5 * dt * k1[i];
        hw_rhs(N, M, head, tail, y, p, k2, w);
        for (i = 0; i < n; ++i) y[i] = x[i] + 0.5 * dt * k2[i];
        hw_rhs(N, M, head, tail, y, p, k3, w);
        for (i = 0; i < n; ++i) y[i] = x[i] + dt * k3[i];
        hw_rhs(N, M, head, tail, y, p, k4, w);
        for (i = 0; i < n; ++i) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}
