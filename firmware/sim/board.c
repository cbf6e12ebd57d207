/* board.c - an ATmega328P under simavr with an emulated SX1278; see board.h. */
#include "board.h"

#include <stdio.h>
#include <string.h>

#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_spi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"

#define CYCLES_PER_US (BOARD_F_CPU / 1000000ull)
#define NSS_PORT 'B'
#define NSS_PIN 2
#define DIO0_PORT 'D'
#define DIO0_PIN 2
#define SPI_INSTANCE 0 /* the 328P's SPI is registered under the integer 0, not '0' */
#define UART_INSTANCE '0'
/* ATmega328P data-space addresses (datasheet register summary): MCUSR (I/O 0x34) and WDTCSR. */
#define MCUSR_ADDR 0x54u
#define MCUSR_WDRF 0x08u
#define WDTCSR_ADDR 0x60u

uint64_t board_now_us(const board_t *b)
{
    return b->avr->cycle / CYCLES_PER_US;
}

/* The firmware shifted a byte out on MOSI: answer MISO at once, as a slave on the bus does.
 * (simavr 1.6 as packaged by Debian raises SPIF about 100 us after the SPDR write, whatever
 * the SPI clock: a transfer costs ~1600 cycles instead of 16, which adds a few ms per packet.) */
static void on_spi_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    board_t *b = param;
    uint8_t miso = sxm_spi_byte(&b->chip, (uint8_t)value, board_now_us(b));
    avr_raise_irq(b->spi_in, miso);
}

static avr_cycle_count_t on_tx_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    board_t *b = param;
    b->tx_timer_armed = false;
    sxm_advance(&b->chip, board_now_us(b));
    return 0;
}

/* A TX started (or restarted): have simavr call us back exactly at its end, so TxDone
 * and DIO0 rise on time even while the firmware sleeps. */
static void arm_tx_timer(board_t *b)
{
    if (!b->chip.tx_active || (b->tx_timer_armed && b->tx_timer_end_us == b->chip.tx_end_us)) {
        return;
    }
    if (b->tx_timer_armed) {
        avr_cycle_timer_cancel(b->avr, on_tx_timer, b);
    }
    uint64_t end_cycle = b->chip.tx_end_us * CYCLES_PER_US;
    avr_cycle_count_t when = (end_cycle > b->avr->cycle) ? (avr_cycle_count_t)(end_cycle - b->avr->cycle) : 1u;
    avr_cycle_timer_register(b->avr, when, on_tx_timer, b);
    b->tx_timer_armed = true;
    b->tx_timer_end_us = b->chip.tx_end_us;
}

static void on_nss(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    board_t *b = param;
    if (value == 0u) {
        sxm_spi_select(&b->chip, board_now_us(b));
    } else {
        sxm_spi_deselect(&b->chip);
        arm_tx_timer(b);
    }
}

static void on_dio0(void *ctx, bool level)
{
    board_t *b = ctx;
    avr_raise_irq(b->dio0_pin, level ? 1u : 0u);
}

static void on_chip_tx(void *ctx, const uint8_t *data, uint8_t len, uint64_t start_us, uint64_t end_us)
{
    board_t *b = ctx;
    if (b->on_tx != NULL) {
        b->on_tx(b->ctx, b, data, len, start_us, end_us);
    }
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    board_t *b = param;
    if (b->out_len == 0u) {
        b->out_t_us = board_now_us(b);
    }
    if (b->out_len < BOARD_OUT_MAX) {
        b->out[b->out_len++] = (uint8_t)value;
    }
}

static void on_uart_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    board_t *b = param;
    b->uart_xon = true;
    board_pump_uart(b);
}

static void on_uart_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    board_t *b = param;
    b->uart_xon = false;
}

/* Sleep costs no wall time: simavr already advanced the cycle counter to the next timer. */
static void on_sleep(struct avr_t *avr, avr_cycle_count_t how_long)
{
    board_t *b = avr->custom.data;
    b->sleep_cycles += how_long;
}

void board_pump_uart(board_t *b)
{
    while (b->uart_xon && b->uart_q_len > 0u) {
        uint8_t byte = b->uart_q[b->uart_q_head];
        b->uart_q_head = (b->uart_q_head + 1u) % BOARD_UART_QUEUE;
        b->uart_q_len--;
        avr_raise_irq(b->uart_in, byte);
    }
}

size_t board_uart_queue(board_t *b, const uint8_t *data, size_t len)
{
    size_t n = 0;
    for (; n < len && b->uart_q_len < BOARD_UART_QUEUE; n++) {
        b->uart_q[(b->uart_q_head + b->uart_q_len) % BOARD_UART_QUEUE] = data[n];
        b->uart_q_len++;
    }
    b->uart_q_dropped += (uint32_t)(len - n);
    board_pump_uart(b);
    return n;
}

int board_init(board_t *b, const char *name, const char *elf_path, board_tx_cb on_tx, void *ctx)
{
    elf_firmware_t fw;
    memset(b, 0, sizeof(*b));
    memset(&fw, 0, sizeof(fw));
    snprintf(b->name, sizeof(b->name), "%s", name);
    b->on_tx = on_tx;
    b->ctx = ctx;
    if (elf_read_firmware(elf_path, &fw) != 0) {
        fprintf(stderr, "lorasim: %s: cannot read ELF %s\n", name, elf_path);
        return -1;
    }
    b->avr = avr_make_mcu_by_name("atmega328p");
    if (b->avr == NULL) {
        fprintf(stderr, "lorasim: %s: simavr has no atmega328p core\n", name);
        return -1;
    }
    avr_init(b->avr);
    fw.frequency = (uint32_t)BOARD_F_CPU;
    avr_load_firmware(b->avr, &fw);
    b->avr->frequency = (uint32_t)BOARD_F_CPU;
    b->avr->custom.data = b;
    b->avr->sleep = on_sleep;
    b->avr->log = 0;

    sxm_init(&b->chip, on_chip_tx, on_dio0, b);

    b->spi_in = avr_io_getirq(b->avr, AVR_IOCTL_SPI_GETIRQ(SPI_INSTANCE), SPI_IRQ_INPUT);
    avr_irq_t *spi_out = avr_io_getirq(b->avr, AVR_IOCTL_SPI_GETIRQ(SPI_INSTANCE), SPI_IRQ_OUTPUT);
    avr_irq_t *nss = avr_io_getirq(b->avr, AVR_IOCTL_IOPORT_GETIRQ(NSS_PORT), NSS_PIN);
    b->dio0_pin = avr_io_getirq(b->avr, AVR_IOCTL_IOPORT_GETIRQ(DIO0_PORT), DIO0_PIN);
    b->uart_in = avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ(UART_INSTANCE), UART_IRQ_INPUT);
    avr_irq_t *uart_out = avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ(UART_INSTANCE), UART_IRQ_OUTPUT);
    avr_irq_t *xon = avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ(UART_INSTANCE), UART_IRQ_OUT_XON);
    avr_irq_t *xoff = avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ(UART_INSTANCE), UART_IRQ_OUT_XOFF);
    if (b->spi_in == NULL || spi_out == NULL || nss == NULL || b->dio0_pin == NULL || b->uart_in == NULL ||
        uart_out == NULL || xon == NULL || xoff == NULL) {
        fprintf(stderr, "lorasim: %s: a simavr IRQ is missing\n", name);
        return -1;
    }
    avr_irq_register_notify(spi_out, on_spi_out, b);
    avr_irq_register_notify(nss, on_nss, b);
    avr_irq_register_notify(uart_out, on_uart_out, b);
    avr_irq_register_notify(xon, on_uart_xon, b);
    avr_irq_register_notify(xoff, on_uart_xoff, b);

    /* No repeated level-triggered INT0 while DIO0 idles low; the firmware uses rising edges. */
    avr_extint_set_strict_lvl_trig(b->avr, 0, 0);
    /* Bytes go out over our line protocol, not simavr's console, and polling must not usleep. */
    uint32_t flags = 0;
    avr_ioctl(b->avr, AVR_IOCTL_UART_GET_FLAGS(UART_INSTANCE), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
    avr_ioctl(b->avr, AVR_IOCTL_UART_SET_FLAGS(UART_INSTANCE), &flags);
    b->uart_xon = true;
    return 0;
}

static avr_cycle_count_t stop_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    return 0;
}

uint8_t board_wdtcsr(const board_t *b)
{
    return b->avr->data[WDTCSR_ADDR];
}

void board_run_until(board_t *b, uint64_t t_us)
{
    avr_cycle_count_t target = (avr_cycle_count_t)(t_us * CYCLES_PER_US);
    if (b->crashed || b->avr->cycle >= target) {
        return;
    }
    /* A timer at the target bounds how far one sleep may jump. */
    avr_cycle_timer_register(b->avr, target - b->avr->cycle, stop_timer, b);
    board_pump_uart(b);
    bool at_reset = (b->avr->pc == 0u);
    while (b->avr->cycle < target) {
        int state = avr_run(b->avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "lorasim: %s: core stopped (state %d) at pc 0x%04x\n", b->name, state,
                    (unsigned)b->avr->pc);
            b->crashed = true;
            break;
        }
        bool now_reset = (b->avr->pc == 0u);
        if (now_reset && !at_reset) {
            b->resets++;
            /* simavr's watchdog has just reset the core (avr_reset) and set WDRF; nothing has
             * run since, so the firmware has not read and cleared MCUSR yet. A jump to 0 leaves
             * MCUSR as the firmware left it (cleared at boot). */
            if ((b->avr->data[MCUSR_ADDR] & MCUSR_WDRF) != 0u) {
                b->wdt_resets++;
            }
            /* avr_reset dropped every cycle timer, ours too (the clock itself runs on). The SX1278
             * is a chip of its own: the MCU's reset leaves it as it was, mid-TX included. */
            avr_cycle_timer_register(b->avr, target - b->avr->cycle, stop_timer, b);
            b->tx_timer_armed = false;
            arm_tx_timer(b);
        }
        at_reset = now_reset;
    }
    avr_cycle_timer_cancel(b->avr, stop_timer, b);
}
