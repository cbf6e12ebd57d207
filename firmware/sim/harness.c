/*
 * harness.c - lorasim: runs up to four firmware boards under simavr on one simulated clock
 * and lets a controller (sitl/link/simavr_bridge.py) play the radio channel between them.
 *
 *   lorasim node=build/avr/node.elf flgw=build/avr/flgw.elf glgw=build/avr/glgw.elf
 *
 * Line protocol on stdin/stdout (one command, one or more reply lines; hex is lower case):
 *   run T_US                 run every board to T_US in 1 ms lockstep quanta; stops early at the
 *                            end of the quantum in which any board's TX ended. Replies: events, then "ok T_REACHED_US".
 *   rx BOARD HEX RSSI SNR CRC  a LoRa packet finishes arriving at BOARD now, with RegPktRssiValue
 *                            RSSI (0..255), RegPktSnrValue SNR (-128..127 or the raw byte 0..255)
 *                            and CRC 1 (good) / 0 (PayloadCrcError). Reply "rx BOARD 1" when the
 *                            chip was listening, "rx BOARD 0" when the packet was missed.
 *   uart BOARD HEX           bytes for BOARD's USART RX (they enter at 9600 baud). Reply "ok".
 *   stat BOARD               "stat BOARD t_us=.. sleep_us=.. resets=.. crashed=.. tx=.. rx=..
 *                            rx_missed=.. mode=.. uart_pending=.. uart_dropped=.. wdt_resets=..
 *                            wdtcsr=.." (resets: the PC back at 0; wdt_resets: those with WDRF set,
 *                            i.e. by the watchdog; wdtcsr: the watchdog control register, decimal)
 *   quit                     "bye", exit 0.
 * Events: "tx BOARD START_US END_US HEX" (a packet left BOARD's antenna), "uart BOARD T_US HEX"
 * (bytes BOARD wrote on USART TX since the last report, first byte at T_US).
 * Errors: "err MESSAGE" and the command is ignored. simavr's own chatter goes to stderr.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "board.h"

#define MAX_BOARDS 4
#define LINE_MAX 8192
#define QUANTUM_US 1000u /* lockstep step between boards */

typedef struct {
    board_t boards[MAX_BOARDS];
    int n_boards;
    uint64_t now_us;
    bool tx_seen;
    FILE *out;
} harness_t;

static void on_tx(void *ctx, board_t *b, const uint8_t *data, uint8_t len, uint64_t start_us, uint64_t end_us)
{
    harness_t *h = ctx;
    fprintf(h->out, "tx %s %llu %llu ", b->name, (unsigned long long)start_us, (unsigned long long)end_us);
    for (uint8_t i = 0; i < len; i++) {
        fprintf(h->out, "%02x", data[i]);
    }
    fputc('\n', h->out);
    h->tx_seen = true;
}

static board_t *find_board(harness_t *h, const char *name)
{
    for (int i = 0; i < h->n_boards; i++) {
        if (strcmp(h->boards[i].name, name) == 0) {
            return &h->boards[i];
        }
    }
    return NULL;
}

static size_t parse_hex(const char *s, uint8_t *out, size_t cap, bool *ok)
{
    size_t n = 0;
    size_t len = strlen(s);
    *ok = (len % 2u) == 0u;
    for (size_t i = 0; *ok && i + 1u < len + 1u && i < len; i += 2u) {
        unsigned v;
        if (n >= cap || sscanf(s + i, "%2x", &v) != 1) {
            *ok = false;
            break;
        }
        out[n++] = (uint8_t)v;
    }
    return n;
}

static void flush_uart(harness_t *h)
{
    for (int i = 0; i < h->n_boards; i++) {
        board_t *b = &h->boards[i];
        if (b->out_len == 0u) {
            continue;
        }
        fprintf(h->out, "uart %s %llu ", b->name, (unsigned long long)b->out_t_us);
        for (size_t k = 0; k < b->out_len; k++) {
            fprintf(h->out, "%02x", b->out[k]);
        }
        fputc('\n', h->out);
        b->out_len = 0;
    }
}

/* Run all boards to target in lockstep quanta; a quantum also ends at the next TX end, so
 * the controller hears of a packet at most one quantum after it left the antenna. */
static void cmd_run(harness_t *h, uint64_t target_us)
{
    h->tx_seen = false;
    while (h->now_us < target_us && !h->tx_seen) {
        uint64_t step_to = h->now_us + QUANTUM_US;
        if (step_to > target_us) {
            step_to = target_us;
        }
        for (int i = 0; i < h->n_boards; i++) {
            uint64_t ev = sxm_next_event_us(&h->boards[i].chip);
            if (ev > h->now_us && ev < step_to) {
                step_to = ev;
            }
        }
        for (int i = 0; i < h->n_boards; i++) {
            board_run_until(&h->boards[i], step_to);
        }
        h->now_us = step_to;
        for (int i = 0; i < h->n_boards; i++) {
            sxm_advance(&h->boards[i].chip, h->now_us);
        }
    }
    flush_uart(h);
    fprintf(h->out, "ok %llu\n", (unsigned long long)h->now_us);
}

static void cmd_rx(harness_t *h, char *args)
{
    char name[32];
    char hex[LINE_MAX];
    int rssi = 0;
    int snr = 0;
    int crc = 1;
    uint8_t pkt[SXM_MAX_PACKET];
    bool ok = false;
    if (sscanf(args, "%31s %8191s %d %d %d", name, hex, &rssi, &snr, &crc) != 5) {
        fprintf(h->out, "err rx needs BOARD HEX RSSI SNR CRC\n");
        return;
    }
    board_t *b = find_board(h, name);
    size_t n = parse_hex(hex, pkt, sizeof(pkt), &ok);
    if (b == NULL || !ok || n == 0u || rssi < 0 || rssi > 255 || snr < -128 || snr > 255) {
        fprintf(h->out, "err rx: bad board, hex or register value\n");
        return;
    }
    bool got = sxm_inject_rx(&b->chip, pkt, (uint8_t)n, (uint8_t)rssi, (uint8_t)(snr & 0xFF), crc != 0);
    fprintf(h->out, "rx %s %d\n", b->name, got ? 1 : 0);
}

static void cmd_uart(harness_t *h, char *args)
{
    char name[32];
    static char hex[LINE_MAX];
    static uint8_t bytes[LINE_MAX / 2];
    bool ok = false;
    if (sscanf(args, "%31s %8191s", name, hex) != 2) {
        fprintf(h->out, "err uart needs BOARD HEX\n");
        return;
    }
    board_t *b = find_board(h, name);
    size_t n = parse_hex(hex, bytes, sizeof(bytes), &ok);
    if (b == NULL || !ok) {
        fprintf(h->out, "err uart: bad board or hex\n");
        return;
    }
    (void)board_uart_queue(b, bytes, n);
    fprintf(h->out, "ok\n");
}

static void cmd_stat(harness_t *h, char *args)
{
    char name[32];
    board_t *b = (sscanf(args, "%31s", name) == 1) ? find_board(h, name) : NULL;
    if (b == NULL) {
        fprintf(h->out, "err stat: unknown board\n");
        return;
    }
    fprintf(h->out,
            "stat %s t_us=%llu sleep_us=%llu resets=%u crashed=%d tx=%u rx=%u rx_missed=%u mode=%u "
            "uart_pending=%zu uart_dropped=%u wdt_resets=%u wdtcsr=%u\n",
            b->name, (unsigned long long)board_now_us(b), (unsigned long long)(b->sleep_cycles / 16u),
            (unsigned)b->resets, b->crashed ? 1 : 0, (unsigned)b->chip.n_tx, (unsigned)b->chip.n_rx,
            (unsigned)b->chip.n_rx_missed, (unsigned)sxm_mode(&b->chip), b->uart_q_len,
            (unsigned)b->uart_q_dropped, (unsigned)b->wdt_resets, (unsigned)board_wdtcsr(b));
}

int main(int argc, char **argv)
{
    static harness_t h;
    static char line[LINE_MAX + 64];
    /* The protocol owns the real stdout; anything simavr prints goes to stderr. */
    int proto_fd = dup(STDOUT_FILENO);
    if (proto_fd < 0 || dup2(STDERR_FILENO, STDOUT_FILENO) < 0) {
        perror("lorasim: dup");
        return 1;
    }
    h.out = fdopen(proto_fd, "w");
    if (h.out == NULL) {
        perror("lorasim: fdopen");
        return 1;
    }
    for (int i = 1; i < argc; i++) {
        char *eq = strchr(argv[i], '=');
        if (eq == NULL || h.n_boards >= MAX_BOARDS || (size_t)(eq - argv[i]) >= sizeof(h.boards[0].name)) {
            fprintf(stderr, "usage: lorasim NAME=FIRMWARE.elf ... (at most %d boards)\n", MAX_BOARDS);
            return 2;
        }
        *eq = '\0';
        if (board_init(&h.boards[h.n_boards], argv[i], eq + 1, on_tx, &h) != 0) {
            return 1;
        }
        h.n_boards++;
    }
    if (h.n_boards == 0) {
        fprintf(stderr, "usage: lorasim NAME=FIRMWARE.elf ... (at most %d boards)\n", MAX_BOARDS);
        return 2;
    }
    fprintf(h.out, "ready %d\n", h.n_boards);
    fflush(h.out);
    while (fgets(line, sizeof(line), stdin) != NULL) {
        line[strcspn(line, "\r\n")] = '\0';
        char *args = strchr(line, ' ');
        if (args != NULL) {
            *args++ = '\0';
        } else {
            args = line + strlen(line);
        }
        if (strcmp(line, "run") == 0) {
            unsigned long long t = strtoull(args, NULL, 10);
            cmd_run(&h, (uint64_t)t);
        } else if (strcmp(line, "rx") == 0) {
            cmd_rx(&h, args);
        } else if (strcmp(line, "uart") == 0) {
            cmd_uart(&h, args);
        } else if (strcmp(line, "stat") == 0) {
            cmd_stat(&h, args);
        } else if (strcmp(line, "quit") == 0) {
            fprintf(h.out, "bye\n");
            fflush(h.out);
            return 0;
        } else if (line[0] != '\0') {
            fprintf(h.out, "err unknown command %s\n", line);
        }
        fflush(h.out);
    }
    return 0;
}
