/* flgw_app.c - the flying gateway's state machine; see apps.h. */
#include <string.h>

#include "apps.h"
#include "hal.h"

/* Missed-beacon deadline: 1.5 slots after the last good beacon, then every slot. */
#define MISSED_FIRST_NUM 3ul
#define MISSED_FIRST_DEN 2ul

static bool due(uint32_t now_ms, uint32_t at_ms)
{
    return (int32_t)(now_ms - at_ms) >= 0;
}

void flgw_app_init(flgw_app_t *app, uint32_t slot_ms)
{
    memset(app, 0, sizeof(*app));
    nmea_init(&app->nmea);
    app->slot_ms = slot_ms;
    app->radio = RADIO_DOWN;
    app->retry_ms = hal_millis();
    hal_uart_rx_enable(true); /* GPS NMEA on RXD; drain_gps() reads it every step */
}

static void radio_up(flgw_app_t *app, uint32_t now_ms)
{
    sx_config_t cfg;
    sx1278_default_config(&cfg);
    app->last_status = sx1278_init(&cfg);
    if (app->last_status == SX_OK) {
        app->last_status = sx1278_rx_start();
    }
    if (app->last_status != SX_OK) {
        app->radio = RADIO_DOWN;
        app->retry_ms = now_ms + APP_RETRY_MS;
        return;
    }
    app->radio = RADIO_RX;
    app->check_ms = now_ms + APP_RADIO_CHECK_MS;
}

static void drain_gps(flgw_app_t *app, uint32_t now_ms)
{
    uint8_t byte;
    while (hal_uart_read(&byte)) {
        nmea_result_t r = nmea_feed(&app->nmea, byte);
        if ((r == NMEA_GGA || r == NMEA_RMC) && app->nmea.fix.valid) {
            app->fix_ms = now_ms;
        }
    }
    /* Latch staleness: a fix older than NMEA_STALE_MS stays invalid until the next valid
     * GGA/RMC. Checked every step, so the 32-bit age is never more than a step past the
     * limit here, and a silent GPS cannot come back as "fresh" when now - fix_ms wraps
     * after 2^32 ms (49.7 days). */
    if (app->nmea.fix.valid && (uint32_t)(now_ms - app->fix_ms) > NMEA_STALE_MS) {
        app->nmea.fix.valid = false;
    }
}

/* Fill the position part of a report from the latest fix (SPEC: zeroes without a fix). */
static void stamp_fix(const flgw_app_t *app, uint32_t now_ms, wire_report_t *r)
{
    const nmea_fix_t *fix = &app->nmea.fix;
    bool fresh = fix->valid && fix->have_position && (uint32_t)(now_ms - app->fix_ms) <= NMEA_STALE_MS;
    r->gps_fix_valid = fresh;
    r->lat_e7 = fresh ? fix->lat_e7 : 0;
    r->lon_e7 = fresh ? fix->lon_e7 : 0;
    r->alt_mm = (fresh && fix->have_alt) ? fix->alt_msl_mm : 0;
    r->gps_time_ms = fix->time_of_day_ms;
}

static void emit(flgw_app_t *app, const wire_report_t *r)
{
    uint8_t frame[WIRE_REPORT_FRAME_LEN];
    size_t len = 0;
    if (wire_encode_report(r, frame, sizeof(frame), &len) != WIRE_OK) {
        app->bad_packets++;
        return;
    }
    (void)hal_uart_write(frame, len);
    if (app->radio != RADIO_RX) {
        app->lora_skipped++;
        return;
    }
    app->last_status = sx1278_tx_start(frame, (uint8_t)len);
    if (app->last_status == SX_OK) {
        app->radio = RADIO_TX;
    } else {
        app->tx_errors++;
        app->last_status = sx1278_rx_start();
    }
}

static void on_packet(flgw_app_t *app, const sx_packet_t *pkt, uint32_t now_ms)
{
    wire_beacon_t b;
    if (wire_decode_beacon(pkt->data, pkt->len, &b) != WIRE_OK) {
        app->bad_packets++;
        return;
    }
    wire_report_t r;
    memset(&r, 0, sizeof(r));
    r.node_id = b.node_id;
    r.seq = b.seq;
    r.rssi_dbm = wire_rssi_dbm(pkt->pkt_rssi_value, pkt->pkt_snr_value);
    r.snr_q = (int8_t)pkt->pkt_snr_value;
    memcpy(r.mac, b.mac, WIRE_MAC_LEN);
    stamp_fix(app, now_ms, &r);
    app->heard = true;
    app->node_id = b.node_id;
    app->last_seq = b.seq;
    app->missed_in_row = 0u;
    app->deadline_ms = now_ms + (app->slot_ms * MISSED_FIRST_NUM) / MISSED_FIRST_DEN;
    app->reports++;
    emit(app, &r);
}

static void on_missed(flgw_app_t *app, uint32_t now_ms)
{
    wire_report_t r;
    memset(&r, 0, sizeof(r));
    app->missed_in_row++;
    r.node_id = app->node_id;
    r.seq = (uint16_t)(app->last_seq + app->missed_in_row);
    r.missed_beacon = true;
    stamp_fix(app, now_ms, &r);
    app->deadline_ms += app->slot_ms;
    if (due(now_ms, app->deadline_ms)) {
        app->deadline_ms = now_ms + app->slot_ms;
    }
    app->missed_reports++;
    emit(app, &r);
}

void flgw_app_step(flgw_app_t *app)
{
    uint32_t now = hal_millis();
    drain_gps(app, now);
    if (app->radio == RADIO_DOWN) {
        if (due(now, app->retry_ms)) {
            radio_up(app, now);
        }
        return;
    }
    if (app->radio == RADIO_TX) {
        sx_status_t st = sx1278_tx_poll();
        if (st == SX_BUSY) {
            return;
        }
        if (st != SX_OK) {
            app->tx_errors++;
            app->radio = RADIO_DOWN; /* re-initialise: the chip stopped answering */
            app->retry_ms = now;
            return;
        }
        app->last_status = sx1278_rx_start();
        app->radio = (app->last_status == SX_OK) ? RADIO_RX : RADIO_DOWN;
        return;
    }
    /* RADIO_RX: sx1278_rx_start ran to its end in this or an earlier step (a TX is RADIO_TX
     * until TxDone and the rx_start after it), so RegOpMode must read LoRa RX continuous;
     * anything else (a chip reset, a failed rx_start) re-initialises. */
    if (due(now, app->check_ms)) {
        app->check_ms = now + APP_RADIO_CHECK_MS;
        sx_status_t hc = sx1278_rx_check();
        if (hc != SX_OK) {
            app->radio_lost++;
            app->last_status = hc;
            app->radio = RADIO_DOWN; /* re-initialise now; no missed report while deaf */
            app->retry_ms = now;
            return;
        }
    }
    sx_packet_t pkt;
    sx_status_t st = sx1278_rx_poll(&pkt);
    if (st == SX_OK) {
        on_packet(app, &pkt, now);
        return;
    }
    if (st != SX_BUSY) {
        app->bad_packets++;
        app->last_status = st;
    }
    if (app->heard && due(now, app->deadline_ms)) {
        on_missed(app, now);
    }
}
