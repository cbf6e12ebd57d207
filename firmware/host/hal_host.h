/*
 * hal_host.h - the fake board behind hal.h for gcc unit tests.
 *
 * SPI traffic goes to an sxm_t chip model and is logged byte by byte (with select and
 * deselect markers) so tests can assert the exact bus sequence. Time only moves when
 * the test says so, or by 1 ms per hal_sleep() call that sleeps. The UART is two byte
 * queues. Like hal_avr.c, the receiver starts off (host_reset = after hal_init): bytes
 * pushed while it is off are lost, and while it is on hal_sleep() returns at once, without
 * time passing, as long as a pushed byte has not been read. The watchdog is a set of
 * counters: hal_init starts it, hal_watchdog_feed counts, hal_sleep counts the sleeps not
 * preceded by a feed; hal_reset_cause returns reset_cause (HAL_RESET_POWER_ON after
 * host_reset). on_sleep, when set, runs at the end of each hal_sleep(): the host tests use
 * it to play a scenario into the real main() and to leave its endless loop (longjmp).
 */
#ifndef HAL_HOST_H
#define HAL_HOST_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "sx1278_model.h"

#define HOST_BUS_SELECT 0x100u   /* log marker: NSS went low */
#define HOST_BUS_DESELECT 0x200u /* log marker: NSS went high */
#define HOST_BUS_LOG_MAX 8192u
#define HOST_UART_MAX 4096u
#define HOST_TX_MAX 32u

typedef struct {
    uint8_t data[SXM_MAX_PACKET];
    uint8_t len;
    uint64_t start_us;
    uint64_t end_us;
} host_tx_t;

typedef struct {
    sxm_t chip;
    uint16_t bus_log[HOST_BUS_LOG_MAX]; /* MOSI bytes and markers */
    size_t bus_len;
    uint64_t now_us;
    unsigned dio0_edges;                /* latched rising edges not yet taken */
    uint8_t uart_rx[HOST_UART_MAX];
    size_t uart_rx_len;
    size_t uart_rx_pos;
    bool uart_rx_on;                    /* hal_uart_rx_enable() state */
    size_t uart_rx_lost;                /* bytes pushed while the receiver was off */
    uint8_t uart_tx[HOST_UART_MAX];
    size_t uart_tx_len;
    host_tx_t tx[HOST_TX_MAX];          /* packets the chip model transmitted */
    size_t n_tx;
    unsigned sleeps;
    unsigned sleeps_refused;            /* hal_sleep() calls that returned at once */
    bool wdt_on;                        /* hal_init started the watchdog */
    unsigned wdt_feeds;                 /* hal_watchdog_feed() calls */
    unsigned sleeps_unfed;              /* hal_sleep() calls with no feed since the previous sleep */
    bool fed_since_sleep;
    uint64_t last_feed_us;              /* time of the last feed (of hal_init before the first) */
    uint64_t max_feed_gap_us;           /* longest time between two feeds */
    uint8_t reset_cause;                /* what hal_reset_cause() returns */
    void (*on_sleep)(void);             /* test hook, see above */
} host_board_t;

extern host_board_t g_host;

/* Fresh board: chip at reset values, empty logs, time 0. */
void host_reset(void);
void host_bus_clear(void);
void host_advance_us(uint64_t dt_us);
void host_uart_push(const uint8_t *data, size_t len);
void host_uart_push_str(const char *s);

#endif /* HAL_HOST_H */
