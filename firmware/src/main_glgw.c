/* main_glgw.c - entry point of the glgw board: bring up the board, then step and sleep. */
#include "apps.h"
#include "hal.h"

static glgw_app_t app;

int main(void)
{
    hal_init();
    glgw_app_init(&app);
    for (;;) {
        glgw_app_step(&app);
        hal_sleep();
    }
}
