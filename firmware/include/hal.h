/*
 * hal.h - the board seam between the firmware logic and the hardware.
 *
 * Two implementations are linked in, never both: hal_avr.c (ATmega328P at F_CPU,
 * SX1278 on SPI with NSS on PB2 and DIO0 on PD2/INT0, one USART at 9600 8N1) and
 * host/hal_host.c (a fake board for gcc unit tests that logs every SPI byte and
 * plays an SX1278 register file). The driver and the three programs only call these.
 *
 * Progress is designed in (no unbounded waits on the radio, the UART queue or the NMEA
 * stream), and the AVR's hardware watchdog backs it up against what design cannot rule
 * out (a stuck bus wait, a stack or program counter corrupted by ESD or a brown-out the
 * BOD missed, a software fault): hal_init starts it
 * with a ~1 s timeout (WDTO_1S; why 1 s: firmware/README.md, "Watchdog") and each
 * program's main loop calls hal_watchdog_feed() once per iteration, there and nowhere
 * else (never from an interrupt, which keeps running while the loop is stuck). A loop
 * that stops iterating for ~1 s resets the MCU; the program then boots as from power-on
 * (hal_reset_cause() says why). The simavr tests check both sides: the shipped images
 * never reset, a test image that hangs is reset and comes back.
 */
#ifndef HAL_H
#define HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Board bring-up: tick timer (1 ms), SPI master, INT0 on DIO0 rising edge, USART transmitter,
 * watchdog (~1 s, reset on expiry), sei. The USART receiver stays off (see hal_uart_rx_enable).
 * From here on the caller must call hal_watchdog_feed() at least every ~1 s. */
void hal_init(void);

/* Restart the watchdog's timeout (the WDR instruction). Called once per main-loop iteration. */
void hal_watchdog_feed(void);

/* Why the MCU last reset: the reset flags (MCUSR) as they were at boot, saved and cleared
 * before the C runtime ran (a set WDRF keeps the watchdog on, at 16 ms). Any OR of the bits
 * below (simavr 1.6 gives PORF at power-on, WDRF after a watchdog reset); 0 when no flag was
 * set: a jump to the reset vector, or a bootloader that read and cleared MCUSR first. The
 * wire protocol has no field for it (SPEC.md stays as it is): it is for a debugger, the
 * test images (which print it at boot), or a later protocol version. */
#define HAL_RESET_POWER_ON 0x01u  /* PORF */
#define HAL_RESET_EXTERNAL 0x02u  /* EXTRF: the RESET pin */
#define HAL_RESET_BROWN_OUT 0x04u /* BORF */
#define HAL_RESET_WATCHDOG 0x08u  /* WDRF: the main loop stopped feeding */
uint8_t hal_reset_cause(void);

/* SPI: one transaction is select, N transfers, deselect. NSS is active low. */
void hal_spi_select(void);
void hal_spi_deselect(void);
uint8_t hal_spi_transfer(uint8_t mosi);

/* DIO0: true once per rising edge seen since the last call (latched by the INT0 ISR). */
bool hal_dio0_take(void);

/* Milliseconds since hal_init; wraps after 49.7 days (compare with subtraction). */
uint32_t hal_millis(void);

/* UART transmit queue: copies all bytes, sleeping while the queue is full.
 * Returns the number of bytes queued (== len). */
size_t hal_uart_write(const uint8_t *data, size_t len);
/* Sleep until every queued byte has left the shift register. */
void hal_uart_flush(void);
/* UART receiver, off after hal_init. Only a program that reads the UART switches it on (the
 * flgw: GPS NMEA). Off, RXD is a plain input with its pull-up: a byte on the line (noise, a
 * debug adapter, the USB host) neither wakes the CPU nor stays in the receive ring, where it
 * would keep hal_sleep from ever sleeping. Either switch discards bytes not read yet. */
void hal_uart_rx_enable(bool on);
/* UART receive: non-blocking; false when no byte is waiting (always, with the receiver off). */
bool hal_uart_read(uint8_t *byte);
/* Bytes dropped because the receive ring was full (never reset). */
uint16_t hal_uart_rx_overruns(void);

/* Sleep (CPU idle) until the next interrupt: the 1 ms tick, DIO0 or a UART byte.
 * Returns at once when a DIO0 edge is already latched or, with the receiver on, a received
 * byte is waiting: a program that switches the receiver on must drain it with hal_uart_read. */
void hal_sleep(void);

#endif /* HAL_H */
