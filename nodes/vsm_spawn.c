/* vsm-node --spawn: start many nodes from one loaded process (see vsm_spawn.h). */
#define _GNU_SOURCE
#include "vsm_spawn.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define MAX_NODES 1024
#define MAX_FIELDS 16
#define SPEC_LINE_MAX 2048 /* characters of a spec line, its newline and NUL included */
#define KILL_AFTER 2.0 /* s after the first forwarded signal: SIGKILL to the nodes still running */
#define ORPHAN_GRACE 3.0 /* s the nodes get to end on their own (the coordinator's ABORT) once the
                            launcher died, before they are sent SIGTERM */

typedef struct {
  char *id, *cpu, *log;
  char *env[MAX_FIELDS];
  int n_env;
  const char *out;  /* ">PATH": stdout there (else the log) */
  const char *args; /* "@FILE": the coordinator's arguments, NUL-separated */
  int keep[MAX_FIELDS]; /* "&N": descriptors only this process keeps */
  int n_keep;
  pid_t pid;
} spawn_line;

static volatile sig_atomic_t got_signal, launcher_died, stop_coordinator;

static void on_signal(int sig) { got_signal = sig; }
static void on_launcher_death(int sig) { launcher_died = sig; }
static void on_stop_coordinator(int sig) { stop_coordinator = sig; }

static int is_coordinator(const spawn_line *l) { return strcmp(l->id, "coordinator") == 0; }
static int is_relay(const spawn_line *l) { return strcmp(l->id, "relay") == 0; }

__attribute__((format(printf, 1, 2))) static int fail(const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  fprintf(stderr, "vsm-node: error: --spawn: ");
  vfprintf(stderr, fmt, ap);
  fputc('\n', stderr);
  va_end(ap);
  return 2;
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One spec line, TAB-separated: ID, CPU ("-": none), LOG, then VAR=VALUE fields, and on the
 * coordinator's line also >PATH, @FILE and &N fields (vsm_spawn.h). */
static int parse_line(char *s, spawn_line *l, long lineno) {
  char *f[MAX_FIELDS + 3];
  int n = 0;
  for (char *p = s;;) {
    if (n == MAX_FIELDS + 3)
      return fail("spec line %ld: more than %d fields", lineno, MAX_FIELDS + 3);
    f[n++] = p;
    char *t = strchr(p, '\t');
    if (!t)
      break;
    *t = 0;
    p = t + 1;
  }
  if (n < 3)
    return fail("spec line %ld: want ID<TAB>CPU<TAB>LOG[<TAB>VAR=VALUE...]", lineno);
  char *e = NULL;
  const long id = strtol(f[0], &e, 10);
  const int named = !strcmp(f[0], "relay") || !strcmp(f[0], "coordinator");
  if (!named && (e == f[0] || *e || id < 1))
    return fail("spec line %ld: the node id must be a positive integer (or \"relay\", "
                "\"coordinator\")", lineno);
  l->id = f[0];
  l->cpu = strcmp(f[1], "-") ? f[1] : NULL;
  if (l->cpu && named)
    return fail("spec line %ld: the %s takes no CPU (\"-\")", lineno, f[0]);
  l->log = f[2];
  l->n_env = l->n_keep = 0;
  l->out = l->args = NULL;
  const int coord = is_coordinator(l);
  for (int k = 3; k < n; k++) {
    const char c = f[k][0];
    if ((c == '>' || c == '@' || c == '&') && !coord)
      return fail("spec line %ld: only the coordinator's line takes a %c field", lineno, c);
    if (c == '>' || c == '@') {
      if (!f[k][1])
        return fail("spec line %ld: a %c field needs a path", lineno, c);
      *(c == '>' ? &l->out : &l->args) = f[k] + 1;
    } else if (c == '&') {
      const long fd = strtol(f[k] + 1, &e, 10);
      if (e == f[k] + 1 || *e || fd < 3 || fd > 1023)
        return fail("spec line %ld: a & field must be a descriptor number in [3, 1023]", lineno);
      l->keep[l->n_keep++] = (int)fd;
    } else if (!strchr(f[k], '=') || c == '=') {
      return fail("spec line %ld: an environment field must be VAR=VALUE", lineno);
    } else {
      l->env[l->n_env++] = f[k];
    }
  }
  if (coord && !l->args)
    return fail("spec line %ld: the coordinator's line needs its arguments (@FILE)", lineno);
  return 0;
}

/* The process title a forked node shows in ps (args: "vsm-node 2 run 4f2a1c00") and top
 * (comm, at most 15 characters: "vsm-node 2"): without it every node's command line would be
 * its spawner's. The kernel shows the memory of the argv strings the process was exec'd with
 * (argv[0] up to the end of the last one, contiguous), so the title is written there,
 * setproctitle-style, truncated to that length and the rest zeroed; nothing in that memory
 * may be used afterwards (the caller copied what it needs). */
static void set_title(char **argv, int argc, const char *title) {
  if (argc < 1 || !argv[0])
    return;
  char *start = argv[0], *end = argv[0] + strlen(argv[0]) + 1;
  for (int k = 1; k < argc && argv[k] == end; k++) /* only the contiguous part */
    end = argv[k] + strlen(argv[k]) + 1;
  const size_t room = (size_t)(end - start);
  memset(start, 0, room);
  memcpy(start, title, strnlen(title, room - 1));
  char comm[16];
  memcpy(comm, title, strnlen(title, sizeof comm - 1));
  comm[strnlen(title, sizeof comm - 1)] = 0;
  char *sp = strstr(comm, " run"); /* comm: the program and the node id only */
  if (sp)
    *sp = 0;
  prctl(PR_SET_NAME, comm);
}

/* The run id the spawner was given (--run ID among the node flags), or NULL. */
static const char *run_flag(int argc, char **argv) {
  for (int k = 0; k + 1 < argc; k++)
    if (!strcmp(argv[k], "--run") || !strcmp(argv[k], "-r"))
      return argv[k + 1];
  return NULL;
}

/* The coordinator's arguments: FILE's NUL-separated strings, after argv[0]; NULL-terminated
 * (NULL: unreadable, over 64 kB or over 254 arguments). */
static char **read_args(const char *path, int *na) {
  FILE *f = fopen(path, "r");
  if (!f)
    return NULL;
  static char buf[65536];
  const size_t len = fread(buf, 1, sizeof buf - 1, f);
  const int whole = feof(f) && !ferror(f);
  fclose(f);
  if (!whole)
    return NULL;
  buf[len] = 0;
  static char *v[256];
  int n = 0;
  v[n++] = "vsm-coordinator";
  for (size_t k = 0; k < len; k += strlen(buf + k) + 1) {
    if (n == 255)
      return NULL; /* more arguments than a coordinator takes */
    v[n++] = buf + k;
  }
  v[n] = NULL;
  *na = n;
  return v;
}

/* The child: its environment and log, then the node's own main (the relay's for the line
 * "relay", the coordinator's for "coordinator"). Never returns. */
static void run_child(const spawn_line *l, const spawn_line *all, int n_all, int argc, char **argv,
                      const vsm_spawn_mains *m, pid_t zygote, int main_argc, char **main_argv) {
  const int relay = is_relay(l), coord = is_coordinator(l);
  setsid(); /* its own session, as an exec'd node started with setsid has (see vsm_spawn.h) */
  prctl(PR_SET_PDEATHSIG, SIGTERM); /* a node never outlives its spawner */
  if (getppid() != zygote)
    _exit(1);
  const int sigs[] = {SIGTERM, SIGINT, SIGHUP, SIGUSR1, SIGUSR2};
  for (size_t k = 0; k < sizeof sigs / sizeof sigs[0]; k++)
    signal(sigs[k], SIG_DFL);
  for (int i = 0; i < n_all; i++) /* the coordinator's descriptors (the run's lock): its own */
    for (int k = 0; &all[i] != l && k < all[i].n_keep; k++)
      close(all[i].keep[k]);
  for (int k = 0; k < l->n_env; k++)
    putenv(l->env[k]);
  static char spawner[48]; /* the coordinator's launcher is its parent's parent (vsm_coord.h) */
  snprintf(spawner, sizeof spawner, "VSM_SPAWNER_PID=%ld", (long)zygote);
  if (coord)
    putenv(spawner);
  const int fd = open(l->log, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const int ofd = l->out ? open(l->out, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644) : fd;
  if (fd < 0 || ofd < 0 || dup2(ofd, STDOUT_FILENO) < 0 || dup2(fd, STDERR_FILENO) < 0) {
    fprintf(stderr, "vsm-node: error: --spawn: cannot open the log %s of %s%s: %s\n",
            fd < 0 || !l->out ? l->log : l->out, relay || coord ? "the " : "node ", l->id,
            strerror(errno));
    _exit(1);
  }
  close(fd);
  if (ofd != fd)
    close(ofd);
  char *nargv[8 + 64];
  char **av = nargv;
  int na = 0;
  if (coord) {
    if (!(av = read_args(l->args, &na))) {
      fprintf(stderr, "vsm-node: error: --spawn: cannot read the coordinator's arguments %s\n",
              l->args);
      _exit(2);
    }
  } else {
    nargv[na++] = relay ? "vsm-relay" : "vsm-node";
    if (!relay) {
      nargv[na++] = "--id";
      nargv[na++] = l->id;
    }
    if (l->cpu) {
      nargv[na++] = "--cpu";
      nargv[na++] = l->cpu;
    }
    /* the node flags are copied: their memory (main's argv) becomes the title */
    for (int k = 0; k < argc && na < 8 + 63; k++)
      if (!(nargv[na++] = strdup(argv[k])))
        _exit(1);
    nargv[na] = NULL;
  }
  char title[96];
  const char *run = coord ? run_flag(na, av) : run_flag(argc, argv); /* before the title */
  snprintf(title, sizeof title, "%s%s%s%.16s",
           coord ? "vsm-coordinator" : relay ? "vsm-relay" : "vsm-node ",
           relay || coord ? "" : l->id, run ? " run " : "", run ? run : "");
  set_title(main_argv, main_argc, title);
  const int rc = (coord ? m->coordinator : relay ? m->relay : m->node)(na, av);
  /* the log's buffered lines, then _exit: exit()'s handlers and the libraries' destructors
   * would fault in code and data pages this child never used (a forked child maps them only
   * as it touches them): 1-1.5 MB more of a 118-node coordinator's max RSS, at its exit. Every
   * file it wrote is closed by then and DDS shut down (vsm_bus_close). */
  fflush(NULL);
  _exit(rc);
}

/* The exit status of child pid into DIR/PID (written whole: a temporary name, then rename). */
static void record(const char *dir, pid_t pid, int status) {
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  char tmp[4096], dst[4096];
  snprintf(tmp, sizeof tmp, "%s/.%ld", dir, (long)pid);
  snprintf(dst, sizeof dst, "%s/%ld", dir, (long)pid);
  FILE *f = fopen(tmp, "w");
  if (!f || fprintf(f, "%d\n", code) < 0 || fclose(f) != 0 || rename(tmp, dst) != 0)
    fprintf(stderr, "vsm-node: error: --spawn: cannot record the exit status of pid %ld in %s\n",
            (long)pid, dir);
}

int vsm_spawn_main(int argc, char **argv, const vsm_spawn_mains *m) {
  if (argc < 4)
    return fail("missing operands: usage: vsm-node --spawn SPEC STATUS_DIR [node flags...]");
  const char *spec = argv[2], *dir = argv[3];
  struct stat st;
  if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
    return fail("the status directory %s does not exist", dir);
  /* The spec is read into one buffer of its own size and the lines parsed in place: every
   * child inherits the spawner's touched pages and counts them in its RSS (two fixed tables of
   * 1024 lines, 2 kB each, were 0.3 MB of every child at 118 nodes). */
  FILE *f = fopen(spec, "r");
  if (!f)
    return fail("cannot read the spec file %s", spec);
  size_t cap = 4096, len = 0;
  char *text = malloc(cap);
  for (size_t got; text && (got = fread(text + len, 1, cap - len - 1, f)) > 0;) {
    len += got;
    if (len + 1 == cap && len < (size_t)MAX_NODES * SPEC_LINE_MAX) {
      char *t = realloc(text, 2 * cap);
      if (!t)
        free(text);
      text = t;
      cap *= 2;
    } else if (len + 1 == cap) {
      break; /* over MAX_NODES full lines: the count below says so */
    }
  }
  const int read_err = ferror(f);
  fclose(f);
  if (!text)
    return fail("out of memory reading the spec file %s", spec);
  if (read_err) {
    free(text);
    return fail("cannot read the spec file %s", spec);
  }
  text[len] = 0;
  size_t n_lines = 1;
  for (size_t i = 0; i < len; i++)
    n_lines += text[i] == '\n';
  spawn_line *lines = calloc(n_lines < MAX_NODES ? n_lines : MAX_NODES, sizeof *lines);
  if (!lines) {
    free(text);
    return fail("out of memory reading the spec file %s", spec);
  }
  int n = 0, more = 0, bad = 0;
  long lineno = 0;
  for (char *p = text; *p;) {
    char *nl = strchr(p, '\n');
    if (nl)
      *nl = 0;
    lineno++;
    if (strlen(p) > SPEC_LINE_MAX - 2) {
      bad = fail("spec line %ld is longer than %d characters", lineno, SPEC_LINE_MAX - 2);
      break;
    }
    if (*p) {
      if (n == MAX_NODES) {
        more = 1;
        break;
      }
      if ((bad = parse_line(p, &lines[n], lineno)) != 0)
        break;
      const int named = is_coordinator(&lines[n]) || is_relay(&lines[n]);
      for (int i = 0; named && i < n && !bad; i++) /* one of each: the coordinator's descriptors are its */
        if (!strcmp(lines[i].id, lines[n].id))
          bad = fail("spec line %ld: a second %s", lineno, lines[n].id);
      if (bad)
        break;
      n++;
    }
    if (!nl)
      break;
    p = nl + 1;
  }
  if (!bad && more)
    bad = fail("%s holds more than %d nodes", spec, MAX_NODES);
  if (!bad && n == 0)
    bad = fail("%s names no node", spec);
  if (bad) {
    free(lines);
    free(text);
    return bad;
  }
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal; /* no SA_RESTART: waitpid returns to forward it */
  sigaction(SIGTERM, &sa, NULL);
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGHUP, &sa, NULL);
  sa.sa_handler = on_stop_coordinator; /* SIGUSR2: SIGTERM to the coordinator alone */
  sigaction(SIGUSR2, &sa, NULL);
  /* The launcher ($VSM_LAUNCHER_PID, our parent): when it dies, however it dies, the kernel
   * tells us (SIGUSR1), and the nodes, whose coordinator ends the run at once, get
   * ORPHAN_GRACE s before they are stopped. "parent": whoever our parent is stands in for the
   * launcher (run_scenario.sh --hosts starts us through a host's command prefix: the process
   * that ip netns exec became, ssh's session on that host, srun's step daemon). */
  const char *lp = getenv("VSM_LAUNCHER_PID");
  if (lp && *lp) {
    const int parent = strcmp(lp, "parent") == 0;
    const pid_t ppid = getppid();
    sa.sa_handler = on_launcher_death;
    sigaction(SIGUSR1, &sa, NULL);
    prctl(PR_SET_PDEATHSIG, SIGUSR1);
    if (parent ? ppid == 1 || getppid() != ppid : (long)getppid() != strtol(lp, NULL, 10))
      launcher_died = 1; /* it died before we asked */
  }
  const pid_t self = getpid();
  int rc = 0, alive = 0;
  /* the log's (stderr's) first line says which process wrote it */
  const char *run = run_flag(argc - 4, argv + 4);
  fprintf(stderr, "vsm-node: --spawn: pid %ld: forking %d process%s%s%.16s\n", (long)self, n,
          n == 1 ? "" : "es", run ? " of run " : "", run ? run : "");
  fflush(stderr);
  for (int i = 0; i < n; i++) {
    fflush(stdout);
    const pid_t p = fork();
    if (p == 0)
      run_child(&lines[i], lines, n, argc - 4, argv + 4, m, self, argc, argv);
    if (p < 0) {
      fprintf(stderr, "vsm-node: error: --spawn: cannot start node %s: %s\n", lines[i].id, strerror(errno));
      rc = 1;
      break;
    }
    lines[i].pid = p;
    alive++;
    printf("%s %ld\n", lines[i].id, (long)p); /* the launcher reads who is who */
  }
  fflush(stdout);
  for (int i = 0; i < n; i++) /* the coordinator's descriptors are its own from here on */
    for (int k = 0; k < lines[i].n_keep; k++)
      close(lines[i].keep[k]);
  /* Reap, recording each status. A signal is forwarded to the nodes still running, and those
   * still running KILL_AFTER s later get SIGKILL: only their parent can signal them by PID
   * without the risk that the PID already belongs to somebody else (an unreaped child's PID is
   * never reused), so the launcher leaves this to the spawner. */
  double kill_at = 0.0, term_at = 0.0;
  long top_rss = 0; /* the largest child's max RSS (kB, wait4: its exit included) and its line */
  int top = -1;
  while (alive > 0) {
    if (launcher_died && term_at == 0.0) {
      fprintf(stderr, "vsm-node: --spawn: the launcher (pid %s) died: stopping the nodes still "
                      "running in %.0f s\n", lp, ORPHAN_GRACE);
      term_at = now_s() + ORPHAN_GRACE;
    }
    if (term_at > 0.0 && now_s() >= term_at) {
      term_at = -1.0;
      if (kill_at == 0.0)
        got_signal = SIGTERM;
    }
    if (stop_coordinator) { /* the launcher's clean stop (run_scenario.sh's first signal) */
      stop_coordinator = 0;
      for (int i = 0; i < n; i++)
        if (lines[i].pid > 0 && is_coordinator(&lines[i]))
          kill(lines[i].pid, SIGTERM);
    }
    if (got_signal) {
      const int sig = got_signal;
      got_signal = 0;
      for (int i = 0; i < n; i++)
        if (lines[i].pid > 0)
          kill(lines[i].pid, sig);
      if (kill_at == 0.0)
        kill_at = now_s() + KILL_AFTER;
    }
    int status;
    struct rusage cru; /* the child's whole life, its exit included */
    const pid_t p = wait4(-1, &status, kill_at > 0.0 || term_at > 0.0 ? WNOHANG : 0, &cru);
    if (p > 0) {
      record(dir, p, status);
      for (int i = 0; i < n; i++) /* reaped: its PID may be anybody's from now on */
        if (lines[i].pid == p) {
          lines[i].pid = -1;
          if (cru.ru_maxrss > top_rss) {
            top_rss = cru.ru_maxrss;
            top = i;
          }
        }
      alive--;
    } else if (p == 0) { /* stopping: nobody ended yet */
      if (kill_at > 0.0 && now_s() >= kill_at) {
        for (int i = 0; i < n; i++)
          if (lines[i].pid > 0)
            kill(lines[i].pid, SIGKILL);
        kill_at = -1.0; /* done: from here on a blocking wait */
      } else {
        const struct timespec nap = {0, 20 * 1000 * 1000};
        nanosleep(&nap, NULL);
      }
    } else if (errno == ECHILD) {
      break;
    }
  }
  struct rusage ru; /* its own memory (the library pages its children share), bench/scale.sh */
  if (getrusage(RUSAGE_SELF, &ru) == 0)
    fprintf(stderr, "vsm-node: --spawn: all %d ended; max RSS %.1f MB; the largest child %s%s, %.1f MB\n",
            n, (double)ru.ru_maxrss / 1024.0,
            top < 0 || is_coordinator(&lines[top]) || is_relay(&lines[top]) ? "" : "node ",
            top < 0 ? "none" : lines[top].id, (double)top_rss / 1024.0);
  free(lines);
  free(text);
  return rc;
}
