/* vsm-node --spawn SPEC STATUS_DIR [node flags...]: start the processes listed in SPEC by fork()
 * from this one process, instead of one exec() each (run_scenario.sh's default, --spawn fork).
 *
 * Why: an exec'd process relocates its shared libraries into private pages (libddsc's, libc's
 * GOT and relocated data), so 64 nodes hold 64 copies of the same hot data and each process
 * switch on a core pulls its own copy into the caches. Children forked from one loaded
 * process share those pages. On this 2-core machine a 64-node ring's step took 25-43 % less
 * with the same messages (bench/README.md, "Fork or exec"). Nothing of DDS exists before the
 * fork: each child creates its own participant, exactly as an exec'd node does.
 *
 * SPEC: one line per node, TAB-separated: ID, CPU (a number, or "-" for none), LOG (the
 * node's stdout and stderr, truncated), then any VAR=VALUE environment settings of that node.
 * The ID "relay" starts the run's relay instead (relay_main, as `vsm-relay [node flags...]`, which
 * takes the same --run, --domain and --start-timeout; its CPU is "-"): exec'd on its own it
 * held 10.3 MB RSS in a 54-node run, its own relocated copy of every library; forked, it
 * shares the spawner's, as the nodes do (bench/README.md, "The relay's memory").
 * The ID "coordinator" starts the run's coordinator (vsm-coordinator's main; exec'd it held
 * 13.6 MB in a 54-node run, 6.4 MB of it library pages the loader touched): its line takes
 * its arguments from @FILE (NUL-separated, instead of the node flags) and may also have
 * >PATH (its stdout, truncated; LOG is then its stderr only) and &N fields (descriptor N,
 * inherited from the spawner, stays open in the coordinator only: its output lock, its
 * progress descriptor; the spawner and every other child close it). The coordinator gets
 * VSM_SPAWNER_PID (its parent's PID): the launcher it watches is then its parent's parent.
 * SIGUSR2 to the spawner sends SIGTERM to the coordinator alone (run_scenario.sh's first
 * signal: a clean stop; the coordinator sees it from its parent, so it reads the launcher's
 * note).
 * Each child runs as `vsm-node --id ID [--cpu CPU] [node flags...]` would, in a session of its
 * own (setsid, as run_scenario.sh starts an exec'd node: the kernel groups processes by
 * session for scheduling, and nodes sharing their spawner's session starved a run beside
 * them), and dies with its spawner (PR_SET_PDEATHSIG). Its process title is its own
 * (`ps -o args`: "vsm-node ID run RUN"; comm "vsm-node ID"), written over the spawner's argv
 * strings, which would otherwise be every node's command line. The spawner prints "ID PID" per started node on stdout, writes
 * each node's exit status (128 + signal if killed) to STATUS_DIR/PID when it ends, forwards
 * SIGTERM, SIGINT and SIGHUP to the nodes still running and sends SIGKILL to those still
 * running 2 s after the first (the launcher stops forked nodes only through their spawner:
 * an unreaped child's PID cannot have been reused), and exits when all have ended: 0, or 1 if
 * a node could not be started, 2 on a bad SPEC (naming the line). With VSM_LAUNCHER_PID set it
 * notices its launcher's death (the nodes then get 3 s before SIGTERM); VSM_LAUNCHER_PID=parent
 * (run_scenario.sh --hosts) makes whatever process it was started under the launcher: the
 * process a host's command prefix runs it under (the ssh session, srun's step daemon). */
#ifndef VSM_SPAWN_H
#define VSM_SPAWN_H

/* The mains a child runs: a node's, the relay's, the coordinator's. */
typedef struct {
  int (*node)(int argc, char **argv);
  int (*relay)(int argc, char **argv);
  int (*coordinator)(int argc, char **argv);
} vsm_spawn_mains;

int vsm_spawn_main(int argc, char **argv, const vsm_spawn_mains *mains);

#endif
