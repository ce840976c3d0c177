/* The PAM physics of pamtwin's twin in C: MuJoCo's actuator and sensor callbacks.

   A line-by-line port of pamtwin/twin/kernels.py (PamPhysics.control for the
   ideal profile, PamPhysics.control_bench with the bench's non-idealities,
   PamPhysics.sensor), which in turn evaluates the laws of pamtwin.physics:
   the same operations in the same order, so that with the same libm and no
   contraction of multiply-adds (built with -ffp-contract=off) both kernels
   give the same bits.  tests/test_native_kernel.py pins the two together.

   Parameters: one pam_params per model, filled once from Python at attach
   (pamtwin.twin.native) and found by the mjModel's address; the model itself
   is only read.  Per-evaluation results (every state's rate, every force)
   and the per-simulation inputs (prescribed pressures) live in the mjData's
   userdata, from udadr on (see the PAM_UD_* offsets), so several mjData of
   one mjModel may step at once on different threads.

   Order within an evaluation: MuJoCo calls mjcb_control once per forward
   pass (every RK4 stage included) after the velocity stage and before the
   actuation stage; pam_control evaluates every muscle there and stores the
   results; the dyn and bias callbacks of each actuator then return them.

   Models that are not registered here go to the fallback callbacks (the
   Python dispatchers of the Python kernel, as ctypes thunks) where set,
   else get zero. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define PAM_MAXM 16          /* muscles per model */
#define PAM_MAXCURVE 64      /* points of the valve's opening curve */
#define PAM_MAXSENSOR 64     /* pressure sensors per model */
#define PAM_STRIDE 8         /* userdata slots per muscle's rates (the largest block is 7) */
#define PAM_MAXMODELS 256
#define PRESSURE_SOURCE_TAU_S 0.002

/* userdata layout, from udadr, with n = nm muscles:
   [0, n)            mode: 0 valve, 1 prescribed pressure
   [n, 2n)           the prescribed pressure, Pa
   [2n, 3n)          each muscle's actuator force of this evaluation (negative: pulls), N
   [3n, 3n + 8n)     each muscle's state rates, PAM_STRIDE apart
   3n + 8n           the joint friction's bristle rate
   3n + 8n + 1       the joint friction torque */
#define PAM_UD_SIZE(n) (11 * (n) + 2)

typedef struct {
  int nm, bench, udadr, nu;
  int curve, ncurve, lugre, jf_id, jf_adr, sensor_at_valve, nsensor, elastic;
  int ids[PAM_MAXM], actadr[PAM_MAXM], two_node[PAM_MAXM];
  int node[PAM_MAXM], spool[PAM_MAXM], sensor[PAM_MAXM], braid[PAM_MAXM], length[PAM_MAXM], size[PAM_MAXM];
  int sensor_adr[PAM_MAXSENSOR], sensor_k[PAM_MAXSENSOR];
  int iso;
  double p0, ps, gamma, rt, b, u0, span, umax, kflow, r_lam, f_lam;
  double h, wn, zeta, kleak, tau_sensor, f0, f1, kh, cv, kt, ct, tc, ts, vs, s0, s1, s2;
  double vc[4], fc[6], phi[6], psi[6];
  double fck[PAM_MAXM][6], hck[PAM_MAXM][3];
  double offset[PAM_MAXM], vtube[PAM_MAXM], vnode[PAM_MAXM], vref[PAM_MAXM], k_lam[PAM_MAXM], k_turb[PAM_MAXM];
  double curve_v[PAM_MAXCURVE], curve_x[PAM_MAXCURVE], curve_slope[PAM_MAXCURVE];
} pam_params;

/* ---- registry ------------------------------------------------------------ */
static const mjModel* reg_model[PAM_MAXMODELS];
static pam_params* reg_params[PAM_MAXMODELS];

static pam_params* lookup(const mjModel* m) {
  for (int j = 0; j < PAM_MAXMODELS; j++) {
    if (__atomic_load_n(&reg_model[j], __ATOMIC_ACQUIRE) == m) {
      return reg_params[j];
    }
  }
  return NULL;
}

int pam_params_size(void) { return (int)sizeof(pam_params); }
int pam_userdata_size(int nm) { return PAM_UD_SIZE(nm); }
int pam_max_muscles(void) { return PAM_MAXM; }
int pam_max_curve(void) { return PAM_MAXCURVE; }
int pam_max_sensors(void) { return PAM_MAXSENSOR; }

/* Copy the parameters for model address m; 0 on success, -1 if the registry is full. */
int pam_attach(const mjModel* m, const pam_params* src) {
  pam_params* p = (pam_params*)malloc(sizeof(pam_params));
  if (!p) return -1;
  memcpy(p, src, sizeof(pam_params));
  for (int j = 0; j < PAM_MAXMODELS; j++) {
    if (reg_model[j] == m) {          /* attached again: the old copy goes */
      pam_params* old = reg_params[j];
      reg_params[j] = p;
      free(old);
      return 0;
    }
  }
  for (int j = 0; j < PAM_MAXMODELS; j++) {
    if (reg_model[j] == NULL) {
      reg_params[j] = p;
      __atomic_store_n(&reg_model[j], m, __ATOMIC_RELEASE);
      return 0;
    }
  }
  free(p);
  return -1;
}

void pam_detach(const mjModel* m) {
  for (int j = 0; j < PAM_MAXMODELS; j++) {
    if (reg_model[j] == m) {
      __atomic_store_n(&reg_model[j], (const mjModel*)NULL, __ATOMIC_RELEASE);
      free(reg_params[j]);
      reg_params[j] = NULL;
    }
  }
}

int pam_attached(const mjModel* m) { return lookup(m) != NULL; }

/* ---- fallbacks (models of the Python kernel) ----------------------------- */
static mjfAct fb_dyn = NULL, fb_bias = NULL;
static mjfGeneric fb_control = NULL;
static mjfSensor fb_sensor = NULL;

void pam_set_fallbacks(mjfAct dyn, mjfAct bias, mjfGeneric control, mjfSensor sensor) {
  fb_dyn = dyn;
  fb_bias = bias;
  fb_control = control;
  fb_sensor = sensor;
}

/* ---- laws ------------------------------------------------------------------ */
static inline double volume(const pam_params* P, double s) {
  const double* c = P->vc;
  return ((c[3] * s + c[2]) * s + c[1]) * s + c[0];
}

static inline double volume_slope(const pam_params* P, double s) {
  const double* c = P->vc;
  return (3.0 * c[3] * s + 2.0 * c[2]) * s + c[1];
}

static inline double force_gain(const pam_params* P, double s) {
  const double* c = P->fc;
  return ((((c[5] * s + c[4]) * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0];
}

/* ISO 6358 with the laminar end (kernels.PamPhysics.iso_flow) */
static inline double iso_flow(const pam_params* P, double p_up, double p_down, double frac) {
  double r = p_down / p_up;
  double k = frac * P->kflow * p_up;
  if (r <= P->b) return k;
  if (r >= P->r_lam) return k * P->f_lam * (1.0 - r) / (1.0 - P->r_lam);
  double x = (r - P->b) / (1.0 - P->b);
  return k * sqrt(1.0 - x * x);
}

/* the ideal valve, ISO 6358 or eq. (5) (kernels.PamPhysics.flow) */
static double flow_ideal(const pam_params* P, double u, double p) {
  if (u > P->umax) {
    u = P->umax;
  } else if (u < 0.0) {
    u = 0.0;
  }
  if (!P->iso) {
    const double *pc = P->phi, *sc = P->psi;
    double ph = ((((pc[5] * p + pc[4]) * p + pc[3]) * p + pc[2]) * p + pc[1]) * p + pc[0];
    double pz = ((((sc[5] * p + sc[4]) * p + sc[3]) * p + sc[2]) * p + sc[1]) * p + sc[0];
    double q = ph + pz * u;
    if ((q < 0.0 && p <= P->p0) || (q > 0.0 && p >= P->ps)) return 0.0;
    return q;
  }
  double x = (u - P->u0) / P->span;
  if (x > 1.0) {
    x = 1.0;
  } else if (x < -1.0) {
    x = -1.0;
  }
  if (x == 0.0) return 0.0;
  double port = x > 0.0 ? P->ps : P->p0;
  double frac = fabs(x);
  if (p < port) return iso_flow(P, port, p, frac);
  if (p > port) return -iso_flow(P, p, port, frac);
  return 0.0;
}

/* the spool opening, measured curve or linear (kernels.PamPhysics.opening) */
static double opening(const pam_params* P, double u) {
  if (P->curve) {
    const double* cv = P->curve_v;
    int n = P->ncurve;
    int i = 0;                              /* bisect_right(cv, u) - 1 */
    while (i < n && !(u < cv[i])) i++;
    i -= 1;
    i = i < 0 ? 0 : (i > n - 2 ? n - 2 : i);
    return P->curve_x[i] + (u - cv[i]) * P->curve_slope[i];
  }
  double x = (u - P->u0) / P->span;
  return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x);
}

/* the leaky valve, both metering edges (kernels.PamPhysics.flow_bench and its inlined copy) */
static double flow_bench(const pam_params* P, double u, double p) {
  if (u > P->umax) {
    u = P->umax;
  } else if (u < 0.0) {
    u = 0.0;
  }
  double x = opening(P, u);
  double q = 0.0;
  double ports[2] = {P->ps, P->p0};
  double fracs[2] = {x > 0.0 ? x : 0.0, x < 0.0 ? -x : 0.0};
  for (int j = 0; j < 2; j++) {
    double port = ports[j];
    double k = fracs[j] * P->kflow + P->kleak;
    if (k == 0.0 || p == port) continue;
    if (p < port) {
      q += iso_flow(P, port, p, k / P->kflow);
    } else {
      q -= iso_flow(P, p, port, k / P->kflow);
    }
  }
  return q;
}

/* the two-node line's tube (kernels.PamPhysics.tube_flow, physics.line.tube_mass_flow) */
static inline double tube_flow(const pam_params* P, double pa, double pb, int k) {
  double dp2 = pa * pa - pb * pb;
  if (dp2 == 0.0) return 0.0;
  double x = fabs(dp2);
  double a = x / P->k_lam[k], t = pow(x / P->k_turb[k], 4.0 / 7.0);
  double q = t < a ? t : a;               /* Python's min(a, t) */
  return dp2 > 0 ? q : -q;
}

/* ---- evaluation ------------------------------------------------------------- */
static void control_ideal(const pam_params* P, mjData* d) {
  const double *act = d->act, *lengths = d->actuator_length, *vel = d->actuator_velocity, *ctrl = d->ctrl;
  double* ud = d->userdata + P->udadr;
  int n = P->nm;
  double gamma = P->gamma, rt = P->rt, p0 = P->p0;
  for (int k = 0; k < n; k++) {
    int i = P->ids[k];
    double* rates = ud + 3 * n + PAM_STRIDE * k;
    double theta = act[P->actadr[k]];
    double s = lengths[i] - P->offset[k];
    double v = volume(P, s) + P->vtube[k];
    double p = theta * pow(P->vref[k] / v, gamma);
    if (!(p > 0.0)) {
      rates[0] = 0.0;
      rates[1] = 0.0;
      ud[2 * n + k] = 0.0;
      continue;
    }
    int prescribed = ud[k] != 0.0;
    double cmd = ud[n + k];
    if (P->two_node[k]) {
      double pa = act[P->actadr[k] + 1];
      double q_line = tube_flow(P, pa, p, k);
      if (!prescribed) {
        double qa = flow_ideal(P, ctrl[i], pa) - q_line;
        rates[1] = gamma * rt * qa / P->vnode[k];
      } else {
        rates[1] = (cmd - pa) / PRESSURE_SOURCE_TAU_S;
      }
      rates[0] = gamma * rt * q_line * theta / (p * v);
    } else if (!prescribed) {
      rates[0] = gamma * rt * flow_ideal(P, ctrl[i], p) * theta / (p * v);
    } else {
      double dp = (cmd - p) / PRESSURE_SOURCE_TAU_S;
      rates[0] = theta / p * (dp + gamma * p * volume_slope(P, s) * vel[i] / v);
    }
    double f = (p - p0) * force_gain(P, s);
    ud[2 * n + k] = f > 0.0 ? -f : 0.0;
  }
}

static void control_bench(const pam_params* P, mjData* d) {
  const double *act = d->act, *lengths = d->actuator_length, *vel = d->actuator_velocity, *ctrl = d->ctrl;
  double* ud = d->userdata + P->udadr;
  int n = P->nm;
  double gamma = P->gamma, rt = P->rt, h = P->h, p0 = P->p0;
  double kt = P->kt, ct = P->ct, cv = P->cv;
  for (int k = 0; k < n; k++) {
    int i = P->ids[k];
    int a = P->actadr[k];
    double* rates = ud + 3 * n + PAM_STRIDE * k;
    double length = lengths[i] - P->offset[k];
    double length_rate = vel[i];
    double s = P->length[k] >= 0 ? act[a + P->length[k]] : length;
    double v = volume(P, s) + P->vtube[k];
    double theta = act[a];
    double p = theta * pow(P->vref[k] / v, gamma);
    if (!(p > 0.0)) {
      for (int j = 0; j < P->size[k]; j++) rates[j] = 0.0;
      ud[2 * n + k] = 0.0;
      continue;
    }
    const double *fc = P->fck[k], *hc = P->hck[k];
    double f6 = ((p - p0) * (((((fc[5] * s + fc[4]) * s + fc[3]) * s + fc[2]) * s + fc[1]) * s + fc[0])
                 + ((hc[2] * s + hc[1]) * s + hc[0]));
    double fm = (f6 > 0.0 ? f6 : 0.0) + (P->braid[k] >= 0 ? act[a + P->braid[k]] : 0.0);
    double sdot, t, s_rate = 0.0;
    if (P->length[k] >= 0) {
      double e = length - s;
      sdot = (kt * e + ct * length_rate - fm) / (cv + ct);
      double km = 0.0;
      if (f6 > 0.0) {
        km = ((p - p0) * ((((5.0 * fc[5] * s + 4.0 * fc[4]) * s + 3.0 * fc[3]) * s + 2.0 * fc[2]) * s + fc[1])
              + (2.0 * hc[2] * s + hc[1]));
      }
      km = km > 0.0 ? km : 0.0;
      double lam, r_eq;
      if (kt * e + ct * (length_rate - sdot) > 0.0) {
        lam = (kt + km) / (cv + ct);
        r_eq = length_rate * kt / (kt + km);
      } else {
        sdot = -fm / cv;                   /* slack */
        lam = km / cv;
        r_eq = 0.0;
      }
      t = kt * e + ct * (length_rate - sdot);
      t = t > 0.0 ? t : 0.0;
      double a_s = lam * h;                /* the length's exact relaxation step */
      if (a_s < 1e-9) {
        s_rate = sdot;
      } else {
        double phi = -expm1(-a_s) / a_s;
        s_rate = phi * sdot + (1.0 - phi) * r_eq;
      }
    } else {
      sdot = length_rate;
      t = fm + cv * sdot;
      t = t > 0.0 ? t : 0.0;
    }
    double u = ctrl[i];
    if (P->spool[k] >= 0) {
      double x = act[a + P->spool[k]], xd = act[a + P->spool[k] + 1];
      double wn = P->wn;
      rates[P->spool[k]] = xd;
      rates[P->spool[k] + 1] = wn * wn * (u - x) - 2.0 * P->zeta * wn * xd;
      u = x;
    }
    int prescribed = ud[k] != 0.0;
    double cmd = ud[n + k];
    double p_sensed;
    if (P->node[k] >= 0) {
      double pa = act[a + P->node[k]];
      double q_line = tube_flow(P, pa, p, k);
      if (!prescribed) {
        rates[P->node[k]] = gamma * rt * (flow_bench(P, u, pa) - q_line) / P->vnode[k];
      } else {
        rates[P->node[k]] = (cmd - pa) / PRESSURE_SOURCE_TAU_S;
      }
      rates[0] = gamma * rt * q_line * theta / (p * v);
      p_sensed = P->sensor_at_valve ? pa : p;
    } else if (!prescribed) {
      rates[0] = gamma * rt * flow_bench(P, u, p) * theta / (p * v);
      p_sensed = p;
    } else {
      double dp = (cmd - p) / PRESSURE_SOURCE_TAU_S;
      rates[0] = theta / p * (dp + gamma * p * volume_slope(P, s) * sdot / v);
      p_sensed = p;
    }
    if (P->sensor[k] >= 0) {
      rates[P->sensor[k]] = (p_sensed - act[a + P->sensor[k]]) / P->tau_sensor;
    }
    if (P->braid[k] >= 0) {
      if (sdot == 0.0) {
        rates[P->braid[k]] = 0.0;
      } else {
        double g = p - p0;
        double limit = P->f0 + P->f1 * (g > 0.0 ? g : 0.0);
        double target = sdot > 0.0 ? limit : -limit;
        double r = P->kh * fabs(sdot) / limit;
        double ar = r * h;
        double fh = act[a + P->braid[k]];
        rates[P->braid[k]] = ar < 1e-9 ? r * (target - fh) : (target - fh) * (-expm1(-ar)) / h;
      }
    }
    if (P->length[k] >= 0) rates[P->length[k]] = s_rate;
    ud[2 * n + k] = -t;
  }
  if (P->lugre) {
    double jv = vel[P->jf_id];
    double z = act[P->jf_adr];
    double zdot;
    if (jv == 0.0) {
      zdot = 0.0;
    } else {
      double rv = jv / P->vs;
      double g = P->tc + (P->ts - P->tc) * exp(-rv * rv);
      double target = (jv > 0.0 ? g : -g) / P->s0;
      double r = P->s0 * fabs(jv) / g;
      double ar = r * h;
      zdot = ar < 1e-9 ? r * (target - z) : (target - z) * (-expm1(-ar)) / h;
    }
    ud[11 * n] = zdot;
    ud[11 * n + 1] = -(P->s0 * z + P->s1 * zdot + P->s2 * jv);
  }
}

/* ---- callbacks ------------------------------------------------------------------ */
static inline int slot_of(const pam_params* P, int i) {
  for (int k = 0; k < P->nm; k++) {
    if (P->ids[k] == i) return k;
  }
  return -1;
}

void pam_control(const mjModel* m, mjData* d) {
  const pam_params* P = lookup(m);
  if (!P) {
    if (fb_control) fb_control(m, d);
    return;
  }
  if (P->bench) {
    control_bench(P, d);
  } else {
    control_ideal(P, d);
  }
}

mjtNum pam_act_dyn(const mjModel* m, const mjData* d, int i) {
  const pam_params* P = lookup(m);
  if (!P) return fb_dyn ? fb_dyn(m, d, i) : 0.0;
  const double* ud = d->userdata + P->udadr;
  if (P->lugre && i == P->jf_id) return ud[11 * P->nm];
  int k = slot_of(P, i);
  if (k < 0) return 0.0;
  const double* rates = ud + 3 * P->nm + PAM_STRIDE * k;
  if (P->size[k] > 1) {
    /* actdim > 1: MuJoCo reads act_dot, which the dyn callback writes */
    double* act_dot = ((mjData*)d)->act_dot + P->actadr[k];
    for (int j = 0; j < P->size[k]; j++) act_dot[j] = rates[j];
  }
  return rates[0];
}

mjtNum pam_act_bias(const mjModel* m, const mjData* d, int i) {
  const pam_params* P = lookup(m);
  if (!P) return fb_bias ? fb_bias(m, d, i) : 0.0;
  const double* ud = d->userdata + P->udadr;
  if (P->lugre && i == P->jf_id) return ud[11 * P->nm + 1];
  int k = slot_of(P, i);
  return k < 0 ? 0.0 : ud[2 * P->nm + k];
}

/* the pressure of muscle k in d (kernels.PamPhysics.pressure_k) */
double pam_pressure(const pam_params* P, const mjData* d, int k) {
  double s = P->elastic ? d->act[P->actadr[k] + P->length[k]] : d->actuator_length[P->ids[k]] - P->offset[k];
  return d->act[P->actadr[k]] * pow(P->vref[k] / (volume(P, s) + P->vtube[k]), P->gamma);
}

void pam_sensor(const mjModel* m, mjData* d, int stage) {
  const pam_params* P = lookup(m);
  if (!P) {
    if (fb_sensor) fb_sensor(m, d, stage);
    return;
  }
  if (stage != mjSTAGE_POS) return;
  for (int j = 0; j < P->nsensor; j++) {
    d->sensordata[P->sensor_adr[j]] = pam_pressure(P, d, P->sensor_k[j]);
  }
}

/* ---- one control period of a twin ------------------------------------------------
   What Twin.step does around mj_step, for a twin whose commands reach MuJoCo at
   once (no lumped-line delay): each muscle's valve command saturated to
   [0, umax] as Twin.step does it (written back into u), into ctrl; nsub
   mj_step; then the twin's state checks (time advanced, joint finite, every
   content and valve-end pressure in (0, limit)).  Returns 0, or 1 where a check failed
   (Twin._check then says which and raises), or -1 (model not attached or no
   mj_step): nothing done. */
typedef void (*pam_step_fn)(const mjModel*, mjData*);
static pam_step_fn step_fn = NULL;

void pam_set_step(pam_step_fn f) { step_fn = f; }

typedef struct {
  const mjModel* m;
  mjData* d;
  int nsub;
  double limit;
  double u[PAM_MAXM];
  long long count;           /* the twin's step_count before the period (Twin keeps it in step) */
  double control_dt;
  double out[3 * PAM_MAXM];  /* pam_readout's: each muscle's pressure, length and tension */
} pam_period_t;

int pam_period_size(void) { return (int)sizeof(pam_period_t); }

int pam_period(pam_period_t* h) {
  const mjModel* m = h->m;
  mjData* d = h->d;
  const pam_params* P = lookup(m);
  if (!P || !step_fn) return -1;
  double umax = P->umax;
  for (int k = 0; k < P->nm; k++) {
    double x = h->u[k];
    x = x > umax ? umax : (!(x > 0.0) ? 0.0 : x);
    h->u[k] = x;
    d->ctrl[P->ids[k]] = x;
  }
  for (int j = 0; j < h->nsub; j++) step_fn(m, d);
  h->count += 1;
  /* MuJoCo answers a bad acceleration by resetting mjData, which sets time to 0 */
  if (d->time < 0.5 * (double)h->count * h->control_dt) return 1;
  if (!isfinite(d->qpos[0]) || !isfinite(d->qvel[0])) return 1;
  double limit = h->limit;
  for (int k = 0; k < P->nm; k++) {
    double th = d->act[P->actadr[k]];
    if (!(0.0 < th && th < limit)) return 1;
    if (P->two_node[k]) {
      double pa = d->act[P->actadr[k] + 1];
      if (!(0.0 < pa && pa < limit)) return 1;
    }
  }
  return 0;
}

/* The twin's readout (Twin._read) at the state of h->d, its muscle lengths current: each muscle's
   pressure (Pa), length (m) and tension (N) into h->out[3k], [3k + 1], [3k + 2], by the laws of
   Twin._read (ideal) and kernels.PamPhysics.muscle_state (bench), the same operations in the same
   order, so the same bits; tests/test_native_kernel.py pins it to the Python readout. */
int pam_readout(pam_period_t* h) {
  const pam_params* P = lookup(h->m);
  if (!P) return -1;
  const mjData* d = h->d;
  const double *act = d->act, *lengths = d->actuator_length, *vel = d->actuator_velocity;
  double p0 = P->p0, cv = P->cv, kt = P->kt, ct = P->ct;
  for (int k = 0; k < P->nm; k++) {
    int i = P->ids[k], a = P->actadr[k];
    double length = lengths[i] - P->offset[k];
    double* o = h->out + 3 * k;
    if (!P->bench) {
      double p = act[a] * pow(P->vref[k] / (volume(P, length) + P->vtube[k]), P->gamma);
      double f = (p - p0) * force_gain(P, length);
      o[0] = p;
      o[1] = length;
      o[2] = f > 0.0 ? f : 0.0;
      continue;
    }
    double s = P->length[k] >= 0 ? act[a + P->length[k]] : length;
    double p = act[a] * pow(P->vref[k] / (volume(P, s) + P->vtube[k]), P->gamma);
    const double *fc = P->fck[k], *hc = P->hck[k];
    double f6 = ((p - p0) * (((((fc[5] * s + fc[4]) * s + fc[3]) * s + fc[2]) * s + fc[1]) * s + fc[0])
                 + ((hc[2] * s + hc[1]) * s + hc[0]));
    double fm = (f6 > 0.0 ? f6 : 0.0) + (P->braid[k] >= 0 ? act[a + P->braid[k]] : 0.0);
    double t;
    if (P->length[k] >= 0) {
      double e = length - s;
      double sdot = (kt * e + ct * vel[i] - fm) / (cv + ct);
      if (!(kt * e + ct * (vel[i] - sdot) > 0.0)) sdot = -fm / cv;     /* slack */
      t = kt * e + ct * (vel[i] - sdot);
    } else {
      t = fm + cv * vel[i];
    }
    o[0] = p;
    o[1] = s;
    o[2] = t > 0.0 ? t : 0.0;
  }
  return 0;
}

/* ---- one control period of a batch's closed-loop members ----------------------
   What the batch's Python loop does per member between two batch steps
   (pamtwin.batch.cascade), for every member in one call: the readout its
   controller sees (ClosedLoopDriver.measure: the joint angle and the pressure
   sensors, Twin.sensor_pressures_pa's sensor model, from the member's rows of
   the batch's arrays), the sensor noise (the member's own standard normals,
   drawn beforehand from its own generator in its order: angle, then both
   pressures), its compiled cascade (the exported step's pam_cascade_period,
   pamtwin.run.native_cascade, through a function pointer: each member may run
   another design's library), the error peak (ErrorPeak, on the true angle),
   and the command into ctrl, saturated and through the valve's play as
   Member.command does.  The same operations in the same order as the Python,
   so the same bits. */
typedef int (*pam_cascade_fn)(void*);

typedef struct {
  const mjModel* m;          /* the member's model: its parameters in the registry */
  long long row;             /* its row in the batch's arrays */
  pam_cascade_fn cascade;    /* its design's pam_cascade_period */
  void* call;                /* its pam_cascade_call */
  double* io;                /* that call's inputs and outputs */
  const double* ref;         /* its reference, rad, one value per control period */
  long long n_ref;
  const double* noise;       /* its standard normals from period k0 on, nnoise per period */
  int nnoise;
  int at_valve;              /* the controller reads the pressures at the valve end of the tube */
  int any_offset;
  int status;                /* out: the cascade's return code of the last period */
  double offset[PAM_MAXM];   /* the sensors' offsets, Pa */
  double angle_std, p_std, quantum;
  double umax, play_width;
  double last_u[PAM_MAXM];   /* in and out: the held, saturated commands (Member._last_u) */
  double play[PAM_MAXM];     /* in and out: the play's outputs (Member._play) */
  double peak;               /* in and out: ErrorPeak.max_abs_rad */
  double angle, velocity;    /* out: the true joint state the period read */
  double sensed[PAM_MAXM];   /* out: the sensors' pressures, before the noise */
  double* trace;             /* where given: the true angle of each period k at trace[k] */
  double pressure[PAM_MAXM]; /* out, where traced: the muscles' pressures of the period (Twin.pressures_pa) */
} pam_member_t;

typedef struct {
  pam_member_t* members;
  const int* active;         /* the members of this period (indices into members) */
  int nactive;
  int control;               /* 0: only read (angle, velocity, sensed), no cascade, no command */
  double *qpos, *qvel, *act, *ctrl;
  const double* alen;        /* actuator_length */
  long long sq, sv, sa, sc, sl;   /* the arrays' row strides, in doubles */
  long long k, k0;           /* the period, and the first period of the noise blocks */
  double t;                  /* k * control_dt, as the Python loop computes it */
} pam_batch_t;

int pam_member_size(void) { return (int)sizeof(pam_member_t); }
int pam_batch_size(void) { return (int)sizeof(pam_batch_t); }

/* the pressure of muscle k from a member's rows (kernels.PamPhysics.pressure_k, Twin._read) */
static inline double row_pressure(const pam_params* P, const double* act, const double* alen, int k) {
  double s = P->elastic ? act[P->actadr[k] + P->length[k]] : alen[P->ids[k]] - P->offset[k];
  return act[P->actadr[k]] * pow(P->vref[k] / (volume(P, s) + P->vtube[k]), P->gamma);
}

/* what the pressure sensor of muscle k reads (Twin._sensor_pressures) */
static inline double row_sensor(const pam_params* P, const pam_member_t* M, const double* act,
                                const double* alen, int k) {
  double p;
  if (P->sensor[k] >= 0) {
    p = act[P->actadr[k] + P->sensor[k]];
  } else if (M->at_valve && P->two_node[k]) {
    p = act[P->actadr[k] + 1];
  } else {
    p = row_pressure(P, act, alen, k);
  }
  return M->any_offset ? p + M->offset[k] : p;
}

static inline double saturate(double x, double umax) {
  return x > umax ? umax : (!(x > 0.0) ? 0.0 : x);
}

/* Returns the number of members whose cascade returned non-zero (their status says what), or -1 where a
   member's model is not registered (nothing more done). */
int pam_batch_period(pam_batch_t* B) {
  int bad = 0;
  long long k = B->k;
  for (int j = 0; j < B->nactive; j++) {
    pam_member_t* M = B->members + B->active[j];
    const pam_params* P = lookup(M->m);
    if (!P) return -1;
    long long r = M->row;
    const double* act = B->act + r * B->sa;
    const double* alen = B->alen + r * B->sl;
    int n = P->nm;
    double angle = B->qpos[r * B->sq];
    M->angle = angle;
    M->velocity = B->qvel[r * B->sv];
    for (int i = 0; i < n; i++) M->sensed[i] = row_sensor(P, M, act, alen, i);
    if (M->trace) {
      M->trace[k] = angle;
      for (int i = 0; i < n; i++) M->pressure[i] = row_pressure(P, act, alen, i);
    }
    if (!B->control) continue;
    /* ClosedLoopDriver.measure */
    const double* z = M->noise + (k - B->k0) * M->nnoise;
    double y = angle, p1 = M->sensed[0], p2 = M->sensed[1];
    if (M->angle_std != 0.0) y += M->angle_std * *z++;
    if (M->quantum != 0.0) y = M->quantum * floor(y / M->quantum + 0.5);
    if (M->p_std != 0.0) {
      p1 += M->p_std * *z++;
      p2 += M->p_std * *z++;
    }
    /* NativeCascade.period */
    double* io = M->io;
    io[0] = (double)k;
    io[1] = B->t;
    io[2] = y;
    io[3] = p1;
    io[4] = p2;
    int rc = M->cascade(M->call);
    M->status = rc;
    if (rc) bad++;
    /* ErrorPeak, on the true angle and the reference of the period */
    if (k < M->n_ref) {
      double e = fabs(M->ref[k] - angle);
      if (e > M->peak) M->peak = e;
    }
    /* Member.command */
    double umax = M->umax, w = M->play_width;
    double* ctrl = B->ctrl + r * B->sc;
    for (int i = 0; i < n && i < 2; i++) {
      double u = saturate(io[8 + i], umax);
      M->last_u[i] = u;
      if (w != 0.0) {            /* elements.play */
        double yp = M->play[i], h = 0.5 * w;
        yp = u > yp + h ? u - h : (u < yp - h ? u + h : yp);
        M->play[i] = yp;
        u = saturate(yp, umax);
      }
      ctrl[P->ids[i]] = u;
    }
  }
  return bad;
}
