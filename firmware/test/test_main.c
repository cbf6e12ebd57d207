/* test_main.c - runs every host test suite; exit status 1 on any failure. */
#include "minitest.h"

int mt_failures;
int mt_checks;

typedef struct {
    const char *name;
    void (*run)(void);
} suite_t;

int main(void)
{
    const suite_t suites[] = {
        {"lora_math", suite_lora_math}, {"sx1278", suite_sx1278}, {"nmea", suite_nmea},
        {"wire", suite_wire},           {"apps", suite_apps},     {"app_faults", suite_app_faults},
        {"watchdog", suite_watchdog},
    };
    for (size_t i = 0; i < sizeof(suites) / sizeof(suites[0]); i++) {
        int before = mt_failures;
        int checks_before = mt_checks;
        suites[i].run();
        printf("suite %-10s %4d checks, %d failed\n", suites[i].name, mt_checks - checks_before,
               mt_failures - before);
    }
    printf("host tests: %d checks, %d failed\n", mt_checks, mt_failures);
    return mt_failures == 0 ? 0 : 1;
}
