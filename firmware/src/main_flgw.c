/* main_flgw.c - entry point of the flgw board: bring up the board, then step and sleep. */
#include "apps.h"
#include "hal.h"

static flgw_app_t app;

int main(void)
{
    hal_init();
    flgw_app_init(&app, SLOT_MS);
    for (;;) {
        flgw_app_step(&app);
        hal_sleep();
    }
}
