/* test_apps.c - node / flgw / glgw state machines on the fake board, against the Python twins'
 * golden event sequences. */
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

void suite_apps(void)
{
    test_uart_rx_only_where_read();
    test_node();
    test_flgw_sequence();
    test_glgw_sequence();
    test_flgw_robust();
}
