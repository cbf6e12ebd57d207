/* test_app_faults.c - the gateways' state machines on the fake board when things go wrong: a
 * radio that resets or stops answering, a GPS fix gone stale across the millisecond clock's
 * wrap, and the altitude a report carries. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "app_steps.h"
#include "apps.h"
#include "golden_vectors.h"
#include "hal.h"
#include "hal_host.h"
#include "minitest.h"
#include "sx1278_regs.h"

static void chip_reset(void)
{
    sxm_init(&g_host.chip, g_host.chip.on_tx, g_host.chip.on_dio0, NULL);
}

static void beacon(uint8_t node_id, uint16_t seq, uint8_t out[WIRE_BEACON_LEN])
{
    wire_beacon_t b = {.node_id = node_id, .seq = seq, .mac = {0}};
    (void)wire_encode_beacon(&b, out);
}

static void push_nmea_body(const char *body)
{
    char line[128];
    uint8_t sum = 0;
    for (const char *c = body; *c != '\0'; c++) {
        sum ^= (uint8_t)*c;
    }
    snprintf(line, sizeof(line), "$%s*%02X\r\n", body, sum);
    host_uart_push_str(line);
}

/* The newest REPORT frame on the UART since byte `from`, decoded; false if none. */
static bool last_report(size_t from, wire_report_t *out)
{
    if (g_host.uart_tx_len < from + WIRE_REPORT_FRAME_LEN) {
        return false;
    }
    wire_frame_t f;
    const uint8_t *p = g_host.uart_tx + g_host.uart_tx_len - WIRE_REPORT_FRAME_LEN;
    if (wire_decode_frame(p, WIRE_REPORT_FRAME_LEN, &f) != WIRE_OK || f.type != WIRE_TYPE_REPORT) {
        return false;
    }
    *out = f.report;
    return true;
}

/* The GL re-initialises a radio that lost LoRa RX, within one check period, and relays again;
 * while the radio is fine the check is one register read a second and never fires. */
static void test_glgw_radio_recovers(void)
{
    glgw_app_t app;
    host_reset();
    hal_init();
    glgw_app_init(&app);
    LOOP(glgw_app_step(&app));
    CHECK_EQ_INT(app.radio, RADIO_RX, "glgw listening");
    host_bus_clear();
    for (int ms = 0; ms < 10000; ms++) {
        LOOP(glgw_app_step(&app));
    }
    CHECK_EQ_INT(app.radio_lost, 0, "no spurious health-check failure in 10 s");
    /* 10 checks, each one register read = 4 log entries (select, address, data, deselect) */
    CHECK(g_host.bus_len >= 36u && g_host.bus_len <= 44u, "bus use idle 10 s: %zu entries", g_host.bus_len);
    CHECK(g_host.bus_len >= 4u && g_host.bus_log[1] == SX_REG_OP_MODE, "the check reads RegOpMode");

    chip_reset();
    for (int ms = 0; ms < 1100 && app.radio_lost == 0u; ms++) {
        LOOP(glgw_app_step(&app));
    }
    for (int ms = 0; ms < 10; ms++) {
        LOOP(glgw_app_step(&app));
    }
    CHECK_EQ_INT(app.radio_lost, 1, "chip reset detected within 1.1 s");
    CHECK_EQ_INT(app.radio, RADIO_RX, "glgw listening again");
    CHECK_EQ_INT(g_host.chip.regs[SX_REG_OP_MODE], SX_OPMODE_LONG_RANGE | SX_OPMODE_LOW_FREQ_ON | SX_MODE_RX_CONTINUOUS,
                 "chip back in LoRa RX continuous");
    size_t before = g_host.uart_tx_len;
    const gv_gl_event_t *e = &GV_GLGW_EVENTS[0];
    CHECK(sxm_inject_rx(&g_host.chip, e->packet, (uint8_t)e->packet_len, e->pkt_rssi, e->pkt_snr_reg, true),
          "chip receives after the re-init");
    LOOP(glgw_app_step(&app));
    CHECK(g_host.uart_tx_len - before == e->out_len && memcmp(g_host.uart_tx + before, e->out, e->out_len) == 0,
          "glgw relays after the re-init");

    /* A chip that stays broken (SPI reads 0x00): retried once a second, never stuck. */
    g_host.chip.regs[SX_REG_OP_MODE] = 0x00u;
    g_host.chip.regs[SX_REG_VERSION] = 0x00u;
    for (int ms = 0; ms < 3500; ms++) {
        LOOP(glgw_app_step(&app));
    }
    CHECK_EQ_INT(app.radio, RADIO_DOWN, "radio down while the chip does not answer");
    CHECK_EQ_INT(app.last_status, SX_ERR_VERSION, "init retried: RegVersion");
    g_host.chip.regs[SX_REG_VERSION] = SX_VERSION_SX1278;
    for (int ms = 0; ms < 1100; ms++) {
        LOOP(glgw_app_step(&app));
    }
    CHECK_EQ_INT(app.radio, RADIO_RX, "back once the chip answers");
}

/* The FL re-initialises a radio that was reset before the first beacon (it never transmits
 * then, so the TX timeout cannot catch it), and after it; across many TX -> RX switches, at
 * every phase against the check period, the check never fires spuriously. */
static void test_flgw_radio_recovers(void)
{
    flgw_app_t app;
    uint8_t b[WIRE_BEACON_LEN];
    host_reset();
    hal_init();
    flgw_app_init(&app, 2000u);
    flgw_until_rx(&app);
    for (int ms = 0; ms < 20; ms++) {
        LOOP(flgw_app_step(&app));
    }
    chip_reset();
    for (int ms = 0; ms < 1100; ms++) {
        LOOP(flgw_app_step(&app));
    }
    CHECK_EQ_INT(app.radio_lost, 1, "reset before the first beacon detected");
    CHECK_EQ_INT(app.radio, RADIO_RX, "flgw listening again");
    size_t before = g_host.uart_tx_len;
    beacon(7u, 5u, b);
    CHECK(sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true), "chip in RX for the first beacon");
    LOOP(flgw_app_step(&app));
    CHECK_EQ_INT(app.reports, 1, "first beacon reported");
    CHECK_EQ_INT(g_host.uart_tx_len - before, WIRE_REPORT_FRAME_LEN, "report on the UART");

    /* Beacons every 1999 ms for 2 min: each REPORT is sent over LoRa (TX 247 ms, then RX
     * again), drifting through every phase of the 1 s check. */
    unsigned received = 0;
    uint32_t tx_before = app.tx_errors;
    for (int k = 0; k < 60; k++) {
        for (int ms = 0; ms < 1999; ms++) {
            LOOP(flgw_app_step(&app));
        }
        beacon(7u, (uint16_t)(6 + k), b);
        if (sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true)) {
            received++;
        }
        LOOP(flgw_app_step(&app));
    }
    CHECK_EQ_INT(received, 60, "chip in RX at every beacon");
    CHECK_EQ_INT(app.reports, 61, "every beacon reported");
    CHECK_EQ_INT(app.radio_lost, 1, "no spurious health-check failure across 60 TX/RX switches");
    CHECK_EQ_INT(app.tx_errors, tx_before, "no TX error");

    /* Reset after beacons were heard: caught by the check within a second, so at most one
     * missed report goes out while deaf, and reports resume. */
    for (int ms = 0; ms < 400; ms++) {
        LOOP(flgw_app_step(&app)); /* the last REPORT's TX ends: listening */
    }
    CHECK_EQ_INT(app.radio, RADIO_RX, "listening after the last report");
    chip_reset();
    unsigned missed0 = app.missed_reports;
    for (int ms = 0; ms < 1100; ms++) {
        LOOP(flgw_app_step(&app));
    }
    CHECK_EQ_INT(app.radio_lost, 2, "reset after the first beacon detected");
    CHECK_EQ_INT(app.radio, RADIO_RX, "listening again");
    CHECK(app.missed_reports - missed0 <= 1u, "missed reports while deaf: %u", app.missed_reports - missed0);
    beacon(7u, 70u, b);
    CHECK(sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true), "chip in RX again");
    LOOP(flgw_app_step(&app));
    CHECK_EQ_INT(app.reports, 62, "reports resume");
}

/* A fix whose GPS went silent stays stale: the 32-bit age wrapping after 2^32 ms (49.7 days)
 * does not bring it back as a valid fix. */
static void test_flgw_stale_fix_wrap(void)
{
    flgw_app_t app;
    uint8_t b[WIRE_BEACON_LEN];
    wire_report_t r;
    host_reset();
    hal_init();
    flgw_app_init(&app, 2000u);
    flgw_until_rx(&app);
    push_nmea_body("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
    LOOP(flgw_app_step(&app));
    uint32_t fix_ms = app.fix_ms;
    size_t before = g_host.uart_tx_len;
    beacon(7u, 0u, b);
    CHECK(sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true), "beacon 0");
    LOOP(flgw_app_step(&app));
    CHECK(last_report(before, &r) && r.gps_fix_valid && r.lat_e7 == 481173000l, "fresh fix reported");

    host_advance_us(5100000ull);
    for (int ms = 0; ms < 300; ms++) {
        LOOP(flgw_app_step(&app));
    }
    before = g_host.uart_tx_len;
    beacon(7u, 1u, b);
    CHECK(sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true), "beacon 1");
    LOOP(flgw_app_step(&app));
    CHECK(last_report(before, &r) && !r.gps_fix_valid && r.lat_e7 == 0, "5.1 s old fix sent as no fix");
    for (int ms = 0; ms < 400; ms++) {
        LOOP(flgw_app_step(&app));
    }
    /* 2^32 ms + 1 s after the fix, with no NMEA at all in between */
    host_advance_us(((uint64_t)fix_ms + 4294967296ull + 1000ull) * 1000ull - g_host.now_us);
    for (int ms = 0; ms < 5; ms++) {
        LOOP(flgw_app_step(&app));
    }
    CHECK_EQ_INT((uint32_t)(hal_millis() - fix_ms) < NMEA_STALE_MS, 1, "the 32-bit age has wrapped");
    before = g_host.uart_tx_len;
    beacon(7u, 2u, b);
    CHECK(sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true), "beacon 2");
    LOOP(flgw_app_step(&app));
    CHECK(last_report(before, &r) && !r.gps_fix_valid && r.lat_e7 == 0 && r.alt_mm == 0,
          "49.7 days old fix still no fix (valid %d lat %ld)", r.gps_fix_valid, (long)r.lat_e7);
    /* a new valid sentence makes it fresh again */
    push_nmea_body("GPRMC,123600.00,A,4807.038,N,01131.000,E,0.0,0.0,141226,,,A");
    for (int ms = 0; ms < 400; ms++) {
        LOOP(flgw_app_step(&app));
    }
    before = g_host.uart_tx_len;
    beacon(7u, 3u, b);
    CHECK(sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true), "beacon 3");
    LOOP(flgw_app_step(&app));
    CHECK(last_report(before, &r) && r.gps_fix_valid && r.lat_e7 == 481173000l, "new sentence: fix again");
}

/* Reports carry the altitude of their own fix: 0 (unknown) for a 2D fix or an RMC-only
 * position more than one epoch after the last GGA; dead reckoning is sent as no fix. */
static void test_flgw_report_altitude(void)
{
    flgw_app_t app;
    uint8_t b[WIRE_BEACON_LEN];
    wire_report_t r;
    uint16_t seq = 0;
    host_reset();
    hal_init();
    flgw_app_init(&app, 2000u);
    flgw_until_rx(&app);
    struct {
        const char *nmea;
        bool valid;
        int32_t lat_e7;
        int32_t alt_mm;
        const char *what;
    } steps[] = {
        {"GPGGA,100000.00,4807.03800,N,01131.00000,E,1,08,0.9,545.4,M,46.9,M,,", true, 481173000l, 545400l, "3D fix"},
        {"GPGGA,100001.00,4810.00000,N,01131.00000,E,1,04,2.5,,M,,M,,", true, 481666667l, 0, "2D fix"},
        {"GPGGA,100002.00,4807.03800,N,01131.00000,E,1,08,0.9,545.4,M,46.9,M,,", true, 481173000l, 545400l, "3D"},
        {"GPRMC,100003.00,A,4810.00000,N,01131.00000,E,0.0,0.0,141226,,,A", true, 481666667l, 545400l,
         "RMC one epoch on"},
        {"GPRMC,100004.00,A,4810.00000,N,01131.00000,E,0.0,0.0,141226,,,A", true, 481666667l, 0,
         "RMC two epochs on"},
        {"GPGGA,100005.00,4807.03800,N,01131.00000,E,6,00,99.9,545.4,M,46.9,M,,", false, 0, 0, "dead reckoning"},
    };
    for (size_t i = 0; i < sizeof(steps) / sizeof(steps[0]); i++) {
        push_nmea_body(steps[i].nmea);
        for (int ms = 0; ms < 400; ms++) {
            LOOP(flgw_app_step(&app));
        }
        size_t before = g_host.uart_tx_len;
        beacon(7u, seq++, b);
        CHECK(sxm_inject_rx(&g_host.chip, b, WIRE_BEACON_LEN, 100, 20, true), "%s: beacon", steps[i].what);
        LOOP(flgw_app_step(&app));
        bool got = last_report(before, &r);
        CHECK(got && r.gps_fix_valid == steps[i].valid && r.lat_e7 == steps[i].lat_e7 &&
                  r.alt_mm == steps[i].alt_mm,
              "%s: report valid %d lat %ld alt %ld", steps[i].what, r.gps_fix_valid, (long)r.lat_e7,
              (long)r.alt_mm);
    }
}

void suite_app_faults(void)
{
    test_glgw_radio_recovers();
    test_flgw_radio_recovers();
    test_flgw_stale_fix_wrap();
    test_flgw_report_altitude();
}
