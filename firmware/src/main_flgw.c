/* main_flgw.c - entry point of the flgw board: bring up the board, then feed the watchdog, step
 * and sleep. The host tests compile this file with -Dmain=host_main_flgw (test/test_watchdog.c). */
#include "apps.h"
#include "hal.h"

static flgw_app_t app;

int main(void)
{
    hal_init(); /* starts the watchdog */
    flgw_app_init(&app, SLOT_MS);
    for (;;) {
        hal_watchdog_feed(); /* here only: a loop that stops iterating resets the MCU in ~1 s */
        flgw_app_step(&app);
        hal_sleep();
    }
}
