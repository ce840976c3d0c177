/*
 * pam_cascade.h - one 1 kHz sample of the cascade controller of the
 * two-muscle PAM arm (Chikh et al., ACC 2010, Fig. 6), in dependency-free C99:
 *
 *   GPC position loop (eqs. 25-36)  -> v      (rad/s^2)
 *   computed torque (eq. 39)        -> tau    (N m)
 *   torque-to-pressure allocation (eqs. 41-43, corrected) -> p1_ref, p2_ref (Pa)
 *   two discrete H-infinity pressure loops (eq. 37, Tustin) -> v1, v2 (Pa/s)
 *   feedback linearization (eq. 8) and inverse valve (eq. 5) -> u1, u2 (V)
 *
 * The numbers come from pam_cascade_data.h, written with cascade.json by
 * `pamtwin synth --export DIR`; the arithmetic is that of the Python
 * package `controllers` (CascadeController.step), operation by operation.
 * To reproduce it to rounding, compile with IEEE double arithmetic and no
 * contraction of a*b + c into fused multiply-adds:
 *     cc -std=c99 -O2 -ffp-contract=off -c pam_cascade.c
 * (never -ffast-math).  Link with -lm (cos, isfinite).
 *
 * Units are SI: angles in rad, pressures absolute in Pa, voltages in V.
 */
#ifndef PAM_CASCADE_H
#define PAM_CASCADE_H

#include <stddef.h>

#include "pam_cascade_data.h"   /* array sizes (the numbers only where PAM_CASCADE_DATA_DEFINE is set) */

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes of pam_cascade_step. */
enum {
    PAM_OK = 0,
    PAM_ERR_NONFINITE = 1,   /* a non-finite angle, acceleration, torque or output: reset before going on */
    PAM_ERR_FORCE_GAIN = 2   /* force gain g(s) <= 0: a muscle length outside the force law's range */
};

/* Saturation mode of the allocation (controllers.allocation). */
enum {
    PAM_ALLOC_FREE = 0,              /* the references of eq. (43) lie inside [p_min, p_max] */
    PAM_ALLOC_SHIFTED_MEAN = 1,      /* torque kept, average pressure moved into the box */
    PAM_ALLOC_TORQUE_SATURATED = 2,  /* torque not reachable: the box corner of its sign */
    PAM_ALLOC_NONE = -1              /* not computed (an error came first) */
};

/* Controller state; fill it with pam_cascade_reset, never by hand. */
typedef struct {
    double angle_prev_rad;                /* rate filter: previous angle */
    double rate_rad_s;                    /* rate filter: filtered rate */
    double y[PAM_GPC_NY];                 /* GPC: y(t), y(t-1), ... in the GPC's units */
    double du[PAM_GPC_NDU_ALLOC];         /* GPC: du(t-1), du(t-2), ... in rad/s^2 */
    double v_rad_s2;                      /* GPC: last output v(t-1) */
    double x1[PAM_HINF_NX], x2[PAM_HINF_NX];  /* pressure-loop controller states */
    double p1_ref_prev_pa, p2_ref_prev_pa;    /* previous pressure references (feedforward) */
    int has_prev_ref;                     /* 0 right after a reset: no reference rate yet */
} pam_cascade_state;

/* Outputs of one sample (the fields of controllers.CascadeOutput). */
typedef struct {
    double u1_v, u2_v;            /* valve voltages, V, inside [u_min, u_max] */
    double p1_ref_pa, p2_ref_pa;  /* absolute pressure references, Pa */
    double tau_ref_nm;            /* torque reference, N m */
    double v_rad_s2;              /* GPC output, rad/s^2 */
    double v1_pa_s, v2_pa_s;      /* desired pressure rates, Pa/s */
    double angle_rate_rad_s;      /* filtered angle rate, rad/s */
    int allocation_mode;          /* PAM_ALLOC_* */
} pam_cascade_output;

/* Restart at rest at the measured angle (rad); the pressures (Pa) are informational. */
void pam_cascade_reset(pam_cascade_state *s, double angle_rad, double p1_pa, double p2_pa);

/*
 * One sample at time t_s (informational).  angle_ref_rad is w(t);
 * future_ref_rad holds w(t+1), w(t+2), ... (n_future values, may be NULL):
 * the first PAM_GPC_N are used, fewer are padded with the last one, none
 * holds w(t) over the horizon (as without preview).  angle_rad, p1_pa,
 * p2_pa are the measured angle and absolute pressures.  Returns PAM_OK or
 * a PAM_ERR_* code; after an error the outputs are not to be applied
 * (NaN where not computed) and the state needs a reset.
 */
int pam_cascade_step(pam_cascade_state *s, double t_s, double angle_ref_rad,
                     const double *future_ref_rad, size_t n_future,
                     double angle_rad, double p1_pa, double p2_pa, pam_cascade_output *out);

#ifdef __cplusplus
}
#endif

#endif /* PAM_CASCADE_H */
