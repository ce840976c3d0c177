/*
 * pam_cascade.c - one sample of the PAM cascade; see pam_cascade.h.
 *
 * Each block below mirrors one Python runtime function of the package
 * `controllers` (named in its comment), with the same floating-point
 * operations in the same order, so that the outputs agree to rounding.
 * The one place where they cannot agree bit for bit is the GPC preview
 * sum K . w (numpy's dot product adds in an order of its own), unless the
 * build defines PAM_CASCADE_DOT(n, x, y) as that same dot product.
 */
#define PAM_CASCADE_DATA_DEFINE   /* pam_cascade_data.h: define the numbers here, once */
#include "pam_cascade.h"

#include <math.h>

/* Horner's rule on ascending coefficients, from acc = 0.0 as controllers.nominal does. */
static double horner(const double *c, int n, double x)
{
    double acc = 0.0;
    int i;
    for (i = n - 1; i >= 0; --i)
        acc = acc * x + c[i];
    return acc;
}

/* Python's max(a, b) and min(a, b): the first argument unless the second is strictly beyond it. */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

void pam_cascade_reset(pam_cascade_state *s, double angle_rad, double p1_pa, double p2_pa)
{
    int i;
    (void)p1_pa;
    (void)p2_pa;
    /* GPC.reset(angle, 0.0) */
    for (i = 0; i < PAM_GPC_NY; ++i)
        s->y[i] = angle_rad * pam_gpc_scale;
    for (i = 0; i < PAM_GPC_NDU_ALLOC; ++i)
        s->du[i] = 0.0;
    s->v_rad_s2 = 0.0;
    /* TorqueLoop.reset: PressureLoop.reset of both loops */
    for (i = 0; i < PAM_HINF_NX; ++i) {
        s->x1[i] = 0.0;
        s->x2[i] = 0.0;
    }
    s->p1_ref_prev_pa = 0.0;
    s->p2_ref_prev_pa = 0.0;
    s->has_prev_ref = 0;
    /* AngleRateFilter.reset(angle) */
    s->angle_prev_rad = angle_rad;
    s->rate_rad_s = 0.0;
}

/* AngleRateFilter.step */
static double rate_filter_step(pam_cascade_state *s, double angle_rad)
{
    double raw = (angle_rad - s->angle_prev_rad) / pam_rate_filter_ts_s;
    s->angle_prev_rad = angle_rad;
    s->rate_rad_s += pam_rate_filter_a * (raw - s->rate_rad_s);
    return s->rate_rad_s;
}

/* GPC.step: du = K w - (K F) y - (K G') du_past, v = v(t-1) + du (eq. 36) */
static double gpc_step(pam_cascade_state *s, double angle_ref_rad, const double *future, size_t n_future,
                       double angle_rad)
{
    double kw, du, v;
    int i;
    for (i = PAM_GPC_NY - 1; i > 0; --i)
        s->y[i] = s->y[i - 1];
    s->y[0] = angle_rad * pam_gpc_scale;
    if (pam_gpc_preview && future != NULL && n_future > 0) {
        /* w = [w(t+1) .. w(t+N)], padded with its last value */
#ifdef PAM_CASCADE_DOT
        /* a build that must give the bits of a host's own dot product defines
           PAM_CASCADE_DOT(n, x, y) (pamtwin's closed loop: numpy's) */
        double w[PAM_GPC_N];
        const double *wp = future;
        if (n_future < (size_t)PAM_GPC_N) {
            for (i = 0; i < PAM_GPC_N; ++i)
                w[i] = (size_t)i < n_future ? future[i] : future[n_future - 1];
            wp = w;
        }
        kw = PAM_CASCADE_DOT(PAM_GPC_N, pam_gpc_K, wp) * pam_gpc_scale;
#else
        double acc = 0.0;
        for (i = 0; i < PAM_GPC_N; ++i) {
            double w = (size_t)i < n_future ? future[i] : future[n_future - 1];
            acc += pam_gpc_K[i] * w;
        }
        kw = acc * pam_gpc_scale;
#endif
    } else {
        kw = pam_gpc_K_sum * angle_ref_rad * pam_gpc_scale;
    }
    du = kw;
    for (i = 0; i < PAM_GPC_NY; ++i)
        du -= pam_gpc_KF[i] * s->y[i];
    for (i = 0; i < PAM_GPC_NDU; ++i)
        du -= pam_gpc_KG[i] * s->du[i];
    v = s->v_rad_s2 + du;
    if (pam_gpc_v_limit_on) {
        v = py_min(pam_gpc_v_limit_rad_s2, py_max(-pam_gpc_v_limit_rad_s2, v));
        du = v - s->v_rad_s2;
    }
    s->v_rad_s2 = v;
    for (i = PAM_GPC_NDU - 1; i > 0; --i)
        s->du[i] = s->du[i - 1];
    if (PAM_GPC_NDU > 0)
        s->du[0] = du;
    return v;
}

/* TorqueAllocator.step and allocate_pressures: references (p1, p2) for the torque tau */
static int allocate(double tau, double s1, double s2, double *p1_out, double *p2_out, int *mode)
{
    const double p0 = pam_atmospheric_pa;
    const double R = pam_pulley_radius_m;
    double g1 = horner(pam_force_coeffs, PAM_FORCE_NC, s1);
    double g2 = horner(pam_force_coeffs, PAM_FORCE_NC, s2);
    double t, Pm, Lo, Hi, P1, P2;
    if (g1 > 0.0 && g2 > 0.0 && isfinite(tau)) {   /* the inlined unsaturated case */
        double p1, p2;
        t = tau / R;
        P2 = (2.0 * (pam_pm_pa - p0) * g1 - t) / (g1 + g2);
        P1 = (2.0 * (pam_pm_pa - p0) * g2 + t) / (g1 + g2);
        p1 = P1 + p0;
        p2 = P2 + p0;
        if (pam_p_min_pa <= p1 && p1 <= pam_p_max_pa && pam_p_min_pa <= p2 && p2 <= pam_p_max_pa) {
            *p1_out = p1;
            *p2_out = p2;
            *mode = PAM_ALLOC_FREE;
            return PAM_OK;
        }
    }
    if (!isfinite(tau) || !isfinite(s1) || !isfinite(s2))
        return PAM_ERR_NONFINITE;
    if (!(g1 > 0.0 && g2 > 0.0))
        return PAM_ERR_FORCE_GAIN;
    t = tau / R;
    Pm = pam_pm_pa - p0;
    Lo = pam_p_min_pa - p0;
    Hi = pam_p_max_pa - p0;
    P2 = (2.0 * Pm * g1 - t) / (g1 + g2);
    P1 = (2.0 * Pm * g2 + t) / (g1 + g2);
    *mode = PAM_ALLOC_FREE;
    if (!(Lo <= P1 && P1 <= Hi && Lo <= P2 && P2 <= Hi)) {
        double p2_lo = py_max(Lo, (Lo * g1 - t) / g2);
        double p2_hi = py_min(Hi, (Hi * g1 - t) / g2);
        if (p2_lo <= p2_hi) {
            P2 = py_min(py_max(P2, p2_lo), p2_hi);
            P1 = (t + P2 * g2) / g1;
            P1 = py_min(py_max(P1, Lo), Hi);
            *mode = PAM_ALLOC_SHIFTED_MEAN;
        } else {
            if (t > 0) {
                P1 = Hi;
                P2 = Lo;
            } else {
                P1 = Lo;
                P2 = Hi;
            }
            *mode = PAM_ALLOC_TORQUE_SATURATED;
        }
    }
    *p1_out = P1 + p0;
    *p2_out = P2 + p0;
    return PAM_OK;
}

/* PressureLoop.step: v = K(p - p_ref) + dp_ref/dt (backward difference, 0 right after a reset) */
static double pressure_loop_step(double *x, double p_ref, double p, double p_ref_prev, int has_prev)
{
    double y = p - p_ref;
    double u;
#if PAM_HINF_NX == 1
    u = pam_hinf_Cd[0] * x[0] + pam_hinf_Dd * y;
    x[0] = pam_hinf_Ad[0] * x[0] + pam_hinf_Bd[0] * y;
#else
    double xn[PAM_HINF_NX];
    int i, j;
    u = 0.0;
    for (j = 0; j < PAM_HINF_NX; ++j)
        u += pam_hinf_Cd[j] * x[j];
    u = u + pam_hinf_Dd * y;
    for (i = 0; i < PAM_HINF_NX; ++i) {
        double acc = 0.0;
        for (j = 0; j < PAM_HINF_NX; ++j)
            acc += pam_hinf_Ad[i * PAM_HINF_NX + j] * x[j];
        xn[i] = acc + pam_hinf_Bd[i] * y;
    }
    for (i = 0; i < PAM_HINF_NX; ++i)
        x[i] = xn[i];
#endif
    if (pam_hinf_feedforward)
        u += has_prev ? (p_ref - p_ref_prev) / pam_hinf_ts_s : 0.0;
    return u;
}

/* FeedbackLinearization.step: eq. (8), then the inverse of eq. (5) with the psi floor, saturated */
static double valve_voltage(double v_pa_s, double p, double s, double sdot)
{
    double vol = horner(pam_volume_coeffs, PAM_VOLUME_NC, s);
    double dv = horner(pam_dvolume_coeffs, PAM_DVOLUME_NC, s);
    double q, phi, psi, u;
    vol += pam_extra_volume_m3;
    q = vol * pam_inv_gamma_r_t * (v_pa_s + pam_gamma / vol * dv * sdot * p);
    phi = horner(pam_valve_phi_coeffs, PAM_VALVE_PHI_NC, p);
    psi = horner(pam_valve_psi_coeffs, PAM_VALVE_PSI_NC, p);
    if (psi < pam_psi_floor_kg_s_v)
        psi = pam_psi_floor_kg_s_v;
    u = (q - phi) / psi;
    u = u > pam_u_max_v ? pam_u_max_v : (u < pam_u_min_v ? pam_u_min_v : u);
#if PAM_VALVE_CURVE_N > 0
    /* FeedbackLinearization.compensate: the datasheet curve's set-point for eq. (5)'s linear opening */
    {
        double c = pam_valve_centre_v, x;
        size_t i = 0;
        x = (u - c) / (u >= c ? pam_u_max_v - c : c - pam_u_min_v);
        while (i + 2 < PAM_VALVE_CURVE_N && pam_valve_curve_x[i + 1] <= x)
            i++;
        u = pam_valve_curve_v[i] + (x - pam_valve_curve_x[i])
            * ((pam_valve_curve_v[i + 1] - pam_valve_curve_v[i]) / (pam_valve_curve_x[i + 1] - pam_valve_curve_x[i]));
    }
#endif
    return u;
}

int pam_cascade_step(pam_cascade_state *s, double t_s, double angle_ref_rad,
                     const double *future_ref_rad, size_t n_future,
                     double angle_rad, double p1_pa, double p2_pa, pam_cascade_output *out)
{
    double omega, v, tau, s1, s2, s1dot, s2dot, p1_ref, p2_ref, v1, v2;
    int mode = PAM_ALLOC_NONE, rc;
    (void)t_s;
    out->u1_v = out->u2_v = NAN;
    out->p1_ref_pa = out->p2_ref_pa = out->tau_ref_nm = NAN;
    out->v1_pa_s = out->v2_pa_s = NAN;
    out->allocation_mode = PAM_ALLOC_NONE;
    /* CascadeController.step */
    omega = rate_filter_step(s, angle_rad);
    out->angle_rate_rad_s = omega;
    v = gpc_step(s, angle_ref_rad, future_ref_rad, n_future, angle_rad);
    out->v_rad_s2 = v;
    /* computed_torque_nm (eq. 39) */
    if (!(isfinite(v) && isfinite(angle_rad)))
        return PAM_ERR_NONFINITE;
    tau = pam_inertia_kg_m2 * v + pam_mass_kg * pam_gravity_m_s2 * pam_com_distance_m * cos(angle_rad);
    out->tau_ref_nm = tau;
    /* TorqueLoop.step: NominalPlant.muscle_lengths_m, muscle_rates_m_s */
    s1 = pam_length_at_zero_m - pam_pulley_radius_m * angle_rad;
    s2 = pam_length_at_zero_m + pam_pulley_radius_m * angle_rad;
    s1dot = -pam_pulley_radius_m * omega;
    s2dot = pam_pulley_radius_m * omega;
    rc = allocate(tau, s1, s2, &p1_ref, &p2_ref, &mode);
    if (rc != PAM_OK)
        return rc;
    out->p1_ref_pa = p1_ref;
    out->p2_ref_pa = p2_ref;
    out->allocation_mode = mode;
    v1 = pressure_loop_step(s->x1, p1_ref, p1_pa, s->p1_ref_prev_pa, s->has_prev_ref);
    v2 = pressure_loop_step(s->x2, p2_ref, p2_pa, s->p2_ref_prev_pa, s->has_prev_ref);
    s->p1_ref_prev_pa = p1_ref;
    s->p2_ref_prev_pa = p2_ref;
    s->has_prev_ref = 1;
    out->v1_pa_s = v1;
    out->v2_pa_s = v2;
    out->u1_v = valve_voltage(v1, p1_pa, s1, s1dot);
    out->u2_v = valve_voltage(v2, p2_pa, s2, s2dot);
    if (!(isfinite(out->u1_v) && isfinite(out->u2_v)))
        return PAM_ERR_NONFINITE;
    return PAM_OK;
}
