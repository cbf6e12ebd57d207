/*
 * board.h - one ATmega328P under simavr wired to an emulated SX1278 (sx1278_model) and a
 * byte-queue UART, the way the real boards are wired: NSS on PB2, SPI0, DIO0 on PD2/INT0,
 * USART0. Time is the board's cycle counter at F_CPU (16 MHz); boards are only ever run
 * forward to a target time, never paced by the wall clock.
 */
#ifndef SIM_BOARD_H
#define SIM_BOARD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "sx1278_model.h"

#define BOARD_F_CPU 16000000ull
#define BOARD_UART_QUEUE 8192u
#define BOARD_OUT_MAX 8192u

struct avr_t;
struct avr_irq_t;
typedef struct board board_t;

/* A packet left this board's antenna. */
typedef void (*board_tx_cb)(void *ctx, board_t *b, const uint8_t *data, uint8_t len, uint64_t start_us,
                            uint64_t end_us);

struct board {
    char name[16];
    struct avr_t *avr;
    sxm_t chip;
    struct avr_irq_t *spi_in;
    struct avr_irq_t *dio0_pin;
    struct avr_irq_t *uart_in;
    bool uart_xon;
    uint8_t uart_q[BOARD_UART_QUEUE]; /* bytes waiting to enter the USART RX */
    size_t uart_q_head;
    size_t uart_q_len;
    uint32_t uart_q_dropped;
    uint8_t out[BOARD_OUT_MAX];       /* bytes the firmware sent on USART TX, not yet reported */
    size_t out_len;
    uint64_t out_t_us;                /* time of the first byte in out */
    uint64_t sleep_cycles;            /* cycles spent in SLEEP */
    uint32_t resets;                  /* times the PC came back to the reset vector */
    uint32_t wdt_resets;              /* of those, resets by the watchdog (WDRF set) */
    bool crashed;
    bool tx_timer_armed;              /* a cycle timer will complete the chip's TX */
    uint64_t tx_timer_end_us;
    board_tx_cb on_tx;
    void *ctx;
};

/* Load elf_path into a fresh ATmega328P; returns 0 or -1 with a message on stderr. */
int board_init(board_t *b, const char *name, const char *elf_path, board_tx_cb on_tx, void *ctx);
uint64_t board_now_us(const board_t *b);
/* Run the core until its clock reaches t_us (sleep is skipped, not waited for). */
void board_run_until(board_t *b, uint64_t t_us);
/* Queue bytes for the USART RX; they enter at the baud rate as the firmware reads them. */
size_t board_uart_queue(board_t *b, const uint8_t *data, size_t len);
void board_pump_uart(board_t *b);
/* The firmware's WDTCSR (watchdog control: WDE 0x08, WDIE 0x40, prescaler WDP3 0x20, WDP2..0). */
uint8_t board_wdtcsr(const board_t *b);

#endif /* SIM_BOARD_H */
