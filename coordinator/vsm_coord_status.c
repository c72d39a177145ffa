/* vsm_coord_status: what people and monitors see while the run goes: Status samples (every
 * node's omega, angle, u, P_e; best effort, for vsm-monitor) and the progress line on a
 * terminal. */
#include "vsm_coord_ctx.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "vsm_log.h"

/* The progress line goes to --progress-fd, else to stderr when it is a terminal, else (with
 * --progress) to the terminal; none with --quiet. */
void coord_open_progress(coord_ctx *c) {
  const vsm_coord_opts *o = c->o;
  if (!o->quiet && (isatty(2) || o->progress || o->progress_to))
    c->progress = o->progress_to ? o->progress_to : isatty(2) ? stderr : fopen("/dev/tty", "w");
}

void coord_publish_status(coord_ctx *c, int state, double now) {
  const vsm_recorder *r = &c->rec;
  if (r->last_step < 0)
    return;
  vsm_StatusRow *rows = calloc(c->n, sizeof *rows);
  if (!rows)
    return;
  vsm_Status st;
  memset(&st, 0, sizeof st);
  st.run = c->run;
  st.step = r->last_step;
  st.steps = c->final;
  st.t = (double)r->last_step * c->s->dt;
  st.rate = now > c->t_status ? (double)(r->last_step - c->status_step) / (now - c->t_status) : 0.0;
  st.run_state = (uint8_t)state;
  uint32_t n = 0;
  for (size_t i = 0; i < c->n; i++, n++) {
    rows[n].id = c->s->nodes[i].id;
    rows[n].omega = r->last[i].omega;
    rows[n].theta_rel = r->theta_rel[i];
    rows[n].u = r->last[i].u;
    rows[n].p_e = r->pe[i];
  }
  vsm_codec_status_rows(rows, n, &st);
  (void)vsm_bus_write(c->bus, VSM_TOPIC_STATUS, &st); /* best effort by design */
  free(rows);
  c->t_status = now;
  c->status_step = r->last_step;
}

void coord_show_progress(coord_ctx *c, double now, int last) {
  if (!c->progress)
    return;
  const double t = (double)(c->next_rec > 0 ? c->next_rec - 1 : 0) * c->s->dt;
  const double wall = now - c->t_run_start;
  const double rate = wall > 0 ? (double)c->next_rec / wall : 0.0;
  if (c->final >= 0) {
    const double pct = 100.0 * (double)c->next_rec / (double)(c->final + 1);
    const double eta = rate > 0 ? (double)(c->final + 1 - c->next_rec) / rate : 0.0;
    fprintf(c->progress, "\r%s: t = %9.3f s of %.3f s  %5.1f%%  %8.0f steps/s  ETA %6.1f s ",
            vsm_log_name(), t, (double)c->final * c->s->dt, pct, rate, eta);
  } else {
    fprintf(c->progress, "\r%s: t = %9.3f s (open-ended)  %8.0f steps/s ", vsm_log_name(), t, rate);
  }
  if (last)
    fputc('\n', c->progress);
  fflush(c->progress);
  c->t_progress = now;
}
