/* glgw_app.c - the ground gateway's state machine; see apps.h. */
#include <string.h>

#include "apps.h"
#include "hal.h"

static bool due(uint32_t now_ms, uint32_t at_ms)
{
    return (int32_t)(now_ms - at_ms) >= 0;
}

void glgw_app_init(glgw_app_t *app)
{
    memset(app, 0, sizeof(*app));
    app->radio = RADIO_DOWN;
    app->retry_ms = hal_millis();
}

static void on_packet(glgw_app_t *app, const sx_packet_t *pkt)
{
    wire_frame_t f;
    if (wire_decode_frame(pkt->data, pkt->len, &f) != WIRE_OK || f.type != WIRE_TYPE_REPORT) {
        app->bad_packets++;
        return;
    }
    uint8_t out[WIRE_RELAYED_FRAME_LEN];
    size_t len = 0;
    if (wire_encode_relayed(&f.report, wire_rssi_dbm(pkt->pkt_rssi_value, pkt->pkt_snr_value),
                            (int8_t)pkt->pkt_snr_value, out, sizeof(out), &len) != WIRE_OK) {
        app->bad_packets++;
        return;
    }
    (void)hal_uart_write(out, len);
    app->relayed++;
}

void glgw_app_step(glgw_app_t *app)
{
    uint32_t now = hal_millis();
    if (app->radio == RADIO_DOWN) {
        if (!due(now, app->retry_ms)) {
            return;
        }
        sx_config_t cfg;
        sx1278_default_config(&cfg);
        app->last_status = sx1278_init(&cfg);
        if (app->last_status == SX_OK) {
            app->last_status = sx1278_rx_start();
        }
        if (app->last_status != SX_OK) {
            app->retry_ms = now + APP_RETRY_MS;
            return;
        }
        app->radio = RADIO_RX;
        app->check_ms = now + APP_RADIO_CHECK_MS;
        return;
    }
    if (due(now, app->check_ms)) {
        /* Without this a reset chip (FSK standby) would never raise DIO0 again: deaf for ever. */
        app->check_ms = now + APP_RADIO_CHECK_MS;
        sx_status_t hc = sx1278_rx_check();
        if (hc != SX_OK) {
            app->radio_lost++;
            app->last_status = hc;
            app->radio = RADIO_DOWN;
            app->retry_ms = now; /* re-initialise now, then every APP_RETRY_MS */
            return;
        }
    }
    sx_packet_t pkt;
    sx_status_t st = sx1278_rx_poll(&pkt);
    if (st == SX_OK) {
        on_packet(app, &pkt);
    } else if (st != SX_BUSY) {
        app->bad_packets++;
        app->last_status = st;
    }
}
