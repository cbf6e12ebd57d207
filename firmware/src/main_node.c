/* main_node.c - entry point of the node board: bring up the board, then step and sleep. */
#include "apps.h"
#include "hal.h"

static node_app_t app;

int main(void)
{
    hal_init();
    node_app_init(&app, NODE_ID, SLOT_MS);
    for (;;) {
        node_app_step(&app);
        hal_sleep();
    }
}
