/* main_glgw.c - entry point of the glgw board: bring up the board, then feed the watchdog, step
 * and sleep. The host tests compile this file with -Dmain=host_main_glgw (test/test_watchdog.c). */
#include "apps.h"
#include "hal.h"

static glgw_app_t app;

int main(void)
{
    hal_init(); /* starts the watchdog */
    glgw_app_init(&app);
    for (;;) {
        hal_watchdog_feed(); /* here only: a loop that stops iterating resets the MCU in ~1 s */
        glgw_app_step(&app);
        hal_sleep();
    }
}
