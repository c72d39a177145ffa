/* vsm_cli: strict flag value parsing and the mains' shared plumbing; see vsm_cli.h. */
#include "vsm_cli.h"

#include <errno.h>
#include <float.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int vsm_cli_long(const char *s, long lo, long hi, long *out) {
  if (!s || !*s)
    return -1;
  char *end;
  errno = 0;
  long v = strtol(s, &end, 10);
  if (errno || *end || v < lo || v > hi)
    return -1;
  *out = v;
  return 0;
}

int vsm_cli_double(const char *s, double lo, double hi, double *out) {
  if (!s || !*s)
    return -1;
  char *end;
  errno = 0;
  double v = strtod(s, &end);
  /* ERANGE is overflow (+-HUGE_VAL, refused) or underflow: a value smaller than DBL_MIN,
   * which strtod rounds to a subnormal or 0 and which is as valid as any other (1e-310) */
  if (errno == ERANGE && fabs(v) <= DBL_MIN)
    errno = 0;
  if (errno || end == s || *end || !isfinite(v) || v < lo || v > hi)
    return -1;
  *out = v;
  return 0;
}

int vsm_cli_run_id(const char *s, uint32_t *out) {
  if (!s || !*s)
    return -1;
  int n = 0;
  for (const char *c = s; *c; c++, n++) {
    if (!((*c >= '0' && *c <= '9') || (*c >= 'a' && *c <= 'f') || (*c >= 'A' && *c <= 'F')))
      return -1;
  }
  if (n > 8)
    return -1;
  unsigned long v = strtoul(s, NULL, 16);
  if (v == 0)
    return -1;
  *out = (uint32_t)v;
  return 0;
}

double vsm_cli_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

double vsm_cli_wall(void) {
  struct timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int vsm_cli_out_dir(const char *arg, char *err, size_t errlen) {
  if (!arg || !*arg) {
    snprintf(err, errlen, "--out needs a directory name");
    return -1;
  }
  const size_t bad = strcspn(arg, "\t\n");
  if (arg[bad]) {
    snprintf(err, errlen, "--out must not contain a %s (got a name with one at character %zu)",
             arg[bad] == '\t' ? "tab" : "newline", bad + 1);
    return -1;
  }
  return 0;
}

int vsm_cli_seconds(const char *flag, const char *arg, double *out, char *err, size_t errlen) {
  if (vsm_cli_double(arg, 0.1, 3600.0, out) == 0)
    return 0;
  snprintf(err, errlen, "%s must be a number of seconds in [0.1, 3600] (got '%s')", flag, arg);
  return -1;
}

int vsm_cli_options(int argc, char **argv, const char *shortopts, const struct option *longopts,
                    char *err, size_t errlen) {
  opterr = 0;
  const int c = getopt_long(argc, argv, shortopts, longopts, NULL);
  if (c == ':') {
    snprintf(err, errlen, "option %s needs a value (see --help)", argv[optind - 1]);
    return '?';
  }
  if (c == '?') {
    snprintf(err, errlen, "unknown option %s (see --help)", argv[optind - 1]);
    return '?';
  }
  return c;
}

int vsm_cli_operands(int argc, int min, int max, const char *what, char *err, size_t errlen) {
  const int n = argc - optind;
  if (n >= min && (max < 0 || n <= max))
    return 0;
  snprintf(err, errlen, "expected %s (see --help)", what);
  return -1;
}

int vsm_cli_getopt(int argc, char **argv, vsm_cli_flags *f, char *err, size_t errlen) {
  if (!f->begun) {
    f->begun = 1;
    if (f->domain && vsm_cli_env_domain(f->domain, err, errlen) != 0)
      return '?';
  }
  for (;;) {
    const int c = vsm_cli_options(argc, argv, f->shortopts, f->longopts, err, errlen);
    if (c == -1) {
      if (!f->operands && optind != argc) {
        snprintf(err, errlen, "unexpected argument '%s' (see --help)", argv[optind]);
        return '?';
      }
      return -1;
    }
    long v;
    if (c == '?') {
      return '?';
    } else if (c == 'r' && f->run) {
      if (vsm_cli_run_id(optarg, f->run) != 0) {
        snprintf(err, errlen, "--run must be a non-zero hex number of at most 8 digits (got '%s')", optarg);
        return '?';
      }
    } else if (c == 'd' && f->domain) {
      if (vsm_cli_long(optarg, 0, 229, &v) != 0) {
        snprintf(err, errlen, "--domain must be an integer in [0, 229] (got '%s')", optarg);
        return '?';
      }
      *f->domain = (uint32_t)v;
    } else if (c == 't' && f->timeout) {
      if (vsm_cli_seconds("--timeout", optarg, f->timeout, err, errlen) != 0)
        return '?';
    } else {
      return c;
    }
  }
}

int vsm_cli_env_domain(uint32_t *domain, char *err, size_t errlen) {
  const char *env = getenv("VSM_DOMAIN");
  if (!env || !*env)
    return 0;
  long v;
  if (vsm_cli_long(env, 0, 229, &v) != 0) {
    snprintf(err, errlen, "VSM_DOMAIN must be an integer in [0, 229] (got '%s')", env);
    return -1;
  }
  *domain = (uint32_t)v;
  return 0;
}

int vsm_cli_env_scale(double *scale, char *err, size_t errlen) {
  *scale = 1.0;
  const char *env = getenv("VSM_TIMEOUT_SCALE");
  if (!env || !*env)
    return 0;
  if (vsm_cli_double(env, 0.1, 100.0, scale) != 0) {
    snprintf(err, errlen, "VSM_TIMEOUT_SCALE must be a number in [0.1, 100] (got '%s')", env);
    return -1;
  }
  return 0;
}

static volatile sig_atomic_t *sig_count;
static volatile sig_atomic_t sig_last, sig_from;

static void sig_wrap(int sig, siginfo_t *si, void *uc) {
  (void)uc;
  sig_last = sig;
  sig_from = si && si->si_code <= 0 ? (sig_atomic_t)si->si_pid : 0; /* sent by a process */
  ++*sig_count; /* last: a main that sees the count finds the signal's text set */
}

void vsm_cli_signals(volatile sig_atomic_t *count, int keep_ignored) {
  static const int sigs[] = {SIGINT, SIGHUP, SIGTERM};
  struct sigaction sa, old;
  memset(&sa, 0, sizeof sa);
  sig_count = count;
  sa.sa_sigaction = sig_wrap;
  sa.sa_flags = SA_SIGINFO;
  for (size_t k = 0; k < sizeof sigs / sizeof sigs[0]; k++) {
    if (keep_ignored && sigs[k] != SIGTERM && sigaction(sigs[k], NULL, &old) == 0 &&
        old.sa_handler == SIG_IGN)
      continue;
    sigaction(sigs[k], &sa, NULL);
  }
}

int vsm_cli_signal_text(const char *prog, char *buf, size_t len, long *sender) {
  const int sig = (int)sig_last;
  const long from = (long)sig_from;
  if (sender)
    *sender = from;
  if (!sig) {
    snprintf(buf, len, "no signal");
    return -1;
  }
  const char *name = sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : sig == SIGHUP ? "SIGHUP" : "a signal";
  char comm[64] = "";
  if (from > 0) {
    char path[64];
    snprintf(path, sizeof path, "/proc/%ld/comm", from);
    FILE *f = fopen(path, "r");
    if (f) {
      if (fgets(comm, sizeof comm, f))
        comm[strcspn(comm, "\n")] = 0;
      fclose(f);
    }
  }
  if (from > 0)
    snprintf(buf, len, "%s received by %s (pid %ld) from pid %ld%s%s%s", name, prog, (long)getpid(),
             from, comm[0] ? " (" : "", comm, comm[0] ? ")" : "");
  else
    snprintf(buf, len, "%s received by %s (pid %ld) from the terminal or the kernel", name, prog,
             (long)getpid());
  return 0;
}

uint64_t vsm_cli_random64(void) {
  uint64_t v = 0;
  FILE *f = fopen("/dev/urandom", "rb");
  if (f) {
    if (fread(&v, sizeof v, 1, f) != 1)
      v = 0;
    fclose(f);
  }
  if (v == 0) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    v = ((uint64_t)ts.tv_nsec << 20) ^ (uint64_t)ts.tv_sec ^ ((uint64_t)getpid() << 40);
  }
  return v ? v : 1;
}

long vsm_cli_ppid_of(long pid) {
  char path[64], buf[1024];
  snprintf(path, sizeof path, "/proc/%ld/stat", pid);
  FILE *f = fopen(path, "r");
  if (!f)
    return -1;
  const size_t len = fread(buf, 1, sizeof buf - 1, f);
  fclose(f);
  buf[len] = 0;
  /* "PID (COMM) STATE PPID ...": COMM may hold spaces and parentheses, so after the last ')' */
  const char *p = strrchr(buf, ')');
  char state;
  long ppid;
  if (!p || sscanf(p + 1, " %c %ld", &state, &ppid) != 2)
    return -1;
  return ppid;
}
