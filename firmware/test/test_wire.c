/* test_wire.c - the C codec against firmware/protocol/golden_vectors.json. */
#include <string.h>

#include "golden_vectors.h"
#include "minitest.h"
#include "wire.h"

static bool report_eq(const wire_report_t *a, const wire_report_t *b)
{
    return a->node_id == b->node_id && a->seq == b->seq && a->missed_beacon == b->missed_beacon &&
           a->gps_fix_valid == b->gps_fix_valid && a->rssi_dbm == b->rssi_dbm && a->snr_q == b->snr_q &&
           a->lat_e7 == b->lat_e7 && a->lon_e7 == b->lon_e7 && a->alt_mm == b->alt_mm &&
           a->gps_time_ms == b->gps_time_ms && memcmp(a->mac, b->mac, WIRE_MAC_LEN) == 0;
}

static bool frame_eq(const wire_frame_t *a, const wire_frame_t *b)
{
    return a->type == b->type && report_eq(&a->report, &b->report) &&
           (a->type != WIRE_TYPE_RELAYED_REPORT || (a->gl_rssi_dbm == b->gl_rssi_dbm && a->gl_snr_q == b->gl_snr_q));
}

static void test_frames(void)
{
    size_t n_valid = 0;
    for (size_t i = 0; i < GV_COUNT(GV_FRAMES); i++) {
        const gv_frame_t *v = &GV_FRAMES[i];
        wire_frame_t got;
        memset(&got, 0, sizeof(got));
        wire_status_t st = wire_decode_frame(v->bytes, v->len, &got);
        CHECK(st == v->reason, "%s: decode status %d, want %d", v->name, st, v->reason);
        if (v->reason != WIRE_OK) {
            continue;
        }
        n_valid++;
        CHECK(frame_eq(&got, &v->frame), "%s: decoded fields differ", v->name);
        uint8_t out[WIRE_MAX_FRAME];
        size_t len = 0;
        if (v->frame.type == WIRE_TYPE_REPORT) {
            st = wire_encode_report(&v->frame.report, out, sizeof(out), &len);
        } else {
            st = wire_encode_relayed(&v->frame.report, v->frame.gl_rssi_dbm, v->frame.gl_snr_q, out, sizeof(out),
                                     &len);
        }
        CHECK(st == WIRE_OK && len == v->len && memcmp(out, v->bytes, len) == 0, "%s: encoding differs", v->name);
        CHECK_EQ_INT(wire_encode_report(&v->frame.report, out, WIRE_REPORT_FRAME_LEN - 1u, &len), WIRE_ERR_BUFFER,
                     "short output buffer");
    }
    CHECK(n_valid >= 10u && GV_COUNT(GV_FRAMES) >= 30u, "golden frames present (%zu valid of %zu)", n_valid,
          GV_COUNT(GV_FRAMES));

    /* The encoder refuses what the spec forbids. */
    wire_report_t r = GV_FRAMES[0].frame.report;
    uint8_t out[WIRE_MAX_FRAME];
    size_t len = 0;
    r.missed_beacon = true;
    CHECK_EQ_INT(wire_encode_report(&r, out, sizeof(out), &len), WIRE_ERR_BAD_FIELD, "missed beacon with rssi");
    r = GV_FRAMES[0].frame.report;
    r.gps_fix_valid = false;
    CHECK_EQ_INT(wire_encode_report(&r, out, sizeof(out), &len), WIRE_ERR_BAD_FIELD, "no fix with a position");
    r = GV_FRAMES[0].frame.report;
    r.gps_time_ms = WIRE_GPS_TIME_MS_LIMIT;
    CHECK_EQ_INT(wire_encode_report(&r, out, sizeof(out), &len), WIRE_ERR_BAD_FIELD, "time out of range");
}

typedef struct {
    wire_frame_t frames[8];
    size_t n;
} sink_t;

static void sink(void *ctx, const wire_frame_t *f)
{
    sink_t *s = ctx;
    if (s->n < 8u) {
        s->frames[s->n] = *f;
    }
    s->n++;
}

static void run_stream(const gv_stream_t *v, size_t chunk, const char *how)
{
    wire_stream_t s;
    sink_t out;
    memset(&out, 0, sizeof(out));
    wire_stream_init(&s);
    for (size_t pos = 0; pos < v->len; pos += chunk) {
        size_t n = (v->len - pos < chunk) ? v->len - pos : chunk;
        wire_stream_feed(&s, v->bytes + pos, n, sink, &out);
    }
    CHECK(out.n == v->n_frames, "%s (%s): %zu frames, want %zu", v->name, how, out.n, v->n_frames);
    for (size_t i = 0; i < out.n && i < v->n_frames; i++) {
        CHECK(frame_eq(&out.frames[i], &v->frames[i]), "%s (%s): frame %zu differs", v->name, how, i);
    }
    const uint32_t got[8] = {s.frames_ok, s.crc_errors,    s.length_errors, s.unknown,
                             s.field_errors, s.bytes_skipped, s.resyncs,      s.len};
    static const char *const names[8] = {"frames_ok",    "crc_errors",    "length_errors", "unknown",
                                         "field_errors", "bytes_skipped", "resyncs",       "buffered"};
    for (size_t k = 0; k < 8u; k++) {
        CHECK(got[k] == v->counters[k], "%s (%s): %s = %u, want %u", v->name, how, names[k], got[k],
              v->counters[k]);
    }
}

static void test_streams(void)
{
    for (size_t i = 0; i < GV_COUNT(GV_STREAMS); i++) {
        run_stream(&GV_STREAMS[i], 1u, "byte by byte");
        run_stream(&GV_STREAMS[i], 7u, "7-byte chunks");
        run_stream(&GV_STREAMS[i], 1000u, "one chunk");
    }
    CHECK(GV_COUNT(GV_STREAMS) >= 5u, "golden streams present");
}

static void test_beacons(void)
{
    for (size_t i = 0; i < GV_COUNT(GV_BEACONS); i++) {
        const gv_beacon_t *v = &GV_BEACONS[i];
        wire_beacon_t b;
        wire_status_t st = wire_decode_beacon(v->bytes, v->len, &b);
        CHECK(st == v->reason, "%s: status %d, want %d", v->name, st, v->reason);
        if (v->reason != WIRE_OK) {
            continue;
        }
        CHECK(b.node_id == v->beacon.node_id && b.seq == v->beacon.seq &&
                  memcmp(b.mac, v->beacon.mac, WIRE_MAC_LEN) == 0,
              "%s: fields", v->name);
        uint8_t out[WIRE_BEACON_LEN];
        CHECK(wire_encode_beacon(&v->beacon, out) == WIRE_OK && memcmp(out, v->bytes, WIRE_BEACON_LEN) == 0,
              "%s: encoding", v->name);
    }
    CHECK(GV_COUNT(GV_BEACONS) >= 5u, "golden beacons present");
    /* CRC-16/CCITT-FALSE and CRC-8 check values for "123456789". */
    const uint8_t check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    CHECK_EQ_INT(wire_crc16(check, 9), 0x29B1, "crc16 check value");
    CHECK_EQ_INT(wire_crc8(check, 9), 0xFB, "crc8 (poly 07, init FF) check value");
}

static void count_bytes(void *ctx, const wire_frame_t *f)
{
    size_t *n = ctx;
    *n += (f->type == WIRE_TYPE_REPORT) ? WIRE_REPORT_FRAME_LEN : WIRE_RELAYED_FRAME_LEN;
}

/* Random bytes with real frames and bit flips mixed in (seeded LCG, under ASan/UBSan): the
 * stream decoder never loses track of a byte, and decode_frame never reads out of bounds. */
static void test_fuzz(void)
{
    wire_stream_t s;
    wire_stream_init(&s);
    size_t fed = 0;
    size_t in_frames = 0;
    uint32_t x = 2024u;
    uint8_t chunk[96];
    for (int round = 0; round < 20000; round++) {
        x = x * 1103515245u + 12345u;
        size_t n = 1u + (x >> 16) % sizeof(chunk);
        const gv_frame_t *v = &GV_FRAMES[(x >> 8) % GV_COUNT(GV_FRAMES)];
        if ((x & 3u) == 0u && v->len <= sizeof(chunk)) {
            memcpy(chunk, v->bytes, v->len);
            n = v->len;
            if ((x & 4u) != 0u) {
                chunk[(x >> 20) % n] ^= (uint8_t)(1u << ((x >> 12) & 7u));
            }
        } else {
            for (size_t i = 0; i < n; i++) {
                x = x * 1103515245u + 12345u;
                chunk[i] = ((x >> 24) & 7u) == 0u ? WIRE_SYNC0 : (uint8_t)(x >> 16);
            }
        }
        wire_frame_t f;
        (void)wire_decode_frame(chunk, n, &f);
        wire_stream_feed(&s, chunk, n, count_bytes, &in_frames);
        fed += n;
    }
    CHECK(fed == in_frames + s.bytes_skipped + s.len, "every byte accounted: fed %zu, frames %zu, skipped %u, "
          "buffered %u", fed, in_frames, s.bytes_skipped, (unsigned)s.len);
    CHECK(s.frames_ok > 500u && s.crc_errors > 100u, "fuzz exercised frames (%u) and bad CRCs (%u)", s.frames_ok,
          s.crc_errors);
}

void suite_wire(void)
{
    test_fuzz();
    test_frames();
    test_beacons();
    test_streams();
}
