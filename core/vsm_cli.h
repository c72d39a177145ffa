/* vsm_cli: strict number parsing for command-line flags (full string, finite, in range), so a
 * typo such as "--id 3x" is a usage error rather than a silent 3; and the plumbing every main
 * shares: the environment settings, the signal handlers and random ids. Nothing here prints:
 * a bad setting comes back as a message for the main to log. */
#ifndef VSM_CLI_H
#define VSM_CLI_H

/* Seconds a coordinator, a node and the relay wait for one another at the start
 * (--start-timeout's default, times $VSM_TIMEOUT_SCALE); VSM_CLI_XSTR makes the help text's. */
#define VSM_CLI_START_TIMEOUT 30
#define VSM_CLI_STR(x) #x
#define VSM_CLI_XSTR(x) VSM_CLI_STR(x)

#include <getopt.h>
#include <signal.h>
#include <stddef.h>
#include <stdint.h>

/* 0 on success; -1 if s is not an integer in [lo, hi]. */
int vsm_cli_long(const char *s, long lo, long hi, long *out);
/* 0 on success; -1 if s is not a finite number in [lo, hi]. */
int vsm_cli_double(const char *s, double lo, double hi, double *out);
/* Run id: a non-zero hex number of at most 8 digits. */
int vsm_cli_run_id(const char *s, uint32_t *out);
/* Monotonic clock, seconds. */
double vsm_cli_now(void);
/* Wall-clock (CLOCK_REALTIME) seconds since the epoch: comparable across processes. */
double vsm_cli_wall(void);
/* The parent of process pid (from /proc/PID/stat), or -1 if there is no such process. */
long vsm_cli_ppid_of(long pid);

/* --out DIR: a directory name without a tab or a newline (run_scenario.sh hands the nodes'
 * log paths to the spawner in TAB-separated lines, and the outputs' names go into logs and
 * lock files line by line, so every program refuses such a name alike). 0 on success; -1 with
 * the message in err. */
int vsm_cli_out_dir(const char *arg, char *err, size_t errlen);

/* A duration flag: seconds in [0.1, 3600]. 0 on success; -1 with the message in err. */
int vsm_cli_seconds(const char *flag, const char *arg, double *out, char *err, size_t errlen);

/* The command line of every program: getopt_long() (no message of its own) with the usage
 * errors formatted here, so every program words them alike. Call it until it returns -1 (the
 * operands are then argv[optind..]); it returns the program's flags one by one, or '?' for an
 * unknown option or a missing value with the message in err ("unknown option --x (see
 * --help)", "option --out needs a value (see --help)"). shortopts starts with ':' (or "+:" to
 * stop at the first operand). The tools without DDS use it directly; vsm_cli_getopt() adds
 * what the DDS programs share. */
int vsm_cli_options(int argc, char **argv, const char *shortopts, const struct option *longopts,
                    char *err, size_t errlen);
/* The number of operands after vsm_cli_options() returned -1: 0 if it is at least min and at
 * most max (max < 0: no limit); -1 otherwise, with "expected WHAT (see --help)" in err. */
int vsm_cli_operands(int argc, int min, int max, const char *what, char *err, size_t errlen);

/* The command line of the DDS programs: vsm_cli_options() with what they share handled here.
 * Set up one vsm_cli_flags (fields not named are 0) and call vsm_cli_getopt() until it
 * returns -1. It takes -r/--run RUN_ID into *run, -d/--domain D into *domain (whose default,
 * read at the first call, is $VSM_DOMAIN) and -t/--timeout S into *timeout, each only where
 * the pointer is set; it returns the program's own flags one by one, -1 after the last one,
 * or '?' for a usage error with the message in err: a bad value, a missing value, an unknown
 * option, a bad $VSM_DOMAIN, or an operand (unless operands is set). */
typedef struct {
  const char *shortopts; /* as for getopt_long, starting with ':' */
  const struct option *longopts;
  uint32_t *run, *domain;
  double *timeout; /* seconds in [0.1, 3600] */
  int operands;    /* 0: an operand is a usage error; 1: the caller takes them from optind */
  int begun;       /* set by vsm_cli_getopt() */
} vsm_cli_flags;
int vsm_cli_getopt(int argc, char **argv, vsm_cli_flags *f, char *err, size_t errlen);

/* $VSM_DOMAIN, the default DDS domain: *domain is left as it is when the variable is unset or
 * empty. 0 on success; -1 if it is not an integer in [0, 229], with the message in err. */
int vsm_cli_env_domain(uint32_t *domain, char *err, size_t errlen);
/* $VSM_TIMEOUT_SCALE, the factor for every default deadline: *scale = 1 when the variable is
 * unset or empty. 0 on success; -1 if it is not a number in [0.1, 100], with the message in
 * err. */
int vsm_cli_env_scale(double *scale, char *err, size_t errlen);

/* Catch SIGTERM, SIGINT and SIGHUP (no SA_RESTART): each one caught adds one to *count, and
 * does nothing else (DDS calls are not async-signal-safe: the programs' waits are sliced and
 * poll it; the coordinator tells a second signal from the first). The number and sender of
 * the last one are kept for vsm_cli_signal_text(). With keep_ignored, an inherited SIG_IGN for
 * SIGINT or SIGHUP stays (a process started in the background by a script, or under nohup,
 * ends through its protocol or a SIGTERM, not by a terminal's Ctrl-C). */
void vsm_cli_signals(volatile sig_atomic_t *count, int keep_ignored);
/* The last signal caught, for people: "SIGTERM received by PROG (pid P) from pid 456 (bash)",
 * or "... from the terminal or the kernel" when it had no sending process. *sender gets the
 * sender's pid (0 none); both may be NULL. 0 if a signal was caught, -1 if none. */
int vsm_cli_signal_text(const char *prog, char *buf, size_t len, long *sender);

/* 64 random bits from /dev/urandom, or from the clock and the pid without it; never 0. */
uint64_t vsm_cli_random64(void);

#endif
