/* test_watchdog.c - the three real main() loops (src/main_*.c, compiled as host_main_BOARD) on
 * the fake board: hal_init starts the watchdog and every iteration feeds it once, through boot,
 * radio bring-up, RX, TX and the UART, with at most one fake sleep (1 ms) between two feeds.
 * Their loops never end, so the hal_sleep hook plays the scenario and leaves by longjmp. */
#include <setjmp.h>
#include <stdio.h>
#include <string.h>

#include "hal.h"
#include "hal_host.h"
#include "minitest.h"
#include "wire.h"

int host_main_node(void);
int host_main_flgw(void);
int host_main_glgw(void);

static jmp_buf g_leave;
static unsigned g_iterations_left;
static void (*g_script)(void);

static void on_sleep(void)
{
    if (g_script != NULL) {
        g_script();
    }
    if (--g_iterations_left == 0u) {
        longjmp(g_leave, 1);
    }
}

/* Run entry() for `iterations` main-loop iterations (each ends in one hal_sleep). */
static void run_main(int (*entry)(void), unsigned iterations, void (*script)(void))
{
    host_reset();
    g_iterations_left = iterations;
    g_script = script;
    g_host.on_sleep = on_sleep;
    if (setjmp(g_leave) == 0) {
        (void)entry();
    }
    g_host.on_sleep = NULL;
    g_script = NULL;
}

static void check_fed_every_iteration(const char *board, unsigned iterations)
{
    uint64_t trailing_us = g_host.now_us - g_host.last_feed_us;
    uint64_t worst_us = (trailing_us > g_host.max_feed_gap_us) ? trailing_us : g_host.max_feed_gap_us;
    CHECK(g_host.wdt_on, "%s: hal_init started the watchdog", board);
    CHECK(g_host.sleeps == iterations, "%s: %u iterations ran (%u sleeps)", board, iterations, g_host.sleeps);
    CHECK(g_host.wdt_feeds == iterations, "%s: %u feeds in %u iterations", board, g_host.wdt_feeds, iterations);
    CHECK(g_host.sleeps_unfed == 0u, "%s: %u iterations slept without a feed", board, g_host.sleeps_unfed);
    CHECK(worst_us <= 1000u, "%s: %llu us without a feed (at most one 1 ms sleep; the watchdog allows ~1 s)",
          board, (unsigned long long)worst_us);
}

static void test_node_main(void)
{
    run_main(host_main_node, 10500u, NULL);
    check_fed_every_iteration("node", 10500u);
    CHECK_EQ_INT(g_host.n_tx, 6, "node: the main loop beaconed (t = 2 ms, then every 2 s)");
}

/* "$BODY*CS\r\n" into the flgw's USART RX. */
static void push_nmea(const char *body)
{
    uint8_t cs = 0;
    for (const char *c = body; *c != '\0'; c++) {
        cs ^= (uint8_t)*c;
    }
    char line[128];
    int n = snprintf(line, sizeof(line), "$%s*%02X\r\n", body, cs);
    CHECK(n > 0 && (size_t)n < sizeof(line), "NMEA line fits");
    host_uart_push_str(line);
}

static void flgw_script(void)
{
    if (g_host.now_us == 100000u) {
        push_nmea("GPGGA,123519.00,4723.8645,N,00832.7356,E,1,08,0.9,788.0,M,46.9,M,,");
    } else if (g_host.now_us == 500000u) {
        uint8_t pkt[WIRE_BEACON_LEN];
        wire_beacon_t b = {.node_id = 7u, .seq = 41u, .mac = {0}};
        (void)wire_encode_beacon(&b, pkt);
        CHECK(sxm_inject_rx(&g_host.chip, pkt, WIRE_BEACON_LEN, 80u, 20u, true), "flgw: chip in RX at 0.5 s");
    }
}

static void test_flgw_main(void)
{
    /* 0.5 s: a beacon -> REPORT on the UART and on the air (247 ms of polled TX); 3.5 s: a
     * missed-beacon REPORT (1.5 slots later); both times the radio goes back to RX. */
    run_main(host_main_flgw, 4500u, flgw_script);
    check_fed_every_iteration("flgw", 4500u);
    CHECK(g_host.uart_rx_on, "flgw: the receiver is on (the GPS)");
    CHECK_EQ_INT(g_host.uart_tx_len, 2u * WIRE_REPORT_FRAME_LEN, "flgw: a REPORT and a missed REPORT on the UART");
    CHECK_EQ_INT(g_host.n_tx, 2, "flgw: both went over LoRa too");
    CHECK(g_host.n_tx == 2u && (g_host.tx[0].data[8] & 0x02u) != 0u, "flgw: the first with the GPS fix");
}

static void glgw_script(void)
{
    if (g_host.now_us == 300000u) {
        wire_report_t r;
        memset(&r, 0, sizeof(r));
        r.node_id = 7u;
        r.seq = 99u;
        r.rssi_dbm = -90;
        r.snr_q = 24;
        uint8_t frame[WIRE_REPORT_FRAME_LEN];
        size_t len = 0;
        CHECK(wire_encode_report(&r, frame, sizeof(frame), &len) == WIRE_OK, "glgw: report encoded");
        CHECK(sxm_inject_rx(&g_host.chip, frame, (uint8_t)len, 100u, 28u, true), "glgw: chip in RX at 0.3 s");
    }
}

static void test_glgw_main(void)
{
    run_main(host_main_glgw, 2500u, glgw_script);
    check_fed_every_iteration("glgw", 2500u);
    CHECK_EQ_INT(g_host.uart_tx_len, WIRE_RELAYED_FRAME_LEN, "glgw: the main loop relayed the report");
}

static void test_reset_cause(void)
{
    host_reset();
    CHECK_EQ_INT(hal_reset_cause(), HAL_RESET_POWER_ON, "fake board boots from power-on");
    g_host.reset_cause = HAL_RESET_WATCHDOG | HAL_RESET_BROWN_OUT;
    CHECK_EQ_INT(hal_reset_cause(), HAL_RESET_WATCHDOG | HAL_RESET_BROWN_OUT, "settable");
    CHECK((HAL_RESET_POWER_ON | HAL_RESET_EXTERNAL | HAL_RESET_BROWN_OUT | HAL_RESET_WATCHDOG) == 0x0Fu,
          "four distinct bits (MCUSR's, checked at compile time in hal_avr.c)");
}

void suite_watchdog(void)
{
    test_node_main();
    test_flgw_main();
    test_glgw_main();
    test_reset_cause();
}
