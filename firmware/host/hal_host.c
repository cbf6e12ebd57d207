/* hal_host.c - hal.h for host unit tests; see hal_host.h. */
#include "hal_host.h"

#include <string.h>

#include "hal.h"

host_board_t g_host;

static void on_tx(void *ctx, const uint8_t *data, uint8_t len, uint64_t start_us, uint64_t end_us)
{
    (void)ctx;
    if (g_host.n_tx < HOST_TX_MAX) {
        host_tx_t *t = &g_host.tx[g_host.n_tx++];
        memcpy(t->data, data, len);
        t->len = len;
        t->start_us = start_us;
        t->end_us = end_us;
    }
}

static void on_dio0(void *ctx, bool level)
{
    (void)ctx;
    if (level) {
        g_host.dio0_edges++;
    }
}

void host_reset(void)
{
    memset(&g_host, 0, sizeof(g_host));
    sxm_init(&g_host.chip, on_tx, on_dio0, NULL);
    g_host.reset_cause = HAL_RESET_POWER_ON;
}

void host_bus_clear(void)
{
    g_host.bus_len = 0;
}

static void bus_log(uint16_t v)
{
    if (g_host.bus_len < HOST_BUS_LOG_MAX) {
        g_host.bus_log[g_host.bus_len++] = v;
    }
}

void host_advance_us(uint64_t dt_us)
{
    g_host.now_us += dt_us;
    sxm_advance(&g_host.chip, g_host.now_us);
}

void host_uart_push(const uint8_t *data, size_t len)
{
    if (!g_host.uart_rx_on) {
        g_host.uart_rx_lost += len; /* receiver off: nothing latches the bytes */
        return;
    }
    /* drop what the firmware already read, so long tests never fill the queue */
    memmove(g_host.uart_rx, g_host.uart_rx + g_host.uart_rx_pos, g_host.uart_rx_len - g_host.uart_rx_pos);
    g_host.uart_rx_len -= g_host.uart_rx_pos;
    g_host.uart_rx_pos = 0;
    size_t room = HOST_UART_MAX - g_host.uart_rx_len;
    if (len > room) {
        len = room;
    }
    memcpy(g_host.uart_rx + g_host.uart_rx_len, data, len);
    g_host.uart_rx_len += len;
}

void host_uart_push_str(const char *s)
{
    host_uart_push((const uint8_t *)s, strlen(s));
}

void hal_init(void)
{
    g_host.uart_rx_on = false; /* as hal_avr.c: transmitter only */
    g_host.wdt_on = true;      /* as hal_avr.c: the watchdog runs from here on */
    g_host.last_feed_us = g_host.now_us;
}

void hal_watchdog_feed(void)
{
    uint64_t gap = g_host.now_us - g_host.last_feed_us;
    if (gap > g_host.max_feed_gap_us) {
        g_host.max_feed_gap_us = gap;
    }
    g_host.last_feed_us = g_host.now_us;
    g_host.wdt_feeds++;
    g_host.fed_since_sleep = true;
}

uint8_t hal_reset_cause(void)
{
    return g_host.reset_cause;
}

void hal_spi_select(void)
{
    bus_log(HOST_BUS_SELECT);
    sxm_spi_select(&g_host.chip, g_host.now_us);
}

void hal_spi_deselect(void)
{
    bus_log(HOST_BUS_DESELECT);
    sxm_spi_deselect(&g_host.chip);
}

uint8_t hal_spi_transfer(uint8_t mosi)
{
    bus_log(mosi);
    return sxm_spi_byte(&g_host.chip, mosi, g_host.now_us);
}

bool hal_dio0_take(void)
{
    bool seen = g_host.dio0_edges > 0u;
    g_host.dio0_edges = 0u;
    return seen;
}

uint32_t hal_millis(void)
{
    return (uint32_t)(g_host.now_us / 1000u);
}

size_t hal_uart_write(const uint8_t *data, size_t len)
{
    size_t room = HOST_UART_MAX - g_host.uart_tx_len;
    size_t n = (len < room) ? len : room;
    memcpy(g_host.uart_tx + g_host.uart_tx_len, data, n);
    g_host.uart_tx_len += n;
    return len;
}

void hal_uart_flush(void)
{
}

void hal_uart_rx_enable(bool on)
{
    g_host.uart_rx_on = on;
    g_host.uart_rx_pos = g_host.uart_rx_len; /* either switch discards unread bytes */
}

bool hal_uart_read(uint8_t *byte)
{
    if (g_host.uart_rx_pos >= g_host.uart_rx_len) {
        return false;
    }
    *byte = g_host.uart_rx[g_host.uart_rx_pos++];
    return true;
}

uint16_t hal_uart_rx_overruns(void)
{
    return 0u;
}

void hal_sleep(void)
{
    g_host.sleeps++;
    if (!g_host.fed_since_sleep) {
        g_host.sleeps_unfed++;
    }
    g_host.fed_since_sleep = false;
    if (g_host.dio0_edges > 0u || (g_host.uart_rx_on && g_host.uart_rx_pos < g_host.uart_rx_len)) {
        g_host.sleeps_refused++; /* as hal_avr.c: a latched edge or an unread byte */
    } else {
        host_advance_us(1000u);
    }
    if (g_host.on_sleep != NULL) {
        g_host.on_sleep();
    }
}
