/* test_nmea.c - NMEA parser: good sentences, bad checksums, truncation, garbage, overlong lines. */
#include <stdio.h>
#include <string.h>

#include "golden_vectors.h"
#include "minitest.h"
#include "nmea.h"

static nmea_result_t feed_str(nmea_parser_t *p, const char *s)
{
    nmea_result_t last = NMEA_NONE;
    for (; *s != '\0'; s++) {
        nmea_result_t r = nmea_feed(p, (uint8_t)*s);
        if (r != NMEA_NONE) {
            last = r;
        }
    }
    return last;
}

/* "$" body "*HH\r\n" with the right checksum. */
static void make_sentence(char *out, size_t cap, const char *body)
{
    uint8_t sum = 0;
    for (const char *c = body; *c != '\0'; c++) {
        sum ^= (uint8_t)*c;
    }
    snprintf(out, cap, "$%s*%02X\r\n", body, sum);
}

static void test_classic(void)
{
    nmea_parser_t p;
    nmea_init(&p);
    /* The textbook sentences, checksums as published. */
    CHECK_EQ_INT(feed_str(&p, "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n"), NMEA_GGA,
                 "classic GGA");
    CHECK(p.fix.valid, "GGA fix valid");
    CHECK_EQ_INT(p.fix.lat_e7, 481173000l, "lat 48 deg 07.038'");
    CHECK_EQ_INT(p.fix.lon_e7, 115166667l, "lon 11 deg 31.000' (rounded)");
    CHECK_EQ_INT(p.fix.alt_msl_mm, 545400l, "altitude");
    CHECK_EQ_INT(p.fix.time_of_day_ms, (12ul * 3600ul + 35ul * 60ul + 19ul) * 1000ul, "time");
    CHECK_EQ_INT(p.fix.satellites, 8, "satellites");
    CHECK_EQ_INT(p.fix.hdop_x100, 90, "hdop");
    CHECK_EQ_INT(feed_str(&p, "$GPRMC,123520,A,4807.038,S,01131.000,W,022.4,084.4,230394,003.1,W*6A\r\n"),
                 NMEA_ERR_CHECKSUM, "RMC with a changed body but the old checksum");
    CHECK_EQ_INT(p.fix.lat_e7, 481173000l, "fix untouched by a bad sentence");
    CHECK_EQ_INT(feed_str(&p, "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n"), NMEA_RMC,
                 "classic RMC");
    CHECK_EQ_INT(p.fix.date_ddmmyy, 230394ul, "RMC date");
    CHECK_EQ_INT(p.fix.updates, 2, "two fixes applied");
    CHECK_EQ_INT(p.n_bad_checksum, 1, "one bad checksum counted");
}

static void test_validity(void)
{
    nmea_parser_t p;
    char s[128];
    nmea_init(&p);
    make_sentence(s, sizeof(s), "GNGGA,010203.45,3436.22332,S,05822.8955,W,2,12,0.7,-12.3,M,0.0,M,,");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_GGA, "GN talker GGA");
    CHECK_EQ_INT(p.fix.lat_e7, -346037220l, "south");
    CHECK_EQ_INT(p.fix.lon_e7, -583815917l, "west");
    CHECK_EQ_INT(p.fix.alt_msl_mm, -12300l, "below MSL");
    CHECK_EQ_INT(p.fix.time_of_day_ms, 3723450ul, "time with centiseconds");
    make_sentence(s, sizeof(s), "GPGGA,010204.00,,,,,0,00,99.99,,,,,,");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_GGA, "GGA without fix");
    CHECK(!p.fix.valid, "quality 0 clears validity");
    CHECK_EQ_INT(p.fix.time_of_day_ms, 3724000ul, "time still tracked without a fix");
    make_sentence(s, sizeof(s), "GPRMC,010205.00,A,4723.86452,N,00832.73564,E,0.0,0.0,141226,,,A");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_RMC, "RMC with mode field");
    CHECK(p.fix.valid && p.fix.lat_e7 == 473977420l && p.fix.lon_e7 == 85455940l, "RMC position");
    make_sentence(s, sizeof(s), "GPRMC,010206.00,V,,,,,,,141226,,,N");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_RMC, "RMC void");
    CHECK(!p.fix.valid, "status V clears validity");
    make_sentence(s, sizeof(s), "GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_OTHER, "GSV ignored");
    make_sentence(s, sizeof(s), "GPGGA,010207.00,48x7.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_ERR_FORMAT, "bad latitude digits");
    make_sentence(s, sizeof(s), "GPGGA,010207.00,4807.038,Q,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_ERR_FORMAT, "bad hemisphere");
    make_sentence(s, sizeof(s), "GPGGA,250000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_ERR_FORMAT, "hour 25");
    make_sentence(s, sizeof(s), "GPGGA,010207.00,9107.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_ERR_FORMAT, "latitude 91");
    make_sentence(s, sizeof(s), "GPGGA,010207.00,4807.038,N");
    CHECK_EQ_INT(feed_str(&p, s), NMEA_ERR_FORMAT, "too few fields");
    CHECK(!p.fix.valid, "no bad sentence revived the fix");
}

static void test_robustness(void)
{
    nmea_parser_t p;
    char good[128];
    nmea_init(&p);
    make_sentence(good, sizeof(good), "GPGGA,111111.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");

    CHECK_EQ_INT(feed_str(&p, "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,\r\n"),
                 NMEA_ERR_CHECKSUM, "missing checksum");
    CHECK_EQ_INT(feed_str(&p, "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*4\r\n"),
                 NMEA_ERR_CHECKSUM, "one-digit checksum");
    CHECK_EQ_INT(feed_str(&p, "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*G7\r\n"),
                 NMEA_ERR_CHECKSUM, "non-hex checksum");
    /* Truncated line: a new '$' restarts, the cut line is never parsed. */
    CHECK_EQ_INT(feed_str(&p, "$GPGGA,123519,4807.0"), NMEA_NONE, "partial line pending");
    CHECK_EQ_INT(feed_str(&p, good), NMEA_GGA, "good line after a truncated one");
    CHECK_EQ_INT(p.fix.time_of_day_ms, 40271000ul, "time from the good line");
    /* The same sentence split byte by byte across many feeds is the same sentence. */
    nmea_parser_t q;
    nmea_init(&q);
    nmea_result_t last = NMEA_NONE;
    for (size_t i = 0; good[i] != '\0'; i++) {
        last = nmea_feed(&q, (uint8_t)good[i]);
    }
    CHECK_EQ_INT(last, NMEA_GGA, "byte-wise feed");
    /* Garbage: binary bytes before and inside a line. */
    const uint8_t junk[] = {0x00, 0xFF, 0x13, '*', ',', 0x80, '\n', '\r'};
    for (size_t i = 0; i < sizeof(junk); i++) {
        CHECK_EQ_INT(nmea_feed(&p, junk[i]), NMEA_NONE, "junk outside a sentence is ignored");
    }
    CHECK_EQ_INT(feed_str(&p, "$GPGGA,1\x01" "23519*00\r\n"), NMEA_ERR_GARBAGE, "control byte in a line");
    /* Overlong: 200 printable bytes without a newline, then the good line. */
    char longline[256];
    memset(longline, 'A', sizeof(longline));
    longline[0] = '$';
    longline[200] = '\n';
    longline[201] = '\0';
    CHECK_EQ_INT(feed_str(&p, longline), NMEA_ERR_OVERLONG, "overlong line dropped");
    CHECK_EQ_INT(feed_str(&p, good), NMEA_GGA, "recovers after an overlong line");
    CHECK_EQ_INT(p.n_overlong, 1, "overlong counted");

    /* Pseudo-random byte storm (seeded LCG), with good lines mixed in: never stuck. */
    uint32_t x = 12345u;
    unsigned parsed = 0;
    for (int round = 0; round < 200; round++) {
        for (int i = 0; i < 300; i++) {
            x = x * 1103515245u + 12345u;
            uint8_t b = (uint8_t)(x >> 16);
            if ((x >> 8 & 0x3Fu) == 0u) {
                b = '$';
            }
            (void)nmea_feed(&p, b);
        }
        (void)nmea_feed(&p, '\n');
        if (feed_str(&p, good) == NMEA_GGA) {
            parsed++;
        }
    }
    CHECK_EQ_INT(parsed, 200u, "every good line after a storm parses");
}

static void test_golden_coords(void)
{
    for (size_t i = 0; i < GV_COUNT(GV_NMEA); i++) {
        int32_t e7 = 0;
        bool ok = nmea_parse_coord(GV_NMEA[i].text, GV_NMEA[i].hemisphere, &e7);
        CHECK(ok && e7 == GV_NMEA[i].coord_e7, "%s %c: ok=%d e7=%ld want %ld", GV_NMEA[i].text,
              GV_NMEA[i].hemisphere, ok, (long)e7, (long)GV_NMEA[i].coord_e7);
    }
    CHECK(GV_COUNT(GV_NMEA) >= 5u, "golden NMEA cases present");
}

/* The SITL's NMEA writer output -> the fix a gateway must take from it. */
static void test_golden_fixes(void)
{
    for (size_t i = 0; i < GV_COUNT(GV_NMEA_FIX); i++) {
        const gv_nmea_fix_t *v = &GV_NMEA_FIX[i];
        for (int order = 0; order < 3; order++) {
            nmea_parser_t p;
            nmea_init(&p);
            /* GGA then RMC, RMC then GGA, GGA alone */
            if (order == 1) {
                (void)feed_str(&p, v->rmc);
            }
            nmea_result_t r = feed_str(&p, v->gga);
            CHECK(r == NMEA_GGA, "%s: GGA parses (%d)", v->name, r);
            if (order == 0) {
                CHECK(feed_str(&p, v->rmc) == NMEA_RMC, "%s: RMC parses", v->name);
            }
            const nmea_fix_t *f = &p.fix;
            CHECK(f->valid == v->fix.valid, "%s/%d: valid %d", v->name, order, f->valid);
            CHECK(f->time_of_day_ms == v->fix.gps_time_ms, "%s/%d: time %lu want %lu", v->name, order,
                  (unsigned long)f->time_of_day_ms, (unsigned long)v->fix.gps_time_ms);
            if (v->fix.valid) {
                CHECK(f->lat_e7 == v->fix.lat_e7 && f->lon_e7 == v->fix.lon_e7 && f->alt_msl_mm == v->fix.alt_mm,
                      "%s/%d: position %ld %ld %ld", v->name, order, (long)f->lat_e7, (long)f->lon_e7,
                      (long)f->alt_msl_mm);
            }
        }
    }
    CHECK(GV_COUNT(GV_NMEA_FIX) >= 3u, "golden NMEA fixes present");
}

static nmea_result_t feed_body(nmea_parser_t *p, const char *body)
{
    char s[128];
    make_sentence(s, sizeof(s), body);
    return feed_str(p, s);
}

/* Numbers too large for 32 bits once scaled (altitude to mm, HDOP x100, time to ms) are
 * rejected, not wrapped modulo 2^32 into small plausible values. */
static void test_overflow(void)
{
    nmea_parser_t p;
    nmea_init(&p);
    /* 4294968.0 m = 4294968000 mm wrapped to 704 mm */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,120000.00,4530.00000,N,00630.00000,E,1,08,0.9,4294968.0,M,0.0,M,,"),
                 NMEA_ERR_FORMAT, "altitude 4294968.0 m");
    CHECK(!p.fix.valid && p.fix.alt_msl_mm == 0, "no fix from it (alt %ld)", (long)p.fix.alt_msl_mm);
    /* HDOP 42949673 = 4294967300 x100 wrapped to 4, under the 0xFFFF limit */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,120000.00,4530.00000,N,00630.00000,E,1,08,42949673,500.0,M,0.0,M,,"),
                 NMEA_ERR_FORMAT, "HDOP 42949673");
    CHECK(!p.fix.valid && p.fix.hdop_x100 == 0, "no fix from it (hdop %u)", p.fix.hdop_x100);
    /* time 12884902 (not hhmmss) = 12884902000 ms wrapped to 112 */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,12884902,4530.00000,N,00630.00000,E,1,08,0.9,500.0,M,0.0,M,,"),
                 NMEA_ERR_FORMAT, "time 12884902");
    CHECK_EQ_INT(feed_body(&p, "GPGGA,12884902,,,,,0,00,99.99,,,,,,"), NMEA_GGA, "no-fix GGA, bad time");
    CHECK_EQ_INT(p.fix.time_of_day_ms, 0, "a bad time field leaves the time alone");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,12884902,V,,,,,,,141226,,,N"), NMEA_RMC, "void RMC, bad time");
    CHECK_EQ_INT(p.fix.time_of_day_ms, 0, "still no time");
    /* the time field is exactly hhmmss before the fraction */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,0123456.00,4530.00000,N,00630.00000,E,1,08,0.9,500.0,M,0.0,M,,"),
                 NMEA_ERR_FORMAT, "7-digit time");
    CHECK_EQ_INT(feed_body(&p, "GPGGA,12345.00,4530.00000,N,00630.00000,E,1,08,0.9,500.0,M,0.0,M,,"),
                 NMEA_ERR_FORMAT, "5-digit time");
    CHECK_EQ_INT(p.n_bad_format, 5, "bad fields counted");
    /* the limits themselves still parse */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,235960.999,4530.0,N,00630.0,E,1,08,655.35,2147483.647,M,0.0,M,,"),
                 NMEA_GGA, "largest altitude and HDOP");
    CHECK(p.fix.valid && p.fix.alt_msl_mm == 2147483647l && p.fix.hdop_x100 == 65535u &&
              p.fix.time_of_day_ms == 86400999ul,
          "alt %ld hdop %u time %lu", (long)p.fix.alt_msl_mm, p.fix.hdop_x100, (unsigned long)p.fix.time_of_day_ms);
    CHECK_EQ_INT(feed_body(&p, "GPGGA,120000,4530.00000,N,00630.00000,E,1,08,1,-2147483.647,M,0.0,M,,"), NMEA_GGA,
                 "lowest altitude, integer HDOP, time without fraction");
    CHECK(p.fix.alt_msl_mm == -2147483647l && p.fix.hdop_x100 == 100u && p.fix.time_of_day_ms == 43200000ul,
          "alt %ld hdop %u", (long)p.fix.alt_msl_mm, p.fix.hdop_x100);

    /* Seeded random altitudes, 1..10 integer digits and 0..4 decimals, either sign: accepted
     * exactly when the value in mm (extra decimals truncated) fits an int32, and then exact. */
    uint32_t x = 2024u;
    unsigned wrong = 0;
    unsigned accepted = 0;
    for (int k = 0; k < 4000; k++) {
        char alt[24];
        char body[120];
        size_t n = 0;
        x = x * 1103515245u + 12345u;
        unsigned int_digits = 1u + (x >> 16) % 10u;
        x = x * 1103515245u + 12345u;
        unsigned decimals = (x >> 16) % 5u;
        bool neg = ((x >> 24) & 1u) != 0u;
        unsigned long long mm = 0;
        if (neg) {
            alt[n++] = '-';
        }
        for (unsigned i = 0; i < int_digits + decimals; i++) {
            x = x * 1103515245u + 12345u;
            unsigned d = (x >> 16) % 10u;
            if (i == int_digits) {
                alt[n++] = '.';
            }
            alt[n++] = (char)('0' + d);
            if (i < int_digits + 3u) {
                mm = mm * 10u + d;
            }
        }
        alt[n] = '\0';
        for (unsigned i = decimals; i < 3u; i++) {
            mm *= 10u;
        }
        bool fits = mm <= 0x7FFFFFFFull;
        nmea_parser_t q;
        nmea_init(&q);
        snprintf(body, sizeof(body), "GPGGA,120000,4530.0,N,00630.0,E,1,08,0.9,%s,M,,M,,", alt);
        nmea_result_t r = feed_body(&q, body);
        long long want = neg ? -(long long)mm : (long long)mm;
        bool ok = fits ? (r == NMEA_GGA && q.fix.alt_msl_mm == want) : (r == NMEA_ERR_FORMAT && !q.fix.valid);
        if (!ok && wrong++ == 0u) {
            CHECK(0, "altitude '%s': result %d alt %ld, want %s %lld", alt, r, (long)q.fix.alt_msl_mm,
                  fits ? "accepted" : "rejected", want);
        }
        accepted += fits ? 1u : 0u;
    }
    CHECK_EQ_INT(wrong, 0, "random altitudes parsed wrongly");
    CHECK(accepted > 1000u && accepted < 3000u, "both outcomes exercised (%u of 4000 fit)", accepted);
}

/* The altitude sent with a fix belongs to that fix: a 2D fix (GGA with an empty altitude) is
 * a position without altitude, an RMC position more than one epoch after the last GGA drops
 * that GGA's altitude, and dead reckoning (GGA quality 6, RMC mode E) is no fix. */
static void test_alt_belongs_to_fix(void)
{
    nmea_parser_t p;
    nmea_init(&p);
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100000.00,4807.03800,N,01131.00000,E,1,08,0.9,545.4,M,46.9,M,,"), NMEA_GGA,
                 "3D fix");
    CHECK(p.fix.valid && p.fix.have_alt && p.fix.alt_msl_mm == 545400l, "altitude %ld", (long)p.fix.alt_msl_mm);
    /* 2D fix: accepted as a position-only update, not rejected whole */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100001.00,4810.00000,N,01131.00000,E,1,04,2.5,,M,,M,,"), NMEA_GGA,
                 "2D fix GGA (empty altitude)");
    CHECK(p.fix.valid && p.fix.lat_e7 == 481666667l && p.fix.time_of_day_ms == 36001000ul,
          "2D fix position %ld time %lu", (long)p.fix.lat_e7, (unsigned long)p.fix.time_of_day_ms);
    CHECK(!p.fix.have_alt, "2D fix: altitude unknown (alt %ld)", (long)p.fix.alt_msl_mm);
    CHECK_EQ_INT(p.fix.satellites, 4, "2D fix satellites");
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100001.00,4810.00000,N,01131.00000,E,1,04,2.5,-,M,,M,,"), NMEA_ERR_FORMAT,
                 "a lone minus is no altitude");

    /* RMC in the same epoch as the GGA, and RMC printed before the next epoch's GGA: kept */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100002.00,4807.03800,N,01131.00000,E,1,08,0.9,545.4,M,46.9,M,,"), NMEA_GGA,
                 "3D fix again");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,100002.00,A,4807.03800,N,01131.00000,E,0.0,0.0,141226,,,A"), NMEA_RMC,
                 "RMC of the same epoch");
    CHECK(p.fix.have_alt && p.fix.alt_msl_mm == 545400l, "same-epoch RMC keeps the GGA altitude");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,100003.00,A,4807.04000,N,01131.00000,E,0.0,0.0,141226,,,A"), NMEA_RMC,
                 "next epoch's RMC before its GGA");
    CHECK(p.fix.have_alt, "altitude one epoch old kept (RMC-before-GGA receivers)");
    /* RMC only from now on: the old altitude is not carried with newer positions */
    CHECK_EQ_INT(feed_body(&p, "GPRMC,100004.00,A,4404.13993,N,12118.86023,W,0.0,0.0,141226,,,A"), NMEA_RMC,
                 "RMC two epochs after the GGA");
    CHECK(p.fix.valid && p.fix.lat_e7 == 440689988l && p.fix.lon_e7 == -1213143372l, "RMC position");
    CHECK(!p.fix.have_alt, "RMC 2 s after the last GGA: altitude no longer belongs to the position");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,100003.00,A,4807.04000,N,01131.00000,E,0.0,0.0,141226,,,A"), NMEA_RMC,
                 "RMC");
    CHECK(!p.fix.have_alt, "dropped altitude stays dropped until a GGA");
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100005.00,4807.03800,N,01131.00000,E,1,08,0.9,600.0,M,46.9,M,,"), NMEA_GGA,
                 "GGA");
    CHECK(p.fix.have_alt && p.fix.alt_msl_mm == 600000l, "a GGA brings the altitude back");
    /* across midnight the age is taken modulo one day */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,235959.50,4807.03800,N,01131.00000,E,1,08,0.9,545.4,M,46.9,M,,"), NMEA_GGA,
                 "GGA before midnight");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,000000.40,A,4807.03800,N,01131.00000,E,0.0,0.0,151226,,,A"), NMEA_RMC,
                 "RMC after midnight");
    CHECK(p.fix.have_alt, "0.9 s across midnight is one epoch");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,000001.60,A,4807.03800,N,01131.00000,E,0.0,0.0,151226,,,A"), NMEA_RMC,
                 "RMC 2.1 s after the GGA");
    CHECK(!p.fix.have_alt, "2.1 s across midnight is too old");

    /* dead reckoning is no GPS fix */
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100006.00,4807.03800,N,01131.00000,E,1,08,0.9,545.4,M,46.9,M,,"), NMEA_GGA,
                 "GGA quality 1");
    CHECK(p.fix.valid, "quality 1 is a fix");
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100007.00,4807.03800,N,01131.00000,E,6,00,99.9,545.4,M,46.9,M,,"), NMEA_GGA,
                 "GGA quality 6");
    CHECK(!p.fix.valid, "quality 6 (dead reckoning) is not a fix");
    CHECK_EQ_INT(p.fix.fix_quality, 6, "quality kept");
    CHECK_EQ_INT(p.fix.time_of_day_ms, 36007000ul, "time still tracked");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,100007.00,A,4807.03800,N,01131.00000,E,0.0,0.0,141226,,,E"), NMEA_RMC,
                 "RMC status A, mode E (u-blox dead reckoning)");
    CHECK(!p.fix.valid, "RMC mode E is not a fix");
    CHECK_EQ_INT(feed_body(&p, "GPRMC,100008.00,A,4807.03800,N,01131.00000,E,0.0,0.0,141226,,,D"), NMEA_RMC,
                 "RMC mode D");
    CHECK(p.fix.valid, "RMC mode D (differential) is a fix");
    CHECK_EQ_INT(feed_body(&p, "GNRMC,100009.00,A,4807.03800,N,01131.00000,E,0.0,0.0,141226,,,N,V"), NMEA_RMC,
                 "RMC mode N with a nav status (NMEA 4.1)");
    CHECK(!p.fix.valid, "RMC mode N is not a fix");
    CHECK_EQ_INT(feed_body(&p, "GPGGA,100010.00,4807.03800,N,01131.00000,E,2,08,0.9,545.4,M,46.9,M,,"), NMEA_GGA,
                 "GGA quality 2");
    CHECK(p.fix.valid && p.fix.fix_quality == 2u, "DGPS is a fix");
}

void suite_nmea(void)
{
    test_alt_belongs_to_fix();
    test_overflow();
    test_golden_fixes();
    test_classic();
    test_validity();
    test_robustness();
    test_golden_coords();
}
