/* test_apps.c - node / flgw / glgw state machines on the fake board, against the Python twins'
 * golden event sequences. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "apps.h"
#include "golden_vectors.h"
#include "hal.h"
#include "hal_host.h"
#include "minitest.h"
#include "sx1278_regs.h"

/* One main-loop iteration of a board: step, then sleep (the fake sleep advances 1 ms). */
#define LOOP(step_call) \
    do {                \
        step_call;      \
        hal_sleep();    \
    } while (0)

static void test_node(void)
{
    node_app_t app;
    host_reset();
    node_app_init(&app, 7u, 2000u);
    unsigned sleep_ms = 0;
    unsigned total_ms = 0;
    while (g_host.now_us < 10500000ull) {
        LOOP(node_app_step(&app));
        total_ms++;
        if (sxm_mode(&g_host.chip) == SX_MODE_SLEEP) {
            sleep_ms++;
        }
    }
    CHECK_EQ_INT(g_host.n_tx, 6, "beacons in 10.5 s at a 2 s slot (t = 2 ms, then every 2 s)");
    for (size_t i = 0; i < g_host.n_tx; i++) {
        uint8_t want[WIRE_BEACON_LEN];
        wire_beacon_t b = {.node_id = 7u, .seq = (uint16_t)i, .mac = {0}};
        (void)wire_encode_beacon(&b, want);
        CHECK(g_host.tx[i].len == WIRE_BEACON_LEN && memcmp(g_host.tx[i].data, want, WIRE_BEACON_LEN) == 0,
              "beacon %zu bytes", i);
        CHECK_EQ_INT(g_host.tx[i].start_us, 2000ull + 2000000ull * i, "beacon start time");
        CHECK_EQ_INT(g_host.tx[i].end_us - g_host.tx[i].start_us, 123904ull, "beacon time on air (SF9)");
    }
    CHECK_EQ_INT(app.beacons_sent, 6, "beacons counted");
    CHECK(sleep_ms * 100u > total_ms * 90u, "radio asleep %u of %u ms", sleep_ms, total_ms);

    /* No radio at boot: retry once a second, never hang; beacons start once it answers. */
    host_reset();
    g_host.chip.regs[SX_REG_VERSION] = 0x00;
    node_app_init(&app, 9u, 2000u);
    while (g_host.now_us < 3500000ull) {
        LOOP(node_app_step(&app));
    }
    CHECK_EQ_INT(app.radio, RADIO_DOWN, "radio still down");
    CHECK_EQ_INT(app.last_status, SX_ERR_VERSION, "status says why");
    CHECK_EQ_INT(g_host.n_tx, 0, "no TX without a radio");
    g_host.chip.regs[SX_REG_VERSION] = SX_VERSION_SX1278;
    while (g_host.now_us < 6500000ull) {
        LOOP(node_app_step(&app));
    }
    CHECK(g_host.n_tx >= 1u && g_host.tx[0].data[0] == 9u, "beacons once the radio answers (%zu)", g_host.n_tx);
}

static void push_gga(const gv_fix_t *fix)
{
    char body[120];
    char line[128];
    uint32_t t_cs = fix->gps_time_ms / 10u;
    unsigned hh = (unsigned)(t_cs / 360000u);
    unsigned mm = (unsigned)(t_cs / 6000u % 60u);
    unsigned ss = (unsigned)(t_cs / 100u % 60u);
    unsigned cs = (unsigned)(t_cs % 100u);
    if (fix->valid) {
        /* 1e-7 deg * 60 = minutes with 7 decimals: exact. */
        long lat = labs((long)fix->lat_e7);
        long lon = labs((long)fix->lon_e7);
        long lat_min7 = (lat % 10000000l) * 60l;
        long lon_min7 = (lon % 10000000l) * 60l;
        long alt_dm = fix->alt_mm / 100;
        snprintf(body, sizeof(body), "GPGGA,%02u%02u%02u.%02u,%02ld%02ld.%07ld,%c,%03ld%02ld.%07ld,%c,1,08,0.9,%ld.%ld,M,,M,,",
                 hh, mm, ss, cs, lat / 10000000l, lat_min7 / 10000000l, lat_min7 % 10000000l,
                 fix->lat_e7 < 0 ? 'S' : 'N', lon / 10000000l, lon_min7 / 10000000l, lon_min7 % 10000000l,
                 fix->lon_e7 < 0 ? 'W' : 'E', alt_dm / 10, labs(alt_dm % 10));
    } else {
        snprintf(body, sizeof(body), "GPGGA,%02u%02u%02u.%02u,,,,,0,00,99.99,,,,,,", hh, mm, ss, cs);
    }
    uint8_t sum = 0;
    for (const char *c = body; *c != '\0'; c++) {
        sum ^= (uint8_t)*c;
    }
    snprintf(line, sizeof(line), "$%s*%02X\r\n", body, sum);
    host_uart_push_str(line);
}

static void flgw_until_rx(flgw_app_t *app)
{
    for (int i = 0; i < 2000 && app->radio != RADIO_RX; i++) {
        LOOP(flgw_app_step(app));
    }
}

static void test_flgw_sequence(void)
{
    flgw_app_t app;
    host_reset();
    flgw_app_init(&app, 2000u);
    flgw_until_rx(&app);
    CHECK_EQ_INT(app.radio, RADIO_RX, "flgw listening");
    size_t n_lora = 0;
    for (size_t i = 0; i < GV_COUNT(GV_FLGW_EVENTS); i++) {
        const gv_fl_event_t *e = &GV_FLGW_EVENTS[i];
        flgw_until_rx(&app);
        push_gga(&e->fix);
        LOOP(flgw_app_step(&app));
        size_t before = g_host.uart_tx_len;
        size_t tx_before = g_host.n_tx;
        if (e->beacon) {
            CHECK(sxm_inject_rx(&g_host.chip, e->packet, (uint8_t)e->packet_len, e->pkt_rssi, e->pkt_snr_reg, true),
                  "event %zu: chip in RX", i);
            LOOP(flgw_app_step(&app));
        } else {
            /* Run until the missed-beacon deadline fires, or 3.5 slots without output. */
            for (int ms = 0; ms < 7000 && g_host.uart_tx_len == before; ms++) {
                LOOP(flgw_app_step(&app));
            }
        }
        size_t got = g_host.uart_tx_len - before;
        CHECK(got == e->out_len && memcmp(g_host.uart_tx + before, e->out, e->out_len) == 0,
              "event %zu: UART %zu bytes, want %zu (bytes %s)", i, got, e->out_len,
              got == e->out_len ? "differ" : "-");
        if (e->out_len > 0u) {
            /* the same frame goes over LoRa to the ground gateway */
            for (int ms = 0; ms < 400 && g_host.n_tx == tx_before; ms++) {
                LOOP(flgw_app_step(&app));
            }
            CHECK(g_host.n_tx == tx_before + 1u && g_host.tx[tx_before].len == e->out_len &&
                      memcmp(g_host.tx[tx_before].data, e->out, e->out_len) == 0,
                  "event %zu: LoRa frame equals the UART frame", i);
            n_lora++;
        }
    }
    CHECK(GV_COUNT(GV_FLGW_EVENTS) >= 5u && n_lora >= 3u, "golden FL events exercised (%zu sent)", n_lora);
    CHECK_EQ_INT(app.bad_packets, 1, "one bad beacon dropped");
}

static void test_glgw_sequence(void)
{
    glgw_app_t app;
    host_reset();
    glgw_app_init(&app);
    LOOP(glgw_app_step(&app));
    CHECK_EQ_INT(sxm_mode(&g_host.chip), SX_MODE_RX_CONTINUOUS, "glgw listening");
    for (size_t i = 0; i < GV_COUNT(GV_GLGW_EVENTS); i++) {
        const gv_gl_event_t *e = &GV_GLGW_EVENTS[i];
        size_t before = g_host.uart_tx_len;
        CHECK(sxm_inject_rx(&g_host.chip, e->packet, (uint8_t)e->packet_len, e->pkt_rssi, e->pkt_snr_reg, true),
              "gl event %zu injected", i);
        LOOP(glgw_app_step(&app));
        size_t got = g_host.uart_tx_len - before;
        CHECK(got == e->out_len && memcmp(g_host.uart_tx + before, e->out, e->out_len) == 0,
              "gl event %zu: UART %zu bytes, want %zu", i, got, e->out_len);
    }
    CHECK(GV_COUNT(GV_GLGW_EVENTS) >= 3u, "golden GL events present");
}

/* Corrupted radio packets and a noisy GPS line never stop the flying gateway. */
static void test_flgw_robust(void)
{
    flgw_app_t app;
    host_reset();
    flgw_app_init(&app, 2000u);
    flgw_until_rx(&app);
    uint32_t x = 99u;
    for (int k = 0; k < 300; k++) {
        uint8_t pkt[SX_MAX_PACKET];
        x = x * 1103515245u + 12345u;
        uint8_t len = (uint8_t)(1u + (x >> 16) % SX_MAX_PACKET);
        for (uint8_t j = 0; j < len; j++) {
            x = x * 1103515245u + 12345u;
            pkt[j] = (uint8_t)(x >> 16);
        }
        bool crc_ok = (k % 3) != 0;
        (void)sxm_inject_rx(&g_host.chip, pkt, len, (uint8_t)(x >> 8), (uint8_t)(x >> 24), crc_ok);
        uint8_t noise[16];
        for (size_t j = 0; j < sizeof(noise); j++) {
            x = x * 1103515245u + 12345u;
            noise[j] = (uint8_t)(x >> 16);
        }
        host_uart_push(noise, sizeof(noise));
        LOOP(flgw_app_step(&app));
    }
    CHECK_EQ_INT(app.reports, 0, "no report from garbage");
    CHECK(app.bad_packets >= 290u, "garbage counted (%u)", (unsigned)app.bad_packets);
    /* Still alive: a real beacon now gives a report. */
    gv_fix_t fix = {true, 473977420l, 85455940l, 735400l, 45296780ul};
    host_uart_push_str("\r\n");
    push_gga(&fix);
    LOOP(flgw_app_step(&app));
    uint8_t beacon[WIRE_BEACON_LEN];
    wire_beacon_t b = {.node_id = 7u, .seq = 1234u, .mac = {0}};
    (void)wire_encode_beacon(&b, beacon);
    size_t before = g_host.uart_tx_len;
    CHECK(sxm_inject_rx(&g_host.chip, beacon, WIRE_BEACON_LEN, 67, 34, true), "chip in RX after the storm");
    LOOP(flgw_app_step(&app));
    CHECK_EQ_INT(g_host.uart_tx_len - before, WIRE_REPORT_FRAME_LEN, "report after the storm");
    /* report_basic in the golden vectors is exactly this beacon with this fix */
    CHECK(memcmp(g_host.uart_tx + before, GV_FRAMES[0].bytes, WIRE_REPORT_FRAME_LEN) == 0,
          "report equals golden report_basic");
}

/* A byte on RXD (a floating line, a debug adapter, the USB host) must not keep the node or
 * the glgw awake. They read no UART input, so their receiver stays off; the flgw switches it
 * on and drains it every step. Each board runs as its main() does: hal_init, init, loop. */
static void test_uart_rx_only_where_read(void)
{
    static const char gga[] = "GPGGA,123519.00,4807.0380000,N,01131.0000000,E,1,08,0.9,545.4,M,,M,,";
    uint8_t sum = 0;
    for (const char *c = gga; *c != '\0'; c++) {
        sum ^= (uint8_t)*c;
    }
    char line[sizeof(gga) + 8u];
    snprintf(line, sizeof(line), "$%s*%02X\r\n", gga, sum);

    node_app_t node;
    host_reset();
    hal_init();
    node_app_init(&node, 7u, 2000u);
    CHECK(!g_host.uart_rx_on, "node: USART receiver off");
    for (int i = 0; i < 100; i++) {
        LOOP(node_app_step(&node));
    }
    host_uart_push_str("A");
    host_uart_push_str(line);
    uint64_t t0 = g_host.now_us;
    unsigned refused0 = g_host.sleeps_refused;
    for (int i = 0; i < 5000; i++) {
        LOOP(node_app_step(&node));
    }
    /* 5000 loops: each sleeps 1 ms, except the few that take a TxDone edge */
    CHECK(g_host.now_us - t0 >= 4990000ull, "node slept %llu us of 5000 loops after bytes on RXD",
          (unsigned long long)(g_host.now_us - t0));
    CHECK(g_host.sleeps_refused - refused0 <= 5u, "node: %u sleeps refused", g_host.sleeps_refused - refused0);
    CHECK_EQ_INT(node.beacons_sent, 3, "node beacons on (t = 2, 2002, 4002 ms)");
    CHECK_EQ_INT(g_host.uart_tx_len, 0, "node writes nothing on the UART");

    glgw_app_t gl;
    host_reset();
    hal_init();
    glgw_app_init(&gl);
    CHECK(!g_host.uart_rx_on, "glgw: USART receiver off");
    LOOP(glgw_app_step(&gl));
    host_uart_push_str("A");
    t0 = g_host.now_us;
    refused0 = g_host.sleeps_refused;
    for (int i = 0; i < 1000; i++) {
        LOOP(glgw_app_step(&gl));
    }
    CHECK_EQ_INT(g_host.now_us - t0, 1000000ull, "glgw sleeps 1 ms per loop after a byte on RXD");
    CHECK_EQ_INT(g_host.sleeps_refused - refused0, 0, "glgw: sleeps refused");
    /* still relays: the golden GL events' first packet */
    size_t before = g_host.uart_tx_len;
    const gv_gl_event_t *e = &GV_GLGW_EVENTS[0];
    CHECK(sxm_inject_rx(&g_host.chip, e->packet, (uint8_t)e->packet_len, e->pkt_rssi, e->pkt_snr_reg, true),
          "glgw in RX");
    LOOP(glgw_app_step(&gl));
    CHECK(g_host.uart_tx_len - before == e->out_len && memcmp(g_host.uart_tx + before, e->out, e->out_len) == 0,
          "glgw relays as before");

    /* The flgw, unchanged: receiver on, GPS bytes read and parsed, and it sleeps again. */
    flgw_app_t fl;
    host_reset();
    hal_init();
    flgw_app_init(&fl, 2000u);
    CHECK(g_host.uart_rx_on, "flgw: USART receiver on");
    flgw_until_rx(&fl);
    host_uart_push_str("A");
    host_uart_push_str(line);
    t0 = g_host.now_us;
    refused0 = g_host.sleeps_refused;
    for (int i = 0; i < 1000; i++) {
        LOOP(flgw_app_step(&fl));
    }
    CHECK_EQ_INT(fl.nmea.n_sentences, 1, "flgw parsed the GGA");
    CHECK(fl.nmea.fix.valid && fl.nmea.fix.alt_msl_mm == 545400, "flgw fix from the GGA (alt %ld mm)",
          (long)fl.nmea.fix.alt_msl_mm);
    CHECK_EQ_INT(g_host.uart_rx_pos, g_host.uart_rx_len, "flgw drained the receiver");
    CHECK_EQ_INT(g_host.now_us - t0, 1000000ull, "flgw sleeps 1 ms per loop once drained");
    CHECK_EQ_INT(g_host.uart_rx_lost, 0, "flgw lost no byte");
}

/* Power-on reset of the SX1278 alone (its own 3.3 V rail browns out, ESD): registers back to
 * reset values, FSK standby (RegOpMode 0x09), so RxDone never comes again. */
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

void suite_apps(void)
{
    test_glgw_radio_recovers();
    test_flgw_radio_recovers();
    test_flgw_stale_fix_wrap();
    test_flgw_report_altitude();
    test_uart_rx_only_where_read();
    test_node();
    test_flgw_sequence();
    test_glgw_sequence();
    test_flgw_robust();
}
