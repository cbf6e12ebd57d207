/* app_steps.h - what the app suites share: one main-loop iteration on the fake board, and the
 * FL gateway stepped until its radio listens. */
#ifndef APP_STEPS_H
#define APP_STEPS_H

#include "apps.h"
#include "hal.h"

/* One main-loop iteration of a board: step, then sleep (the fake sleep advances 1 ms). */
#define LOOP(step_call) \
    do {                \
        step_call;      \
        hal_sleep();    \
    } while (0)

static inline void flgw_until_rx(flgw_app_t *app)
{
    for (int i = 0; i < 2000 && app->radio != RADIO_RX; i++) {
        LOOP(flgw_app_step(app));
    }
}

#endif
