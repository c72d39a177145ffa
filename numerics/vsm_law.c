/* vsm_law: the table of grid-forming laws and what every caller needs of them; see vsm_law.h. */
#include "vsm_law.h"

#include <string.h>

static const vsm_law *const laws[VSM_N_LAWS] = {&vsm_law_vsm, &vsm_law_droop, &vsm_law_dvoc,
                                                &vsm_law_sg};

int vsm_law_never(const vsm_node_params *p) {
  (void)p;
  return 0;
}

int vsm_law_always(const vsm_node_params *p) {
  (void)p;
  return 1;
}

void vsm_law_rest_plain(const vsm_node_params *p, double P, double theta, vsm_node_state *y) {
  (void)p;
  (void)P;
  *y = (vsm_node_state){theta, 0.0, 0.0, 0.0};
}

double vsm_law_p_m_setpoint(const vsm_node_state *y, double P) {
  (void)y;
  return P;
}

const vsm_law *vsm_law_get(vsm_law_id id) {
  return (unsigned)id < VSM_N_LAWS ? laws[id] : laws[VSM_LAW_VSM];
}

const vsm_law *vsm_law_find(const char *name, vsm_law_id *id) {
  for (int k = 0; name && k < VSM_N_LAWS; k++)
    if (!strcmp(laws[k]->name, name)) {
      if (id)
        *id = (vsm_law_id)k;
      return laws[k];
    }
  return NULL;
}

const char *vsm_law_name(vsm_law_id id) { return vsm_law_get(id)->name; }

int vsm_law_is_algebraic(const vsm_node_params *p) { return vsm_law_get(p->law)->algebraic(p); }

void vsm_law_steady(const vsm_node_params *p, double *alpha, double *gamma) {
  vsm_law_get(p->law)->steady(p, alpha, gamma);
}

double vsm_law_inertia(const vsm_node_params *p) { return vsm_law_get(p->law)->inertia(p); }

void vsm_law_rest(const vsm_node_params *p, double P, double theta, vsm_node_state *y) {
  vsm_law_get(p->law)->rest(p, P, theta, y);
}

double vsm_law_accel(const vsm_node_params *p, double omega, double p_m, double p_e, double u) {
  return vsm_law_get(p->law)->accel(p, omega, p_m, p_e, u);
}

double vsm_law_p_m(const vsm_node_params *p, const vsm_node_state *y, double P) {
  return vsm_law_get(p->law)->p_m(y, P);
}

void vsm_law_report(const vsm_node_params *p, const vsm_node_state *y, double P, double freq,
                    double omega_ref, double *omega, double *u, double *p_m) {
  vsm_node_state at = *y;
  at.omega = freq;
  *omega = freq;
  *u = vsm_model_u(p, &at, omega_ref);
  *p_m = vsm_law_p_m(p, y, P);
}

unsigned vsm_law_states(const vsm_node_params *p) {
  return VSM_X_BIT(VSM_X_THETA) | vsm_law_get(p->law)->states(p) |
         (p->ctrl == VSM_CTRL_PI_WASHOUT ? VSM_X_BIT(VSM_X_Z) : 0u);
}

double *vsm_law_component(vsm_node_state *y, int k) {
  switch (k) {
  case VSM_X_THETA: return &y->theta;
  case VSM_X_OMEGA: return &y->omega;
  case VSM_X_Z: return &y->z;
  default: return &y->pm;
  }
}

const char *vsm_law_state_name(int k) {
  static const char *const names[VSM_N_X] = {"theta", "omega", "z", "p_m"};
  return k >= 0 && k < VSM_N_X ? names[k] : NULL;
}

double vsm_law_du(const vsm_node_params *p, const vsm_node_state *dy, double dref) {
  if (p->ctrl != VSM_CTRL_PI_WASHOUT)
    return 0.0;
  return -p->Kp * (dy->omega - dref) - p->Ki * dy->z;
}

/* as vsm_model_rhs: the law's rates, then the shared controller state */
void vsm_law_tangent(const vsm_node_params *p, const vsm_node_state *dy, double dS, double dref,
                     vsm_node_state *d) {
  vsm_law_get(p->law)->tangent(p, dy, dS, dref, d);
  if (p->ctrl == VSM_CTRL_PI_WASHOUT)
    d->z = (d->theta - dref) - dy->z / p->tau;
  else
    d->z = 0.0;
}
