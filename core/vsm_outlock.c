/* vsm_outlock: an output directory held by one run at a time (see vsm_outlock.h). */
#define _GNU_SOURCE
#include "vsm_outlock.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include "vsm_recorder.h"
#include "vsm_status.h"

/* The holder's description from the lock file, on one line: "run R (vsm-coordinator pid P,
 * domain D, host H, started by run_scenario.sh pid L)". */
static void describe_holder(int fd, char *buf, size_t len) {
  char text[1024], run[128] = "?", prog[128] = "?", pid[128] = "?", dom[128] = "", host[128] = "?",
                   launcher[128] = "";
  const ssize_t got = pread(fd, text, sizeof text - 1, 0);
  text[got > 0 ? got : 0] = 0;
  for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
    char key[32], val[128];
    if (sscanf(line, "%31s %127s", key, val) != 2)
      continue;
    if (!strcmp(key, "run"))
      snprintf(run, sizeof run, "%s", val);
    else if (!strcmp(key, "program"))
      snprintf(prog, sizeof prog, "%s", val);
    else if (!strcmp(key, "pid"))
      snprintf(pid, sizeof pid, "%s", val);
    else if (!strcmp(key, "domain"))
      snprintf(dom, sizeof dom, "%s", val);
    else if (!strcmp(key, "host"))
      snprintf(host, sizeof host, "%s", val);
    else if (!strcmp(key, "launcher"))
      snprintf(launcher, sizeof launcher, "%s", val);
  }
  snprintf(buf, len, "run %s (%s pid %s%s%s, host %s%s%s)", run, prog, pid, dom[0] ? ", domain " : "",
           dom, host, launcher[0] ? ", started by run_scenario.sh pid " : "", launcher);
}

static void write_holder(int fd, const char *program, uint32_t run, long domain) {
  char host[128] = "?", text[512];
  if (gethostname(host, sizeof host - 1) != 0)
    snprintf(host, sizeof host, "?");
  host[sizeof host - 1] = 0;
  int n = snprintf(text, sizeof text, "run %08x\nprogram %s\npid %ld\nhost %s\n", (unsigned)run,
                   program, (long)getpid(), host);
  if (domain >= 0)
    n += snprintf(text + n, sizeof text - (size_t)n, "domain %ld\n", domain);
  const char *launcher = getenv("VSM_LAUNCHER_PID");
  if (launcher && *launcher && (long)getppid() == strtol(launcher, NULL, 10))
    n += snprintf(text + n, sizeof text - (size_t)n, "launcher %s\n", launcher);
  if (ftruncate(fd, 0) != 0 || pwrite(fd, text, (size_t)n, 0) != n) {
    /* the lock holds without its description: a refusal then says less */
  }
}

/* The descriptor the launcher passed, if it is this directory's lock file; else -1. */
static int inherited(const char *path) {
  const char *e = getenv("VSM_OUT_LOCK_FD");
  if (!e || !*e)
    return -1;
  char *end;
  const long fd = strtol(e, &end, 10);
  struct stat a, b;
  if (*end || fd < 3 || fd > 1023 || fstat((int)fd, &a) != 0 || stat(path, &b) != 0 ||
      a.st_dev != b.st_dev || a.st_ino != b.st_ino)
    return -1;
  fcntl((int)fd, F_SETFD, FD_CLOEXEC); /* ours alone: the nodes must not hold the directory */
  return (int)fd;
}

int vsm_outlock_take(vsm_outlock *l, const char *dir, const char *program, uint32_t run,
                     long domain, char *err, size_t errlen) {
  l->fd = -1;
  if (vsm_mkdir_p(dir) != 0) {
    snprintf(err, errlen, "%s: cannot create output directory: %s", dir, strerror(errno));
    return VSM_EIO;
  }
  char path[4200];
  snprintf(path, sizeof path, "%s/%s", dir, VSM_OUTLOCK_NAME);
  int fd = inherited(path);
  if (fd < 0)
    fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    snprintf(err, errlen, "%s: cannot open the output directory's lock: %s", path, strerror(errno));
    return VSM_EIO;
  }
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    if (e == EWOULDBLOCK) {
      char who[512];
      describe_holder(fd, who, sizeof who);
      snprintf(err, errlen,
               "--out %s: the directory is in use by %s; its files are left alone: choose another "
               "--out or end that run",
               dir, who);
    } else {
      snprintf(err, errlen, "%s: cannot lock: %s", path, strerror(e));
    }
    close(fd);
    return e == EWOULDBLOCK ? VSM_EREJECT : VSM_EIO;
  }
  l->fd = fd;
  write_holder(fd, program, run, domain);
  return VSM_OK;
}

void vsm_outlock_set_run(vsm_outlock *l, const char *program, uint32_t run, long domain) {
  if (l->fd >= 0)
    write_holder(l->fd, program, run, domain);
}

void vsm_outlock_release(vsm_outlock *l) {
  if (l->fd >= 0)
    close(l->fd);
  l->fd = -1;
}
