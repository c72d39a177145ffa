/* vsm_case: a MATPOWER case turned into the swing network of its generators, in two steps.
 * vsm_case_network() takes the case's matrices (vsm_matpower) and the generators' dynamic data
 * (mpc.gen_dyn, or a vsm_dyn CSV, or for the generators without either a vsm_dyn rule) and
 * checks and builds the in-service network as numerics
 * types; vsm_case_swing_build() runs the maths of numerics/vsm_grid.h on it (Ybus, the
 * mismatch of the case's solution or a power flow, the Kron reduction, the swing parameters)
 * and refuses what a scenario cannot hold. Out-of-service generators and branches, isolated
 * buses (type 4) and what hangs on them are skipped, each reported through the note callback;
 * every error is one line "<file>:<line>: <problem>" naming the case's (or the CSV's) line. */
#ifndef VSM_CASE_H
#define VSM_CASE_H

#include <complex.h>
#include <stdbool.h>
#include <stddef.h>

#include "vsm_dyn.h"
#include "vsm_grid.h"
#include "vsm_matpower.h"

/* Receives the notes about what was skipped or assumed (one line each, no newline). */
typedef void (*vsm_case_note_fn)(void *ctx, const char *msg);

/* The network: in-service buses, branches and generators as numerics types, with the bus
 * numbers and source lines kept for messages. */
typedef struct {
  vsm_grid g;
  unsigned *bus_id;  /* [g.nb] MATPOWER bus numbers */
  int *bus_line;     /* [g.nb] */
  int *gen_line;     /* [g.ng] line of the mpc.gen row */
  size_t *gen_row;   /* [g.ng] row index in mpc.gen */
  unsigned char *gen_rule; /* [g.ng] 1: x'_d, H, D estimated by `rule` from Pg */
  size_t n_rule;           /* generators with gen_rule set */
  vsm_dyn_rule rule;       /* the rule for the generators without machine data */
} vsm_case_net;

/* Build the network from the case and the dynamic data (dyn may be NULL: then mpc.gen_dyn is
 * used; when both are given, dyn wins, with a note). A generator with neither (no mpc.gen_dyn
 * and no dyn row for its bus) gets its x'_d, H, D from rule, estimated here from the case's Pg
 * and again by vsm_case_swing_build() from the Pg after the power flow (one note says how many);
 * with VSM_DYN_RULE_NONE it is refused. Validates the bus numbers and types, the branches' and
 * generators' buses, x'_d > 0, H > 0, D >= 0, one generator per bus, a reference bus, positive
 * baseMVA and ref_freq, and that the network is not islanded. VSM_OK or VSM_EINVAL /
 * VSM_ENOMEM with one line in err. Release with vsm_case_net_free(). */
int vsm_case_network(const vsm_matpower *c, const vsm_dyn *dyn, vsm_dyn_rule rule,
                     vsm_case_net *net, vsm_case_note_fn note, void *note_ctx, char *err,
                     size_t errlen);
void vsm_case_net_free(vsm_case_net *net);

/* The generators' swing network. */
typedef struct {
  size_t n;
  unsigned *id;          /* [n] node ids: the generators' bus numbers */
  double complex *E;     /* [n] internal EMFs, pu */
  double complex *Yred;  /* [n*n] reduced admittance, pu */
  double *K, *phi;       /* [n*n] coupling (pu) and phase (rad), zero diagonal */
  double *P, *M, *D;     /* [n] pu, pu s^2/rad, pu s/rad */
  double mismatch_case;  /* largest bus power mismatch of the case's solution, pu */
  unsigned mismatch_bus; /* bus number where it is largest */
  double mismatch;       /* the same after the power flow (= mismatch_case without it) */
  int pf_iterations;     /* Newton iterations (-1: not run) */
} vsm_case_swing;

#define VSM_CASE_MAX_MISMATCH 1e-3 /* pu: a case's own solution is accepted up to this */

/* Ybus, the mismatch of the case's solution (refused above VSM_CASE_MAX_MISMATCH unless
 * solve_pf, which first runs the Newton-Raphson power flow, Q limits ignored), then the
 * generators' estimated dynamic data from their Pg (net->gen_rule; after the power flow, so
 * the slack unit's is its solved output), the reduction and the swing parameters. net is
 * updated by the power flow and the estimates. VSM_OK or VSM_EINVAL
 * / VSM_ENOCONV / VSM_ENOMEM with one line in err; on success release with
 * vsm_case_swing_free(). */
int vsm_case_swing_build(const vsm_matpower *c, vsm_case_net *net, bool solve_pf,
                         vsm_case_swing *sw, vsm_case_note_fn note, void *note_ctx, char *err,
                         size_t errlen);
void vsm_case_swing_free(vsm_case_swing *sw);

#endif
