/* main_node.c - entry point of the node board: bring up the board, then feed the watchdog, step
 * and sleep. The host tests compile this file with -Dmain=host_main_node (test/test_watchdog.c). */
#include "apps.h"
#include "hal.h"

static node_app_t app;

int main(void)
{
    hal_init(); /* starts the watchdog */
    node_app_init(&app, NODE_ID, SLOT_MS);
    for (;;) {
        hal_watchdog_feed(); /* here only: a loop that stops iterating resets the MCU in ~1 s */
        node_app_step(&app);
        hal_sleep();
    }
}
