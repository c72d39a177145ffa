/* The coordinator's command line: vsm-coordinator's main, which the node spawner also runs in
 * a forked child (nodes/vsm_spawn.h). */
#ifndef VSM_COORD_CLI_H
#define VSM_COORD_CLI_H

int vsm_coordinator_main(int argc, char **argv);

#endif
