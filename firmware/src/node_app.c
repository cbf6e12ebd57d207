/* node_app.c - the beacon node's state machine; see apps.h. */
#include <string.h>

#include "apps.h"
#include "hal.h"
#include "sx1278_regs.h"

static bool due(uint32_t now_ms, uint32_t at_ms)
{
    return (int32_t)(now_ms - at_ms) >= 0;
}

void node_app_init(node_app_t *app, uint8_t node_id, uint32_t slot_ms)
{
    memset(app, 0, sizeof(*app));
    app->node_id = node_id;
    app->slot_ms = slot_ms;
    app->radio = RADIO_DOWN;
    app->retry_ms = hal_millis();
}

static void radio_up(node_app_t *app, uint32_t now_ms)
{
    sx_config_t cfg;
    sx1278_default_config(&cfg);
    app->last_status = sx1278_init(&cfg);
    if (app->last_status != SX_OK) {
        app->retry_ms = now_ms + APP_RETRY_MS;
        return;
    }
    app->last_status = sx1278_set_mode(SX_MODE_SLEEP);
    app->radio = RADIO_IDLE;
    app->awake = false;
    app->next_tx_ms = now_ms + NODE_WAKEUP_MS;
}

void node_app_step(node_app_t *app)
{
    uint32_t now = hal_millis();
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
            /* TxDone never came: re-initialise (and re-check RegVersion) before the next beacon. */
            app->tx_errors++;
            app->last_status = st;
            app->radio = RADIO_DOWN;
            app->retry_ms = now;
            return;
        }
        app->beacons_sent++;
        app->last_status = sx1278_set_mode(SX_MODE_SLEEP);
        app->radio = RADIO_IDLE;
        app->awake = false;
        return;
    }
    if (!app->awake && due(now + NODE_WAKEUP_MS, app->next_tx_ms)) {
        app->last_status = sx1278_set_mode(SX_MODE_STDBY);
        app->awake = true;
        return;
    }
    if (app->awake && due(now, app->next_tx_ms)) {
        uint8_t pkt[WIRE_BEACON_LEN];
        wire_beacon_t b = {.node_id = app->node_id, .seq = app->seq, .mac = {0u, 0u, 0u, 0u}};
        (void)wire_encode_beacon(&b, pkt);
        app->seq++;
        app->next_tx_ms += app->slot_ms;
        if (due(now, app->next_tx_ms)) {
            app->next_tx_ms = now + app->slot_ms; /* fell behind a whole slot: restart the grid */
        }
        app->last_status = sx1278_tx_start(pkt, WIRE_BEACON_LEN);
        if (app->last_status == SX_OK) {
            app->radio = RADIO_TX;
        } else {
            app->tx_errors++;
            app->awake = false;
        }
    }
}
