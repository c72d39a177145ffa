/* vsm_rk4: classical fourth-order Runge-Kutta for one node, split into the exchange rounds
 * that make a distributed step identical to a central RK4 step of the whole network.
 *
 * The coupling depends on angles only. With theta' = omega (a state: vsm, sg, droop with a
 * filter) the step needs two rounds: at the four RK4 stages of step n
 * a node's angle is
 *   a1 = theta_n,  a2 = theta_n + h/2 omega_n,  a3 = theta_n + h/2 omega^(2),  a4 = theta_n + h omega^(3)
 * Round A: every node publishes (theta_n, omega_n); from it each neighbour knows a1 and a2.
 * With S at stages 1 and 2 a node computes k1, k2, hence omega^(2), omega^(3) and a3, a4.
 * Round B: every node publishes (a3, a4); with S at stages 3 and 4 it finishes the step.
 * Two rounds per step reproduce central RK4 exactly; the central reference solver calls these
 * same functions, so both round identically. No allocation, no I/O.
 * With an algebraic law (droop with tau_f = 0, dvoc) omega is a function of the coupling, so
 * a2 = theta + h/2 omega(S1) needs the neighbours' stage-1 angles: each stage's angle is
 * published in its own round (four per step), through vsm_rk4_stage.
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

/* Scratch carried through the stages of one step. */
typedef struct {
  vsm_node_state k[4]; /* stage derivatives */
  vsm_node_state ys;   /* the state of the next stage */
  vsm_node_state y3;   /* stage-3 state (round A to round B) */
} vsm_rk4_work;

/* --- the four stages, one at a time (every law; the four-round exchange) ------------------
 * Stage s (0..3) of the step from y: w->ys holds y_s (vsm_rk4_begin sets y_1 = y). With the
 * coupling sum S at stage s (from the stage-s angles), it computes k_s and y_{s+1} and returns
 * the node's stage-(s+1) angle a_{s+1} (s = 3: NAN; vsm_rk4_finish completes the step). The
 * reference at stage s is omega_ref[0] (s = 0), [1] (s = 1, 2), [2] (s = 3). For a law with
 * theta' = omega (a state) a_2 = theta + h/2 omega does not depend on S; for an algebraic law
 * it does, so every stage needs the neighbours' angles of the same stage. */
void vsm_rk4_begin(const vsm_node_state *y, vsm_rk4_work *w);
double vsm_rk4_stage(const vsm_node_params *p, const vsm_node_state *y, double P, double S,
                     const double omega_ref[3], double h, int s, vsm_rk4_work *w);
void vsm_rk4_finish(const vsm_node_state *y, double h, const vsm_rk4_work *w,
                    vsm_node_state *y_next);

/* --- the two rounds (laws with theta' = omega only, vsm_law_is_algebraic() false) ----------
 * The same arithmetic as the four stages, so both give the same bits. */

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
                     double S4, const double omega_ref[3], double h, vsm_rk4_work *w,
                     vsm_node_state *y_next);

#endif
