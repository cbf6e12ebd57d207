/*
 * hal_avr.c - hal.h on the ATmega328P.
 *
 * Pins: SX1278 NSS on PB2 (also the SPI SS pin, so it must be an output for master
 * mode), MOSI PB3, MISO PB4, SCK PB5, DIO0 on PD2/INT0 (rising edge). USART0 at
 * UART_BAUD 8N1 with U2X; RX and TX are interrupt driven through small rings. The
 * receiver is on only where hal_uart_rx_enable(true) asked for it (the flgw's GPS);
 * elsewhere RXD (PD0) is an input with its pull-up, as the datasheet advises for an
 * unused pin (a floating input draws current while the CPU idles).
 * Timer0 in CTC mode gives the 1 ms tick. Sleep is IDLE so the tick, SPI and USART
 * keep running (POWER_SAVE would stop a synchronously clocked timer).
 * Watchdog: boot_reset_cause() in .init3 saves and clears MCUSR and switches the watchdog
 * off before the C runtime starts (after a watchdog reset it stays on at its shortest
 * timeout, 16 ms); hal_init switches it on at WDTO_1S in reset mode (no interrupt).
 *
 * Test-only switches (build/avr-test images, `make test-images`; never in `all`):
 *   FW_TEST_HANG_AFTER_MS=N  hal_watchdog_feed() never returns once hal_millis() >= N (the
 *                            main loop stops; interrupts keep running), and hal_init writes
 *                            'R' and hal_reset_cause() on the USART at each boot;
 *   FW_TEST_NO_WATCHDOG      with the above: hal_init leaves the watchdog off (the control
 *                            that shows the recovery is the watchdog's).
 */
#include "hal.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#if defined(FW_TEST_NO_WATCHDOG) && !defined(FW_TEST_HANG_AFTER_MS)
#error "FW_TEST_NO_WATCHDOG is only for the hang test image (FW_TEST_HANG_AFTER_MS)"
#endif

_Static_assert(HAL_RESET_POWER_ON == (1u << PORF) && HAL_RESET_EXTERNAL == (1u << EXTRF) &&
                   HAL_RESET_BROWN_OUT == (1u << BORF) && HAL_RESET_WATCHDOG == (1u << WDRF),
               "hal.h's reset-cause bits are MCUSR's");

#ifndef F_CPU
#error "F_CPU must be defined by the Makefile"
#endif
#ifndef UART_BAUD
#define UART_BAUD 9600ul
#endif

#define TICK_PRESCALER 64ul
#define TICK_HZ 1000ul
#define TICK_OCR ((F_CPU / TICK_PRESCALER / TICK_HZ) - 1ul)
#define UBRR_U2X ((F_CPU / (8ul * UART_BAUD)) - 1ul)

#define RX_RING 64u /* power of two */
#define TX_RING 64u /* power of two */

static volatile uint32_t g_millis;
static volatile bool g_dio0;
static volatile uint8_t g_rx_buf[RX_RING];
static volatile uint8_t g_rx_head;
static volatile uint8_t g_rx_tail;
static volatile uint16_t g_rx_overruns;
static volatile uint8_t g_tx_buf[TX_RING];
static volatile uint8_t g_tx_head;
static volatile uint8_t g_tx_tail;
/* MCUSR at boot. In .noinit: .init4 clears .bss after boot_reset_cause() has written it. */
static uint8_t g_reset_cause __attribute__((section(".noinit")));

/* Runs from .init3, straight after .init2 has set the stack pointer and __zero_reg__, before
 * .data is copied and .bss cleared (.init4) and before main(): the earliest C can run. WDRF
 * must be cleared before WDE can be, and the 16 ms watchdog a watchdog reset leaves on must
 * not run through the C runtime's start-up. naked: no prologue, no ret (it falls through
 * into .init4); used: nothing calls it, the linker script's KEEP(*(.init3)) places it. */
void boot_reset_cause(void) __attribute__((naked, used, section(".init3")));
void boot_reset_cause(void)
{
    g_reset_cause = MCUSR;
    MCUSR = 0u;
    wdt_disable();
}

ISR(TIMER0_COMPA_vect)
{
    g_millis++;
}

ISR(INT0_vect)
{
    g_dio0 = true;
}

ISR(USART_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t byte = UDR0;
    uint8_t next = (uint8_t)((g_rx_head + 1u) & (RX_RING - 1u));
    if ((status & ((1u << FE0) | (1u << DOR0))) != 0u || next == g_rx_tail) {
        g_rx_overruns++;
        return;
    }
    g_rx_buf[g_rx_head] = byte;
    g_rx_head = next;
}

ISR(USART_UDRE_vect)
{
    if (g_tx_tail == g_tx_head) {
        UCSR0B &= (uint8_t)~(1u << UDRIE0);
        return;
    }
    UDR0 = g_tx_buf[g_tx_tail];
    g_tx_tail = (uint8_t)((g_tx_tail + 1u) & (TX_RING - 1u));
}

void hal_init(void)
{
    cli();
    /* Timer0: CTC, prescaler 64, compare A every 1 ms. */
    TCCR0A = (uint8_t)(1u << WGM01);
    OCR0A = (uint8_t)TICK_OCR;
    TIMSK0 = (uint8_t)(1u << OCIE0A);
    TCCR0B = (uint8_t)((1u << CS01) | (1u << CS00));

    /* SPI master, mode 0, F_CPU/2 = 8 MHz (SX1278 allows 10 MHz). NSS idles high. */
    PORTB |= (uint8_t)(1u << PB2);
    DDRB |= (uint8_t)((1u << PB2) | (1u << PB3) | (1u << PB5));
    DDRB &= (uint8_t)~(1u << PB4);
    SPCR = (uint8_t)((1u << SPE) | (1u << MSTR));
    SPSR = (uint8_t)(1u << SPI2X);

    /* DIO0 on INT0: input, rising edge. Configure the sense before unmasking and clear
     * a flag latched while the pin was floating. */
    DDRD &= (uint8_t)~(1u << PD2);
    EICRA = (uint8_t)((1u << ISC01) | (1u << ISC00));
    EIFR = (uint8_t)(1u << INTF0);
    EIMSK = (uint8_t)(1u << INT0);

    /* USART0: U2X first (the baud divisor is latched on the UBRR0L write). */
    UCSR0A = (uint8_t)(1u << U2X0);
    UBRR0H = (uint8_t)(UBRR_U2X >> 8);
    UBRR0L = (uint8_t)UBRR_U2X;
    UCSR0C = (uint8_t)((1u << UCSZ01) | (1u << UCSZ00));
    UCSR0B = (uint8_t)(1u << TXEN0);
    /* Receiver off (hal_uart_rx_enable): RXD an input, pulled up. */
    DDRD &= (uint8_t)~(1u << PD0);
    PORTD |= (uint8_t)(1u << PD0);

    set_sleep_mode(SLEEP_MODE_IDLE);
#ifndef FW_TEST_NO_WATCHDOG
    /* Reset mode, ~1 s (the 128 kHz watchdog oscillator, 2^17 cycles): README "Watchdog". */
    wdt_enable(WDTO_1S);
#endif
    sei();
#ifdef FW_TEST_HANG_AFTER_MS
    const uint8_t boot_marker[2] = {(uint8_t)'R', hal_reset_cause()};
    (void)hal_uart_write(boot_marker, sizeof(boot_marker));
#endif
}

void hal_watchdog_feed(void)
{
#ifdef FW_TEST_HANG_AFTER_MS
    while (hal_millis() >= (uint32_t)(FW_TEST_HANG_AFTER_MS)) {
        /* the main loop is stuck here; the tick and the USART interrupts run on */
    }
#endif
    wdt_reset();
}

uint8_t hal_reset_cause(void)
{
    return (uint8_t)(g_reset_cause & (HAL_RESET_POWER_ON | HAL_RESET_EXTERNAL | HAL_RESET_BROWN_OUT |
                                      HAL_RESET_WATCHDOG));
}

void hal_spi_select(void)
{
    PORTB &= (uint8_t)~(1u << PB2);
}

void hal_spi_deselect(void)
{
    PORTB |= (uint8_t)(1u << PB2);
}

uint8_t hal_spi_transfer(uint8_t mosi)
{
    SPDR = mosi;
    while ((SPSR & (1u << SPIF)) == 0u) {
    }
    return SPDR;
}

bool hal_dio0_take(void)
{
    bool seen;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        seen = g_dio0;
        g_dio0 = false;
    }
    return seen;
}

uint32_t hal_millis(void)
{
    uint32_t ms;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        ms = g_millis;
    }
    return ms;
}

size_t hal_uart_write(const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        uint8_t next = (uint8_t)((g_tx_head + 1u) & (TX_RING - 1u));
        while (next == g_tx_tail) {
            hal_sleep(); /* the UDRE interrupt frees a slot */
        }
        g_tx_buf[g_tx_head] = data[i];
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
        {
            g_tx_head = next;
            UCSR0B |= (uint8_t)(1u << UDRIE0);
        }
    }
    return len;
}

void hal_uart_flush(void)
{
    while (g_tx_tail != g_tx_head) {
        hal_sleep();
    }
}

void hal_uart_rx_enable(bool on)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (on) {
            PORTD &= (uint8_t)~(1u << PD0); /* the peer drives RXD: no pull-up, as always on the flgw */
            g_rx_tail = g_rx_head;
            UCSR0B |= (uint8_t)((1u << RXEN0) | (1u << RXCIE0));
        } else {
            /* Disabling the receiver also flushes its hardware buffer. */
            UCSR0B &= (uint8_t)~((1u << RXEN0) | (1u << RXCIE0));
            g_rx_tail = g_rx_head;
            PORTD |= (uint8_t)(1u << PD0);
        }
    }
}

bool hal_uart_read(uint8_t *byte)
{
    if (g_rx_tail == g_rx_head) {
        return false;
    }
    *byte = g_rx_buf[g_rx_tail];
    g_rx_tail = (uint8_t)((g_rx_tail + 1u) & (RX_RING - 1u));
    return true;
}

uint16_t hal_uart_rx_overruns(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        n = g_rx_overruns;
    }
    return n;
}

void hal_sleep(void)
{
    cli();
    if (g_dio0 || g_rx_tail != g_rx_head) {
        sei();
        return;
    }
    sleep_enable();
    sei(); /* the instruction after SEI always runs: no wake-up is lost */
    sleep_cpu();
    sleep_disable();
}
