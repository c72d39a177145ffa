/* vsm_rk4: classical fourth-order Runge-Kutta for one node, split into the two exchange rounds
 * that make a distributed step identical to a central RK4 step of the whole network.
 *
 * The coupling depends on angles only, and theta' = omega. So at the four RK4 stages of step n
 * a node's angle is
 *   a1 = theta_n,  a2 = theta_n + h/2 omega_n,  a3 = theta_n + h/2 omega^(2),  a4 = theta_n + h omega^(3)
 * Round A: every node publishes (theta_n, omega_n); from it each neighbour knows a1 and a2.
 * With S at stages 1 and 2 a node computes k1, k2, hence omega^(2), omega^(3) and a3, a4.
 * Round B: every node publishes (a3, a4); with S at stages 3 and 4 it finishes the step.
 * Two rounds per step reproduce central RK4 exactly; the central reference solver calls these
 * same functions, so both round identically. No allocation, no I/O.
 *
 * Zero-order hold (coupling_mode "zoh", optional): the neighbours' angles of the step start
 * are used at all four stages, so round B is not needed: one exchange per step, as classic
 * co-simulation does. The coupling then lags by up to one step, which makes the scheme first
 * order in dt (the tests measure the order; at dt = 1 ms the paper case deviates from the
 * exact scheme by about 2e-5 rad/s). The stage functions are unchanged: only the neighbour
 * angles fed into the coupling sums differ (the node's own angle still moves per stage). */
#ifndef VSM_RK4_H
#define VSM_RK4_H

#include "vsm_model.h"

/* The node's angles at the four RK4 stages of one step, rad. */
typedef struct {
  double a[4];
} vsm_stage_angles;

/* Scratch carried from round A to round B of one step. */
typedef struct {
  vsm_node_state k1, k2; /* stage derivatives */
  vsm_node_state y3;     /* stage-3 state */
} vsm_rk4_work;

/* Stage-1 and stage-2 angles from the published (theta_n, omega_n). */
void vsm_rk4_angles12(double theta, double omega, double h, vsm_stage_angles *out);

/* Round A: from the coupling sums at stages 1 and 2, compute k1, k2 and the stage-3 and stage-4
 * angles (out->a[2], out->a[3]; a[0], a[1] are filled too). omega_ref[0..2] is the reference at
 * t_n, t_n + h/2 and t_n + h. */
void vsm_rk4_round_a(const vsm_node_params *p, const vsm_node_state *y, double P, double S1,
                     double S2, const double omega_ref[3], double h, vsm_rk4_work *w,
                     vsm_stage_angles *out);

/* Round B: from the coupling sums at stages 3 and 4, finish the step into y_next. */
void vsm_rk4_round_b(const vsm_node_params *p, const vsm_node_state *y, double P, double S3,
                     double S4, const double omega_ref[3], double h, const vsm_rk4_work *w,
                     vsm_node_state *y_next);

#endif
