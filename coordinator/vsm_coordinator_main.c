/* vsm-coordinator: the run's coordinator (flags in vsm_coord_cli.c). run_scenario.sh forks it
 * from the node spawner instead (--spawn fork, nodes/vsm_spawn.h): the same main. */
#include "vsm_coord_cli.h"

int main(int argc, char **argv) { return vsm_coordinator_main(argc, argv); }
