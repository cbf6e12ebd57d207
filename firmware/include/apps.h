/*
 * apps.h - the three programs' state machines, separated from main() so host tests can
 * drive them against the fake board. Each *_step() does the work that is due now and
 * returns; main() calls it in a loop with hal_sleep() in between.
 *
 *   node - the person's beacon: one WIRE beacon per slot, radio and CPU asleep between.
 *   flgw - flying gateway: continuous RX; each beacon (or a missed slot) becomes a REPORT
 *          frame written on the USART TX (companion) and sent over LoRa (ground gateway).
 *          GPS NMEA arrives on the USART RX at the same baud rate: the ATmega328P has one
 *          USART, and each direction has exactly one peer, so no soft UART is needed.
 *          flgw_app_init switches the USART receiver on; it is the only program that does.
 *   glgw - ground gateway: continuous RX; each valid REPORT becomes a RELAYED_REPORT with
 *          the ground link's own RSSI/SNR, written on the USART TX (USB to the host).
 * Both gateways, while listening, read RegOpMode back every APP_RADIO_CHECK_MS
 * (sx1278_rx_check); a chip that is no longer in LoRa RX continuous (reset, brown-out, a
 * lost mode) is re-initialised at once, as after a TX timeout. The check runs only in the
 * app's RADIO_RX state, entered synchronously by a successful sx1278_rx_start, so a TX/RX
 * switch of the flgw can never be caught half-way.
 * The node and the glgw read no UART input, so their receiver stays off (hal.h): a stray
 * byte on RXD cannot keep them awake.
 */
#ifndef APPS_H
#define APPS_H

#include <stdbool.h>
#include <stdint.h>

#include "nmea.h"
#include "sx1278.h"
#include "wire.h"

#ifndef NODE_ID
#define NODE_ID 7u
#endif
#ifndef SLOT_MS
#define SLOT_MS 2000ul
#endif
#define NODE_WAKEUP_MS 2ul       /* radio leaves SLEEP this long before a beacon (oscillator start) */
#define NMEA_STALE_MS 5000ul     /* a fix older than this is reported as no fix */
#define APP_RETRY_MS 1000ul      /* radio init retry period */
#define APP_RADIO_CHECK_MS 1000ul /* gateways in RX: RegOpMode read back this often (sx1278_rx_check) */

typedef enum { RADIO_DOWN = 0, RADIO_IDLE, RADIO_TX, RADIO_RX } radio_state_t;

typedef struct {
    uint8_t node_id;
    uint16_t seq;            /* sequence of the next beacon */
    uint32_t slot_ms;
    uint32_t next_tx_ms;     /* when the next beacon starts */
    uint32_t retry_ms;
    radio_state_t radio;
    bool awake;              /* radio in standby, waiting for next_tx_ms */
    uint32_t beacons_sent;
    uint32_t tx_errors;
    sx_status_t last_status;
} node_app_t;

void node_app_init(node_app_t *app, uint8_t node_id, uint32_t slot_ms);
void node_app_step(node_app_t *app);

typedef struct {
    nmea_parser_t nmea;
    uint32_t fix_ms;          /* hal_millis() of the last valid GGA/RMC */
    uint32_t slot_ms;
    uint32_t retry_ms;
    radio_state_t radio;
    bool heard;               /* a beacon has been received since boot */
    uint8_t node_id;
    uint16_t last_seq;
    uint16_t missed_in_row;
    uint32_t deadline_ms;     /* next missed-beacon report */
    uint32_t check_ms;        /* next radio health check while in RX */
    uint32_t reports;
    uint32_t missed_reports;
    uint32_t bad_packets;     /* CRC error, no CRC, wrong length, bad beacon check */
    uint32_t lora_skipped;    /* report not sent over LoRa: radio busy */
    uint32_t tx_errors;
    uint32_t radio_lost;      /* health checks in RX that found the chip out of LoRa RX (re-initialised) */
    sx_status_t last_status;
} flgw_app_t;

void flgw_app_init(flgw_app_t *app, uint32_t slot_ms);
void flgw_app_step(flgw_app_t *app);

typedef struct {
    uint32_t retry_ms;
    uint32_t check_ms;        /* next radio health check while in RX */
    radio_state_t radio;
    uint32_t relayed;
    uint32_t bad_packets;
    uint32_t radio_lost;      /* health checks in RX that found the chip out of LoRa RX (re-initialised) */
    sx_status_t last_status;
} glgw_app_t;

void glgw_app_init(glgw_app_t *app);
void glgw_app_step(glgw_app_t *app);

#endif /* APPS_H */
