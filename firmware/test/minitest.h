/*
 * minitest.h - the smallest test harness that does the job: CHECK records a failure with
 * file:line and keeps going; main() returns non-zero when anything failed.
 */
#ifndef MINITEST_H
#define MINITEST_H

#include <stdio.h>

extern int mt_failures;
extern int mt_checks;

#define CHECK(cond, ...)                                                                                     \
    do {                                                                                                     \
        mt_checks++;                                                                                         \
        if (!(cond)) {                                                                                       \
            mt_failures++;                                                                                   \
            fprintf(stderr, "%s:%d: CHECK(%s) failed: ", __FILE__, __LINE__, #cond);                         \
            fprintf(stderr, __VA_ARGS__);                                                                    \
            fputc('\n', stderr);                                                                             \
        }                                                                                                    \
    } while (0)

#define CHECK_EQ_INT(a, b, what)                                                                             \
    CHECK((long long)(a) == (long long)(b), "%s: got %lld, want %lld", (what), (long long)(a), (long long)(b))

void suite_lora_math(void);
void suite_sx1278(void);
void suite_nmea(void);
void suite_wire(void);
void suite_apps(void);
void suite_app_faults(void);
void suite_watchdog(void);

#endif /* MINITEST_H */
