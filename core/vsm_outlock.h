/* vsm_outlock: the claim of an output directory for the life of one run. Two runs writing into
 * one directory mix their files silently (the second truncates or unlinks what the first holds
 * open), so whoever writes a run's outputs (vsm-coordinator, vsm-reference; run_scenario.sh
 * before it removes old outputs) holds an advisory lock, flock(2) on DIR/.vsm-run.lock, for as
 * long as it writes. The file also says who holds it, one "key value" per line (run, program,
 * pid, domain, host, launcher), for the refusal. A holder that died holds nothing: the kernel
 * drops the lock with its last descriptor, so a stale file never blocks.
 *
 * A launcher that took the lock passes its descriptor on ($VSM_OUT_LOCK_FD): a lock held on
 * one open file is shared by every process that has a descriptor of it, so the run keeps the
 * directory from the launcher's check to the coordinator's last write without a gap. */
#ifndef VSM_OUTLOCK_H
#define VSM_OUTLOCK_H

#include <stddef.h>
#include <stdint.h>

#define VSM_OUTLOCK_NAME ".vsm-run.lock"

typedef struct {
  int fd; /* -1: none held */
} vsm_outlock;

/* Create DIR (and parents) and take its lock for program (run id run, 0 for none; domain < 0
 * for none), or take over the one the launcher passed in $VSM_OUT_LOCK_FD when it is DIR's.
 * VSM_OK; VSM_EREJECT when another live process holds it (err names its run, program, pid,
 * domain and host); VSM_EIO when DIR cannot be made or the lock file opened (err says). */
int vsm_outlock_take(vsm_outlock *l, const char *dir, const char *program, uint32_t run,
                     long domain, char *err, size_t errlen);
/* Say in the lock file that the run id is now run (a random id that was drawn again). */
void vsm_outlock_set_run(vsm_outlock *l, const char *program, uint32_t run, long domain);
/* Release (close) the lock; the file stays, unlocked. */
void vsm_outlock_release(vsm_outlock *l);

#endif
