/* vsm_exchange: the rules of a distributed step, on plain arrays. A run exchanges the
 * neighbours' angles in one of four ways, decided once per run (vsm_exchange_choose, in the
 * plan) and carried on the wire as this enum:
 *
 *   one-round   no coupling delays and every law with theta' = omega: each node publishes its
 *               State (theta, omega, z, P, p_m) and computes each neighbour's RK4 round A
 *               itself from the States of the neighbour and the neighbour's neighbours
 *               (vsm_exchange_round_a: the neighbour's own arithmetic, so the same bits), then
 *               its own rounds A and B (vsm_exchange_one_round_step);
 *   two-round   State (theta, omega) gives every neighbour stages 1 and 2 (vsm_rk4_angles12),
 *               round A's Stage (a3, a4) stages 3 and 4 (docs/protocol.md, section 3);
 *   four-round  some law is algebraic (droop with tau_f = 0, dvoc): stage s's angle depends on
 *               the stage-s coupling, so every stage's angle is its own message;
 *   zoh         the neighbours' step-start angles at all four stages (one State per step).
 *
 * The receiver's side of each rule is vsm_exchange_angle: which number of a neighbour's
 * sample is its angle at RK4 stage s. The node process and the in-process reference
 * (vsm_network, vsm_refsim) take these rules from here; the node adds only the rings, the
 * state machine and the threads around them. No allocation, no I/O. */
#ifndef VSM_EXCHANGE_H
#define VSM_EXCHANGE_H

#include <stddef.h>

#include "vsm_rk4.h"

typedef enum {
  VSM_EXCHANGE_ONE_ROUND = 0,
  VSM_EXCHANGE_TWO_ROUND = 1,
  VSM_EXCHANGE_FOUR_ROUND = 2,
  VSM_EXCHANGE_ZOH = 3,
  VSM_N_EXCHANGES
} vsm_exchange;

/* The exchange of a run: zoh (coupling_mode "zoh"), some law algebraic, some link delayed
 * (a delay, jitter or loss), two_round asked for (VSM_EXCHANGE=two-round, for comparison).
 * The one-round exchange needs none of them. */
vsm_exchange vsm_exchange_choose(int zoh, int algebraic, int delayed, int two_round);

/* "one-round", "two-round", "four-round", "zoh" (summary.json's exchange); NULL if unknown. */
const char *vsm_exchange_name(vsm_exchange x);

/* Whether a node integrates stage by stage (four-round, zoh) rather than in rounds A and B.
 * Then a node's report row is taken after its first stage (an algebraic law's frequency is
 * its stage-1 value; for theta' = omega laws k1.theta is omega itself), so the run's last
 * step exchanges its States too. */
int vsm_exchange_staged(vsm_exchange x);

/* The stage whose neighbour angles the coupling at stage s (0..3) uses: s, or 0 under zoh. */
int vsm_exchange_stage_used(vsm_exchange x, int s);

/* What one neighbour sent for one step: its State's theta and omega (rad, rad/s) and, in the
 * two-round exchange, round A's a3, a4; in the four-round exchange a2, a3, a4 (one each). */
typedef struct {
  double theta, omega, a2, a3, a4;
} vsm_exchange_sample;

/* The neighbour's angle at RK4 stage s (0..3) of the step whose sample m is, rad, h the step. */
double vsm_exchange_angle(vsm_exchange x, const vsm_exchange_sample *m, double h, int s);

/* All four (out[s] = vsm_exchange_angle(x, m, h, s)): what a receiver keeps of an older
 * sample a delayed link still selects. */
void vsm_exchange_angles(vsm_exchange x, const vsm_exchange_sample *m, double h, double out[4]);

/* The one-round exchange, a neighbour's half: the stage-3 and stage-4 angles that node j (law
 * p, state y at the step's start, power P) computes in its round A, from its k neighbours'
 * stage-1 and stage-2 angles nb_a1[k], nb_a2[k] in j's summation order with j's couplings
 * K[k] and phase shifts phi[k] (NULL: all 0). wref: the reference j tracks at the step's
 * three stage times. */
void vsm_exchange_round_a(const vsm_node_params *p, const vsm_node_state *y, double P, size_t k,
                          const double *K, const double *phi, const double *nb_a1,
                          const double *nb_a2, const double wref[3], double h, double *a3,
                          double *a4);

/* The one-round exchange, the node's own step: from its neighbours' four stage angles (a1 and
 * a2 from their States, a3 and a4 from vsm_exchange_round_a) advance y over one step. */
void vsm_exchange_one_round_step(const vsm_node_params *p, vsm_node_state *y, double P, size_t k,
                                 const double *K, const double *phi, const double *nb_a1,
                                 const double *nb_a2, const double *nb_a3, const double *nb_a4,
                                 const double wref[3], double h, vsm_rk4_work *w);

/* --- how the samples travel: directly, or through the run's relay -------------------------
 * Direct: each node's State (and Stage) goes to every node that uses it, one delivery each:
 * per round sum_i |H_i| deliveries, H_i node i's neighbourhood in that exchange (the
 * neighbours; in the one-round exchange the two-hop neighbourhood). A grid reduced to its
 * generators is dense (all-to-all), and that is N(N-1). Relay: every node sends its sample to
 * the relay, which sends one bundle of the step's samples to every node: 2N deliveries per
 * round, one more hop. The scenario's "exchange" asks for one or the other, or "auto". */
typedef enum { VSM_ROUTE_AUTO = 0, VSM_ROUTE_DIRECT = 1, VSM_ROUTE_RELAY = 2 } vsm_route;

/* "auto", "direct", "relay" (the scenario's key); NULL if unknown. vsm_route_parse: -1 if the
 * name is none of them. */
const char *vsm_route_name(vsm_route r);
int vsm_route_parse(const char *name, vsm_route *out);

/* Auto takes the relay when the direct exchange's deliveries per round reach this many times
 * the relay's (sum_i |H_i| >= VSM_ROUTE_RELAY_RATIO x 2N, i.e. a mean neighbourhood of at least
 * 2 x VSM_ROUTE_RELAY_RATIO); measured in bench/README.md ("relay crossover"). */
#define VSM_ROUTE_RELAY_RATIO 2.5

/* Whether the run of n nodes (CSR adjacency nb_off, nb_idx) under exchange x goes through the
 * relay, as `asked`; why[len] says why in words ("auto: mean neighbourhood 53.0 >= 8").
 * Allocates nothing: the two-hop sizes are counted with mark[n] (scratch, any content). */
int vsm_route_relay(vsm_route asked, vsm_exchange x, size_t n, const size_t *nb_off,
                    const size_t *nb_idx, unsigned char *mark, char *why, size_t len);

/* The reference a node tracks at step n, out[3] at t_n, t_n + h/2, t_n + h: the broadcast
 * values of step n - ref_delay (broadcast, when that step is >= 0), and before t = 0 the
 * broadcast value at t = 0 (at0) at all three times. */
long vsm_exchange_ref_source(long step, long ref_delay);
void vsm_exchange_reference(const double *broadcast, double at0, double out[3]);

#endif
